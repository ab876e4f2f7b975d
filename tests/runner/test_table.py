"""``marl-land table`` (marl_land/runner/table.py): tables from run directories, merged by seed."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from marl_land.runner.table import collect, group, make_table, render

ROOT = Path(__file__).resolve().parents[2]


def _episode(policy: str, seed: int, **metrics) -> dict:
    line = {
        "policy": policy, "variant": policy, "seed": seed, "episode": seed - 100, "cell": {},
        "success": True, "contact": False, "lower_first": False, "decision_latency_s": 1.0,
        "level1_landed_at_s": 20.0, "level2_landed_at_s": 30.0, "level2_landed": True,
        "level2_on_target": True, "min_separation_m": 1.5, "level2_waiting_s": 10.0, "wall_time_s": 5.0,
    }  # fmt: skip
    line.update(metrics)
    return line


def _run(path: Path, lines: list[dict], sensors: str = "world") -> Path:
    path.mkdir(parents=True)
    (path / "config.yaml").write_text(f"experiment:\n  scenario:\n    sensors: {sensors}\n")
    (path / "episodes.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path


def test_rates_counts_and_means(tmp_path: Path) -> None:
    lines = [
        _episode("rule", 100),
        _episode(
            "rule", 101, success=False, level2_landed=False, decision_latency_s=None, level2_waiting_s=90
        ),
        _episode("rule", 102, decision_latency_s=-0.5, min_separation_m=0.9),
        _episode("blind", 100, decision_latency_s=None, level2_waiting_s=0.0),
    ]
    table = make_table([_run(tmp_path / "a", lines)])
    data = json.loads(render(table, "json"))
    rule, blind = data["rows"]
    assert rule["name"] == "rule" and (rule["success"]["value"]["k"], rule["success"]["value"]["n"]) == (2, 3)
    assert rule["success"]["text"] == "0.67 [0.21, 0.94]"
    assert rule["premature"]["value"]["k"] == 1 and blind["premature"]["text"] == "-"
    assert rule["never_landed"]["value"] == 1
    assert rule["both_down"]["value"] == pytest.approx(30.0)  # the successes only
    assert rule["separation"]["text"] == "1.30 / 0.90"
    assert rule["waiting"]["value"] == pytest.approx((10 + 90 + 10) / 3)
    assert rule["episodes"]["text"] == "3 (100-102)"
    markdown = render(table, "markdown").splitlines()
    assert markdown[0].startswith("| Level II | success |") and len(markdown) == 4
    assert markdown[2].startswith("| `rule` | 0.67 [0.21, 0.94] | 0 |")
    csv_lines = render(table, "csv").splitlines()
    assert csv_lines[1].startswith('rule,"0.67 [0.21, 0.94]",0,')  # quoted: the interval has a comma


def test_runs_merge_by_seed_and_disagreement_is_an_error(tmp_path: Path) -> None:
    a = _run(tmp_path / "a", [_episode("rule", 100), _episode("rule", 101)])
    b = _run(tmp_path / "b", [_episode("rule", 101, wall_time_s=9.0), _episode("rule", 102)])
    rows, notes = collect([a, b])
    assert sorted(r["seed"] for r in rows) == [100, 101, 102] and notes == []  # 101 once: the same flight
    c = _run(tmp_path / "c", [_episode("rule", 102, success=False)])
    with pytest.raises(ValueError, match="seed 102 is in .* with different outcomes"):
        collect([b, c])


def test_failed_episodes_are_named_not_counted(tmp_path: Path) -> None:
    failed = {"policy": "rule", "variant": "rule", "seed": 101, "episode": 1, "failed": True}
    run = _run(tmp_path / "a", [_episode("rule", 100), failed])
    table = make_table([run])
    assert table.groups["`rule`"][0]["seed"] == 100 and len(table.groups["`rule`"]) == 1
    assert len(table.notes) == 1 and "seed 101 failed" in table.notes[0]


def test_groups_by_seed_range_and_cell(tmp_path: Path) -> None:
    lines = [_episode("rule", s, cell={"sigma": 75 if s % 2 else 150}) for s in range(100, 110)]
    rows, _ = collect([_run(tmp_path / "a", lines)])
    assert list(group(rows, "seeds:5")) == ["seeds 100-104", "seeds 105-109"]
    assert sorted(group(rows, "cell")) == ["sigma=150", "sigma=75"]
    with pytest.raises(ValueError, match="seeds:N"):
        group(rows, "seeds:0")


def test_sensor_filter_reads_the_cell_then_the_run(tmp_path: Path) -> None:
    ideal = _run(tmp_path / "ideal", [_episode("rule", 100)], sensors="ideal")
    sweep = _run(tmp_path / "sweep", [_episode("rule", 200, cell={"scenario.sensors": "documented"})])
    rows, _ = collect([ideal, sweep], sensors="documented")
    assert [r["seed"] for r in rows] == [200]
    with pytest.raises(ValueError, match="no episode to count"):
        make_table([ideal], sensors="documented")


def test_the_docs_compare_level2_table_is_the_records(tmp_path: Path) -> None:
    """Every cell of the docs' documented-sensor compare_level2 table is what the record gives."""
    table = render(make_table([ROOT / "results" / "compare_level2_documented_sensors"]), "markdown")
    ours = {
        row[0]: row
        for row in ([c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()[2:])
    }
    page = ROOT / "docs" / "experiments" / "compare-level2.md"
    text = page.read_text().split("`marl-land table results/compare_level2_documented_sensors`")
    assert len(text) == 2, "the page names the command of its compare_level2 table"
    rows = [line for line in text[1].splitlines() if line.startswith("| `level2_")][:6]
    assert len(rows) == 6
    for line in rows:
        cells = [re.sub(r"\*\*", "", c).strip() for c in line.strip("|").split("|")]  # bold is the page's
        assert cells == ours[cells[0]][: len(cells)], line


# The README's headline rows that quote a record's rates: (record, columns preset, column of the rate).
HEADLINES = {
    "compare_level2_documented_sensors": ("compare", "success"),
    "compare_level2_ideal_sensors": ("compare", "success"),
    "compare_late_watching_not_timing": ("stress", "L2 down while L1 flew"),
}


@pytest.mark.parametrize("record", sorted(HEADLINES))
def test_the_readmes_headline_rates_are_the_records(record: str) -> None:
    """Each "`agent` rate [lo, hi]" of the README's headline row for a record is that record's."""
    columns, header = HEADLINES[record]
    lines = render(make_table([ROOT / "results" / record], columns=columns), "markdown").splitlines()
    names = [c.strip() for c in lines[0].strip("|").split("|")]
    ours = {
        row[0].strip("`"): row[names.index(header)]
        for row in ([c.strip() for c in line.strip("|").split("|")] for line in lines[2:])
    }
    readme = (ROOT / "README.md").read_text().splitlines()
    rows = [line for line in readme if line.startswith("| ") and f"(results/{record}/)" in line]
    assert len(rows) == 1, f"one headline row links results/{record}/"
    quoted = re.findall(r"`(level2_\w+)` (\d[\d.]* \[[\d.]+, [\d.]+\])", rows[0])
    assert len(quoted) >= 3, rows[0]
    for agent, rate in quoted:
        assert re.sub(r"\*\*", "", ours[agent]) == rate, (record, agent)


def test_cli_prints_the_table_and_one_line_errors(tmp_path: Path) -> None:
    run = _run(tmp_path / "a", [_episode("rule", 100)])
    cli = [sys.executable, "-m", "marl_land.cli", "table"]
    ok = subprocess.run([*cli, str(run), "--format", "csv"], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0 and ok.stdout.startswith("Level II,success,"), ok.stderr
    bad = subprocess.run([*cli, str(tmp_path / "missing")], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no episodes.jsonl" in bad.stderr
