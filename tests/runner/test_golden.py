"""Behaviour is unchanged: flights whose every metric was recorded before a restructuring fly the same.

``tests/runner/golden/episodes.json`` holds the ``episodes.jsonl`` lines of the flights in :data:`FLIGHTS`
(the paper's flight, its timeline, two ``compare_stress`` seeds for the paper rule, the tracking rule and
the learned decision, one ``three_drones`` seed), less what describes the process rather than the flight
(:data:`VOLATILE`: wall time, provenance). The test flies them again through ``marl-land run`` and asserts
every metric equal. Episodes are deterministic per seed on a machine (the renderer, physics and every random
draw are seeded), so a difference is a change of behaviour: record again only on purpose, in a commit of its
own that says why (``python tests/runner/test_golden.py record``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden" / "episodes.json"
FLIGHTS: dict[str, list[str]] = {
    "paper": ["paper"],
    "paper_timeline": ["paper_timeline"],
    "compare_stress": [
        "compare_stress", "--episodes", "2",
        "--policy", "level2_paper_rule", "--policy", "level2_tracking", "--policy", "level2_ppo_decide",
    ],
    "three_drones": ["three_drones", "--episodes", "1", "--policy", "level2_tracking"],
}  # fmt: skip
"""Name -> the ``marl-land run`` arguments of one flight (each with ``--no-video --workers 2``)."""
VOLATILE = ("wall_time_s", "provenance")
"""Keys of an episode line that describe the process, not the flight."""


def fly(name: str, out: Path) -> list[dict[str, Any]]:
    """Fly one entry of :data:`FLIGHTS` into ``out``; its episode lines, without :data:`VOLATILE`, in
    (variant, episode) order."""
    cmd = [sys.executable, "-m", "marl_land.cli", "run", *FLIGHTS[name], "--no-video", "--workers", "2"]
    proc = subprocess.run([*cmd, "--out", str(out)], capture_output=True, text=True, cwd=ROOT, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    lines = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines() if line.strip()]
    for line in lines:
        for key in VOLATILE:
            line.pop(key, None)
    return sorted(lines, key=lambda line: (line.get("variant", ""), line["episode"]))


def _differences(expected: Any, actual: Any, where: str = "") -> list[str]:
    """Where two JSON values differ, as ``path: expected != actual`` lines."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        out = [f"{where}.{k}: missing" for k in expected.keys() - actual.keys()]
        out += [f"{where}.{k}: new" for k in actual.keys() - expected.keys()]
        for key in sorted(expected.keys() & actual.keys()):
            out += _differences(expected[key], actual[key], f"{where}.{key}")
        return out
    if isinstance(expected, list) and isinstance(actual, list) and len(expected) == len(actual):
        pairs = enumerate(zip(expected, actual, strict=True))
        return [d for i, (e, a) in pairs for d in _differences(e, a, f"{where}[{i}]")]
    return [] if expected == actual else [f"{where}: {expected!r} != {actual!r}"]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FLIGHTS))
def test_flight_is_unchanged(name: str, tmp_path: Path) -> None:
    golden = json.loads(GOLDEN.read_text())
    expected = golden[name]
    actual = fly(name, tmp_path / name)
    assert len(actual) == len(expected), (len(actual), len(expected))
    differences = _differences(expected, actual)
    assert not differences, "\n".join(differences[:40])


def test_golden_file_covers_every_flight() -> None:
    golden = json.loads(GOLDEN.read_text())
    assert set(golden) == set(FLIGHTS)
    assert all(golden[name] for name in FLIGHTS)
    for lines in golden.values():
        assert all(not set(VOLATILE) & set(line) for line in lines)
        assert all("success" in line and "sim_time_s" in line for line in lines)


def record(out: Path = GOLDEN) -> None:
    """Fly every flight and write the golden file (see the module docstring)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        golden = {name: fly(name, Path(tmp) / name) for name in FLIGHTS}
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n")
    print(f"{out}: {sum(len(v) for v in golden.values())} episodes")


if __name__ == "__main__":
    if sys.argv[1:] != ["record"]:
        sys.exit("usage: python tests/runner/test_golden.py record")
    record()
