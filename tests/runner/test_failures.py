"""Failed episodes are results; nothing half-written; a run directory is locked while a run writes it.

Faults are injected through :mod:`tests.faulty`, which takes the place of the backend's ``fly_episode``.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from marl_land import assets
from marl_land.cli import main
from marl_land.config import load_experiment
from marl_land.runner import local
from marl_land.runner import rundir as rd
from marl_land.runner.experiment import resolve
from marl_land.runner.report import summarise
from marl_land.runner.run import run_experiment
from marl_land.runner.rundir import EPISODES_FILE, LOCK_FILE, read_episodes
from tests import faulty

POLICY = "level2_no_avoidance"


def _quick(tmp_path: Path, name: str = "quick.yaml", **overrides: object) -> Path:
    """Three short headless episodes (no rendering, 1 s): runner mechanics, not flight quality."""
    spec = {
        "name": "quick_fail",
        "world": "paper_lab",
        "agents": {"level_1": "level1_tag_follower", "level_2": POLICY},
        "episodes": 3,
        "seed": 7,
        "max_time": 1.0,
        "env": {"render_cameras": False},
        "video": False,
        **overrides,
    }
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path


def _raw_lines(run_dir: Path) -> dict[int, str]:
    """The lines of ``episodes.jsonl`` by episode index, as written."""
    text = (run_dir / EPISODES_FILE).read_text(encoding="utf-8")
    return {json.loads(line)["episode"]: line for line in text.splitlines()}


def _one_failure(run_dir: Path, episode: int) -> dict:
    lines = read_episodes(run_dir)
    failed = [e for e in lines if e.get("failed")]
    assert len(lines) == 3 and len(failed) == 1
    assert sorted(e["episode"] for e in lines if not e.get("failed")) == [i for i in range(3) if i != episode]
    (record,) = failed
    assert (record["variant"], record["policy"], record["episode"], record["seed"]) == (
        POLICY,
        POLICY,
        episode,
        7 + episode,
    )
    assert record["traceback"] == f"failures/{POLICY}__{episode:04d}.txt"
    return record


@pytest.mark.slow
def test_an_exception_in_one_episode_is_a_failed_line_and_retry_flies_only_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    flown: list[int] = []

    def spy(config: dict, task: local.EpisodeTask, out_dir: str) -> dict:
        flown.append(task.index)
        return faulty.fly(config, task, out_dir)

    monkeypatch.setattr(local, "fly_episode", spy)
    monkeypatch.setenv(faulty.VARIABLE, "raise:1")
    out, junit = tmp_path / "run", tmp_path / "junit.xml"
    argv = [
        "run",
        str(_quick(tmp_path)),
        "--workers",
        "1",
        "--out",
        str(out),
        "--json",
        "--junit",
        str(junit),
    ]
    assert main([*argv, "--expect", "collision_rate<=0"]) == 1
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert sorted(flown) == [0, 1, 2]
    record = _one_failure(out, 1)
    assert record["error_type"] == "InjectedFault"
    assert record["error"] == "injected fault in episode 1 second line of the message"  # one line
    trace = out / record["traceback"]
    text = trace.read_text(encoding="utf-8")
    assert text.startswith(f"{POLICY} episode 1 (seed 8): InjectedFault:")
    assert "Traceback (most recent call last)" in text and "faulty.py" in text
    # The report: measured episodes only in the figures, the failure counted and listed.
    row = summary["policies"][POLICY]
    assert (row["episodes"], row["failed_episodes"], row["failed_episode_indices"]) == (2, 1, [1])
    assert row["collision_rate"] == 0.0  # measured on the two episodes that flew...
    (outcome,) = summary["expectations"]
    assert outcome["passed"] is False and summary["passed"] is False  # ... yet it cannot pass
    assert summary["failed"] == [
        {k: record[k] for k in ("variant", "episode", "seed", "error_type", "error", "traceback")}
    ]
    md = (out / "summary.md").read_text(encoding="utf-8")
    assert "## Failed episodes (1)" in md and "InjectedFault" in md and "--retry-failed" in md
    assert "2 | 1 |" in md.split("## Failed")[0]  # the row: 2 measured, 1 failed
    csv_header, csv_row = (out / "summary.csv").read_text(encoding="utf-8").splitlines()[:2]
    assert csv_header.startswith("variant,episodes,failed_episodes,") and csv_row.startswith(f"{POLICY},2,1,")
    root = ET.parse(junit).getroot()
    suite = root.find("testsuite")
    assert suite is not None and suite.get("errors") == "1"
    errors = [c for c in suite.findall("testcase") if c.find("error") is not None]
    assert len(errors) == 1 and errors[0].get("name") == "episode 1 (seed 8)"
    error = errors[0].find("error")
    assert error is not None and error.get("type") == "InjectedFault"
    assert "marl-land replay" in (error.text or "") and str(trace) in (error.text or "")
    assert not (out / LOCK_FILE).exists()

    # A plain resume keeps the failure (it is a result): nothing is flown, still exit 1.
    monkeypatch.delenv(faulty.VARIABLE)
    flown.clear()
    before = _raw_lines(out)
    assert main(["run", "--resume", str(out), "--workers", "1", "--json"]) == 1
    capsys.readouterr()
    assert flown == [] and _raw_lines(out) == before
    # --retry-failed flies episode 1 alone; the other lines stay as they were, byte for byte.
    assert main(["run", "--resume", str(out), "--retry-failed", "--workers", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert flown == [1]
    after = _raw_lines(out)
    assert len((out / EPISODES_FILE).read_text(encoding="utf-8").splitlines()) == 3
    assert {k: after[k] for k in (0, 2)} == {k: before[k] for k in (0, 2)}
    assert "failed" not in json.loads(after[1]) and not trace.exists()
    assert summary["failed"] == [] and summary["policies"][POLICY]["failed_episodes"] == 0


@pytest.mark.slow
def test_a_worker_killed_mid_episode_is_a_failed_line_and_the_run_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(local, "fly_episode", faulty.fly)  # by reference: the spawned workers import it
    monkeypatch.setenv(faulty.VARIABLE, "kill:1")
    out = tmp_path / "run"
    assert main(["run", str(_quick(tmp_path)), "--workers", "2", "--out", str(out), "--json"]) == 1
    summary = json.loads(capsys.readouterr().out)
    record = _one_failure(out, 1)
    assert record["error_type"] == "WorkerDied" and "SIGKILL" in record["error"]
    assert "SIGKILL" in (out / record["traceback"]).read_text(encoding="utf-8")
    assert summary["policies"][POLICY]["failed_episodes"] == 1
    monkeypatch.delenv(faulty.VARIABLE)
    before = _raw_lines(out)
    assert main(["run", "--resume", str(out), "--retry-failed", "--workers", "2", "--json"]) == 0
    capsys.readouterr()
    after = _raw_lines(out)
    assert len((out / EPISODES_FILE).read_text(encoding="utf-8").splitlines()) == 3
    assert {k: after[k] for k in (0, 2)} == {k: before[k] for k in (0, 2)}
    assert not any(e.get("failed") for e in read_episodes(out))


@pytest.mark.slow
def test_a_worker_that_crashes_in_c_leaves_its_python_stack_in_the_failure(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(local, "fly_episode", faulty.fly)
    monkeypatch.setenv(faulty.VARIABLE, "segv:1")
    crash_dir = tmp_path / "tmp"
    crash_dir.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(crash_dir))  # the workers' crash files go here
    out = tmp_path / "run"
    assert main(["run", str(_quick(tmp_path)), "--workers", "2", "--out", str(out), "--json"]) == 1
    capsys.readouterr()
    record = _one_failure(out, 1)
    assert record["error_type"] == "WorkerDied" and "SIGSEGV" in record["error"]
    text = (out / record["traceback"]).read_text(encoding="utf-8")
    # faulthandler's dump names the Python line that called into C: where a real segfault came from.
    stacks = text.split("(faulthandler):", 1)[1]
    assert "Fatal Python error: Segmentation fault" in stacks and "faulty.py" in stacks and "in fly" in stacks
    assert len([e for e in read_episodes(out) if not e.get("failed")]) == 2  # the others flew
    assert list(crash_dir.iterdir()) == []  # the workers' crash files are removed


@pytest.mark.slow
def test_a_failed_episode_is_replayed_and_fails_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(local, "fly_episode", faulty.fly)
    monkeypatch.setenv(faulty.VARIABLE, "raise:0")
    out = tmp_path / "run"
    quick = _quick(tmp_path, episodes=1, max_time=0.5)
    assert main(["run", str(quick), "--workers", "1", "--out", str(out), "--json"]) == 1
    capsys.readouterr()
    from marl_land.runner import replay as replay_module

    monkeypatch.setattr(replay_module, "fly_episode", faulty.fly)
    assert main(["replay", str(out), "--episode", "0", "--json"]) == 1
    result = json.loads(capsys.readouterr().out)
    assert result["recorded_failed"] and result["failed"] and result["matches"]
    assert result["error_type"] == "InjectedFault" and result["metrics"] is None
    assert "InjectedFault" in (Path(result["output_dir"]) / "traceback.txt").read_text(encoding="utf-8")
    monkeypatch.delenv(faulty.VARIABLE)  # the bug is fixed: the replay flies, unlike the record
    assert main(["replay", str(out), "--episode", "0"]) == 1
    text = capsys.readouterr().out
    assert "recorded as FAILED; now: it flies" in text


def test_summarise_skips_failed_lines_and_counts_them() -> None:
    def ep(i: int, success: bool) -> dict:
        return {
            "variant": "v", "policy": "p", "cell": {}, "episode": i, "seed": i, "success": success,
            "contact": False, "decision_latency_s": None, "level1_on_target": True,
            "level2_on_target": success,
            "detector": {"frames": 0, "hits": 0, "misses": 0, "false_positives": 0},
            "level1_landed_at_s": 5.0, "level2_landed_at_s": 9.0, "min_separation_m": 1.0,
            "level2_waiting_s": 0.0, "intrusion_s": 0.0, "level1_landing_error_m": 0.0,
            "level2_landing_error_m": 0.0,
        }  # fmt: skip

    def failed(i: int, variant: str = "v") -> dict:
        return {"variant": variant, "policy": "p", "cell": {}, "episode": i, "seed": i, "failed": True,
                "error_type": "E", "error": "boom", "traceback": "failures/x.txt"}  # fmt: skip

    rows = summarise([ep(0, True), failed(1), ep(2, False), failed(0, "w"), failed(1, "w")])
    v, w = rows["v"], rows["w"]
    assert (v["episodes"], v["failed_episodes"], v["success_rate"]) == (2, 1, 0.5)
    assert (w["episodes"], w["failed_episodes"], w["failed_episode_indices"]) == (0, 2, [0, 1])
    assert w["success_rate"] is None and w["collision_rate"] is None and w["policy"] == "p"
    from marl_land.runner import expect as ex

    outcomes = ex.check([ex.parse_rule("success_rate>=0")], rows)
    assert [o.passed for o in outcomes] == [False, False]  # v: a failed episode; w: nothing measured
    assert "(1 episode failed)" in ex.table(outcomes) and "(2 episodes failed)" in ex.table(outcomes)


# ------------------------------------------------------------------------------------ the run lock


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished one-episode run (0.5 s, in this process)."""
    tmp = tmp_path_factory.mktemp("locked")
    spec, path = load_experiment(_quick(tmp, episodes=1, max_time=0.5))
    run_dir = tmp / "run"
    run_experiment(resolve(spec, path), run_dir, workers=1, progress=False)
    return run_dir


def _files(run_dir: Path) -> dict[str, bytes]:
    return {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_a_run_directory_being_written_is_refused_and_a_stale_lock_taken_over(
    finished: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    shutil.copytree(finished, run_dir)
    argv = ["run", "--resume", str(run_dir), "--workers", "1", "--json"]
    # This process writes it (the lock is held through its own open file).
    with rd.lock(run_dir) as lock_file:
        before = _files(run_dir)
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("marl-land: error: ")
        assert "locked by a run that is still writing it" in err and str(lock_file) in err
        assert _files(run_dir) == before
    assert not lock_file.exists()
    # Another live process on this host holds it (its pid in the file).
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        lock_file.write_text(f"{other.pid} {socket.gethostname()}\n", encoding="utf-8")
        assert main(argv) == 2
        assert f"pid {other.pid}" in capsys.readouterr().err
        new = tmp_path / "new"
        new.mkdir()
        (new / LOCK_FILE).write_text(f"{other.pid} {socket.gethostname()}\n", encoding="utf-8")
        assert main(["run", str(_quick(tmp_path, episodes=1)), "--out", str(new)]) == 2
        assert "locked" in capsys.readouterr().err and sorted(p.name for p in new.iterdir()) == [LOCK_FILE]
    finally:
        other.kill()
        other.wait()
    # Now it is dead: the lock is stale, taken over, and removed when the run ends.
    assert main(argv) == 0
    capsys.readouterr()
    assert not lock_file.exists()
    lock_file.write_text("garbage\n", encoding="utf-8")  # a torn lock file holds no one
    assert main(argv) == 0
    capsys.readouterr()
    assert not lock_file.exists()


# ----------------------------------------------------------------- checked before anything is written


def _agent(tmp_path: Path, base: str, name: str, **params: object) -> Path:
    data = yaml.safe_load(assets.resolve("agents", base).read_text(encoding="utf-8"))
    data["params"] = {**data.get("params", {}), **params}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


def _refused(tmp_path: Path, capsys: pytest.CaptureFixture[str], agent: Path) -> str:
    """Run an experiment with ``agent`` as Level II: exit 2, one line, no traceback, no run directory."""
    exp = _quick(
        tmp_path, f"exp_{agent.stem}.yaml", agents={"level_1": "level1_tag_follower", "level_2": str(agent)}
    )
    out = tmp_path / f"out_{agent.stem}"
    assert main(["run", str(exp), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("marl-land: error: ") and "Traceback" not in err, err
    assert not out.exists()
    return err


@pytest.mark.parametrize("backend", ["torch", "auto"])
def test_weights_that_do_not_load_are_one_line_before_the_run_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], backend: str
) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint\n" * 64)
    agent = _agent(tmp_path, "level2_paper_rule", "junk_weights", weights=str(junk), detector_backend=backend)
    err = _refused(tmp_path, capsys, agent)
    assert str(agent) in err and "params.weights" in err and f"{junk}: not a loadable weights file" in err
    assert "marl-land detector train" in err  # what to do
    zipped = tmp_path / "zipped.pt"  # torch's zip format, torn: another of torch's explanations
    zipped.write_bytes(b"PK\x03\x04" + b"\0" * 200)
    agent = _agent(
        tmp_path, "level2_paper_rule", "zipped_weights", weights=str(zipped), detector_backend=backend
    )
    assert "not a loadable weights file" in _refused(tmp_path, capsys, agent)


@pytest.mark.slow
def test_agent_params_calibration_and_models_are_checked_before_the_run_directory(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    agent = _agent(tmp_path, "level2_no_avoidance", "typo", cruise_heigth=0.7)
    err = _refused(tmp_path, capsys, agent)
    assert str(agent) in err and "params.cruise_heigth" in err
    data = yaml.safe_load(assets.resolve("agents", "level2_no_avoidance").read_text(encoding="utf-8"))
    data["calibration"] = "calibration/nowhere.yaml"
    agent = tmp_path / "no_calibration.yaml"
    agent.write_text(yaml.safe_dump(data), encoding="utf-8")
    assert "calibration: file not found" in _refused(tmp_path, capsys, agent)
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"no zip at all")
    agent = _agent(tmp_path, "level2_ppo", "junk_model", model=str(junk))
    err = _refused(tmp_path, capsys, agent)
    assert "params.model" in err and "not a Stable-Baselines3 model" in err
    agent = _agent(tmp_path, "level2_ppo", "no_model", model=str(tmp_path / "missing.zip"))
    assert "params.model: file not found" in _refused(tmp_path, capsys, agent)


def test_the_comparison_plots_skip_failed_lines(tmp_path: Path) -> None:
    """A worker killed mid-episode (compare_stress seed 9038, SIGSEGV) left a failed line without metrics:
    the comparison's plots read every line's touch-down times and raised a bare KeyError at the run's end."""
    from marl_land.runner.compare import _per_episode

    done = {"variant": "v", "failed": False, "level1_landed_at_s": 20.0, "level2_landed_at_s": 31.0,
            "decision_latency_s": 4.0}  # fmt: skip
    failed = {"variant": "v", "policy": "p", "cell": {}, "episode": 1, "seed": 1, "failed": True,
              "error_type": "WorkerDied", "error": "SIGSEGV", "traceback": "failures/x.txt"}  # fmt: skip
    assert _per_episode([done, failed], "v", "both_landed_at_s") == [31.0]
    assert _per_episode([failed, done], "v", "decision_latency_s") == [4.0]
    assert _per_episode([failed], "v", "level2_waiting_s") == []


@pytest.mark.slow
@pytest.mark.parametrize("verb", ["run", "compare"])
def test_the_retry_hint_names_the_command_that_made_the_run(
    verb: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``marl-land run --resume`` of a compare run flies the failed episodes but writes no comparison
    (plots, reading): the hints at a run's end and in its ``summary.md`` name the sub-command that made
    the run."""
    monkeypatch.setattr(local, "fly_episode", faulty.fly)
    monkeypatch.setenv(faulty.VARIABLE, "raise:1")
    out = tmp_path / "run"
    assert main([verb, str(_quick(tmp_path)), "--workers", "1", "--out", str(out)]) == 1
    hints = [line.strip() for line in capsys.readouterr().out.splitlines() if "fly them again" in line]
    assert hints == [f"fly them again: marl-land {verb} --resume {out} --retry-failed"]
    summary = (out / "summary.md").read_text(encoding="utf-8")
    assert f"`marl-land {verb} --resume {out} --retry-failed` flies them again" in summary
