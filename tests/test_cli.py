"""The ``marl-land`` command line: listings, help, benchmarks' JSON, the demo flight and user errors."""

from __future__ import annotations

import contextlib
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from marl_land import __version__, assets
from marl_land.cli import main
from marl_land.config import load_world

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
VERBS = ["demo", "bench", "worlds", "agents", "experiments"]


def _ids(argv: list[str]) -> str:
    return " ".join(argv) or "(none)"


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.fixture
def bad_world(tmp_path) -> Path:
    """paper_lab with one typo'd key."""
    data = yaml.safe_load(assets.resolve("worlds", "paper_lab").read_text(encoding="utf-8"))
    data["physics"]["physic_hz"] = 240
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    return path


# ------------------------------------------------------------------------------------- listings, help
def test_worlds_json_lists_paper_lab(capsys):
    rc, out, _ = _run(capsys, "worlds", "--json")
    assert rc == 0
    names = json.loads(out)
    assert "paper_lab" in names
    assert names == assets.available("worlds")


def test_worlds_plain_lists_one_name_a_line(capsys):
    rc, out, _ = _run(capsys, "worlds")
    assert rc == 0
    assert "paper_lab" in out.splitlines()


@pytest.mark.parametrize("kind", ["agents", "experiments"])
def test_other_listings_are_json_lists(capsys, kind):
    rc, out, err = _run(capsys, kind, "--json")
    assert rc == 0, err
    assert json.loads(out) == assets.available(kind)


@pytest.mark.parametrize("argv", [[], *([v] for v in VERBS), ["bench", "physics"]], ids=_ids)
def test_help_exits_zero(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main([*argv, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: marl-land")
    if not argv:
        for verb in VERBS:
            assert verb in out


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert __version__ in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv", [[], ["fly"], ["bench"], ["bench", "gpu"], ["demo", "--seed", "x"]], ids=_ids
)
def test_usage_errors_exit_two(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert "usage: marl-land" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------ user errors
@pytest.mark.parametrize("verb", [["demo"], ["bench", "physics"], ["bench", "render"], ["bench", "control"]])
def test_bad_world_in_process_is_one_error_line(capsys, tmp_path, bad_world, verb):
    out_dir = tmp_path / "out"
    extra = ["--out", str(out_dir)] if verb == ["demo"] else []
    rc, out, err = _run(capsys, *verb, "--world", str(bad_world), *extra)
    assert rc == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("marl-land: error: "), err
    assert f"{bad_world}: physics.physic_hz: " in err
    assert not out_dir.exists(), "a failed demo must not leave an output directory"


def test_unknown_world_in_process(capsys):
    rc, _, err = _run(capsys, "bench", "render", "--world", "no_such_world")
    assert rc == 2
    assert err.startswith("marl-land: error: ") and "paper_lab" in err and err.count("\n") == 1


@pytest.mark.parametrize("which", ["bad_file", "unknown_name"])
@pytest.mark.slow
def test_user_error_subprocess_has_one_stderr_line_and_no_traceback(tmp_path, bad_world, which):
    world = str(bad_world) if which == "bad_file" else "no_such_world"
    out_dir = tmp_path / "d"
    proc = subprocess.run(
        [sys.executable, "-m", "marl_land.cli", "demo", "--world", world, "--out", str(out_dir)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("marl-land: error: ")
    assert (str(bad_world) if which == "bad_file" else "'no_such_world'") in lines[0]
    assert proc.stdout == ""
    assert not out_dir.exists()


# ------------------------------------------------------------------------------------------- benchmarks
def test_bench_physics_json(capsys):
    rc, out, err = _run(capsys, "bench", "physics", "--seconds", "0.5", "--repeats", "1", "--json")
    assert rc == 0, err
    result = json.loads(out)
    for key in ("realtime_factor", "bare_realtime_factor"):
        assert isinstance(result[key], float) and math.isfinite(result[key]) and result[key] > 0, result
    assert result["repeats"] == 1
    assert result["sim_seconds_per_repeat"] == 0.5


@pytest.mark.slow
def test_bench_render_json(capsys):
    rc, out, err = _run(capsys, "bench", "render", "--frames", "2", "--renderers", "tiny", "--json")
    assert rc == 0, err
    result = json.loads(out)
    spec = load_world("paper_lab")
    assert set(result["renderers"]) == {"tiny"} and result["renderer"] in ("gl", "tiny")
    tiny = result["renderers"]["tiny"]
    for name in ("level_1", "level_2"):
        for key in ("render_ms", "render_ms_with_mask", "render_ms_nominal"):
            assert isinstance(tiny[key][name], float) and tiny[key][name] > 0
        assert tiny["render_size"][name] == list(spec.drones[name].camera.render_resolution)
        assert tiny["nominal_size"][name] == list(spec.drones[name].camera.resolution)


@pytest.mark.parametrize(
    ("value", "message"),
    [("vulkan", "--renderers: expected names from gl, tiny, egl"), (",", "--renderers: expected names")],
)
def test_bench_bad_renderers_is_one_error_line(capsys, value: str, message: str):
    rc, out, err = _run(capsys, "bench", "render", "--renderers", value, "--json")
    assert rc == 2 and out == "" and err.count("\n") == 1 and message in err


def test_bench_render_json_stays_json_with_the_egl_plugin(tmp_path):
    """PyBullet's EGL plugin printf()s to C's stdout; that output must not land in --json output."""
    import subprocess
    import sys

    from marl_land.sim.renderer import _egl_probe

    if not _egl_probe()[0]:
        pytest.skip("EGL plugin unavailable")
    argv = ["bench", "render", "--frames", "1", "--renderers", "egl", "--json"]
    code = f"from marl_land.cli import main; raise SystemExit(main({argv!r}))"
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=False
    )
    assert res.returncode == 0, res.stderr[-2000:]
    result = json.loads(res.stdout)
    assert result["renderers"]["egl"]["renderer"] == "egl"
    assert "EGL" in res.stderr  # the plugin's banner went to stderr


def test_renderer_command_says_what_auto_picks(capsys, monkeypatch):
    monkeypatch.setenv("MARL_LAND_RENDERER", "tiny")
    rc, out, err = _run(capsys, "renderer", "--json")
    assert rc == 0, err
    status = json.loads(out)
    assert status["auto"] == "tiny" and status["override"] == "tiny"
    assert isinstance(status["gl_available"], bool)
    rc, out, _ = _run(capsys, "renderer")
    assert rc == 0 and out.startswith("renderer auto: tiny (MARL_LAND_RENDERER=tiny)")


@pytest.mark.slow
def test_bench_env_render_ceiling_is_the_cameras_budget(monkeypatch):
    from marl_land.bench.env import _render_costs

    monkeypatch.setenv("MARL_LAND_RENDERER", "tiny")
    costs = _render_costs("paper_lab", frames=2)
    spec = load_world("paper_lab")
    budget = sum(spec.drones[n].camera.rate_hz * costs["render_ms"][n] / 1000 for n in ("level_1", "level_2"))
    assert costs["render_s_per_sim_s"] == pytest.approx(budget, abs=1e-3)
    assert costs["realtime_factor_render_ceiling"] == pytest.approx(1 / budget, rel=0.02)
    assert costs["render_size"]["level_2"] == list(spec.drones["level_2"].camera.render_resolution)


# ------------------------------------------------------------------------------------------------ demo
def _demo(out_dir: Path) -> dict:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["demo", "--out", str(out_dir), "--json"])
    assert rc == 0
    return json.loads(buf.getvalue())


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory) -> tuple[Path, dict]:
    out_dir = tmp_path_factory.mktemp("demo") / "d"
    return out_dir, _demo(out_dir)


def _assert_png(path: Path, min_bytes: int = 0) -> None:
    import imageio.v3 as iio

    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE), path
    assert len(data) > min_bytes, (path, len(data))
    img = iio.imread(path)
    assert img.ndim in (2, 3) and min(img.shape[:2]) >= 8


@pytest.mark.slow
def test_demo_lands_both_drones_on_target(demo_run):
    out_dir, summary = demo_run
    assert summary["landed_on_target"] == {"level_1": True, "level_2": True}, summary
    landed = {e["drone"] for e in summary["events"] if e["type"] == "landed" and e.get("on_target")}
    assert landed == {"level_1", "level_2"}
    assert not [e for e in summary["events"] if e["type"] == "crash"], summary["events"]
    assert Path(summary["out_dir"]) == out_dir
    assert 0 < summary["sim_time_s"] < 60


@pytest.mark.slow
def test_demo_writes_plot(demo_run):
    out_dir, _ = demo_run
    _assert_png(out_dir / "flight.png", min_bytes=10_000)
    for name in (
        "overview_start.png",
        "overview_end.png",
        "camera_level_1_start.png",
        "camera_level_2_start.png",
    ):
        _assert_png(out_dir / name)


def test_demo_trajectory_ends_on_the_landing_sites(demo_run):
    out_dir, summary = demo_run
    spec = load_world("paper_lab")
    with np.load(out_dir / "trajectory.npz") as npz:
        t = npz["t"]
        assert t.ndim == 1 and len(t) > 10 and np.all(np.diff(t) > 0)
        assert t[-1] == pytest.approx(summary["sim_time_s"], abs=0.01)
        pos = {name: npz[f"{name}__pos"] for name in ("level_1", "level_2")}
        for name in pos:
            assert pos[name].shape == (len(t), 3)
            assert npz[f"{name}__vel"].shape == (len(t), 3)
            assert npz[f"{name}__rotor"].shape == (len(t), 4)
            assert np.isfinite(pos[name]).all()
            assert pos[name][:, 2].max() > 0.4, f"{name} never took off"
    # Start where the world says, end on the pad (Level I) and in the zone (Level II).
    for name in pos:
        np.testing.assert_allclose(pos[name][0, :2], spec.drones[name].start.position[:2], atol=0.05)
    half = min(spec.site("level_1").size) / 2
    assert np.all(np.abs(pos["level_1"][-1, :2] - spec.site("level_1").position[:2]) < half)
    assert math.dist(pos["level_2"][-1, :2], spec.site("level_2").position[:2]) < spec.site("level_2").radius


@pytest.mark.slow
def test_demo_rerun_keeps_foreign_files_and_is_reproducible(tmp_path, demo_run):
    _, first = demo_run
    out_dir = tmp_path / "d"
    out_dir.mkdir()
    (out_dir / "keep.txt").write_text("mine\n")
    (out_dir / "notes").mkdir()
    (out_dir / "notes" / "n.txt").write_text("also mine\n")
    again = _demo(out_dir)
    assert (out_dir / "keep.txt").read_text() == "mine\n"
    assert (out_dir / "notes" / "n.txt").read_text() == "also mine\n"
    _assert_png(out_dir / "flight.png", min_bytes=10_000)
    # The same seed flies the same mission.
    strip = {"out_dir"}
    assert {k: v for k, v in again.items() if k not in strip} == {
        k: v for k, v in first.items() if k not in strip
    }


@pytest.mark.slow
def test_calibrate_json_recovers_the_focal_length(capsys):
    rc, out, err = _run(capsys, "calibrate", "--camera", "level_1", "--views", "10", "--json")
    assert rc == 0, err
    result = json.loads(out)
    assert result["camera"] == "level_1" and result["n_views_used"] >= 8
    assert abs(result["fx"]["rel_err"]) < 0.01 and abs(result["fy"]["rel_err"]) < 0.01


def test_calibrate_unknown_camera_is_one_error_line(capsys):
    rc, out, err = _run(capsys, "calibrate", "--camera", "level_3")
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and "level_1, level_2" in err


@pytest.mark.slow
def test_bench_perception_json_has_the_issue_figures(capsys):
    rc, out, err = _run(capsys, "bench", "perception", "--views", "4", "--episodes", "1", "--json")
    assert rc == 0, err
    result = json.loads(out)
    for key in ("pnp_position_error_m", "pnp_yaw_error_deg", "level1_landing_error_m"):
        assert set(result[key]) == {"median", "p95"}
    assert result["K"].startswith("calibrated")
    assert result["level1_success_rate"] == 1.0 and result["episodes"] == 1
    assert result["pnp_run_time_s"] > 0 and result["level1_run_time_s"] > 0
