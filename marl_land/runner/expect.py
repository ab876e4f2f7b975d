"""Expectations on a run's summary, for users' CI: thresholds in, a pass/fail table and exit code out.

An experiment file's ``expect:`` block maps summary metrics to bounds, for every policy or per policy::

    expect:
      collision_rate: {max: 0}          # every policy (variant) of the run
      success_rate: {min: 0.95}
      level2_paper_rule:                # only this policy (a variant name or a Level II agent name)
        decision_latency_min_s: {min: 0}

``marl-land run ... --expect 'collision_rate<=0'`` adds one (``policy:metric>=value`` scopes it; operators
``<=``, ``>=``, ``<``, ``>``, ``==``). A metric that a policy does not define (``None``, e.g. a decision
latency for a policy that never decides) fails its expectation: CI must not pass on what was not measured.
"""

from __future__ import annotations

import math
import operator
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

METRICS = (
    "success_rate", "collision_rate", "premature_rate", "level1_on_target_rate", "level2_on_target_rate",
    "min_separation_m", "min_separation_worst_m", "decision_latency_s", "decision_latency_min_s",
    "level1_landed_at_s", "level2_landed_at_s", "both_landed_at_s", "level2_waiting_s", "intrusion_s",
    "level1_landing_error_m", "level2_landing_error_m", "detector_recall",
    "detector_false_positives_per_frame",
)  # fmt: skip
"""Summary metrics an expectation may bound (see :func:`marl_land.runner.report.summarise`)."""

OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt, "==": operator.eq}
_RULE = re.compile(
    r"^\s*(?:(?P<policy>[^:<>=\s]+)\s*:)?\s*(?P<metric>\w+)\s*(?P<op><=|>=|==|<|>)\s*(?P<value>\S+)\s*$"
)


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


def _check_metric(metric: str, where: str) -> None:
    if metric not in METRICS:
        raise ValueError(f"{where}: unknown metric {metric!r} (known: {', '.join(METRICS)})")


def _bounds(metric: str, bounds: object, policy: str | None, where: str) -> list[Expectation]:
    _check_metric(metric, where)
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


def parse_rule(text: str) -> Expectation:
    """One ``--expect`` rule, e.g. ``collision_rate<=0`` or ``level2_tracking:premature_rate==0``."""
    m = _RULE.match(text)
    if not m:
        raise ValueError(f"--expect {text!r}: expected METRIC OP VALUE, e.g. 'collision_rate<=0'")
    _check_metric(m["metric"], f"--expect {text!r}")
    try:
        value = float(m["value"])
    except ValueError:
        raise ValueError(f"--expect {text!r}: {m['value']!r} is not a number") from None
    return Expectation(m["metric"], m["op"], value, m["policy"])


@dataclass(frozen=True)
class Outcome:
    """One expectation checked against one policy's summary."""

    expectation: Expectation
    policy: str
    actual: float | None
    passed: bool


def check(expectations: list[Expectation], policies: Mapping[str, Mapping[str, Any]]) -> list[Outcome]:
    """Check each expectation against every policy it applies to (a variant name or its agent name)."""
    outcomes = []
    for exp in expectations:
        targets = [
            name for name, row in policies.items()
            if exp.policy is None or exp.policy in (name, row.get("policy"))
        ]  # fmt: skip
        if not targets:
            known = ", ".join(policies)
            raise ValueError(f"expectation {exp}: no policy {exp.policy!r} in this run (policies: {known})")
        for name in targets:
            actual = policies[name].get(exp.metric)
            passed = actual is not None and bool(OPS[exp.op](float(actual), exp.value))
            outcomes.append(Outcome(exp, name, None if actual is None else float(actual), passed))
    return outcomes


def table(outcomes: list[Outcome]) -> str:
    """A plain-text pass/fail table (log-friendly: fixed columns, no colour)."""
    rows = [("result", "policy", "expectation", "actual")]
    for o in outcomes:
        actual = "not measured" if o.actual is None else f"{o.actual:.4g}"
        bound = f"{o.expectation.metric} {o.expectation.op} {o.expectation.value:g}"
        rows.append(("PASS" if o.passed else "FAIL", o.policy, bound, actual))
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows]
    failed = sum(not o.passed for o in outcomes)
    lines.append(
        f"{len(outcomes) - failed}/{len(outcomes)} expectations hold"
        + (f"; {failed} FAILED" if failed else "")
    )
    return "\n".join(lines)
