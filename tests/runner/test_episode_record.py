"""The typed episode record (marl_land/runner/episode_record.py): every line the runner wrote loads."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from marl_land.runner.episode_record import (
    DetectorCounts,
    EpisodeRecord,
    FailedEpisode,
    MeasuredEpisode,
    PairOutcome,
    is_failed,
    parse_episode,
)
from marl_land.runner.rundir import EPISODES_FILE, read_episodes, rewrite_episodes

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / "results").rglob(EPISODES_FILE))
DRONE_FIELDS = ("landed", "on_target", "crashed", "landing_error_m", "landed_at_s")
"""The per-drone keys (``<drone>_<field>``), read by the record's methods of the same names."""


def _documented(cls: type) -> set[str]:
    """The keys a record class reads as attributes (its properties and its bases')."""
    return {name for k in cls.__mro__ for name, v in vars(k).items() if isinstance(v, property)}


def _undocumented(line: dict, cls: type) -> set[str]:
    """Keys of ``line`` the record of ``cls`` has no attribute or per-drone method for."""
    drones = {k.removesuffix("_landed") for k in line if k.endswith("_landed")}
    return set(line) - _documented(cls) - {f"{d}_{f}" for d in drones for f in DRONE_FIELDS}


def _line(**over: object) -> dict:
    """A measured line as the runner writes it for two drones (values of a real episode)."""
    line = {
        "variant": "level2_paper_rule", "policy": "level2_paper_rule", "cell": {}, "episode": 0, "seed": 1000,
        "success": True, "all_on_target": True, "contact": False, "lower_first": False,
        "level1_landed": True, "level1_on_target": True, "level1_crashed": False,
        "level1_landing_error_m": 0.0312, "level1_landed_at_s": 15.1875,
        "level2_landed": True, "level2_on_target": True, "level2_crashed": False,
        "level2_landing_error_m": 0.08, "level2_landed_at_s": 26.0208,
        "min_separation_m": 1.4344, "min_separation_xy_m": 1.3059, "intrusion_s": 0.0,
        "pairs": {"level_1|level_2": {"contacts": 0, "lower_first": False, "min_separation_m": 1.4344,
                                      "min_separation_xy_m": 1.3059}},
        "level2_state_s": {"landing": 3.8958, "moving": 6.0, "takeoff": 8.625, "waiting": 7.5},
        "level2_waiting_s": 7.5, "level2_sees_level1_s": 8.6458, "decision_at_s": 16.1458,
        "decision_latency_s": 0.9583, "sigma_px": 75.0,
        "detector": {"false_positives": 0, "frames": 5, "hits": 5, "misses": 0}, "detector_backend": "onnx",
        "scenario": {"wind": [0.0, 0.0]}, "events": [{"drone": "level_1", "time": 1.58, "type": "takeoff"}],
        "sim_time_s": 26.0417, "wall_time_s": 13.07, "provenance": "abc123",
    }  # fmt: skip
    line.update(over)
    return line


FAILED = {
    "variant": "v", "policy": "p", "cell": {}, "episode": 3, "seed": 10, "failed": True,
    "error_type": "WorkerDied", "error": "killed by signal 9", "traceback": "failures/v__0003.txt",
}  # fmt: skip


def test_a_measured_line_reads_as_typed_attributes() -> None:
    e = parse_episode(_line())
    assert isinstance(e, MeasuredEpisode) and not e.failed and not is_failed(e)
    assert (e.variant, e.policy, e.cell, e.episode, e.seed, e.provenance) == (
        "level2_paper_rule", "level2_paper_rule", {}, 0, 1000, "abc123",
    )  # fmt: skip
    assert e.success and e.all_on_target and not e.contact and not e.lower_first
    # Per drone: the world's name or the key's.
    assert e.landed_at_s("level_1") == e.landed_at_s("level1") == 15.1875
    assert e.landed("level_2") and e.on_target("level2") and not e.crashed("level_2")
    assert e.landing_error_m("level_2") == 0.08
    assert e.pairs == {"level_1|level_2": PairOutcome(1.4344, 1.3059, 0, False)}
    assert e.detector == DetectorCounts(frames=5, hits=5, misses=0, false_positives=0)
    assert (e.decision_at_s, e.decision_latency_s, e.level2_sees_level1_s) == (16.1458, 0.9583, 8.6458)
    assert (e.sigma_px, e.detector_backend, e.sim_time_s, e.wall_time_s) == (75.0, "onnx", 26.0417, 13.07)
    assert e.level2_waiting_s == e.level2_state_s["waiting"] == 7.5
    assert e.events[0]["type"] == "takeoff" and e.scenario == {"wind": [0.0, 0.0]}
    assert not _undocumented(_line(), MeasuredEpisode)


def test_a_record_is_the_dict_of_its_line_and_writes_it_back_unchanged(tmp_path: Path) -> None:
    line = _line()
    e = parse_episode(line)
    assert e == line and e is not line and e["success"] is True and e.get("missing") is None
    assert isinstance(e, dict) and json.dumps(e, sort_keys=True) == json.dumps(line, sort_keys=True)
    assert parse_episode(e) is e  # a record is parsed once
    assert parse_episode(json.dumps(line)) == line
    rewrite_episodes(tmp_path, [e, parse_episode(FAILED)])
    text = (tmp_path / EPISODES_FILE).read_text()
    assert text == json.dumps(line, sort_keys=True) + "\n" + json.dumps(FAILED, sort_keys=True) + "\n"
    assert repr(parse_episode(FAILED)) == f"FailedEpisode({FAILED!r})"


def test_a_failed_line_is_a_failed_episode() -> None:
    e = parse_episode(FAILED)
    assert isinstance(e, FailedEpisode) and isinstance(e, EpisodeRecord) and e.failed and is_failed(e)
    assert (e.variant, e.policy, e.episode, e.seed) == ("v", "p", 3, 10)
    assert (e.error_type, e.error, e.traceback) == (
        "WorkerDied",
        "killed by signal 9",
        "failures/v__0003.txt",
    )
    assert e.provenance is None and not hasattr(e, "success")
    assert not _undocumented(FAILED, FailedEpisode)


def test_older_lines_load_absent_fields_read_as_before() -> None:
    # A line from before pairs, provenance and the detector backend were recorded.
    old = _line()
    for key in ("pairs", "provenance", "detector_backend", "all_on_target", "lower_first"):
        del old[key]
    e = parse_episode(old)
    assert e.pairs is None and e.provenance is None and e.detector_backend is None
    assert e.success and e.landed_at_s("level_2") == 26.0208
    for key in ("level2_sees_level1_s", "decision_at_s", "sigma_px"):  # read as optional, as ever
        assert getattr(parse_episode({k: v for k, v in old.items() if k != key}), key) is None
    assert parse_episode({k: v for k, v in old.items() if k != "cell"}).cell == {}
    with pytest.raises(KeyError, match="lower_first"):  # not optional: missing, it fails where read
        _ = e.lower_first
    with pytest.raises(KeyError, match="level3_landed"):
        e.landed("level_3")


@pytest.mark.parametrize(
    ("line", "match"),
    [
        ("[1, 2]", "a JSON object, got list"),
        ('{"variant": 3}', "'variant' must be str"),
        ('{"episode": "0"}', "'episode' must be int"),
        ('{"seed": true}', "'seed' must be int"),
    ],
)
def test_a_line_that_is_no_record_is_one_error_naming_it(tmp_path: Path, line: str, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        parse_episode(line)
    (tmp_path / EPISODES_FILE).write_text(json.dumps(_line()) + "\n" + line + "\n")
    with pytest.raises(ValueError, match=f"{EPISODES_FILE}: line 2: .*{match}"):
        read_episodes(tmp_path)


def test_read_episodes_returns_records() -> None:
    records = read_episodes(SHIPPED[0].parent)
    assert records and all(isinstance(e, MeasuredEpisode | FailedEpisode) for e in records)


def test_every_shipped_line_loads_and_rewrites_byte_for_byte() -> None:
    assert SHIPPED, "results/ holds run directories"
    for path in SHIPPED:
        for number, text in enumerate(path.read_text().splitlines(), 1):
            e = parse_episode(text)
            assert json.dumps(e, sort_keys=True) == text, f"{path}: line {number}"
            where = f"{path}: line {number}"
            assert not _undocumented(e, type(e)), f"{where}: keys the record does not name"
            if isinstance(e, MeasuredEpisode):  # every attribute of the type reads
                for name in _documented(MeasuredEpisode):
                    getattr(e, name)
                for field in DRONE_FIELDS:
                    for drone in ("level_1", "level_2"):
                        getattr(e, field)(drone)


@pytest.mark.slow
def test_the_lines_the_runner_writes_are_what_the_record_names(tmp_path: Path) -> None:
    from marl_land.config import load_experiment
    from marl_land.runner.experiment import resolve
    from marl_land.runner.run import run_experiment

    spec = {
        "name": "record", "world": "paper_lab", "episodes": 1, "seed": 3, "max_time": 1.0,
        "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
        "env": {"render_cameras": False}, "video": False,
    }  # fmt: skip
    path = tmp_path / "record.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    run_dir = tmp_path / "run"
    experiment, source = load_experiment(path)
    run_experiment(resolve(experiment, source), run_dir, workers=1, progress=False)
    (text,) = (run_dir / EPISODES_FILE).read_text().splitlines()
    (e,) = read_episodes(run_dir)
    assert isinstance(e, MeasuredEpisode) and json.dumps(e, sort_keys=True) == text
    assert not _undocumented(e, MeasuredEpisode)
    for name in _documented(MeasuredEpisode) - {"failed"}:
        assert name in e, f"the record names {name!r}, the runner no longer writes it"
    assert e.provenance is not None and e.pairs is not None and e.detector.frames >= 0
