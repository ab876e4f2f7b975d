"""Small headless experiment files for the runner's tests (runner mechanics, not flight quality)."""

from __future__ import annotations

from pathlib import Path

import yaml


def headless_experiment(directory: Path, level_2: list[str], **overrides: object) -> Path:
    """Write ``tiny.yaml`` in ``directory``: the paper lab, Level I's tag follower, the ``level_2`` agent
    files side by side, one 1 s episode each without rendering (seed 5); ``overrides`` replace those keys."""
    spec = {
        "name": "tiny",
        "world": "paper_lab",
        "agents": {"level_1": "level1_tag_follower", "level_2": list(level_2)},
        "episodes": 1,
        "seed": 5,
        "max_time": 1.0,
        "env": {"render_cameras": False},
        "video": False,
        **overrides,
    }
    path = directory / "tiny.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path
