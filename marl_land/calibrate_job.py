"""``marl-land calibrate``: calibrate a drone's camera from rendered checkerboard views, as on the real drone.

Glue between the simulator (:mod:`marl_land.sim.checkerboard` renders the views with the drone's own
camera) and perception (:mod:`marl_land.perception.calibration` runs Zhang's method on the images alone).
The true camera matrix is used only to report the calibration's error, never to calibrate.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from marl_land.config import load_world
from marl_land.perception.calibration import calibrate, errors_vs_truth
from marl_land.sim.checkerboard import Checkerboard, render_calibration_views

__all__ = ["format_report", "run"]

_DEFAULT_WORLD = "paper_lab"


def _command(world: str | Path, camera: str, n_views: int, seed: int, save: Path | None) -> str:
    """The CLI command that reproduces a run (``--world`` only when not the default world)."""
    parts = ["marl-land calibrate"]
    if str(world) != _DEFAULT_WORLD:
        parts.append(f"--world {world}")
    parts += [f"--camera {camera}", f"--views {n_views}", f"--seed {seed}"]
    if save is not None:
        parts.append(f"--save {save}")
    return " ".join(parts)


def run(
    world: str | Path = _DEFAULT_WORLD,
    camera: str = "level_2",
    n_views: int = 20,
    seed: int = 0,
    save: Path | str | None = None,
) -> dict[str, Any]:
    """Render ``n_views`` checkerboard views with a drone's camera, calibrate it and compare with the truth.

    Args:
        world: World name or path (its drone's camera spec and renderer are used).
        camera: Whose camera: a drone of the world (``"level_1"`` or ``"level_2"``).
        n_views: Number of rendered views (at least 5 must show the whole board).
        seed: Seed of the board poses (and of the sensor noise, if the camera has any).
        save: Write the calibration as YAML there (:meth:`Calibration.to_yaml`); None: do not save.

    Returns:
        A JSON-serialisable dict: ``"world"``, ``"camera"``, ``"image_size"`` ([width, height] of the
        calibrated images, pixels: the render resolution), ``"n_views"`` (rendered), ``"n_views_used"``,
        ``"rejected_views"`` ({index: reason}), ``"rms_px"`` (RMS reprojection error, pixels), ``"fx"``,
        ``"fy"``, ``"cx"``, ``"cy"`` (each ``{"est", "true", "err", "abs_err", "rel_err"}``: pixels, with
        ``err = est - true`` and ``rel_err = err / true``), ``"K"`` (3x3, pixels), ``"dist"`` (k1, k2, p1, p2,
        k3), ``"saved_to"`` (str or None) and ``"run_time_s"``.

    Raises:
        ValueError: unknown world or camera (naming the allowed cameras), bad ``n_views``, or too few
            usable views.
    """
    start = time.perf_counter()
    spec = load_world(world)
    allowed = sorted(spec.drones)
    if camera not in spec.drones:
        raise ValueError(f"unknown camera {camera!r}; allowed: {', '.join(allowed)}")
    if isinstance(n_views, bool) or not isinstance(n_views, int) or n_views < 1:
        raise ValueError(f"n_views must be a positive integer, got {n_views!r}")
    board = Checkerboard()
    cam_spec = spec.drones[camera].camera
    images, K_true, image_size = render_calibration_views(spec, camera, n_views, seed, board=board)
    (w, h), (nw, nh) = image_size, cam_spec.resolution
    notes = (
        f"simulated: world {spec.name}, camera {camera}, {n_views} views rendered at {w}x{h} (nominal sensor "
        f"{nw}x{nh}: use Calibration.scaled({nw}, {nh}) for full-size images), {spec.renderer} renderer, "
        f"{board.cols}x{board.rows} inner-corner checkerboard with {board.square} m squares, seed {seed}"
    )
    cal = calibrate(images, board.object_points(), board.pattern, image_size, camera=camera, notes=notes)
    errors = errors_vs_truth(cal, K_true)
    saved_to = None
    if save is not None:
        save = Path(save)
        rel = ", ".join(f"{k} {100 * errors[k]['rel_err']:+.2f} %" for k in ("fx", "fy"))
        px = ", ".join(f"{k} {errors[k]['err']:+.2f} px" for k in ("cx", "cy"))
        header = "\n".join(
            [
                f"Produced by: {_command(world, camera, n_views, seed, save)}",
                f"  (Python: marl_land.calibrate_job.run(world={str(world)!r}, camera={camera!r}, "
                f"n_views={n_views}, seed={seed}, save=...))",
                f"Error against the simulator's true K (for information only): {rel}; {px}",
            ]
        )
        saved_to = str(cal.to_yaml(save, header=header))
    return {
        "world": spec.name,
        "camera": camera,
        "image_size": [int(w), int(h)],
        "n_views": n_views,
        "n_views_used": cal.n_views,
        "rejected_views": dict(cal.rejected_views),
        "rms_px": cal.rms_px,
        **errors,
        "K": cal.K.tolist(),
        "dist": [float(d) for d in cal.dist],
        "saved_to": saved_to,
        "run_time_s": time.perf_counter() - start,
    }


def format_report(result: dict[str, Any]) -> str:
    """Plain-text lines for a :func:`run` result (what ``marl-land calibrate`` prints without ``--json``)."""
    w, h = result["image_size"]
    lines = [
        f"camera {result['camera']} ({result['world']}), {w}x{h} px: "
        f"{result['n_views_used']} of {result['n_views']} views used, "
        f"RMS reprojection error {result['rms_px']:.3f} px",
    ]
    for index, why in sorted(result["rejected_views"].items()):
        lines.append(f"  view {index} rejected: {why}")
    for k in ("fx", "fy", "cx", "cy"):
        e = result[k]
        lines.append(
            f"  {k}: {e['est']:9.3f} px  (true {e['true']:9.3f}, error {e['err']:+7.3f} px, "
            f"{100 * e['rel_err']:+.3f} %)"
        )
    lines.append("  dist (k1 k2 p1 p2 k3): " + " ".join(f"{d:+.4f}" for d in result["dist"]))
    if result["saved_to"]:
        lines.append(f"saved to {result['saved_to']}")
    lines.append(f"({result['run_time_s']:.1f} s)")
    return "\n".join(lines)
