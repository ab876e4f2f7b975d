"""What produced a run: the code, the renderer, the libraries and the machine (``config.yaml``'s
``provenance``).

A run's numbers depend on more than its experiment file: the same file flown at another commit, with the
``tiny`` renderer instead of ``gl``, or with another OpenCV gives other numbers. :func:`collect` records,
in the process that starts (or resumes) the run:

* ``marl_land``: the package version; ``git``: the commit, ``dirty`` (tracked changes or untracked files
  under the package and its data folders) and ``diff_sha256`` (a digest of those changes, so two dirty
  trees at one commit differ) when the package is imported from a git checkout, else ``null``;
* ``renderer``: the renderer the worlds resolve to here (``gl``, ``tiny`` or ``egl``, after ``auto`` and
  ``MARL_LAND_RENDERER``), and ``gl``: the OpenGL vendor, renderer and version strings when it is ``gl``;
* ``libraries``: the installed versions of the libraries that compute an episode (PyBullet, OpenCV, the
  AprilTag binding, ONNX Runtime, PyTorch, Stable-Baselines3, PettingZoo, Gymnasium, NumPy, moderngl,
  PyAV), ``null`` for one that is not installed;
* ``python``, ``platform``, ``machine``, ``cpu_count`` and ``recorded_at`` (UTC, ISO 8601).

``digest`` is a 12-hex-digit hash of what decides an episode's numbers: the package version, the git
fields, the renderer, the library versions and the Python version (not the machine: a run may be spread
over a cluster). Every line of ``episodes.jsonl`` carries the digest it was flown with, so a record that
mixes code says which episodes came from which.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import subprocess
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path
from typing import Any

__all__ = [
    "CODE_FIELDS",
    "LIBRARIES",
    "collect",
    "describe",
    "differences",
    "digest",
    "git_state",
]

LIBRARIES: dict[str, tuple[str, ...]] = {
    "pybullet": ("pybullet",),
    "opencv-python-headless": ("opencv-python-headless",),
    "opencv-python": ("opencv-python",),
    "pupil-apriltags": ("pupil-apriltags",),
    "apriltag": ("apriltag",),
    "onnxruntime": ("onnxruntime",),
    "torch": ("torch",),
    "stable-baselines3": ("stable-baselines3",),
    "pettingzoo": ("pettingzoo",),
    "gymnasium": ("gymnasium",),
    "numpy": ("numpy",),
    "moderngl": ("moderngl",),
    "av": ("av",),
}
"""Recorded library -> the distribution names it may be installed under (the first found is read).
Versions come from the installed metadata, so nothing heavy (torch) is imported to read them."""

CODE_FIELDS: tuple[str, ...] = ("marl_land", "git", "renderer", "libraries", "python")
"""The fields :func:`digest` hashes: what decides an episode's numbers (not the machine)."""

_TRACKED = ("marl_land", "worlds", "agents", "experiments", "training", "pyproject.toml")
"""Paths of a checkout whose changes make it ``dirty``: the code and the data files it ships."""

_GIT_TIMEOUT_S = 10.0


def _version(dists: tuple[str, ...]) -> str | None:
    for name in dists:
        try:
            return metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return None


def _git(root: Path, *args: str) -> bytes | None:
    """``git -C root args`` output, or None when git is missing or fails."""
    try:
        res = subprocess.run(
            ["git", "-C", str(root), *args],
            capture_output=True,
            timeout=_GIT_TIMEOUT_S,
            check=False,
            env={**os.environ, "GIT_OPTIONAL_LOCKS": "0"},  # a status must not take the index lock
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout if res.returncode == 0 else None


def git_state(package_dir: Path | None = None) -> dict[str, Any] | None:
    """``{"commit", "dirty", "diff_sha256"}`` of the checkout the package is imported from, or None
    (installed from a wheel, no git, or a checkout of something else: a virtual environment inside a
    checkout is not the checkout's code).

    Args:
        package_dir: the ``marl_land`` package folder (default: this one).
    """
    pkg = (package_dir or Path(__file__).resolve().parent.parent).resolve()
    root = pkg.parent
    top = _git(root, "rev-parse", "--show-toplevel")
    if top is None or Path(top.decode().strip()).resolve() != root:
        return None
    commit = _git(root, "rev-parse", "HEAD")
    if commit is None:
        return None
    paths = [p for p in _TRACKED if (root / p).exists()]
    status = _git(root, "status", "--porcelain=v1", "-z", "--untracked-files=all", "--", *paths)
    diff = _git(root, "diff", "HEAD", "--binary", "--", *paths)
    if status is None or diff is None:
        return {"commit": commit.decode().strip(), "dirty": None, "diff_sha256": None}
    dirty = bool(status.strip(b"\0"))
    h = hashlib.sha256(diff)
    # Untracked files are part of the code that runs (a new module) but not of `git diff`: hash them too.
    for entry in sorted(e for e in status.split(b"\0") if e.startswith(b"?? ")):
        rel = entry[3:].decode(errors="replace")
        h.update(b"\0untracked\0" + rel.encode())
        with contextlib.suppress(OSError):  # removed since the status: its name is hashed
            h.update((root / rel).read_bytes())
    return {
        "commit": commit.decode().strip(),
        "dirty": dirty,
        "diff_sha256": h.hexdigest() if dirty else None,
    }


def _renderer(world_renderer: str) -> tuple[str | None, dict[str, str] | None]:
    """The renderer worlds resolve to here and, for ``gl``, the context's strings (None, None if the
    choice cannot be resolved: the run's preflight reports that)."""
    from marl_land.sim.renderer import resolve_renderer

    try:
        renderer = resolve_renderer(world_renderer)
    except ValueError:
        return None, None
    gl = None
    if renderer == "gl":
        from marl_land.sim.gl import gl_info

        try:
            gl = gl_info()
        except Exception:  # a context that made it through gl_available but answers nothing
            gl = None
    return renderer, gl


def digest(record: dict[str, Any]) -> str:
    """12 hex digits of :data:`CODE_FIELDS` of a provenance record (stable: sorted-key JSON)."""
    code = {k: record.get(k) for k in CODE_FIELDS}
    return hashlib.sha256(json.dumps(code, sort_keys=True).encode()).hexdigest()[:12]


def collect(world_renderer: str = "auto") -> dict[str, Any]:
    """This process's provenance (module docstring), with its :func:`digest`.

    Args:
        world_renderer: the world file's ``renderer`` (resolved here as the episodes resolve it).
    """
    from marl_land import __version__

    renderer, gl = _renderer(world_renderer)
    record: dict[str, Any] = {
        "marl_land": __version__,
        "git": git_state(),
        "renderer": renderer,
        "gl": gl,
        "libraries": {name: _version(dists) for name, dists in LIBRARIES.items()},
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "recorded_at": datetime.now(timezone.utc).replace(microsecond=0).isoformat(),
    }
    record["digest"] = digest(record)
    return record


def _code_text(record: dict[str, Any]) -> str:
    git = record.get("git")
    if not git:
        return "not from a git checkout"
    state = {True: "dirty", False: "clean", None: "state unknown"}[git.get("dirty")]
    return f"commit {str(git.get('commit'))[:10]} ({state})"


def describe(record: dict[str, Any] | None) -> str:
    """One line for ``summary.md``: version, commit, renderer (and GL renderer), Python, machine."""
    if not record:
        return "Provenance: not recorded (a run made before marl_land recorded it)."
    gl = record.get("gl") or {}
    renderer = str(record.get("renderer"))
    if gl.get("renderer"):
        renderer += f" ({gl['renderer']})"
    libs = record.get("libraries") or {}
    shown = ", ".join(f"{k} {v}" for k, v in libs.items() if v is not None)
    return (
        f"Provenance `{record.get('digest')}`: marl_land {record.get('marl_land')} at "
        f"{_code_text(record)}, renderer {renderer}, Python {record.get('python')} on "
        f"{record.get('machine')} with {record.get('cpu_count')} CPUs; {shown}."
    )


def differences(old: dict[str, Any] | None, new: dict[str, Any]) -> list[str]:
    """What differs between two provenance records in :data:`CODE_FIELDS`, as short phrases
    (``[]``: the same code). A run without a record differs from every one."""
    if not old:
        return ["the run records no provenance (made before marl_land recorded it)"]
    out = []
    a, b = old.get("git") or {}, new.get("git") or {}
    if a.get("commit") != b.get("commit"):
        out.append(f"git commit {str(a.get('commit'))[:10]} -> {str(b.get('commit'))[:10]}")
    elif (a.get("dirty"), a.get("diff_sha256")) != (b.get("dirty"), b.get("diff_sha256")):
        out.append(f"uncommitted changes ({_code_text(old)} -> {_code_text(new)}, another diff)")
    for key in ("marl_land", "renderer", "python"):
        if old.get(key) != new.get(key):
            out.append(f"{key} {old.get(key)} -> {new.get(key)}")
    la, lb = old.get("libraries") or {}, new.get("libraries") or {}
    for name in sorted(set(la) | set(lb)):
        if la.get(name) != lb.get(name):
            out.append(f"{name} {la.get(name)} -> {lb.get(name)}")
    return out
