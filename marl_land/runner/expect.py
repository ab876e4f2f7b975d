"""Expectations on a run's summary, for users' CI: thresholds in, a pass/fail table and exit code out.

An experiment file's ``expect:`` block (parsed by :func:`marl_land.config.expect.parse_block`, which
:mod:`marl_land.config` uses to validate it) maps summary metrics to bounds, for every policy or per policy::

    expect:
      collision_rate: {max: 0}          # every policy (variant) of the run
      success_rate: {min: 0.95}
      level2_paper_rule:                # only this policy (a variant name or a Level II agent name)
        decision_latency_min_s: {min: 0}

``marl-land run ... --expect 'collision_rate<=0'`` adds one (``policy:metric>=value`` scopes it; operators
``<=``, ``>=``, ``<``, ``>``, ``==``). A metric that a policy does not define (``None``, e.g. a decision
latency for a policy that never decides) fails its expectation: CI must not pass on what was not measured.
Nor on what failed: every expectation of a policy with failed episodes (an exception or a dead worker)
fails, whatever the measured episodes give.
"""

from __future__ import annotations

import operator
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from marl_land.config.expect import METRICS, Expectation, check_metric, parse_block

__all__ = ["METRICS", "OPS", "Expectation", "Outcome", "check", "parse_block", "parse_rule", "table"]

OPS = {"<=": operator.le, ">=": operator.ge, "<": operator.lt, ">": operator.gt, "==": operator.eq}
_RULE = re.compile(
    r"^\s*(?:(?P<policy>[^:<>=\s]+)\s*:)?\s*(?P<metric>\w+)\s*(?P<op><=|>=|==|<|>)\s*(?P<value>\S+)\s*$"
)


def parse_rule(text: str) -> Expectation:
    """One ``--expect`` rule, e.g. ``collision_rate<=0`` or ``level2_tracking:premature_rate==0``."""
    m = _RULE.match(text)
    if not m:
        raise ValueError(f"--expect {text!r}: expected METRIC OP VALUE, e.g. 'collision_rate<=0'")
    check_metric(m["metric"], f"--expect {text!r}")
    try:
        value = float(m["value"])
    except ValueError:
        raise ValueError(f"--expect {text!r}: {m['value']!r} is not a number") from None
    return Expectation(m["metric"], m["op"], value, m["policy"])


@dataclass(frozen=True)
class Outcome:
    """One expectation checked against one policy's summary (``failed``: the policy's failed episodes,
    which fail the expectation)."""

    expectation: Expectation
    policy: str
    actual: float | None
    passed: bool
    failed: int = 0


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
            failed = int(policies[name].get("failed_episodes") or 0)
            passed = not failed and actual is not None and bool(OPS[exp.op](float(actual), exp.value))
            outcomes.append(Outcome(exp, name, None if actual is None else float(actual), passed, failed))
    return outcomes


def table(outcomes: list[Outcome]) -> str:
    """A plain-text pass/fail table (log-friendly: fixed columns, no colour)."""
    rows = [("result", "policy", "expectation", "actual")]
    for o in outcomes:
        actual = "not measured" if o.actual is None else f"{o.actual:.4g}"
        if o.failed:
            actual += f" ({o.failed} episode{'s' if o.failed > 1 else ''} failed)"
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
