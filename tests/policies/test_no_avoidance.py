"""The Level II lander without avoidance (``marl_land.policies.no_avoidance``)."""

from __future__ import annotations

from marl_land.policies.base import Policy
from marl_land.policies.no_avoidance import NoAvoidanceLander
from tests.policies.scripted import (
    Feed,
    fly,
)


def test_no_avoidance_flies_to_the_zone_and_runs_no_detector(spec):
    lander = NoAvoidanceLander(spec)
    assert isinstance(lander, Policy) and lander.privileged_keys == ()
    feed = Feed()
    action = fly(lander, feed, 0.5)[-1]
    assert lander.state == "normal" and action[1] > 0.1
    assert lander.watcher is None and not lander.detects  # no detector at all
