"""The Ray backend: same metrics and files as the local one, streaming, cancel + resume, CLI flags, errors."""

from __future__ import annotations

import json
import logging
import socket
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ray = pytest.importorskip("ray")

from marl_land.cli import build_parser, main  # noqa: E402
from marl_land.config import load_experiment  # noqa: E402
from marl_land.runner import ray_backend  # noqa: E402
from marl_land.runner.command import _from_env  # noqa: E402
from marl_land.runner.experiment import resolve  # noqa: E402
from marl_land.runner.run import run_experiment  # noqa: E402
from marl_land.runner.rundir import EPISODES_FILE, read_episodes  # noqa: E402

NONDETERMINISTIC = {"wall_time_s"}


def _tiny(tmp_path: Path, **overrides: object) -> Path:
    """2 sweep cells x 2 episodes of 2 s, headless, a short video of episode 0 (see test_runner._quick)."""
    spec = {
        "name": "tiny",
        "world": "paper_lab",
        "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
        "episodes": 2,
        "seed": 11,
        "max_time": 2.0,
        "scenario": {"start_jitter": {"level_2": {"radius": [0, 0.3]}}, "wind_speed": [0, 0.5]},
        "sweep": {"level_1.descent_speed": [0.1, 0.2]},  # sweep cells are variants, as in sigma_sweep
        "env": {"render_cameras": False},
        "video": True,
        "video_fps": 4.0,
        **overrides,
    }
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path


def _metrics(run_dir: Path) -> list[dict]:
    eps = sorted(read_episodes(run_dir), key=lambda e: (e["variant"], e["episode"]))
    return [{k: v for k, v in e.items() if k not in NONDETERMINISTIC} for e in eps]


def _files(run_dir: Path) -> dict[str, bytes]:
    return {p.relative_to(run_dir).as_posix(): p.read_bytes() for p in run_dir.rglob("*") if p.is_file()}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ray_local():
    """One local Ray instance for the module; the runner uses an initialised Ray as it is."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING)
    yield ray
    ray.shutdown()


# ------------------------------------------------------------------------------ errors, before any Ray


def test_missing_ray_is_one_line_exit_2(tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    out = tmp_path / "out"
    assert main(["run", str(_tiny(tmp_path)), "--backend", "ray", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and 'pip install -e ".[ray]"' in err
    monkeypatch.setenv("MARL_LAND_BACKEND", "ray")
    assert main(["compare", str(_tiny(tmp_path)), "--out", str(out)]) == 2
    assert 'pip install -e ".[ray]"' in capsys.readouterr().err
    assert not out.exists()


def test_unreachable_address_is_one_line_and_keeps_the_run(tmp_path: Path, capsys, monkeypatch) -> None:
    spec, path = load_experiment(_tiny(tmp_path, video=False))
    run_dir = tmp_path / "run"

    def interrupt(_: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(resolve(spec, path), run_dir, on_episode=interrupt, progress=False)
    before = _files(run_dir)
    assert len(read_episodes(run_dir)) == 1
    # As if no Ray were running in this process, whatever the other tests did: the address is checked.
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    address = f"127.0.0.1:{_free_port()}"
    argv = ["run", "--resume", str(run_dir), "--backend", "ray", "--address", address]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and address in err and "ray start --head" in err
    assert _files(run_dir) == before


def test_flags_and_environment(monkeypatch, capsys) -> None:
    for name in ("MARL_LAND_WORKERS", "MARL_LAND_BACKEND", "MARL_LAND_RAY_ADDRESS"):
        monkeypatch.delenv(name, raising=False)
    parser = build_parser()
    args = parser.parse_args(["run", "x", "--backend", "ray", "--address", "auto"])
    _from_env(args)
    assert (args.backend, args.address, args.workers) == ("ray", "auto", None)
    monkeypatch.setenv("MARL_LAND_RAY_ADDRESS", "head:6379")
    args = parser.parse_args(["compare", "x"])
    _from_env(args)
    assert (args.backend, args.address) == ("local", None)  # the address is only for ray
    monkeypatch.setenv("MARL_LAND_BACKEND", "ray")
    monkeypatch.setenv("MARL_LAND_WORKERS", "3")
    args = parser.parse_args(["run", "x"])
    _from_env(args)
    assert (args.backend, args.address, args.workers) == ("ray", "head:6379", 3)
    monkeypatch.setenv("MARL_LAND_BACKEND", "rai")
    assert main(["run", "x"]) == 2
    assert "MARL_LAND_BACKEND" in capsys.readouterr().err
    monkeypatch.delenv("MARL_LAND_BACKEND")
    assert main(["run", "x", "--address", "auto"]) == 2
    assert "only with --backend ray" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["run", "x", "--backend", "dask"])
    assert exc.value.code == 2


# ------------------------------------------------------------------------------- on a local Ray instance


def test_ray_matches_local_and_resumes_after_interrupt(tmp_path: Path, ray_local) -> None:
    spec, path = load_experiment(_tiny(tmp_path))
    local, remote = tmp_path / "local", tmp_path / "ray"
    run_experiment(resolve(spec, path), local, progress=False)

    def interrupt(_: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(resolve(spec, path), remote, on_episode=interrupt, progress=False, backend="ray")
    # Streamed: the first finished episode is on disk, line and trajectory, and nothing else of the run.
    assert len(read_episodes(remote)) == 1
    assert len(list((remote / "trajectories").glob("*.npz"))) == 1
    summary = run_experiment(None, remote, resume=True, progress=False, backend="ray")
    assert summary["episodes"] == 4
    lines = (remote / EPISODES_FILE).read_text(encoding="utf-8").splitlines()
    assert len(lines) == 4  # each episode exactly once
    ml, mr = _metrics(local), _metrics(remote)
    assert len({m["variant"] for m in ml}) == 2 and ml == mr
    # The report follows the experiment's variant order, not the order the episodes finished in.
    assert list(summary["policies"]) == [v.name for v in resolve(spec, path).variants]
    assert (local / "summary.csv").read_bytes() == (remote / "summary.csv").read_bytes()
    # The driver wrote the workers' files: the same trajectories, a video per cell.
    for npz in sorted((local / "trajectories").glob("*.npz")):
        with np.load(npz) as a, np.load(remote / "trajectories" / npz.name) as b:
            assert a.files == b.files
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    videos = sorted(p.name for p in (remote / "videos").glob("*.mp4"))
    assert videos == sorted(p.name for p in (local / "videos").glob("*.mp4")) and len(videos) == 2
    assert all((remote / "videos" / v).stat().st_size > 1000 for v in videos)
    assert not list(remote.rglob("*.tmp"))


def test_cli_compare_on_ray(tmp_path: Path, ray_local, capsys) -> None:
    agents = {"level_1": "level1_tag_follower", "level_2": ["level2_no_avoidance", "level2_paper_oracle"]}
    path = _tiny(tmp_path, episodes=1, sweep={}, video=False, agents=agents)
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--backend", "ray", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert list(summary["policies"]) == ["level2_no_avoidance", "level2_paper_oracle"]
    assert summary["episodes"] == 2 and (out / "plots" / "compare__success_rate.png").is_file()


def test_episode_task_returns_its_files_not_a_path(tmp_path: Path) -> None:
    # What makes a shared filesystem unnecessary: the task gets no run directory and returns the bytes.
    spec, path = load_experiment(_tiny(tmp_path, episodes=1, sweep={}, max_time=1.0))
    resolved = resolve(spec, path)
    metrics, files = ray_backend._episode(resolved.to_dict(), resolved.variants[0].name, 0, True)
    assert metrics["episode"] == 0 and metrics["seed"] == 11
    assert sorted(files) == [
        "trajectories/level2_no_avoidance__0000.npz",
        "videos/level2_no_avoidance__0000.mp4",
    ]
    with pytest.raises(ValueError, match="outside the run directory"):
        ray_backend._write(tmp_path / "run", "../escape.npz", b"")


def _failing(kind: str, index: int):
    """A stand-in for the backend's ``_episode`` that fails episode ``index`` (``raise`` or ``kill``); a
    closure, so Ray ships it to its workers by value."""
    import os
    import signal

    real = ray_backend._episode

    def episode(config: dict, variant: str, i: int, video: bool):
        if i == index and kind == "raise":
            raise RuntimeError(f"injected fault in episode {i}")
        if i == index and kind == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        return real(config, variant, i, video)

    return episode


@pytest.mark.parametrize("kind", ["raise", "kill"])
def test_a_task_that_raises_or_dies_is_a_failed_line(tmp_path: Path, ray_local, monkeypatch, kind) -> None:
    spec, path = load_experiment(_tiny(tmp_path, episodes=3, sweep={}, video=False, max_time=1.0))
    run_dir = tmp_path / "run"
    monkeypatch.setattr(ray_backend, "_episode", _failing(kind, 1))
    summary = run_experiment(resolve(spec, path), run_dir, progress=False, backend="ray")
    lines = read_episodes(run_dir)
    failed = [e for e in lines if e.get("failed")]
    assert len(lines) == 3 and [e["episode"] for e in failed] == [1] and failed[0]["seed"] == 12
    if kind == "raise":
        assert (
            failed[0]["error_type"] == "RuntimeError" and failed[0]["error"] == "injected fault in episode 1"
        )
    else:
        assert failed[0]["error_type"] == "WorkerDied"
    trace = (run_dir / failed[0]["traceback"]).read_text(encoding="utf-8")
    assert ("injected fault" in trace) if kind == "raise" else ("died" in trace)
    assert summary["policies"]["level2_no_avoidance"]["failed_episodes"] == 1
    monkeypatch.undo()
    before = {e["episode"]: e for e in lines if not e.get("failed")}
    summary = run_experiment(None, run_dir, resume=True, retry_failed=True, progress=False, backend="ray")
    lines = read_episodes(run_dir)
    assert len(lines) == 3 and not any(e.get("failed") for e in lines) and summary["failed"] == []
    assert {e["episode"]: e for e in lines if e["episode"] != 1} == before
