"""Profile one vision episode (the ``paper`` experiment by default) with cProfile; print where the time goes.

    python benchmarks/profile_episode.py [EXPERIMENT] [--timer cpu|wall] [--sort tottime|cumulative]
        [--top 12] [--out FILE.prof]

Flies the experiment's first episode through :func:`marl_land.runner.episode.run_episode` (no video), as
``marl-land bench env`` does for ``realtime_factor_vision`` (the paper's rule detecting on every new
frame while it waits: :func:`marl_land.bench.env.vision_experiment`), under cProfile, then prints the
top lines and a summary: simulated time; profiled total; the renderer's share, i.e.
``pybullet.getCameraImage`` and, in all, the time spent inside the camera / renderer modules of
:mod:`marl_land.sim` (entered from outside them: image conversions and effects included); and the rest
per simulated second.

``--timer cpu`` (the default) measures this process's CPU time (``time.process_time``), which other jobs
on a shared machine do not inflate the way they do wall time; ``--timer wall`` measures wall time. Both
include cProfile's own overhead (about 1 us per Python call), so they are above an unprofiled run's.
Not a CLI verb: a developer's tool, next to the benchmark scripts.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from typing import Any

RENDER_FILES = ("marl_land/sim/camera.py", "marl_land/sim/renderer.py", "marl_land/sim/gl.py")
"""Modules whose time counts as rendering (PyBullet's renderers and their GL replacement)."""


def _renderer_seconds(stats: pstats.Stats) -> tuple[float, float]:
    """``(getCameraImage tottime, time inside RENDER_FILES entered from outside them)``, profiler seconds."""
    raw: dict[Any, Any] = stats.stats  # type: ignore[attr-defined]
    get_image = sum(v[2] for k, v in raw.items() if k[2] == "<built-in method pybullet.getCameraImage>")
    inside = 0.0
    for (file, _, _), (_, _, _, _, callers) in raw.items():
        if not file.replace("\\", "/").endswith(RENDER_FILES):
            continue
        for caller, edge in callers.items():
            if not caller[0].replace("\\", "/").endswith(RENDER_FILES):
                inside += edge[3]  # cumulative time of the calls made along this edge
    return get_image, inside


def profile(
    experiment: str = "paper",
    timer: str = "cpu",
    sort: str = "tottime",
    top: int = 12,
    out: str | None = None,
) -> str:
    """Fly the experiment's first episode under cProfile; returns the report (see the module docstring)."""
    from marl_land.bench.env import vision_experiment
    from marl_land.runner.episode import run_episode

    resolved = vision_experiment(experiment)
    clock = time.process_time if timer == "cpu" else time.perf_counter
    prof = cProfile.Profile(clock)
    wall0 = time.perf_counter()
    prof.enable()
    result = run_episode(resolved, resolved.variants[0], 0)
    prof.disable()
    wall = time.perf_counter() - wall0
    if out:
        prof.dump_stats(out)
    buf = io.StringIO()
    stats = pstats.Stats(prof, stream=buf)
    stats.sort_stats(sort).print_stats(top)
    total = stats.total_tt  # type: ignore[attr-defined]
    get_image, render = _renderer_seconds(stats)
    m = result["metrics"]
    sim = float(m["sim_time_s"])
    lines = [
        f"experiment {resolved.spec.name}, variant {resolved.variants[0].name}: {sim:.2f} s simulated, "
        f"success {m['success']}, detector backend {m.get('detector_backend')}",
        f"profiled total ({timer} time): {total:.2f} s = {total / sim:.3f} s per simulated s "
        f"(wall {wall:.1f} s under the profiler)",
        f"  pybullet.getCameraImage: {get_image:.2f} s = {get_image / sim:.3f} s/sim s",
        f"  all of the camera / renderer modules: {render:.2f} s = {render / sim:.3f} s/sim s",
        f"  the rest (total - getCameraImage): {total - get_image:.2f} s = "
        f"{(total - get_image) / sim:.3f} s/sim s",
        f"  outside the camera / renderer modules: {total - render:.2f} s = "
        f"{(total - render) / sim:.3f} s/sim s",
    ]
    return "\n".join(lines) + "\n" + buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("experiment", nargs="?", default="paper")
    ap.add_argument("--timer", choices=["cpu", "wall"], default="cpu")
    ap.add_argument("--sort", choices=["tottime", "cumulative"], default="tottime")
    ap.add_argument("--top", type=int, default=12)
    ap.add_argument("--out", help="also write the raw profile here (pstats / snakeviz)")
    args = ap.parse_args()
    print(profile(args.experiment, args.timer, args.sort, args.top, args.out))


if __name__ == "__main__":
    main()
