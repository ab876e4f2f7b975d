"""``marl-land bench frames`` and ``bench soak --mode perception``: record what the cameras gave the
policies, then replay it through their perception."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from marl_land.bench import frames
from marl_land.cli import main
from marl_land.runner.rundir import read_config
from tests.experiment_files import headless_experiment


def _short(tmp_path: Path) -> Path:
    """Four rendered seconds of the paper's flight (Level II takes off at once, so that it sees tags)."""
    return headless_experiment(
        tmp_path,
        ["level2_paper_rule"],
        name="short",
        seed=0,
        max_time=4.0,
        env={"render_cameras": True},
        params={"level_2": {"takeoff_delay": 0.0}},
    )


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    tmp = tmp_path_factory.mktemp("frames")
    out = tmp / "rec"
    return out, frames.record(_short(tmp), out, episodes=1, every=2)


@pytest.mark.slow
def test_record_keeps_every_nth_new_frame_of_each_camera_with_the_run_config(recording) -> None:
    out, summary = recording
    files = sorted(out.glob("*.npz"))
    assert [f.name for f in files] == ["level2_paper_rule__0000.npz"]
    assert summary["episodes"] == 1 and summary["bytes"] == files[0].stat().st_size
    with np.load(files[0]) as data:
        l1, l2, t1 = data["level_1"], data["level_2"], data["level_1_t"]
        assert l1.dtype == np.uint8 and l1.shape[1:] == (240, 320, 1)  # Level I's grey render size
        assert l2.shape[1:] == (360, 480, 3)
        assert summary["frames"] == {"level_1": len(l1), "level_2": len(l2)}
        # 30 Hz cameras, every second new frame: 15 a second (the first frame at t = 0 included).
        assert len(t1) == len(l1) and np.all(np.diff(t1) > 0)
        assert np.median(np.diff(t1)) == pytest.approx(2 / 30, abs=0.021)
    config = read_config(out)
    assert config["experiment"]["name"] == "short" and config["provenance"]["digest"]
    with pytest.raises(ValueError, match="already holds a recording"):
        frames.record(_short(out.parent), out)


@pytest.mark.slow
def test_perception_soak_replays_each_drones_own_stack(recording, capsys) -> None:
    out, summary = recording
    argv = ["bench", "soak", "--mode", "perception", "--frames-dir", str(out), "--calls", "200", "--json"]
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    calls = result["calls_by_component"]
    assert result["calls"] >= 200
    assert result["calls"] == calls["tag_detection"] + calls["pnp"] + calls["detector"]
    # Level I (the tag follower) has no detector; Level II's paper rule runs YOLO on each of its frames.
    assert calls["tag_detection"] == calls["pnp"] > calls["detector"] > 0
    assert result["frames"] == summary["frames"] and result["fixes"] > 0
    assert result["passes"] >= 1


def test_perception_soak_without_a_recording_is_one_line(tmp_path: Path, capsys) -> None:
    assert main(["bench", "soak", "--mode", "perception", "--frames-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a recording" in err[0]
    assert main(["bench", "soak", "--mode", "perception"]) == 2
    assert "--frames-dir" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--every"):
        frames.record("paper", tmp_path / "x", every=0)
