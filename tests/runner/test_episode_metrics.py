"""Episode metrics from synthetic infos and logs: what ``success`` means."""

from __future__ import annotations

import pytest

from marl_land.config import parse_experiment
from marl_land.runner.episode import EpisodeLog, episode_metrics
from marl_land.runner.experiment import resolve


@pytest.mark.parametrize(
    ("level1_down", "level2_down", "success", "lower_first"),
    [
        (5.0, 9.0, True, False),  # Level I first: the mission
        (9.0, 5.0, False, True),  # Level II down while Level I flew: no success, though both are on target
    ],
)
def test_success_is_the_mission_not_only_the_landings(
    level1_down: float, level2_down: float, success: bool, lower_first: bool
) -> None:
    resolved = resolve(
        parse_experiment({"agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"}})
    )
    world = resolved.world
    log = EpisodeLog(world.names)
    events = []
    for k in range(0, 480):
        t = k / 48
        log.t.append(t)
        log.intrusion.append(0)
        for name, down in (("level_1", level1_down), ("level_2", level2_down)):
            site = world.site(name).position
            log.pos[name].append([site[0], site[1], 0.5 if t < down else 0.0])
            log.vel[name].append([0.0, 0.0, 0.0])
            log.flying[name].append(t < down)
    last = {}
    for name, down in (("level_1", level1_down), ("level_2", level2_down)):
        site = world.site(name).position
        events.append({"type": "landed", "drone": name, "time": down})
        last[name] = {
            "landed": True,
            "on_target": True,
            "crashed": False,
            "out_of_bounds": False,
            "pose": {"position": [site[0], site[1], 0.0]},
        }
    events.sort(key=lambda e: e["time"])
    m = episode_metrics(resolved, last, log, events, {}, None, {})
    assert m["all_on_target"] and not m["contact"]
    assert m["lower_first"] is lower_first and m["pairs"]["level_1|level_2"]["lower_first"] is lower_first
    assert m["success"] is success
