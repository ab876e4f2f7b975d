"""Run reports (``marl_land.runner.report``): the rate strings of the tables and their Wilson intervals."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from marl_land.runner.report import rate_text, wilson


def test_rate_text_prints_the_rate_and_its_wilson_interval() -> None:
    assert rate_text([True] * 89 + [False] * 11) == "0.89 [0.81, 0.94]"
    # No event: the rate is printed as 0 and the interval keeps only its upper bound's digits.
    assert rate_text([False] * 100) == "0 [0, 0.04]"
    assert rate_text([True] * 100) == "1.00 [0.96, 1.00]"


@given(st.lists(st.booleans(), min_size=1, max_size=300))
def test_the_printed_rate_lies_inside_its_printed_interval(flags: list[bool]) -> None:
    rate, interval = rate_text(flags).split(" ", 1)
    lo, hi = (float(v) for v in interval.strip("[]").split(", "))
    assert lo <= float(rate) <= hi
    assert hi == round(wilson(sum(flags), len(flags))[1], 2)
