"""Expectations on a run's summary metrics: what they are and how an ``expect:`` block is parsed.

An experiment file's ``expect:`` block maps summary metrics to bounds, for every policy or per policy::

    expect:
      collision_rate: {max: 0}          # every policy (variant) of the run
      success_rate: {min: 0.95}
      level2_paper_rule:                # only this policy (a variant name or a Level II agent name)
        decision_latency_min_s: {min: 0}

Pure data and parsing (no simulator, no runner): :mod:`marl_land.config` validates an experiment's block
with :func:`parse_block`; :mod:`marl_land.runner.expect` adds the command line's rules, the check against a
run's summary and the pass/fail table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

METRICS = (
    "success_rate", "collision_rate", "premature_rate", "level1_on_target_rate", "level2_on_target_rate",
    "min_separation_m", "min_separation_worst_m", "decision_latency_s", "decision_latency_min_s",
    "level1_landed_at_s", "level2_landed_at_s", "both_landed_at_s", "level2_waiting_s",
    "level2_sees_level1_s", "decision_at_s", "intrusion_s",
    "level1_landing_error_m", "level2_landing_error_m", "detector_recall",
    "detector_false_positives_per_frame", "lower_first_rate", "all_on_target_rate",
    "landing_time_slope", "landing_time_r",
)  # fmt: skip
"""Summary metrics an expectation may bound (see :func:`marl_land.runner.report.summarise`)."""


@dataclass(frozen=True)
class Expectation:
    """``metric op value`` for ``policy`` (``None``: every policy)."""

    metric: str
    op: str
    value: float
    policy: str | None = None

    def __str__(self) -> str:
        scope = f"{self.policy}:" if self.policy else ""
        return f"{scope}{self.metric} {self.op} {self.value:g}"


def check_metric(metric: str, where: str) -> None:
    """Raise a one-line ``ValueError`` (naming ``where``) unless ``metric`` is one of :data:`METRICS`."""
    if metric not in METRICS:
        raise ValueError(f"{where}: unknown metric {metric!r} (known: {', '.join(METRICS)})")


def _bounds(metric: str, bounds: object, policy: str | None, where: str) -> list[Expectation]:
    check_metric(metric, where)
    if not isinstance(bounds, Mapping) or not bounds or set(bounds) - {"min", "max"}:
        raise ValueError(f"{where}: expected {{min: X}} and/or {{max: Y}}, got {bounds!r}")
    out = []
    for key, op in (("min", ">="), ("max", "<=")):
        if key in bounds:
            value = bounds[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{where}.{key}: expected a finite number, got {value!r}")
            out.append(Expectation(metric, op, float(value), policy))
    return out


def parse_block(block: Mapping[str, Any], where: str = "expect") -> list[Expectation]:
    """The expectations of an ``expect:`` mapping (see the module docstring); errors name the key path
    below ``where`` (``""``: the key itself)."""

    def at(*keys: str) -> str:
        return ".".join([where, *keys] if where else keys)

    out: list[Expectation] = []
    for key, value in block.items():
        if key in METRICS:
            out += _bounds(key, value, None, at(key))
        elif isinstance(value, Mapping) and all(k in METRICS for k in value):
            for metric, bounds in value.items():
                out += _bounds(metric, bounds, key, at(key, metric))
        else:
            raise ValueError(
                f"{at(key)}: neither a metric ({', '.join(METRICS[:4])}, ...) nor a policy's metrics"
            )
    return out
