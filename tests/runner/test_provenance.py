"""A run says what produced it: code, renderer, libraries, machine; a resume by other code is refused."""

from __future__ import annotations

import json
import platform
import subprocess
from pathlib import Path

import pytest
import yaml

from marl_land import __version__
from marl_land.cli import main
from marl_land.runner import provenance
from marl_land.runner.rundir import EPISODES_FILE, read_episodes
from marl_land.sim.renderer import resolve_renderer
from tests.experiment_files import headless_experiment


def _quick(tmp_path: Path) -> Path:
    """One short episode without cameras: runner mechanics only."""
    return headless_experiment(tmp_path, ["level2_no_avoidance"], seed=3, max_time=2.0)


def _git(repo: Path, *args: str) -> None:
    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True)


def _repo(tmp_path: Path) -> Path:
    """A git checkout holding a ``marl_land`` package folder, one commit."""
    repo = tmp_path / "checkout"
    (repo / "marl_land").mkdir(parents=True)
    (repo / "marl_land" / "__init__.py").write_text("x = 1\n")
    (repo / "notes.txt").write_text("not code\n")
    _git(repo, "init", "-q")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "add", ".")
    _git(repo, "-c", "user.email=t@t", "-c", "user.name=t", "commit", "-q", "-m", "one")
    return repo


needs_git = pytest.mark.skipif(
    subprocess.run(["git", "--version"], capture_output=True).returncode != 0, reason="git is not installed"
)


def test_collect_records_every_field() -> None:
    rec = provenance.collect("auto")
    assert rec["marl_land"] == __version__
    assert rec["renderer"] == resolve_renderer("auto")
    if rec["renderer"] == "gl":
        assert set(rec["gl"]) == {"vendor", "renderer", "version"} and all(rec["gl"].values())
    else:
        assert rec["gl"] is None
    libs = rec["libraries"]
    for name in ("pybullet", "pupil-apriltags", "torch", "stable-baselines3", "pettingzoo", "numpy"):
        assert isinstance(libs[name], str) and libs[name][0].isdigit(), name
    assert libs["opencv-python-headless"] or libs["opencv-python"]
    assert "onnxruntime" in libs  # None where it is not installed (Python 3.10)
    assert rec["python"] == platform.python_version()
    assert rec["machine"] == platform.machine() and rec["cpu_count"] >= 1
    assert rec["recorded_at"].endswith("+00:00")
    assert rec["digest"] == provenance.digest(rec) and len(rec["digest"]) == 12
    json.dumps(rec)  # plain data: it goes into config.yaml


def test_digest_follows_the_code_not_the_machine() -> None:
    rec = provenance.collect("tiny")
    assert rec["renderer"] == "tiny" and rec["gl"] is None
    moved = {**rec, "platform": "elsewhere", "cpu_count": 64, "recorded_at": "later", "gl": {"vendor": "x"}}
    assert provenance.digest(moved) == rec["digest"]
    other_commit = {**rec, "git": {"commit": "0" * 40, "dirty": False, "diff_sha256": None}}
    other_lib = {**rec, "libraries": {**rec["libraries"], "pybullet": "0.0.1"}}
    other_renderer = {**rec, "renderer": "gl"}
    digests = {provenance.digest(r) for r in (rec, other_commit, other_lib, other_renderer)}
    assert len(digests) == 4
    assert provenance.differences(rec, other_lib) == [f"pybullet {rec['libraries']['pybullet']} -> 0.0.1"]
    assert provenance.differences(rec, moved) == []
    assert provenance.differences(None, rec)  # a run that recorded nothing is never the same code


@needs_git
def test_git_state_commit_dirty_and_the_diff(tmp_path: Path) -> None:
    repo = _repo(tmp_path)
    head = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True, text=True)
    clean = provenance.git_state(repo / "marl_land")
    assert clean == {"commit": head.stdout.strip(), "dirty": False, "diff_sha256": None}
    (repo / "notes.txt").write_text("edited, but not code\n")
    assert provenance.git_state(repo / "marl_land") == clean
    (repo / "marl_land" / "__init__.py").write_text("x = 2\n")
    edited = provenance.git_state(repo / "marl_land")
    assert edited["dirty"] is True and len(edited["diff_sha256"]) == 64
    (repo / "marl_land" / "__init__.py").write_text("x = 3\n")
    other_edit = provenance.git_state(repo / "marl_land")
    assert other_edit["diff_sha256"] != edited["diff_sha256"]  # two dirty trees at one commit differ
    (repo / "marl_land" / "__init__.py").write_text("x = 1\n")
    (repo / "marl_land" / "new.py").write_text("y = 1\n")  # an untracked module is code too
    assert provenance.git_state(repo / "marl_land")["dirty"] is True


@needs_git
def test_git_state_is_none_outside_a_checkout_of_the_package(tmp_path: Path) -> None:
    assert provenance.git_state(tmp_path / "marl_land") is None
    repo = _repo(tmp_path)
    # A virtual environment inside a checkout: site-packages/marl_land is not the checkout's code.
    site = repo / ".venv" / "lib" / "site-packages" / "marl_land"
    site.mkdir(parents=True)
    assert provenance.git_state(site) is None


@pytest.mark.slow
def test_a_run_records_its_provenance_and_resume_by_other_code_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = tmp_path / "run"
    assert main(["run", str(_quick(tmp_path)), "--workers", "1", "--out", str(run_dir)]) == 0
    config = yaml.safe_load((run_dir / "config.yaml").read_text(encoding="utf-8"))
    rec = config["provenance"]
    for field in ("marl_land", "git", "renderer", "gl", "libraries", "python", "platform", "machine"):
        assert field in rec, field
    assert rec["digest"] == provenance.digest(rec)
    assert [e["provenance"] for e in read_episodes(run_dir)] == [rec["digest"]]
    summary = (run_dir / "summary.md").read_text(encoding="utf-8")
    line = next(s for s in summary.splitlines() if s.startswith("Provenance"))
    assert f"renderer {rec['renderer']}" in line and rec["digest"] in line
    if rec["git"]:
        assert f"commit {rec['git']['commit'][:10]}" in line

    # As if the run had been flown at another commit: a resume is refused in one line, nothing changes.
    config["provenance"] = {**rec, "git": {"commit": "f" * 40, "dirty": False, "diff_sha256": None}}
    config["provenance"]["digest"] = provenance.digest(config["provenance"])
    (run_dir / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    before = (run_dir / EPISODES_FILE).read_bytes(), (run_dir / "config.yaml").read_bytes()
    capsys.readouterr()
    assert main(["run", "--resume", str(run_dir), "--episodes", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "other code" in err[0] and "git commit ffffffffff" in err[0]
    assert "--allow-mixed" in err[0]
    assert ((run_dir / EPISODES_FILE).read_bytes(), (run_dir / "config.yaml").read_bytes()) == before

    # Told to: the run grows, config.yaml keeps both records and the table says which episode is which.
    assert main(["run", "--resume", str(run_dir), "--episodes", "2", "--allow-mixed", "--workers", "1"]) == 0
    notes = [s for s in capsys.readouterr().err.splitlines() if s.startswith("marl-land: note:")]
    assert len(notes) == 1 and "other code" in notes[0] and "git commit ffffffffff" in notes[0]
    config = yaml.safe_load((run_dir / "config.yaml").read_text(encoding="utf-8"))
    assert [r["digest"] for r in config["mixed_provenance"]] == [rec["digest"]]
    lines = read_episodes(run_dir)
    assert [e["provenance"] for e in lines] == [rec["digest"], rec["digest"]]  # the old line keeps its own
    summary = (run_dir / "summary.md").read_text(encoding="utf-8")
    assert "no provenance" not in summary
    # The old line was rewritten here to another digest: the report tells the two apart.
    old = config["provenance"]["digest"]
    lines[0]["provenance"] = old
    (run_dir / EPISODES_FILE).write_text("".join(json.dumps(e) + "\n" for e in lines), encoding="utf-8")
    assert main(["run", "--resume", str(run_dir), "--allow-mixed"]) == 0
    summary = (run_dir / "summary.md").read_text(encoding="utf-8")
    assert "**Mixed provenance**" in summary
    row = next(s for s in summary.splitlines() if s.startswith("| level2_no_avoidance |"))
    assert f"`{old}` x1" in row and f"`{rec['digest']}` x1" in row


def test_allow_mixed_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(_quick(tmp_path)), "--allow-mixed", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--allow-mixed" in err[0]
    assert not (tmp_path / "r").exists()
