"""``marl-land demo``: a headless flight of both drones through the paper's scene, written as a plot.

Both drones are flown by ground-truth scripts (:mod:`marl_land.scripted`), not by the vision policies:
this shows the simulator -- take-off, cruise, Level II waiting clear of Level I, touch-downs on the pad and
in the zone, downwash and ground effect acting -- and writes ``flight.png``, ``overview.png``, the
cameras' views and ``trajectory.npz`` to the output directory.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from marl_land.scripted import waypoint_rc, yaw_of
from marl_land.sim.world import World

DESCENT_RC = -0.4
"""Touch-down descent command (0.4 m/s) once over the landing site."""


def _lander(
    world: World, name: str, waypoints: list[tuple[float, float, float]], land_xy: tuple[float, float]
) -> Iterator[np.ndarray]:
    """A generator of rc commands: fly the waypoints, then descend over ``land_xy`` until landed."""
    quad = world.drones[name]
    for wp in waypoints:
        while np.linalg.norm(np.subtract(wp, quad.position)) > 0.08:
            yield waypoint_rc(quad.position, yaw_of(quad.quaternion), wp)
    while quad.mode == "flying":
        rc = waypoint_rc(quad.position, yaw_of(quad.quaternion), (*land_xy, quad.position[2]))
        rc[2] = DESCENT_RC
        yield rc
    while True:
        yield np.zeros(4)


def fly(
    world: World,
    max_time: float = 60.0,
    snapshot_time: float | None = None,
    on_snapshot: Callable[[World], None] | None = None,
) -> dict[str, np.ndarray]:
    """Fly the demo mission; returns time series (``t``, and per drone ``pos``, ``vel``, ``rotor``).

    ``on_snapshot(world)`` is called once when the simulated time first reaches ``snapshot_time`` (s).
    """
    spec = world.spec
    pad, zone = spec.site("level_1").position, spec.site("level_2").position
    l1_start = spec.drones["level_1"].start.position
    l2_start = spec.drones["level_2"].start.position
    level_1 = _lander(
        world,
        "level_1",
        [(l1_start[0], l1_start[1], 1.2), (pad[0], pad[1], 1.2), (pad[0], pad[1], 0.5)],
        pad[:2],
    )
    # Level II climbs, then waits 1.4 m short of its zone -- Level I in its camera's view, well outside its
    # wake -- until Level I is down (the paper's State 1), then moves in and lands (State 2).
    wait = (zone[0], zone[1] - 1.4, 1.0)
    level_2_wait = _lander(world, "level_2", [(l2_start[0], l2_start[1], 1.0), wait], wait[:2])
    level_2_go = None
    log: dict[str, list] = {"t": []}
    for name in world.drones:
        log[f"{name}/pos"], log[f"{name}/vel"], log[f"{name}/rotor"] = [], [], []
    while world.time < max_time:
        l1_down = world.drones["level_1"].mode != "flying" and world.time > 1.0
        if l1_down and level_2_go is None:
            level_2_go = _lander(world, "level_2", [(zone[0], zone[1], 0.6)], zone[:2])
        rc2 = next(level_2_go) if level_2_go else _hold(next(level_2_wait), world, wait)
        world.step({"level_1": next(level_1), "level_2": rc2})
        if on_snapshot is not None and snapshot_time is not None and world.time >= snapshot_time:
            on_snapshot(world)
            on_snapshot = None
        log["t"].append(world.time)
        for name, quad in world.drones.items():
            log[f"{name}/pos"].append(quad.position)
            log[f"{name}/vel"].append(quad.velocity)
            log[f"{name}/rotor"].append(list(quad.rotor_speeds))
        if all(q.mode != "flying" for q in world.drones.values()) and level_2_go and world.time > 5:
            break
    return {k: np.asarray(v) for k, v in log.items()}


def _hold(rc: np.ndarray, world: World, wait: tuple[float, float, float]) -> np.ndarray:
    """At the waiting point, hover (0 cm/s, the paper's State 1) instead of descending."""
    quad = world.drones["level_2"]
    if math.dist(quad.position[:2], wait[:2]) < 0.1:
        return np.zeros(4)
    return rc


def plot(log: dict[str, np.ndarray], world: World, path: Path) -> None:
    """Top view, altitude and rotor speeds over time, saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    spec = world.spec
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    pad = spec.site("level_1")
    assert pad.kind == "pad"
    (px, py, _), (sx, sy) = pad.position, pad.size
    ax.add_patch(Rectangle((px - sx / 2, py - sy / 2), sx, sy, fc="0.85", ec="k", label="pad (tag 6)"))
    zone = spec.site("level_2")
    assert zone.kind == "zone"
    ax.add_patch(Circle(zone.position[:2], zone.radius, fc="#8fb3e6", ec="b", label="zone"))
    tag_x = [t.position[0] for t in spec.tags]
    tag_y = [t.position[1] for t in spec.tags]
    ax.plot(tag_x, tag_y, "ks", ms=4, label="tags 0-5")
    colors = {"level_1": "tab:red", "level_2": "tab:blue"}
    for name, col in colors.items():
        pos = log[f"{name}/pos"]
        ax.plot(pos[:, 0], pos[:, 1], color=col, label=name)
        ax.plot(*pos[0, :2], "o", color=col)
        ax.plot(*pos[-1, :2], "x", color=col, ms=9)
    ax.set(xlabel="x [m]", ylabel="y [m] (towards the tags)", title="Top view (ENU)", aspect="equal")
    ax.legend(fontsize=8, loc="lower right")
    t = log["t"]
    for name, col in colors.items():
        axes[1].plot(t, log[f"{name}/pos"][:, 2], color=col, label=name)
        axes[2].plot(t, log[f"{name}/rotor"].mean(axis=1) * 60 / (2 * np.pi), color=col, label=name)
    axes[1].set(xlabel="time [s]", ylabel="z [m]", title="Altitude")
    axes[2].set(xlabel="time [s]", ylabel="mean rotor speed [rpm]", title="Rotors")
    for a in axes[1:]:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    for ev in world.events:
        if ev["type"] in ("landed", "contact", "crash"):
            axes[1].axvline(ev["time"], color="0.5", ls=":", lw=1)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def views(world: World, path: Path) -> None:
    """The overview and both drones' own camera images side by side, saved as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    images = [
        ("overview", world.render_overview(800, 600)),
        ("level_2 front camera (Tello)", world.render_camera("level_2")),
        ("level_1 down camera (OV7251)", world.render_camera("level_1")),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), gridspec_kw={"width_ratios": [1.33, 1.33, 1.33]})
    for ax, (title, img) in zip(axes, images, strict=True):
        ax.imshow(img, cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=255)
        ax.set_title(f"{title}  t = {world.time:.1f} s", fontsize=10)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run_demo(
    out_dir: Path, world_name: str = "paper_lab", seed: int = 0, snapshot_time: float = 6.5
) -> dict[str, Any]:
    """Fly, write the outputs into ``out_dir``, return a summary. Files already there are kept."""
    import imageio.v3 as iio

    out_dir.mkdir(parents=True, exist_ok=True)
    with World(world_name, seed=seed) as world:
        iio.imwrite(out_dir / "overview_start.png", world.render_overview())
        for name in world.drones:
            iio.imwrite(out_dir / f"camera_{name}_start.png", world.render_camera(name))
        log = fly(world, snapshot_time=snapshot_time, on_snapshot=lambda w: views(w, out_dir / "views.png"))
        iio.imwrite(out_dir / "overview_end.png", world.render_overview())
        # numpy's stub: mypy matches the **mapping against allow_pickle: bool too.
        np.savez_compressed(out_dir / "trajectory.npz", **{k.replace("/", "__"): v for k, v in log.items()})  # type: ignore[arg-type]
        plot(log, world, out_dir / "flight.png")
        return {
            "out_dir": str(out_dir),
            "sim_time_s": round(world.time, 2),
            "events": [
                {k: (round(v, 3) if isinstance(v, float) else v) for k, v in e.items() if k != "position"}
                for e in world.events
            ],
            "landed_on_target": {
                name: world.on_target(name) and q.mode == "landed" for name, q in world.drones.items()
            },
        }
