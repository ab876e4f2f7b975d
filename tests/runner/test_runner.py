"""The experiment runner: outputs, resume, determinism, worker independence, CLI errors."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import pytest
import yaml

from marl_land.cli import main
from marl_land.config import load_experiment
from marl_land.runner import local as local_backend
from marl_land.runner.experiment import resolve
from marl_land.runner.run import run_experiment
from marl_land.runner.rundir import EPISODES_FILE, read_episodes
from marl_land.runner.workers import THREAD_ENV, usable_cores, worker_count

NONDETERMINISTIC = {"wall_time_s"}


def _quick(tmp_path: Path, **overrides: object) -> Path:
    """A short headless experiment: no rendering, 3 s episodes (runner mechanics, not flight quality)."""
    spec = {
        "name": "quick",
        "world": "paper_lab",
        "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
        "episodes": 3,
        "seed": 7,
        "max_time": 3.0,
        "scenario": {"start_jitter": {"level_2": {"radius": [0, 0.3]}}, "wind_speed": [0, 0.5]},
        "env": {"render_cameras": False},
        "video": False,
        **overrides,
    }
    path = tmp_path / "quick.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path


def _metrics(run_dir: Path) -> list[dict]:
    eps = sorted(read_episodes(run_dir), key=lambda e: (e["variant"], e["episode"]))
    return [{k: v for k, v in e.items() if k not in NONDETERMINISTIC} for e in eps]


@pytest.mark.parametrize("workers", [1, 2], ids=["in_process", "pool"])
@pytest.mark.slow
def test_resume_after_interrupt_finishes_exactly_once(tmp_path: Path, workers: int) -> None:
    spec, path = load_experiment(_quick(tmp_path))
    run_dir = tmp_path / "run"

    def interrupt(_: dict) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_experiment(resolve(spec, path), run_dir, workers=workers, on_episode=interrupt, progress=False)
    assert len(read_episodes(run_dir)) == 1
    # A torn line, as if the process died while writing the second one.
    with open(run_dir / EPISODES_FILE, "a", encoding="utf-8") as f:
        f.write('{"variant": "level2_no_avoidance", "episo')
    summary = run_experiment(None, run_dir, resume=True, progress=False)
    lines = (run_dir / EPISODES_FILE).read_text(encoding="utf-8").splitlines()
    assert len(lines) == 3 and summary["episodes"] == 3
    assert sorted(json.loads(line)["episode"] for line in lines) == [0, 1, 2]
    with pytest.raises(ValueError, match="already holds a run"):
        run_experiment(resolve(spec, path), run_dir, progress=False)


@pytest.mark.slow
def test_resume_with_more_episodes_grows_the_run_on_the_same_seeds(tmp_path: Path) -> None:
    spec, path = load_experiment(_quick(tmp_path, episodes=1))
    grown, direct = tmp_path / "grown", tmp_path / "direct"
    run_experiment(resolve(spec, path), grown, progress=False)
    first = _metrics(grown)
    assert main(["run", "--resume", str(grown), "--episodes", "2", "--json"]) == 0
    config = yaml.safe_load((grown / "config.yaml").read_text(encoding="utf-8"))
    assert config["experiment"]["episodes"] == 2
    run_experiment(resolve(spec.model_copy(update={"episodes": 2}), path), direct, progress=False)
    assert _metrics(grown)[:1] == first and _metrics(grown) == _metrics(direct)
    before = (grown / EPISODES_FILE).read_bytes()
    with pytest.raises(ValueError, match="can only grow"):
        run_experiment(None, grown, resume=True, extend_to=1, progress=False)
    assert (grown / EPISODES_FILE).read_bytes() == before


@pytest.mark.slow
def test_same_seed_same_metrics_and_independent_of_workers(tmp_path: Path) -> None:
    spec, path = load_experiment(_quick(tmp_path))
    a, b = tmp_path / "a", tmp_path / "b"
    run_experiment(resolve(spec, path), a, workers=1, progress=False)  # in this process
    run_experiment(resolve(spec, path), b, workers=2, progress=False)  # a pool
    ma, mb = _metrics(a), _metrics(b)
    assert len(ma) == 3 and ma == mb
    # Different episodes differ (the scenario is drawn per seed).
    assert ma[0]["scenario"] != ma[1]["scenario"]


# ------------------------------------------------------------------------------ workers: default, threads


class _Flown(BaseException):
    """Raised by the stand-ins below once they have seen how the episodes would be flown (not an
    ``Exception``: the backends turn those into failed episodes and go on)."""


def _cores(monkeypatch: pytest.MonkeyPatch, n: int) -> None:
    """As if this process could run on ``n`` cores (its CPU affinity)."""
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(range(n)), raising=False)


def _spy(monkeypatch: pytest.MonkeyPatch) -> list[tuple[str, int, int]]:
    """Record (``"pool"``, workers, episodes) or (``"here"``, pid, 1) instead of flying anything."""
    seen: list[tuple[str, int, int]] = []

    def pool(config: dict, tasks: list, run_dir: Path, workers: int, finished: Any, failed: Any) -> None:
        seen.append(("pool", workers, len(tasks)))
        raise _Flown

    def here(config: dict, task: Any, out_dir: str) -> dict:
        seen.append(("here", os.getpid(), 1))
        raise _Flown

    monkeypatch.setattr(local_backend, "_run_pool", pool)
    monkeypatch.setattr(local_backend, "fly_episode", here)
    return seen


def test_default_workers_are_the_usable_cores_capped_by_the_episodes(monkeypatch: pytest.MonkeyPatch) -> None:
    _cores(monkeypatch, 8)
    assert usable_cores() == 8
    assert [worker_count(None, n) for n in (0, 1, 3, 8, 100)] == [1, 1, 3, 8, 8]
    assert worker_count(2, 100) == worker_count(2, 1) == 2  # asked for: kept as is
    _cores(monkeypatch, 0)
    assert worker_count(None, 5) == 1  # never 0
    # No affinity API (macOS, Windows): all cores, or 1 when even that is unknown.
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: 6)
    assert usable_cores() == 6 and worker_count(None, 4) == 4
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert usable_cores() == 1
    for bad in (0, -3):
        with pytest.raises(ValueError, match=r"^--workers: expected a positive integer, got -?\d+$"):
            worker_count(bad, 10)


@pytest.mark.slow
def test_run_flies_the_default_workers_and_1_in_this_process(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("MARL_LAND_WORKERS", raising=False)
    seen = _spy(monkeypatch)
    spec, path = load_experiment(_quick(tmp_path))  # 3 episodes
    _cores(monkeypatch, 8)
    with pytest.raises(_Flown):
        run_experiment(resolve(spec, path), tmp_path / "a", progress=False)
    _cores(monkeypatch, 2)
    with pytest.raises(_Flown):
        run_experiment(resolve(spec, path), tmp_path / "b", progress=False)
    assert seen == [("pool", 3, 3), ("pool", 2, 3)]  # capped by the episodes, then by the cores
    # The command line, with and without MARL_LAND_WORKERS, follows the same default.
    seen.clear()
    quick = str(_quick(tmp_path))
    with pytest.raises(_Flown):
        main(["run", quick, "--out", str(tmp_path / "c")])
    assert "local: 2 worker processes (2 usable cores)" in capsys.readouterr().err
    monkeypatch.setenv("MARL_LAND_WORKERS", "")
    with pytest.raises(_Flown):
        main(["compare", quick, "--out", str(tmp_path / "d"), "--json"])
    monkeypatch.setenv("MARL_LAND_WORKERS", "3")
    with pytest.raises(_Flown):
        main(["run", quick, "--out", str(tmp_path / "e"), "--json"])
    assert seen == [("pool", 2, 3), ("pool", 2, 3), ("pool", 3, 3)]
    # 1, asked for or the default on one core, flies the episodes in this process, as before.
    seen.clear()
    with pytest.raises(_Flown):
        main(["run", quick, "--workers", "1", "--out", str(tmp_path / "f"), "--json"])
    monkeypatch.delenv("MARL_LAND_WORKERS")
    _cores(monkeypatch, 1)
    with pytest.raises(_Flown):
        main(["run", quick, "--out", str(tmp_path / "g"), "--json"])
    assert seen == [("here", os.getpid(), 1)] * 2


def test_bad_workers_is_one_error_line_exit_2(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("MARL_LAND_WORKERS", raising=False)
    seen = _spy(monkeypatch)
    quick = str(_quick(tmp_path))
    for verb, value in (("run", "0"), ("compare", "-2")):
        out = tmp_path / f"{verb}{value}"
        assert main([verb, quick, "--workers", value, "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err == f"marl-land: error: --workers: expected a positive integer, got {int(value)}\n"
        assert not out.exists()
    monkeypatch.setenv("MARL_LAND_WORKERS", "0")
    assert main(["run", quick, "--out", str(tmp_path / "env")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "MARL_LAND_WORKERS" in err and not (tmp_path / "env").exists()
    spec, path = load_experiment(quick)
    with pytest.raises(ValueError, match="--workers"):
        run_experiment(resolve(spec, path), tmp_path / "api", workers=0, progress=False)
    assert not (tmp_path / "api").exists() and seen == []


def _threads_seen() -> dict[str, Any]:
    """Pool task: what a worker process runs with (imports torch and cv2 only now, as an episode would)."""
    import cv2
    import torch

    return {
        "pid": os.getpid(),
        "torch": torch.get_num_threads(),
        "cv2": cv2.getNumThreads(),
        **{k: os.environ.get(k) for k in THREAD_ENV},
    }


@pytest.mark.slow
def test_pool_workers_run_torch_blas_llvmpipe_and_opencv_single_threaded(monkeypatch: pytest.MonkeyPatch):
    # The caller's settings, meant for one process, are what a worker would inherit without the initializer.
    for name in THREAD_ENV:
        monkeypatch.setenv(name, "4")
    with local_backend.process_pool(2) as pool:
        seen = [f.result() for f in [pool.submit(_threads_seen) for _ in range(2)]]
    for worker in seen:
        assert worker["pid"] != os.getpid()
        assert worker["torch"] == 1 and worker["cv2"] == 1 and worker["LP_NUM_THREADS"] == "0"
        assert {k: worker[k] for k in THREAD_ENV} == THREAD_ENV
    assert all(os.environ[k] == "4" for k in THREAD_ENV)  # this process keeps its own threads
    # The Ray backend's tasks get the same environment (one helper, not a copy); it imports Ray lazily.
    from marl_land.runner import ray_backend

    assert ray_backend.THREAD_ENV is THREAD_ENV


@pytest.mark.slow
def test_cli_run_writes_every_output_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _quick(tmp_path, episodes=1, video=True, video_fps=4.0)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["episodes"] == 1 and summary["output_dir"] == str(out)
    row = summary["policies"]["level2_no_avoidance"]
    for key in ("success_rate", "collision_rate", "min_separation_m", "decision_latency_s",
                "level1_landed_at_s", "level2_landed_at_s", "level2_waiting_s"):  # fmt: skip
        assert key in row
    for name in ("config.yaml", "episodes.jsonl", "summary.md", "summary.csv"):
        assert (out / name).is_file(), name
    assert list((out / "trajectories").glob("*.npz"))
    assert list((out / "videos").glob("*.mp4"))[0].stat().st_size > 1000
    assert {p.name.split("__")[1] for p in (out / "plots").glob("*.png")} >= {"velocity.png", "paths.png"}


def test_cli_bad_experiment_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = _quick(tmp_path, episodes=0)
    assert main(["run", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "episodes" in err and str(bad) in err
    assert not (tmp_path / "x").exists()
    bad = _quick(tmp_path, agents={"level_1": "level1_tag_follower", "level_2": "level2_nope"})
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "agents.level_2" in err and "level2_nope" in err
    assert main(["run", "no_such_experiment"]) == 2
    assert "available:" in capsys.readouterr().err
    assert main(["run", "--resume", str(tmp_path / "nothing")]) == 2
    assert "not a run directory" in capsys.readouterr().err


@pytest.mark.slow
def test_compare_adds_plots_and_a_reading(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    agents = {"level_1": "level1_tag_follower", "level_2": ["level2_no_avoidance", "level2_paper_oracle"]}
    path = _quick(tmp_path, episodes=1, agents=agents)
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert list(summary["policies"]) == ["level2_no_avoidance", "level2_paper_oracle"]
    assert "no policy succeeded" in summary["reading"]  # 3 s episodes: nothing lands
    assert (out / "plots" / "compare__success_rate.png").is_file()
    assert "## Comparison" in (out / "summary.md").read_text(encoding="utf-8")


def _landing_episode(variant: str, i: int, l1: float | None, l2: float | None) -> dict:
    """An episode line with only the touch-down times to tell (Level I's ``l1``, Level II's ``l2``, s)."""
    return {
        "variant": variant, "policy": variant, "cell": {}, "episode": i, "success": l1 is not None,
        "contact": False, "decision_latency_s": None, "level1_on_target": True, "level2_on_target": True,
        "detector": {"frames": 1, "hits": 0, "misses": 0, "false_positives": 0},
        "level1_landed_at_s": l1, "level2_landed_at_s": l2, "min_separation_m": 1.0,
        "level2_waiting_s": 0.0, "intrusion_s": 0.0, "level1_landing_error_m": 0.0,
        "level2_landing_error_m": 0.0,
    }  # fmt: skip


def test_level2_first_counts_touch_downs_while_level1_flies() -> None:
    from marl_land.runner.compare import reading
    from marl_land.runner.report import summarise

    def ep(i: int, l1: float | None, l2: float | None) -> dict:
        return _landing_episode("v", i, l1, l2)

    # After Level I, before it, while it never lands, and Level II never down.
    row = summarise([ep(0, 10.0, 12.0), ep(1, 10.0, 8.0), ep(2, None, 20.0), ep(3, 10.0, None)])["v"]
    assert row["level2_first_rate"] == 0.5 and row["level2_first_ci95"][0] < 0.5 < row["level2_first_ci95"][1]
    assert "touched down while Level I was still flying: v 0.50" in reading({"policies": {"v": row}})


def test_landing_time_slope_tells_waiting_from_timing(tmp_path: Path) -> None:
    from marl_land.runner.compare import comparison_plots, reading
    from marl_land.runner.report import summarise

    ep = _landing_episode

    level1 = [12.0, 30.0, 55.0, 80.0]
    waits = [ep("waits", i, t, t + 4.0 + 0.5 * (i % 2)) for i, t in enumerate(level1)]
    times = [
        ep("times", i, t, d) for i, (t, d) in enumerate(zip(level1, [20.0, 20.5, 20.5, 20.0], strict=True))
    ]
    rows = summarise([*waits, *times, ep("times", 4, None, 20.0)])  # Level I never down: not a point
    assert rows["waits"]["landing_time_slope"] == pytest.approx(1.0, abs=0.01)
    assert rows["waits"]["landing_time_r"] > 0.99
    assert abs(rows["times"]["landing_time_slope"]) < 0.02 and abs(rows["times"]["landing_time_r"]) < 0.2
    few = summarise(waits[:2])["waits"]
    assert few["landing_time_slope"] is None and few["landing_time_r"] is None  # 2 points: no line
    assert "waits 1.00, times" in reading({"policies": rows})
    written = comparison_plots(tmp_path, {"policies": rows}, [*waits, *times])
    assert tmp_path / "plots" / "compare__landing_times.png" in written


@pytest.mark.slow
def test_every_shipped_experiment_validates_and_resolves() -> None:
    from marl_land import assets

    names = assets.available("experiments")
    assert {"paper", "ci_smoke", "sigma_sweep", "robustness", "compare_level2"} <= set(names)
    for name in names:
        spec, path = load_experiment(name)
        resolved = resolve(spec, path)
        cells = 1
        for values in spec.sweep.values():
            cells *= len(values)
        assert len(resolved.variants) == len(spec.policies()) * cells, name


@pytest.mark.slow
def test_ci_smoke_flies_end_to_end_and_meets_its_expectations(tmp_path: Path) -> None:
    # The shipped smoke experiment: both cameras, AprilTags + PnP, the shipped detector, both policies.
    out = tmp_path / "ci_smoke"
    junit = tmp_path / "junit.xml"
    assert main(["run", "ci_smoke", "--check", "--out", str(out), "--junit", str(junit)]) == 0
    (episode,) = read_episodes(out)
    assert episode["success"] and not episode["contact"]
    assert episode["decision_latency_s"] >= 0  # the paper's rule decided after Level I's touch-down
    assert episode["level2_sees_level1_s"] < episode["decision_at_s"]
    for name in ("config.yaml", "summary.md", "summary.csv"):
        assert (out / name).is_file()
    assert list((out / "videos").glob("*.mp4")) and list((out / "trajectories").glob("*.npz"))
    assert len(list((out / "plots").glob("*.png"))) >= 4
    assert junit.is_file()


def test_summary_means_the_timeline_so_an_expectation_can_bound_it() -> None:
    from marl_land.config.expect import METRICS, parse_block
    from marl_land.runner.expect import check
    from marl_land.runner.report import summarise

    def ep(i: int, sees: float | None, decides: float | None) -> dict:
        return {
            "variant": "v", "policy": "p", "cell": {}, "episode": i, "success": True, "contact": False,
            "decision_latency_s": None, "level1_on_target": True, "level2_on_target": True,
            "detector": {"frames": 1, "hits": 0, "misses": 0, "false_positives": 0},
            "level1_landed_at_s": 30.0, "level2_landed_at_s": 40.0, "min_separation_m": 1.0,
            "level2_waiting_s": 0.0, "intrusion_s": 0.0, "level1_landing_error_m": 0.0,
            "level2_landing_error_m": 0.0, "level2_sees_level1_s": sees, "decision_at_s": decides,
        }  # fmt: skip

    # An episode that never saw Level I (nor decided) counts in neither mean.
    row = summarise([ep(0, 10.0, 36.0), ep(1, 12.0, 38.0), ep(2, None, None)])["v"]
    assert row["level2_sees_level1_s"] == 11.0 and row["decision_at_s"] == 37.0
    assert {"level2_sees_level1_s", "decision_at_s"} <= set(METRICS)
    spec, _ = load_experiment("paper_timeline")
    timeline = ("level2_sees_level1_s", "decision_at_s")
    outcomes = check(parse_block(spec.expect), {"v": row})
    assert all(o.passed for o in outcomes if o.expectation.metric in timeline)
    late = check(parse_block(spec.expect), {"v": summarise([ep(0, 13.0, 36.0)])["v"]})
    assert [o.passed for o in late if o.expectation.metric in timeline] == [True, False, True, True]
