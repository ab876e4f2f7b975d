"""The plots of a run's report (``plots/``, the first episode of each variant), drawn with matplotlib.

Level II's x, y velocity with its states shaded (the paper's Fig. 8), f(t) against sigma, the box centre's
track in Level II's image, top-down paths of both drones, and their separation over time. With
``paper_timeline`` the first two mark the paper's sighting (11 s) and decision (37 s). Read from the
trajectories the runner saved (``trajectories/*.npz``); times in s, positions in m (world ENU), pixels in
the rendered image.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from marl_land.runner.episode_record import MeasuredEpisode
from marl_land.runner.experiment import Resolved
from marl_land.runner.rundir import slug, trajectory_path

__all__ = ["PAPER_TIMELINE", "STATE_COLOURS", "episode_plots"]

PAPER_TIMELINE = {"level2_sees_level1_s": 11.0, "decision_at_s": 37.0}
"""The paper's flight (Section III, Fig. 8): Level I detected after 11 s; "landed" decided at 37 s."""
STATE_COLOURS = {
    "takeoff": "#dddddd",
    "normal": "#e8f1fb",
    "looking": "#f6f0c8",
    "waiting": "#fde2b8",
    "moving": "#cdeccd",
    "landing": "#d9d2f0",
    "landed": "#eeeeee",
}


def _load_trajectory(run_dir: Path, variant: str, episode: int) -> dict[str, np.ndarray] | None:
    path = trajectory_path(run_dir, variant, episode)
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _shade_states(ax: Any, t: np.ndarray, states: np.ndarray, names: np.ndarray) -> None:
    if len(t) == 0:
        return
    start = 0
    seen: set[str] = set()
    for i in range(1, len(t) + 1):
        if i == len(t) or states[i] != states[start]:
            name = str(names[states[start]])
            ax.axvspan(
                t[start], t[min(i, len(t) - 1)], color=STATE_COLOURS.get(name, "#f4f4f4"), lw=0,
                label=name if name not in seen else None, zorder=0,
            )  # fmt: skip
            seen.add(name)
            start = i


def _paper_marks(ax: Any) -> None:
    """The paper's sighting and decision times as dotted lines (an experiment with ``paper_timeline``)."""
    p = PAPER_TIMELINE
    ax.axvline(p["level2_sees_level1_s"], color="0.3", ls=":", lw=1.2, label="paper: sees Level I")
    ax.axvline(p["decision_at_s"], color="0.3", ls="-.", lw=1.2, label="paper: decides landed")


def episode_plots(resolved: Resolved, run_dir: Path, firsts: dict[str, MeasuredEpisode]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = run_dir / "plots"
    out.mkdir(exist_ok=True)
    written: list[Path] = []
    world = resolved.world
    for name, ep in firsts.items():
        tr = _load_trajectory(run_dir, name, ep.episode)
        if tr is None or len(tr["t"]) == 0:
            continue
        stem = slug(name)
        t, names, states = tr["t"], tr["level2_state_names"], tr["level2_state"]

        # Legends sit right of the axes: inside, they hide the states they label.
        fig, ax = plt.subplots(figsize=(9.5, 3.6))
        _shade_states(ax, t, states, names)
        v = tr["level2_velocity"] * 100.0
        ax.plot(t, v[:, 0], label="x velocity", color="tab:blue")
        ax.plot(t, v[:, 1], label="y velocity", color="tab:red")
        if resolved.spec.paper_timeline:
            _paper_marks(ax)
        ax.set(xlabel="time (s)", ylabel="cm/s", title=f"Level II x, y velocity (world) - {name}")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
        fig.tight_layout()
        written.append(out / f"{stem}__velocity.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

        f = tr["f_px"]
        if np.isfinite(f).any():
            fig, ax = plt.subplots(figsize=(9.5, 3.2))
            _shade_states(ax, t, states, names)
            ax.plot(t, f, "o", ms=4, color="k", label="f(t) at each sample")
            ax.set(xlabel="time (s)", ylabel="px (rendered image)", title=f"f(t) - {name}", ylim=(0, None))
            if ep.sigma_px:
                ax.axhline(ep.sigma_px, color="tab:red", ls="--", label="sigma")
            if resolved.spec.paper_timeline:
                _paper_marks(ax)
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
            fig.tight_layout()
            written.append(out / f"{stem}__f.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)

        box, truth = tr["box"], tr["true_box"]
        if np.isfinite(box).any() or np.isfinite(truth).any():
            w, h = (
                world.drones["level_2"].camera.render_resolution or world.drones["level_2"].camera.resolution
            )
            fig, ax = plt.subplots(figsize=(5.5, 4.2))
            ax.plot(truth[:, 0], truth[:, 1], color="0.6", lw=1, label="true box centre")
            sc = ax.scatter(box[:, 0], box[:, 1], c=t, s=6, cmap="viridis", label="detected (after NMS)")
            fig.colorbar(sc, ax=ax, label="time (s)")
            ax.set(xlim=(0, w), ylim=(h, 0), xlabel="x (px)", ylabel="y (px)", aspect="equal",
                   title="Level I box centre in Level II's image")  # fmt: skip
            ax.legend(loc="lower left", fontsize=8)
            fig.tight_layout()
            written.append(out / f"{stem}__box_track.png")
            fig.savefig(written[-1], dpi=120)
            plt.close(fig)

        fig, ax = plt.subplots(figsize=(5.5, 5))
        for k, site in enumerate(d.site for d in world.drones.values()):
            if site.kind == "pad":
                corner = (site.position[0] - site.size[0] / 2, site.position[1] - site.size[1] / 2)
                label = f"pad (tag {site.tag_id})"
                ax.add_patch(plt.Rectangle(corner, *site.size, color="0.85", label=label))
            else:
                ax.add_patch(plt.Circle(site.position[:2], site.radius, color="#9bb7e0",
                                        label="zone" if k <= 1 else None))  # fmt: skip
        colours = ["tab:orange", "tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:pink"]
        for k, drone in enumerate(world.names):
            path = tr[f"{drone.replace('_', '')}_position"]
            label = (
                {"level_1": "Level I", "level_2": "Level II"}.get(drone, drone)
                if len(world.names) == 2
                else drone
            )
            ax.plot(path[:, 0], path[:, 1], color=colours[k % len(colours)], label=label)
        for tag in world.tags:
            ax.plot(tag.position[0], tag.position[1], "ks", ms=4)
        ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="top-down paths (tags: squares)")
        ax.legend(loc="lower right", fontsize=8)
        fig.tight_layout()
        written.append(out / f"{stem}__paths.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)

        fig, ax = plt.subplots(figsize=(8, 3))
        _shade_states(ax, t, states, names)
        ax.plot(t, tr["separation_m"], color="k", label="3D separation")
        air = tr["level1_airborne"].astype(bool)
        ax.fill_between(t, 0, tr["separation_m"].max() * 1.05, where=air, color="tab:orange", alpha=0.12,
                        label="Level I airborne")  # fmt: skip
        ax.set(xlabel="time (s)", ylabel="m", title=f"separation of the drones - {name}", ylim=(0, None))
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        written.append(out / f"{stem}__separation.png")
        fig.savefig(written[-1], dpi=120)
        plt.close(fig)
    return written
