"""``marl-land run/compare --sensors SETTING``: every episode's sensor errors, over the file's, recorded."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from marl_land.cli import main
from marl_land.config import ExperimentSpec, load_experiment
from marl_land.runner.command import with_sensors
from marl_land.runner.experiment import resolve
from marl_land.runner.rundir import read_config
from tests.experiment_files import headless_experiment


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
