"""The run and compare commands (``marl_land.runner.command``): ``--policy NAME`` flies only some policies
of an experiment, ``--sensors SETTING`` sets every episode's sensor errors over the file's; both recorded
in the run directory."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from marl_land.cli import main
from marl_land.config import ExperimentSpec, load_experiment
from marl_land.runner.command import policy_names, select_policies, with_sensors
from marl_land.runner.experiment import resolve
from marl_land.runner.rundir import read_config, read_episodes
from tests.experiment_files import headless_experiment

TWO = ["level2_no_avoidance", "level2_paper_oracle"]


def _tiny(tmp_path: Path, **overrides: object) -> Path:
    """Two Level II policies, one 1 s headless episode each (runner mechanics, not flight quality)."""
    return headless_experiment(tmp_path, TWO, **overrides)


@pytest.fixture(autouse=True)
def _no_env_policy(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("MARL_LAND_POLICY", raising=False)


def test_unknown_policy_is_one_line_exit_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny(tmp_path)
    out = tmp_path / "out"
    assert main(["run", str(path), "--policy", "level2_nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("marl-land: error: --policy:")
    assert "level2_nope" in err and all(name in err for name in TWO)
    assert not out.exists()
    # One known name beside an unknown one is refused all the same.
    assert main(["compare", str(path), "--policy", TWO[0], "--policy", "nope", "--out", str(out)]) == 2
    assert "'nope'" in capsys.readouterr().err
    assert not out.exists()


def test_unknown_policy_from_the_environment_names_the_variable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("MARL_LAND_POLICY", f"{TWO[0]}, level2_nope")
    out = tmp_path / "out"
    assert main(["run", str(_tiny(tmp_path)), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "MARL_LAND_POLICY" in err and "level2_nope" in err
    assert not out.exists()


def test_policy_with_resume_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    run_dir = tmp_path / "run"
    assert main(["run", "--resume", str(run_dir), "--policy", TWO[0]]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--policy" in err and "--resume" in err
    assert not run_dir.exists()
    monkeypatch.setenv("MARL_LAND_POLICY", TWO[0])
    assert main(["run", "--resume", str(run_dir)]) == 2
    assert "MARL_LAND_POLICY" in capsys.readouterr().err


def test_select_policies_keeps_the_same_positions_of_every_list() -> None:
    spec, _ = load_experiment("three_drones")
    assert policy_names(spec) == [
        "level2_paper_rule", "level2_tracking", "level2_no_avoidance", "level2_paper_oracle",
    ]  # fmt: skip
    # Asked out of order and twice: the experiment's order, each once.
    picked = select_policies(spec, ["level2_paper_oracle", "level2_tracking", "level2_tracking"])
    assert picked.agents == {
        "level_1": "level1_tag_follower",
        "level_2": ["level2_tracking", "level2_paper_oracle"],
        "level_3": ["level2_tracking", "level2_paper_oracle"],
    }
    assert policy_names(picked) == ["level2_tracking", "level2_paper_oracle"]
    assert picked.model_dump(exclude={"agents"}) == spec.model_dump(exclude={"agents"})
    one = select_policies(spec, ["level2_tracking"])
    assert one.agents["level_2"] == ["level2_tracking"] and len(one.policies()) == 1


def test_select_policies_drops_only_the_expectations_of_the_policies_left_out() -> None:
    from marl_land.config import ExperimentSpec

    spec = ExperimentSpec.model_validate(
        {
            "agents": {"level_1": "level1_tag_follower", "level_2": TWO},
            "expect": {
                "collision_rate": {"max": 0},
                TWO[0]: {"success_rate": {"min": 1}},
                f"{TWO[1]}[sigma=150]": {"success_rate": {"min": 1}},
                TWO[1]: {"premature_rate": {"max": 0}},
            },
        }
    )
    assert select_policies(spec, [TWO[0]]).expect == {
        "collision_rate": {"max": 0},
        TWO[0]: {"success_rate": {"min": 1}},
    }


@pytest.mark.slow
def test_filtered_run_records_only_that_policy_and_resumes_without_the_flag(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _tiny(tmp_path)
    out = tmp_path / "out"
    args = ["run", str(path), "--policy", TWO[1], "--out", str(out), "--workers", "1", "--json"]
    assert main(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert list(summary["policies"]) == [TWO[1]]
    stored = read_config(out)
    assert stored is not None
    assert stored["experiment"]["agents"] == {"level_1": "level1_tag_follower", "level_2": [TWO[1]]}
    assert [v["policy"] for v in stored["variants"]] == [TWO[1]]
    assert list(stored["agents"]) == [TWO[1]]
    episodes = read_episodes(out)
    assert [(e["policy"], e["episode"]) for e in episodes] == [(TWO[1], 0)]
    # config.yaml is what --resume reads: growing the run flies that policy only, with no --policy.
    assert main(["run", "--resume", str(out), "--episodes", "2", "--workers", "1", "--json"]) == 0
    capsys.readouterr()
    assert sorted((e["policy"], e["episode"]) for e in read_episodes(out)) == [(TWO[1], 0), (TWO[1], 1)]


# ---------------------------------------- --sensors
def test_with_sensors_sets_every_cell_and_keeps_the_rest_of_the_scenario() -> None:
    spec, _ = load_experiment("compare_level2")
    assert spec.scenario.sensors == "world"
    documented = with_sensors(spec, "documented")
    assert isinstance(documented, ExperimentSpec)
    assert documented.scenario.sensors == "documented"
    assert documented.scenario.model_dump(exclude={"sensors"}) == spec.scenario.model_dump(
        exclude={"sensors"}
    )
    resolved = resolve(documented)
    assert {resolved.spec.scenario_for(v.cell).sensors for v in resolved.variants} == {"documented"}
    assert spec.scenario.sensors == "world"  # the file's spec is not changed


def test_sensors_on_an_experiment_that_sweeps_them_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["run", "sensors", "--sensors", "ideal", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--sensors" in err and "scenario.sensors" in err
    assert not out.exists()


def test_sensors_with_resume_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    assert main(["run", "--resume", str(run_dir), "--sensors", "documented"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--sensors" in err and "--resume" in err
    assert list(run_dir.iterdir()) == []


@pytest.mark.slow
def test_the_setting_is_recorded_and_resume_keeps_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = headless_experiment(tmp_path, ["level2_no_avoidance"])
    out = tmp_path / "out"
    assert (
        main(["run", str(path), "--sensors", "documented", "--out", str(out), "--workers", "1", "--json"])
        == 0
    )
    capsys.readouterr()
    stored = read_config(out)
    assert stored is not None and stored["experiment"]["scenario"]["sensors"] == "documented"
    # --resume reads config.yaml: the grown run flies with the same setting.
    assert main(["run", "--resume", str(out), "--episodes", "2", "--workers", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 2
    stored = read_config(out)
    assert stored is not None and stored["experiment"]["scenario"]["sensors"] == "documented"
