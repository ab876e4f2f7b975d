"""Roles as data: worlds of 2, 3 and 4 prioritized drones through PettingZoo's API, seeds and renders, the
pairwise physics and infos, and the rules waiting for every drone above them."""

from __future__ import annotations

import copy

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test, seed_test

import marl_land
from marl_land.config import load_world, parse_world
from marl_land.policies.lander import LanderSpec
from marl_land.policies.paper_lander import PaperLander, PaperLanderParams
from marl_land.sim.world import World


def _world(n: int):
    """The paper lab (2), the shipped three-drone world (3), or that world with a fourth drone (4)."""
    if n == 2:
        return load_world("paper_lab")
    three = load_world("three_drones")
    if n == 3:
        return three
    data = three.model_dump(mode="json")
    fourth = copy.deepcopy(data["drones"]["level_3"])
    fourth.update(priority=4)
    fourth["start"]["position"] = [1.9, 1.5, 0.0]
    fourth["site"]["position"] = [1.95, 3.1, 0.0]
    data["drones"]["level_4"] = fourth
    return parse_world(data, "<four drones>")


@pytest.mark.parametrize("n", [2, 3, 4])
def test_agents_and_priority_come_from_the_world(n: int) -> None:
    world = _world(n)
    env = marl_land.parallel_env(world=world, render_cameras=False)
    assert env.possible_agents == world.names == [f"level_{k}" for k in range(1, n + 1)]
    assert env.unwrapped.priority == {f"level_{k}": k for k in range(1, n + 1)}
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == set(world.names)
    for name in world.names:
        info = infos[name]
        others = [o for o in world.names if o != name]
        assert set(info["separations"]) == set(info["true_boxes"]) == set(others)
        assert info["separation"] == min(info["separations"].values(), key=lambda d: d["xyz"])
        assert ("in_safety_cylinder" in info) == (name != "level_1")
    assert "scenario" in infos[world.names[-1]]
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize("n", [3, 4])
def test_pettingzoo_api_seed_and_render(n: int, monkeypatch: pytest.MonkeyPatch) -> None:
    from marl_land.envs import landing

    # No display here: the GUI mirror is replaced (tests/envs/test_env.py tests the human path itself).
    monkeypatch.setattr(landing.LandingEnv, "_show", lambda self: None)
    world = _world(n)
    parallel_api_test(marl_land.parallel_env(world=world, render_cameras=False), num_cycles=100)
    api_test(marl_land.env(world=world, render_cameras=False), num_cycles=30)
    seed_test(
        lambda: marl_land.env(world=world, render_cameras=False, scenario={"wind_speed": [0, 1]}),
        num_cycles=20,
    )
    parallel_seed_test(
        lambda: marl_land.parallel_env(world=world, scenario={"image_noise_std": [0, 4]}), num_cycles=10
    )
    render_test(
        lambda render_mode=None: marl_land.env(world=world, render_mode=render_mode, render_cameras=False)
    )


def test_downwash_acts_between_every_pair() -> None:
    """A drone hovering under either of two others feels their wake; with the effect off it does not."""
    world = _world(3)
    drops = {}
    for downwash in (True, False):
        effects = world.physics.effects.model_copy(update={"downwash": downwash})
        spec = world.model_copy(update={"physics": world.physics.model_copy(update={"effects": effects})})
        with World(spec) as sim:
            import pybullet as p

            # level_3 straight under level_2, level_1 far away: level_3 sinks in level_2's wake.
            for name, xyz in (
                ("level_1", (-2.0, 0.0, 1.0)),
                ("level_2", (1.3, 2.0, 1.4)),
                ("level_3", (1.3, 2.0, 0.9)),
            ):
                q = sim.drones[name]
                p.resetBasePositionAndOrientation(q.body_id, xyz, (0, 0, 0, 1), physicsClientId=sim.client)
                q.read_state()
            for _ in range(3):
                sim.step({n: (0.0, 0.0, 1.0, 0.0) for n in sim.names})  # take off
            for _ in range(24):
                sim.step({})
            drops[downwash] = sim.drones["level_3"].position[2] - sim.drones["level_2"].position[2]
    assert drops[True] < drops[False] - 0.01, drops


def test_contacts_between_any_two_drones_are_events_naming_them() -> None:
    world = _world(3)
    with World(world) as sim:
        import pybullet as p

        a, b = sim.drones["level_2"], sim.drones["level_3"]
        p.resetBasePositionAndOrientation(
            a.body_id, (0.5, 1.0, 0.05), (0, 0, 0, 1), physicsClientId=sim.client
        )
        p.resetBasePositionAndOrientation(
            b.body_id, (0.62, 1.0, 0.05), (0, 0, 0, 1), physicsClientId=sim.client
        )
        a.read_state()
        b.read_state()
        for _ in range(4):
            sim.step({})
        contacts = [e for e in sim.events if e["type"] == "contact"]
        assert contacts and contacts[0]["drones"] == ["level_2", "level_3"]
        assert sim.touching("level_2") == ["level_3"] and sim.touching("level_1") == []


# ------------------------------------------------------------------------------------ the rules, K = 2
class _Feed:
    """Observations for a lander in the air at its start (the tests drive only its decision)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> dict[str, np.ndarray]:
        self.t += 1 / 48
        return {
            "image": np.zeros((360, 480, 3), np.uint8),
            "image_stamp": np.array([self.t], np.float32),
            "imu": np.zeros(9, np.float32),
            "height": np.array([0.7], np.float32),
        }


def _two_above(spec: LanderSpec) -> LanderSpec:
    import dataclasses

    return dataclasses.replace(spec, higher_sites=(spec.pad, (spec.zone[0], spec.zone[1])))


@pytest.fixture
def k2_spec():
    from marl_land.config import load_agent
    from marl_land.policies.registry import lander_spec

    world = _world(3)
    return lander_spec(load_agent("level2_paper_rule"), world, 1 / 48, "level_3")


def _waiting(lander, feed, boxes) -> None:
    """Put the lander in the air and make it wait on ``boxes``."""
    lander.reset(0)
    lander.state, lander.tick = "normal", lander.pilot._delay_ticks
    lander.watcher.detector.boxes = boxes
    lander.act(feed())
    assert lander.state == "waiting"


class _Det:
    def __init__(self) -> None:
        self.boxes: list = []

    def __call__(self, image: np.ndarray) -> list:
        return [(np.asarray(b, np.float32), c) for b, c in self.boxes]


def test_lander_spec_of_the_third_drone_lists_both_sites_above_it(k2_spec: LanderSpec) -> None:
    world = _world(3)
    assert k2_spec.higher_sites == tuple(tuple(world.site(n).position[:2]) for n in ("level_1", "level_2"))
    assert k2_spec.zone == tuple(world.site("level_3").position[:2])


def test_paper_rule_moves_only_when_every_tracked_box_has_jumped(k2_spec: LanderSpec) -> None:
    det = _Det()
    lander = PaperLander(k2_spec, PaperLanderParams(dt=0.5), detector=det)
    feed = _Feed()
    a, b = [100.0, 200.0, 40.0, 30.0], [350.0, 150.0, 20.0, 15.0]
    _waiting(lander, feed, [(a, 0.9), (b, 0.8)])
    sigma = lander.sigma_px

    def run(seconds: float) -> None:
        for _ in range(round(seconds * 48)):
            lander.act(feed())

    run(1.0)
    assert lander.state == "waiting" and lander.debug["tracks_open"] == 2
    # The first drone lands: its box jumps by more than sigma; the second still hovers.
    det.boxes = [([a[0], a[1] + 2 * sigma, 40.0, 30.0], 0.9), (b, 0.8)]
    run(1.0)
    assert lander.state == "waiting" and lander.debug["tracks_done"] == 1
    # The second drone's box jumps too: now it moves.
    det.boxes = [([a[0], a[1] + 2 * sigma, 40.0, 30.0], 0.9), ([b[0] + 2 * sigma, b[1], 20.0, 15.0], 0.8)]
    run(1.0)
    assert lander.state == "moving"


def test_paper_rule_with_one_drone_above_ignores_a_second_box(k2_spec: LanderSpec) -> None:
    """K = 1 (the paper lab): the best box only, as the paper's rule; a second box opens no track."""
    import dataclasses

    det = _Det()
    spec = dataclasses.replace(k2_spec, higher_sites=(k2_spec.pad,))
    lander = PaperLander(spec, PaperLanderParams(dt=0.5), detector=det)
    feed = _Feed()
    a, b = [100.0, 200.0, 40.0, 30.0], [350.0, 150.0, 20.0, 15.0]
    _waiting(lander, feed, [(a, 0.9), (b, 0.8)])
    det.boxes = [([a[0], a[1] + 2 * lander.sigma_px, 40.0, 30.0], 0.9), (b, 0.8)]
    for _ in range(48):
        lander.act(feed())
    assert lander.state == "moving"


# ------------------------------------------------------------------------------- runner and report
@pytest.mark.slow
def test_three_drone_experiment_runs_and_reports_every_pair(tmp_path) -> None:
    """Two Tellos flying one rule (lists side by side), headless; metrics and summary per pair."""
    import yaml

    from marl_land.cli import main
    from marl_land.runner.rundir import read_episodes

    spec = {
        "name": "three_quick",
        "world": "three_drones",
        "agents": {
            "level_1": "level1_tag_follower",
            "level_2": ["level2_no_avoidance"],
            "level_3": ["level2_no_avoidance"],
        },
        "episodes": 2,
        "seed": 5,
        "max_time": 4.0,
        "env": {"render_cameras": False},
        "scenario": {"start_jitter": {"level_3": {"radius": [0, 0.1]}}},
        "video": False,
    }
    path = tmp_path / "three.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "--workers", "1"]) == 0
    eps = read_episodes(out)
    assert len(eps) == 2
    for e in eps:
        assert set(e["pairs"]) == {"level_1|level_2", "level_1|level_3", "level_2|level_3"}
        assert {"level1_landed", "level2_landed", "level3_landed"} <= set(e)
        assert e["min_separation_m"] == min(
            p["min_separation_m"] for p in e["pairs"].values() if p["min_separation_m"] is not None
        )
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert "## Pairs (higher > lower priority)" in summary and "level_2 > level_3" in summary


def test_experiment_naming_a_drone_the_world_lacks_is_one_line(tmp_path, capsys) -> None:
    import yaml

    from marl_land.cli import main

    path = tmp_path / "bad.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "world": "paper_lab",
                "agents": {"level_1": "level1_tag_follower", "level_9": "level2_paper_rule"},
            }
        ),
        encoding="utf-8",
    )
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "level_9" in err and "level_2" in err, err
    assert not (tmp_path / "run").exists()
