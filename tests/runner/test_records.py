"""The docs' results tables are their records: every table of ``results/index.yaml`` is rebuilt with its
``marl-land table`` call (in-process, the CLI's parser and :func:`marl_land.runner.command.table_text`) and
compared cell by cell with the table its page marks ``<!-- table: ID -->``; every table of
``docs/experiments*`` is indexed; ``results/`` holds records named by claim, not by version, and no scripts.
"""

from __future__ import annotations

import difflib
import re
import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from marl_land.cli import build_parser
from marl_land.runner.command import cmd_table, table_text

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "results"
INDEX = yaml.safe_load((RESULTS / "index.yaml").read_text(encoding="utf-8"))["tables"]
PAGES = sorted([ROOT / "docs" / "experiments.md", *(ROOT / "docs" / "experiments").glob("*.md")])
MARKER = re.compile(r"^<!--\s*table:\s*(?P<id>[\w.-]+)\s*-->$")
SEPARATOR = re.compile(r"^\|(\s*:?-{3,}:?\s*\|)+$")
FENCE = re.compile(r"^(`{3,}|~{3,})")


@dataclass(frozen=True)
class PageTable:
    """A Markdown table of a page: the line it starts on (1-based), its marker's id (None: unmarked), the
    nearest heading above it, and its lines."""

    page: Path
    line: int
    marker: str | None
    heading: str | None
    lines: list[str]


def page_tables(page: Path) -> list[PageTable]:
    """The Markdown tables of ``page`` (outside fenced blocks), each with the marker on the line before it."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found: list[PageTable] = []
    heading: str | None = None
    fence: str | None = None
    i = 0
    while i < len(lines):
        text = lines[i].strip()
        if FENCE.match(text):
            fence = None if fence and text.startswith(fence) else (fence or text[:3])
        elif fence is None and text.startswith("#"):
            heading = text.lstrip("#").strip()
        elif (
            fence is None
            and text.startswith("|")
            and i + 1 < len(lines)
            and SEPARATOR.match(lines[i + 1].strip())
        ):
            end = i
            while end < len(lines) and lines[end].strip().startswith("|"):
                end += 1
            match = MARKER.match(lines[i - 1].strip()) if i else None
            found.append(PageTable(page, i + 1, match["id"] if match else None, heading, lines[i:end]))
            i = end
            continue
        i += 1
    return found


def cells(lines: list[str]) -> list[list[str]]:
    """A Markdown table's cells, stripped (the separator row included: alignment is part of the table)."""
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in lines]


TABLES = {t.marker: t for page in PAGES for t in page_tables(page) if t.marker}


def _args(command: str) -> Any:
    words = shlex.split(command)
    assert words[:2] == ["marl-land", "table"], f"not a marl-land table call: {command}"
    args = build_parser().parse_args(words[1:])
    assert args.func is cmd_table
    return args


def test_every_table_of_the_experiment_pages_is_indexed() -> None:
    tables = [t for page in PAGES for t in page_tables(page)]
    assert tables, "no table found: the parser or the pages moved"
    unmarked = [f"{t.page.relative_to(ROOT)}:{t.line}" for t in tables if t.marker is None]
    assert not unmarked, f"tables without a <!-- table: ID --> marker on the line before: {unmarked}"
    unknown = [t.marker for t in tables if t.marker not in INDEX]
    assert not unknown, f"marked tables missing from results/index.yaml: {unknown}"
    ids = [t.marker for t in tables]
    assert len(ids) == len(set(ids)), "a marker id is used twice"
    assert sorted(ids) == sorted(INDEX), f"index entries with no table in the pages: {set(INDEX) - set(ids)}"


@pytest.mark.parametrize("table_id", sorted(INDEX))
def test_index_entry_names_its_page_heading_and_records(table_id: str) -> None:
    entry = INDEX[table_id]
    table = TABLES[table_id]
    assert (ROOT / entry["page"]).resolve() == table.page.resolve(), f"{table_id} is in {table.page}"
    assert entry["heading"] == table.heading, f"{table_id} stands under {table.heading!r}"
    if "missing" in entry:
        assert entry["records"] == [] and "command" not in entry and entry["missing"].strip()
        return
    records = [ROOT / r for r in entry["records"]]
    assert records and all(r.is_dir() and r.parent == RESULTS for r in records), entry["records"]
    runs = [(ROOT / r).resolve() for r in _args(entry["command"]).runs]
    for run in runs:
        assert any(run.is_relative_to(r.resolve()) for r in records), f"{run} is in no record of {table_id}"
    for record in records:
        assert any(run.is_relative_to(record.resolve()) for run in runs), f"{record} is not in the command"


@pytest.mark.parametrize("table_id", sorted(k for k, v in INDEX.items() if "command" in v))
def test_the_docs_table_is_rebuilt_from_its_records(table_id: str) -> None:
    entry = INDEX[table_id]
    args = _args(entry["command"])
    args.runs = [str(ROOT / r) for r in args.runs]
    text, _ = table_text(args)
    rebuilt, page = cells(text.splitlines()), cells(TABLES[table_id].lines)
    header = rebuilt[0]
    found = [
        {"row": r - 1, "column": header[c], "page": page[r][c], "record": rebuilt[r][c]}
        for r in range(2, min(len(rebuilt), len(page)))
        for c in range(min(len(rebuilt[r]), len(page[r])))
        if rebuilt[r][c] != page[r][c]
    ]
    same_shape = len(rebuilt) == len(page) and all(
        len(a) == len(b) for a, b in zip(rebuilt, page, strict=True)
    )
    known = entry.get("differs", [])
    if same_shape and rebuilt[:2] == page[:2] and found == known:
        return
    diff = "\n".join(
        difflib.unified_diff(
            TABLES[table_id].lines,
            text.splitlines(),
            f"{entry['page']} ({table_id})",
            entry["command"],
            lineterm="",
        )
    )
    pytest.fail(
        f"{table_id}: the page's table is not its records' (differing cells {found}, known {known}):\n{diff}"
    )


def test_results_holds_records_by_claim_and_no_scripts() -> None:
    versioned = [
        str(p.relative_to(ROOT)) for p in RESULTS.rglob("*") if p.is_dir() and re.search(r"_v\d", p.name)
    ]
    assert not versioned, f"folders named by version, not by claim: {versioned}"
    scripts = [str(p.relative_to(ROOT)) for p in RESULTS.rglob("*.py")]
    assert not scripts, f"scripts in results/ (marl-land table and baseline do their work): {scripts}"
