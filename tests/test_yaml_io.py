"""Pathological YAML (deep nesting, huge scalars, alias bombs) is one error line and exit code 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from marl_land import yaml_io
from marl_land.cli import main
from marl_land.yaml_io import MAX_DEPTH, MAX_NODES, MAX_SCALAR_CHARS, parse_yaml


def _flow(depth: int) -> str:
    return "world: " + "[" * depth + "1" + "]" * depth + "\n"


def _block(depth: int) -> str:
    return "".join("  " * i + f"k{i}:\n" for i in range(depth)) + "  " * depth + "v\n"


def _bomb(levels: int, width: int = 10) -> str:
    """The billion laughs: each anchor a list of ``width`` aliases of the one before."""
    lines = ["a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    for k in range(1, levels):
        lines.append(f"a{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * width) + "]")
    return "name: bomb\nparams:\n" + "\n".join("  " + line for line in lines) + "\n"


PATHOLOGICAL = {
    "deep_flow": _flow(5000),
    "deep_block": _block(3000),
    "deep_mixed": "x:\n" + "  - " * 1 + "[" * 2000 + "]" * 2000 + "\n",
    "huge_scalar": "name: " + "x" * (MAX_SCALAR_CHARS + 1) + "\n",
    "huge_integer": "episodes: " + "9" * 10_000 + "\n",
    "alias_bomb": _bomb(9),
    "python_tag": "name: !!python/object/apply:os.system ['true']\n",
}


@given(depth=st.integers(1, 3 * MAX_DEPTH), block=st.booleans())
@example(depth=MAX_DEPTH, block=True).via("the bound")
@example(depth=MAX_DEPTH + 1, block=True).via("the bound")
@example(depth=MAX_DEPTH - 1, block=False).via("the bound")
@example(depth=MAX_DEPTH, block=False).via("the bound")
@settings(max_examples=60, deadline=None)
def test_nesting_is_read_up_to_the_bound_and_refused_beyond(depth: int, block: bool) -> None:
    text = _block(depth) if block else _flow(depth)
    # Block: `depth` nested mappings. Flow: the top mapping holding `depth` nested sequences.
    levels = depth if block else depth + 1
    if levels <= MAX_DEPTH:
        assert isinstance(parse_yaml(text, "f.yaml"), dict)
    else:
        with pytest.raises(ValueError, match=r"^f\.yaml: nested deeper than") as err:
            parse_yaml(text, "f.yaml")
        assert "\n" not in str(err.value)


@given(levels=st.integers(1, 8), width=st.integers(2, 12))
@settings(max_examples=60, deadline=None)
def test_aliases_are_counted_expanded(levels: int, width: int) -> None:
    text = _bomb(levels, width)
    # Expanded nodes: the top mapping, "name", "params"' mapping, the keys and each anchor's subtree.
    sizes = [1 + width]
    for _ in range(1, levels):
        sizes.append(1 + width * sizes[-1])
    total = 1 + 2 + 1 + levels + sum(sizes)
    if total <= MAX_NODES:
        assert parse_yaml(text, "f.yaml")["name"] == "bomb"
    else:
        with pytest.raises(ValueError, match="through its aliases"):
            parse_yaml(text, "f.yaml")


@pytest.mark.parametrize("kind", sorted(PATHOLOGICAL))
def test_pathological_experiment_is_one_line_exit_2(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / f"{kind}.yaml"
    path.write_text(PATHOLOGICAL[kind], encoding="utf-8")
    assert main(["run", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"marl-land: error: {path}: "), err[:3]
    assert len(err[0]) < 400  # the message, not the value
    assert not (tmp_path / "run").exists()


def test_oversized_file_is_refused_before_it_is_read(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "big.yaml"
    path.write_text("name: big\n# " + "x" * 4096 + "\n", encoding="utf-8")
    monkeypatch.setattr(yaml_io, "MAX_BYTES", 1024)
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "too large" in err[0] and str(path) in err[0]


@pytest.mark.parametrize("kind", ["deep_flow", "alias_bomb"])
def test_pathological_world_through_the_console_script(kind: str, tmp_path: Path) -> None:
    world = tmp_path / "world.yaml"
    world.write_text(PATHOLOGICAL[kind].replace("name: bomb", "extends: paper_lab"), encoding="utf-8")
    proc = subprocess.run(
        [sys.executable, "-m", "marl_land.cli", "demo", "--world", str(world), "--out", str(tmp_path / "d")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"marl-land: error: {world}: "), lines[:5]
    assert "Traceback" not in proc.stderr
