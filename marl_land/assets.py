"""Locate the project's data folders (``worlds/``, ``agents/``, ``experiments/``, ``training/``).

The folders live at the top of a source checkout, next to ``marl_land/``, because they are data, not code.
A wheel carries them inside the package as ``marl_land/_data/<kind>/`` (hatch ``force-include`` in
``pyproject.toml``). :func:`data_dir` looks in the wheel location first, then in the checkout, so the same
name resolves in both installs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

DataKind = Literal["worlds", "agents", "experiments", "training"]
KINDS: tuple[DataKind, ...] = ("worlds", "agents", "experiments", "training")
"""``worlds``: scenes and airframes; ``agents``: agent files (a policy and its parameters), calibrations and
weights; ``experiments``: what ``marl-land run`` flies; ``training``: the training configs of the detector
and of the learned baseline (``marl-land detector train`` / ``baseline train``)."""
_SINGULAR = {"worlds": "world", "agents": "agent", "experiments": "experiment", "training": "training config"}

_PACKAGE_DIR = Path(__file__).resolve().parent


def _check_kind(kind: str) -> None:
    if kind not in KINDS:
        raise ValueError(f"unknown data kind {kind!r}; expected one of {', '.join(KINDS)}")


def data_dir(kind: DataKind) -> Path:
    """The folder holding data of ``kind``, in a wheel install or a checkout.

    Raises:
        ValueError: ``kind`` is not one of :data:`KINDS`.
        FileNotFoundError: neither location exists (a broken install).
    """
    _check_kind(kind)
    for candidate in (_PACKAGE_DIR / "_data" / kind, _PACKAGE_DIR.parent / kind):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"marl_land data folder {kind!r} not found in {_PACKAGE_DIR / '_data'} or {_PACKAGE_DIR.parent}"
    )


def available(kind: DataKind) -> list[str]:
    """Names (file stems) of the YAML files of ``kind`` that ship with the project, sorted."""
    return sorted(p.stem for p in data_dir(kind).glob("*.yaml"))


def resolve(kind: DataKind, name_or_path: str | Path) -> Path:
    """Turn a shipped name (``"paper_lab"``) or a path (``"./my_world.yaml"``) into an existing file.

    A value that names an existing file is used as is; otherwise it is looked up as ``<name>.yaml`` in
    :func:`data_dir`. Raises ``ValueError`` listing what ships when nothing matches.
    """
    _check_kind(kind)
    path = Path(name_or_path).expanduser()
    if path.is_file():
        return path.resolve()
    if path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
        raise ValueError(f"{_SINGULAR[kind]} file not found: {path}")
    shipped = data_dir(kind) / f"{path.name}.yaml"
    if shipped.is_file():
        return shipped
    names = ", ".join(available(kind)) or "(none)"
    raise ValueError(f"unknown {_SINGULAR[kind]} {str(name_or_path)!r}; available: {names}")


def model_path(filename: str) -> Path:
    """Absolute path of an airframe or mesh file under ``worlds/models/``."""
    path = data_dir("worlds") / "models" / filename
    if not path.is_file():
        shipped = sorted(p.name for p in (data_dir("worlds") / "models").glob("*.urdf"))
        raise ValueError(f"model file not found: {path} (shipped airframes: {', '.join(shipped)})")
    return path
