"""``marl-land tello``'s command line: every documented form, on the interpreter that runs the suite.

The client command is what follows the first ``--``; :func:`marl_land.cli.split_command` cuts it off before
argparse parses the rest, since argparse's ``REMAINDER`` keeps or drops a ``--`` depending on the Python
version and on the positionals before it (issue 40: ``marl-land tello paper -- python my_script.py`` once
failed on Python 3.11). The parser is checked in this process on every ``marl-land tello`` line of the README
and the docs, and each form once through a real ``marl-land tello`` subprocess, whose client records the
arguments it was given.
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from marl_land.cli import parse, split_command
from tests.tello.test_tello_twin import _namespaces_work

ROOT = Path(__file__).resolve().parents[2]
TELLO_LINE = re.compile(r"^\s*(marl-land tello\b.*)$")


def _documented_lines() -> list[str]:
    """Every ``marl-land tello ...`` command line in a code block of the README and the docs."""
    lines: list[str] = []
    pages = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    for page in [p for p in pages if "_build" not in p.parts]:
        inside = False
        for line in page.read_text().splitlines():
            if line.lstrip().startswith("```"):
                inside = not inside
                continue
            match = TELLO_LINE.match(line) if inside else None
            if match and not match.group(1).rstrip().endswith("\\"):
                lines.append(match.group(1))
    return lines


DOCUMENTED = _documented_lines()


def test_documented_lines_were_found() -> None:
    assert len(DOCUMENTED) >= 3, DOCUMENTED


@pytest.mark.parametrize("line", DOCUMENTED)
def test_every_documented_form_parses(line: str) -> None:
    words = shlex.split(line)[1:]
    args = parse(words)
    head, client = split_command(words)
    assert args.command == "tello"
    assert args.client == client  # the words after the first `--`, exactly
    positionals = [w for w in head[1:] if not w.startswith("-")]
    # The experiment is the first word that is neither an option nor an option's value (default: paper).
    assert args.experiment in ([*positionals, "paper"])
    if client is not None:
        assert client, line


@pytest.mark.parametrize(
    ("words", "experiment", "client", "clock"),
    [
        (["tello"], "paper", None, "wall"),
        (["tello", "paper", "--", "python", "x.py"], "paper", ["python", "x.py"], "wall"),
        (["tello", "--", "python", "x.py"], "paper", ["python", "x.py"], "wall"),
        (["tello", "--clock", "sim", "three_drones"], "three_drones", None, "sim"),
        (["tello", "paper", "--clock", "sim", "--", "a", "--", "b"], "paper", ["a", "--", "b"], "sim"),
        (["tello", "--clock", "sim", "--", "paper"], "paper", ["paper"], "sim"),
    ],
)
def test_forms(words: list[str], experiment: str, client: list[str] | None, clock: str) -> None:
    args = parse(words)
    assert (args.experiment, args.client, args.clock) == (experiment, client, clock)


def test_other_verbs_keep_their_parsing() -> None:
    args = parse(["run", "paper", "--episodes", "2"])
    assert args.command == "run" and args.episodes == 2 and not hasattr(args, "client")


def _cli(*words: str, cwd: Path = ROOT, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "marl_land.cli", *words],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


@pytest.mark.parametrize(
    "words",
    [
        ["tello", "--bogus"],
        ["tello", "paper", "python", "my_script.py"],
        ["tello", "paper", "--"],
    ],
)
def test_user_errors_are_one_line(words: list[str]) -> None:
    proc = _cli(*words)
    assert proc.returncode == 2, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("marl-land: error: tello: "), proc.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    "before",
    [["paper"], [], ["paper", "--clock", "sim", "--no-video"], ["--no-video", "paper"]],
    ids=["experiment", "bare", "experiment-options", "options-experiment"],
)
def test_client_runs_with_its_arguments(before: list[str], tmp_path: Path) -> None:
    """A real session: the twin serves, the client gets exactly the words after `--`, its exit code is the
    command's."""
    if not _namespaces_work():
        pytest.skip("unprivileged network namespaces unavailable")
    seen = tmp_path / "argv.json"
    client = f"import json, sys; json.dump(sys.argv[1:], open({str(seen)!r}, 'w')); sys.exit(3)"
    proc = _cli(
        "tello", *before, "--out", str(tmp_path / "run"), "--", sys.executable, "-c", client, "a", "--", "-b"
    )
    assert proc.returncode == 3, proc.stderr[-2000:]
    assert json.loads(seen.read_text()) == ["a", "--", "-b"]
    config = (tmp_path / "run" / "config.yaml").read_text()
    assert "paper" in config
