"""DESIGN.md's one-way data flow, checked on the imports of every module."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "marl_land"

# package folder -> imports it must never make
FORBIDDEN = {
    "sim": (
        "marl_land.perception",
        "marl_land.detection",
        "marl_land.policies",
        "marl_land.env",
        "marl_land.runner",
    ),
    "perception": ("marl_land.sim", "marl_land.env", "marl_land.policies", "pybullet"),
    "policies": ("marl_land.sim", "marl_land.env", "pybullet"),
    "detection": ("marl_land.sim", "marl_land.env", "marl_land.policies", "pybullet"),
}


# Data generation renders in the simulator by design; the detector at run time never imports it.
EXEMPT = {"detection/dataset.py"}


def _imports(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


@pytest.mark.parametrize("folder", sorted(FORBIDDEN))
def test_layer_does_not_import_what_it_must_not(folder):
    files = [f for f in sorted((PACKAGE / folder).rglob("*.py")) if str(f.relative_to(PACKAGE)) not in EXEMPT]
    if not files:
        pytest.skip(f"marl_land/{folder}/ does not exist yet")
    bad = [
        f"{f.relative_to(PACKAGE)} imports {name}"
        for f in files
        for name in _imports(f)
        if any(name == banned or name.startswith(banned + ".") for banned in FORBIDDEN[folder])
    ]
    assert not bad, bad
