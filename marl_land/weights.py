"""The shipped weights' manifest: which files of ``agents/weights/`` ship, and their SHA-256.

``agents/weights/MANIFEST.yaml`` lists every weights file that ships (the detectors' ``.pt`` and ``.onnx``,
the learned Level II's ``.zip``) with its size in bytes, its SHA-256 and the model card that describes it,
and the patterns of what never ships (``exclude``: training checkpoints, reproducible from ``training/``;
``pyproject.toml`` keeps them out of the wheel and the sdist).

Every loader of shipped weights calls :func:`verify_shipped` before it reads a file: a file of the
shipped folder that the manifest lists and whose SHA-256 differs (a corrupt download, a file retrained or
re-exported without updating the manifest) is refused with a one-line :class:`WeightsMismatchError` (a
``ValueError``, so ``marl-land`` prints it as its one error line). A file outside the shipped folder (your
own weights) is not checked, nor is one the manifest does not list (``tests/test_weights.py`` fails on
such a file). A file is hashed once per process (cached by path, inode, size and modification time).

After retraining or re-exporting a shipped file, regenerate the manifest::

    python -m marl_land.weights --write    # without --write: check every file (exit 1 on a problem)
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from marl_land import assets

MANIFEST_NAME = "MANIFEST.yaml"
"""The manifest's file name, in the shipped weights folder."""
CARD_PATTERN = "MODEL_CARD*.md"
"""The model cards: documents beside the weights, not weights (not listed)."""
TODO = "TODO"
"""How ``--write`` starts the ``what`` of a file it lists for the first time (to be written by hand)."""

_HEADER = """\
# The shipped weights (marl_land/weights.py). Every loader of a file listed here checks its SHA-256
# before reading it and refuses a file that differs. After retraining or re-exporting, regenerate it:
#   python -m marl_land.weights --write
# It keeps each file's `card` and `what`; a new file gets the card its name suggests and a `what` to
# write (tests/test_weights.py fails until it is written).
# `exclude`: what never ships, relative to this folder (`name/` a folder anywhere, else a file-name
# pattern); pyproject.toml excludes the same from the wheel and the sdist. Training checkpoints are
# reproducible from training/ (the model cards say how).
"""
_DEFAULT_EXCLUDE = ("checkpoints/", "best.pt", "last.pt", "*_epoch*.pt", "*.tmp")


class WeightsMismatchError(ValueError):
    """A shipped weights file whose SHA-256 is not the manifest's (one line, naming the file)."""


@dataclass(frozen=True)
class Entry:
    """One shipped file: its SHA-256 (hex), its size in bytes, and what it is (``card``: the model card
    that describes it; ``what``: one line)."""

    sha256: str
    bytes: int
    card: str
    what: str


@dataclass(frozen=True)
class Manifest:
    """The manifest: ``files`` (path relative to the weights folder -> :class:`Entry`) and ``exclude``."""

    files: dict[str, Entry]
    exclude: tuple[str, ...]


def weights_dir() -> Path:
    """The shipped weights folder: ``agents/weights/`` of the checkout or of the wheel."""
    return assets.data_dir("agents") / "weights"


def manifest_path(directory: Path | None = None) -> Path:
    return (directory if directory is not None else weights_dir()) / MANIFEST_NAME


_Key = tuple[str, int, int, int]
_DIGESTS: dict[_Key, str] = {}
_MANIFESTS: dict[_Key, Manifest] = {}


def _key(path: Path) -> _Key:
    st = path.stat()
    return (str(path), st.st_ino, st.st_size, st.st_mtime_ns)


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes, computed once per process for a file that does not change."""
    file = Path(path).resolve()
    key = _key(file)
    digest = _DIGESTS.get(key)
    if digest is None:
        h = hashlib.sha256()
        with open(file, "rb") as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        digest = _DIGESTS[key] = h.hexdigest()
    return digest


def load_manifest(directory: Path | None = None) -> Manifest:
    """The manifest of the weights folder ``directory`` (None: the shipped one); cached while unchanged.

    Raises:
        ValueError: no manifest, or one that is not a mapping of ``files`` and ``exclude``.
    """
    path = manifest_path(directory).resolve()
    if not path.is_file():
        raise ValueError(f"weights manifest not found: {path} (a broken install: reinstall marl_land)")
    key = _key(path)
    manifest = _MANIFESTS.get(key)
    if manifest is None:
        manifest = _MANIFESTS[key] = _parse(path)
    return manifest


def _parse(path: Path) -> Manifest:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        files = {
            str(name): Entry(str(e["sha256"]), int(e["bytes"]), str(e["card"]), str(e["what"]))
            for name, e in (data.get("files") or {}).items()
        }
        exclude = tuple(str(p) for p in data.get("exclude") or ())
    except (yaml.YAMLError, AttributeError, KeyError, TypeError, ValueError) as exc:
        what = f"{type(exc).__name__}: {exc}".splitlines()[0]
        raise ValueError(f"{path}: not a weights manifest ({what})") from None
    return Manifest(files, exclude)


def is_excluded(relative: str, patterns: Sequence[str]) -> bool:
    """Whether a path relative to the weights folder matches an ``exclude`` pattern: ``name/`` matches a
    folder of that name at any depth, any other pattern the file's name (``fnmatch``)."""
    parts = relative.split("/")
    for pattern in patterns:
        if pattern.endswith("/"):
            if any(fnmatch.fnmatchcase(p, pattern[:-1]) for p in parts[:-1]):
                return True
        elif fnmatch.fnmatchcase(parts[-1], pattern):
            return True
    return False


def weight_files(directory: Path | None = None, exclude: Sequence[str] | None = None) -> list[str]:
    """The files of the weights folder that ship (relative paths, sorted): all but the model cards, the
    manifest and what ``exclude`` (None: the manifest's) matches."""
    root = directory if directory is not None else weights_dir()
    patterns = load_manifest(root).exclude if exclude is None else exclude
    names = []
    for file in sorted(root.rglob("*")):
        rel = file.relative_to(root).as_posix()
        if not file.is_file() or rel == MANIFEST_NAME or fnmatch.fnmatchcase(rel, CARD_PATTERN):
            continue
        if not is_excluded(rel, patterns):
            names.append(rel)
    return names


def verify_shipped(path: str | Path) -> None:
    """Refuse a shipped weights file that does not match the manifest; any other file passes unchecked.

    ``path`` is checked when it lies in :func:`weights_dir` and the manifest lists it; a missing file
    passes (the loader reports it).

    Raises:
        WeightsMismatchError: its SHA-256 is not the manifest's: one line naming the file, both digests'
            first 12 digits and the ways out.
    """
    file = Path(path).expanduser()
    if not file.is_file():
        return
    root = weights_dir().resolve()
    try:
        rel = file.resolve().relative_to(root).as_posix()
    except ValueError:
        return  # not a shipped file: the user's own weights
    manifest = load_manifest(root)
    entry = manifest.files.get(rel)
    if entry is None:
        return
    actual = sha256(file)
    if actual != entry.sha256:
        raise WeightsMismatchError(
            f"{file}: does not match the weights manifest {root / MANIFEST_NAME} (sha256 {actual[:12]}..., "
            f"expected {entry.sha256[:12]}...): corrupt or changed; re-fetch it (reinstall marl_land, or "
            f"`git checkout -- agents/weights/{rel}`), after retraining or re-exporting it run "
            "`python -m marl_land.weights --write`, or pass your own weights from another folder"
        )


def check(directory: Path | None = None) -> list[str]:
    """Every problem of the weights folder against its manifest, one line each (empty: all match):
    a listed file missing or differing, a file not listed, an entry without a model card or a ``what``."""
    root = directory if directory is not None else weights_dir()
    manifest = load_manifest(root)
    problems = []
    present = weight_files(root, manifest.exclude)
    for rel in present:
        entry = manifest.files.get(rel)
        if entry is None:
            problems.append(f"{rel}: not in {MANIFEST_NAME} (run `python -m marl_land.weights --write`)")
            continue
        actual, size = sha256(root / rel), (root / rel).stat().st_size
        if actual != entry.sha256 or size != entry.bytes:
            problems.append(
                f"{rel}: sha256 {actual[:12]}... ({size} bytes), the manifest says {entry.sha256[:12]}... "
                f"({entry.bytes} bytes)"
            )
    for rel, entry in manifest.files.items():
        if rel not in present:
            problems.append(f"{rel}: listed in {MANIFEST_NAME} but not shipped (missing or excluded)")
        if not (root / entry.card).is_file():
            problems.append(f"{rel}: card {entry.card} not found")
        if not entry.what.strip() or entry.what.startswith(TODO):
            problems.append(f"{rel}: `what` not written")
    return problems


def _default_card(rel: str) -> str:
    return "MODEL_CARD_level2_ppo.md" if Path(rel).name.startswith("level2_ppo") else "MODEL_CARD.md"


def write(directory: Path | None = None) -> Path:
    """Write the manifest of the weights folder from the files there now (keeping each listed file's
    ``card`` and ``what``, and the ``exclude`` patterns); returns its path."""
    root = directory if directory is not None else weights_dir()
    path = manifest_path(root)
    old = load_manifest(root) if path.is_file() else Manifest({}, _DEFAULT_EXCLUDE)
    files = {}
    for rel in weight_files(root, old.exclude):
        entry = old.files.get(rel)
        files[rel] = {
            "sha256": sha256(root / rel),
            "bytes": (root / rel).stat().st_size,
            "card": entry.card if entry else _default_card(rel),
            "what": entry.what if entry else f"{TODO}: one line, what it is (which section of the card)",
        }
    body = yaml.safe_dump(
        {"exclude": list(old.exclude), "files": files}, sort_keys=False, width=110, allow_unicode=True
    )
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(_HEADER + body, encoding="utf-8")
    tmp.replace(path)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m marl_land.weights", description="Check or regenerate the shipped weights' manifest."
    )
    parser.add_argument("--write", action="store_true", help="regenerate MANIFEST.yaml from the files")
    parser.add_argument("--dir", type=Path, help="the weights folder (default: the shipped agents/weights/)")
    args = parser.parse_args(argv)
    try:
        if args.write:
            path = write(args.dir)
            print(f"wrote {path}: {len(load_manifest(path.parent).files)} files")
        problems = check(args.dir)
    except (ValueError, OSError) as exc:
        print(f"marl_land.weights: error: {exc}", file=sys.stderr)
        return 2
    for line in problems:
        print(line, file=sys.stderr)
    if not problems:
        print(f"{manifest_path(args.dir)}: every file matches")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
