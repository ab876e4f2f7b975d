"""``marl-land table`` (marl_land/runner/table.py): tables from run directories, merged by seed; the clock
bound (marl_land/runner/clock_bound.py). The docs' tables against the records:
tests/runner/test_records.py."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from marl_land.runner.clock_bound import clock_bound, render_clock_bound
from marl_land.runner.table import collect, group, make_table, render, run_dirs

ROOT = Path(__file__).resolve().parents[2]


def _episode(policy: str, seed: int, **metrics) -> dict:
    line = {
        "policy": policy, "variant": policy, "seed": seed, "episode": seed - 100, "cell": {},
        "success": True, "contact": False, "lower_first": False, "decision_latency_s": 1.0,
        "decision_at_s": 21.0, "level1_landed": True, "level1_landed_at_s": 20.0,
        "level2_landed_at_s": 30.0, "level2_landed": True, "level2_on_target": True,
        "level2_crashed": False, "all_on_target": True, "min_separation_m": 1.5,
        "level2_waiting_s": 10.0, "sim_time_s": 60.0, "wall_time_s": 5.0,
        "detector": {"frames": 10, "hits": 9, "misses": 1, "false_positives": 0},
        "detector_backend": "onnx",
    }  # fmt: skip
    line.update(metrics)
    return line


def _run(path: Path, lines: list[dict], sensors: str = "world", variants: list[str] | None = None) -> Path:
    path.mkdir(parents=True)
    text = f"experiment:\n  scenario:\n    sensors: {sensors}\n"
    if variants:
        text += "variants:\n" + "".join(f"- name: {v}\n" for v in variants)
    (path / "config.yaml").write_text(text)
    (path / "episodes.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))
    return path


def _cells(markdown: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip().strip("|").split("|")] for line in markdown.splitlines()]


def test_rates_counts_and_means(tmp_path: Path) -> None:
    lines = [
        _episode("rule", 100),
        _episode(
            "rule",
            101,
            success=False,
            level2_landed=False,
            level2_landed_at_s=None,
            decision_latency_s=None,
            level2_waiting_s=90,
        ),  # fmt: skip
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


def test_a_folder_of_runs_stands_for_its_runs(tmp_path: Path) -> None:
    record = tmp_path / "record"
    b = _run(record / "b_later", [_episode("rule", 101)])
    a = _run(record / "a_first", [_episode("rule", 100)])
    (record / "notes").mkdir()  # not a run directory: left out
    assert run_dirs([record]) == [a, b] and run_dirs([a]) == [a]
    rows, _ = collect([record])
    assert sorted(r["seed"] for r in rows) == [100, 101]
    with pytest.raises(ValueError, match="no episodes.jsonl"):
        collect([record / "notes"])


def test_failed_episodes_are_named_not_counted(tmp_path: Path) -> None:
    failed = {"policy": "rule", "variant": "rule", "seed": 101, "episode": 1, "failed": True}
    run = _run(tmp_path / "a", [_episode("rule", 100), failed])
    table = make_table([run])
    assert table.groups[("`rule`",)][0]["seed"] == 100 and len(table.groups[("`rule`",)]) == 1
    assert len(table.notes) == 1 and "seed 101 failed" in table.notes[0]


def test_groups_by_seed_range_and_cell(tmp_path: Path) -> None:
    lines = [_episode("rule", s, cell={"level_2.sigma": 75 if s % 2 else 150}) for s in range(100, 110)]
    rows, _ = collect([_run(tmp_path / "a", lines)])
    assert list(group(rows, "seeds:5")) == [("seeds 100-104",), ("seeds 105-109",)]
    # One sweep parameter: the cell is its value (and the header its name); several: name=value pairs.
    assert list(group(rows, "cell")) == [("`150`",), ("`75`",)]
    assert make_table([tmp_path / "a"], by="cell").group_headers == ("sigma",)
    both = [_episode("rule", 100, cell={"a": 1, "b": 2})]
    assert list(group(collect([_run(tmp_path / "b", both)])[0], "cell")) == [("a=1, b=2",)]
    with pytest.raises(ValueError, match="seeds:N"):
        group(rows, "seeds:0")
    with pytest.raises(ValueError, match="--by must be"):
        group(rows, "colour")


def test_rows_follow_the_configs_variants_or_the_policies_given(tmp_path: Path) -> None:
    lines = [_episode("b", 100), _episode("a", 100), _episode("c", 100)]  # as the workers finished
    run = _run(tmp_path / "a", lines, variants=["a", "b", "c"])
    assert list(make_table([run]).groups) == [("`a`",), ("`b`",), ("`c`",)]
    chosen = make_table([run], policies=["c", "a"])
    assert list(chosen.groups) == [("`c`",), ("`a`",)]  # only those, in that order
    with pytest.raises(ValueError, match="no episode of d"):
        make_table([run], policies=["a", "d"])


def test_rows_by_run_are_not_merged_and_name_the_run(tmp_path: Path) -> None:
    a = _run(tmp_path / "first", [_episode("rule", 100)])
    b = _run(tmp_path / "second", [_episode("rule", 100, success=False)])  # another commit, same seed
    table = make_table([a, b], by="run")
    assert list(table.groups) == [("`first`",), ("`second`",)] and table.group_headers == ("run",)
    assert [len(rows) for rows in table.groups.values()] == [1, 1]


def test_two_groupings_leave_a_repeated_name_blank(tmp_path: Path) -> None:
    lines = [
        _episode(p, 100 + i, cell={"scenario.sensors": s}, variant=f"{p}[sensors={s}]")
        for i, (p, s) in enumerate([("rule", "ideal"), ("rule", "documented"), ("blind", "ideal")])
    ]
    table = make_table([_run(tmp_path / "a", lines)], columns="success", by="policy,cell")
    rows = _cells(render(table, "markdown"))
    assert rows[0] == ["Level II", "sensors", "success"]
    assert [r[:2] for r in rows[2:]] == [["`rule`", "`ideal`"], ["", "`documented`"], ["`blind`", "`ideal`"]]
    assert json.loads(render(table, "json"))["rows"][1]["key"] == {
        "Level II": "rule",
        "sensors": "documented",
    }


def test_across_makes_a_column_group_per_policy(tmp_path: Path) -> None:
    lines = [
        _episode(p, s, cell={"scenario.faults": f}, variant=f"{p}[faults={f}]", success=s != 101 or p == "b")
        for p in ("a", "b")
        for f in ("none", "gust")
        for s in (100, 101)
    ]
    table = make_table([_run(tmp_path / "a", lines)], columns="faults", by="cell", across="policy")
    rows = _cells(render(table, "markdown"))
    assert rows[0][0] == "faults" and rows[0][1].startswith("`a`: contact · L2 down first · L2 crashed")
    assert rows[2] == [
        "`none`",
        "0/2 · 0/2 · 0/2 · 1/2 [0.09, 0.91] · 30.0",
        "0/2 · 0/2 · 0/2 · 2/2 [0.34, 1.00] · 30.0",
    ]
    data = json.loads(render(table, "json"))
    assert data["rows"][1]["across"]["b"]["success_of"]["value"]["k"] == 2
    with pytest.raises(ValueError, match="a row grouping too"):
        make_table([tmp_path / "a"], by="policy", across="policy")


def test_counts_with_intervals_keep_a_small_bound_visible(tmp_path: Path) -> None:
    lines = [_episode("rule", 100 + i, lower_first=i == 0) for i in range(50)]
    table = make_table([_run(tmp_path / "a", lines)], columns="lower_first_count,lower_first_of")
    (row,) = _cells(render(table, "markdown"))[2:]
    assert row[1:] == ["1 [0.004, 0.10]", "1/50"]
    zero = [_episode("rule", 100 + i) for i in range(50)]
    (row,) = _cells(
        render(make_table([_run(tmp_path / "b", zero)], columns="lower_first_count"), "markdown")
    )[2:]
    assert row[1] == "0 [0.00, 0.07]"  # Wilson's lower bound of no success: 0
    with pytest.raises(ValueError, match="unknown: colour"):
        make_table([tmp_path / "a"], columns="success,colour")


def test_detector_recall_pools_frames_and_names_the_oracle(tmp_path: Path) -> None:
    none = {"frames": 0, "hits": 0, "misses": 0, "false_positives": 0}
    lines = [
        _episode("yolo", 100, detector={"frames": 10, "hits": 9, "misses": 1, "false_positives": 2}),
        _episode("yolo", 101, detector={"frames": 10, "hits": 8, "misses": 2, "false_positives": 0}),
        _episode("oracle", 100, detector_backend=None),
        _episode("blind", 100, detector_backend=None, detector=none),
    ]
    table = make_table([_run(tmp_path / "a", lines)], columns="recall")
    assert [r[1] for r in _cells(render(table, "markdown"))[2:]] == ["0.85", "(oracle)", "-"]


def test_clock_bound_pairs_level1s_touch_downs_with_the_deciders_flights(tmp_path: Path) -> None:
    # Level I down at 50 s on seed 100 (median of 40, 50, 60 over the agents) and never on seed 101; the
    # decider's flights after deciding: 10 s and 20 s.
    lines = [
        _episode(
            "level2_ppo_decide", 100, level1_landed_at_s=50.0, decision_at_s=30.0, level2_landed_at_s=40.0
        ),
        _episode("rule", 100, level1_landed_at_s=40.0),
        _episode("blind", 100, level1_landed_at_s=60.0, level2_landed=False),
        _episode("level2_ppo_decide", 101, level1_landed=False, decision_at_s=40.0, level2_landed_at_s=60.0),
    ]
    bound = clock_bound([_run(tmp_path / "a", lines)], first=30, step=10)
    assert bound.seeds == 2 and bound.flights == 2 and bound.max_time == 60.0
    assert bound.level1_down["latest"] == float("inf")
    by_t = {row["t"]: row for row in bound.rows}
    assert list(by_t) == [30.0, 40.0, 50.0, 60.0]
    # Committing at 30 s: down at 40 or 50 s; seed 100 (Level I down at 50 s) early with the 10 s flight
    # only, seed 101 (never down) with both: 3 of the 4 seed-flight pairs. None is past the 60 s limit.
    assert by_t[30.0]["early"] == pytest.approx(3 / 4) and by_t[30.0]["late"] == 0.0
    assert by_t[50.0]["early"] == pytest.approx(2 / 4) and by_t[50.0]["late"] == pytest.approx(1 / 2)
    text = render_clock_bound(bound)
    assert text.startswith("2 seeds; episodes end at 60 s\n") and "| 50 s | 0.500 | 0.500 |" in text
    assert json.loads(render_clock_bound(bound, "json"))["level1_down_s"]["latest"] is None  # inf
    with pytest.raises(ValueError, match="no level2_ppo_decide"):
        clock_bound([_run(tmp_path / "b", [_episode("rule", 100)])])


def test_clock_bound_of_the_records_is_the_docs_figures() -> None:
    """compare-stress.md: "Level I was down by 84 s in 99 of its 100 seeds (a median 48 s; the latest 105 s).
    A Level II that commits 80 s in ... (181 flights, a median 11 s), would have touched down while Level I
    flew in 0.9 % of those seed-flight pairs, and been down by the 120 s limit in all of them"."""
    record = ROOT / "results" / "compare_stress_rules_vs_learned"
    runs = [record / r for r in ("deciders_9000", "tracking_and_deciders_9020", "tracking_and_deciders_9040")]
    bound = clock_bound([*runs, record / "no_avoidance", record / "paper_oracle"])
    assert (bound.seeds, bound.flights) == (100, 181)
    assert round(bound.level1_down["median"]) == 48 and round(bound.flight["median"]) == 11
    assert round(bound.level1_down["p99"]) == 84 and round(bound.level1_down["latest"]) == 105
    at_80 = next(row for row in bound.rows if row["t"] == 80)
    assert f"{at_80['early']:.3f}" == "0.009" and at_80["late"] == 0.0
    late = clock_bound([ROOT / "results" / "compare_late_watching_not_timing"])
    at_150 = next(row for row in late.rows if row["t"] == 150)
    assert at_150["early"] == 0.0 and round(100 * at_150["late"]) == 4  # compare-late.md: none, 4 %


# The README's headline rows that quote a record's rates: (record, columns preset, column of the rate).
HEADLINES = {
    "compare_level2_documented_sensors": ("compare", "success"),
    "compare_level2_ideal_sensors": ("compare", "success"),
    "compare_stress_rules_vs_learned": ("stress", "success"),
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
    run = _run(tmp_path / "a", [_episode("rule", 100), _episode("level2_ppo_decide", 100)])
    cli = [sys.executable, "-m", "marl_land.cli", "table"]
    ok = subprocess.run([*cli, str(run), "--format", "csv"], capture_output=True, text=True, cwd=ROOT)
    assert ok.returncode == 0 and ok.stdout.startswith("Level II,success,"), ok.stderr
    js = subprocess.run(
        [*cli, str(run), "--format", "json", "--policy", "rule"], capture_output=True, text=True
    )
    assert [r["name"] for r in json.loads(js.stdout)["rows"]] == ["rule"], js.stderr
    cb = subprocess.run([*cli, "--clock-bound", str(run), "--format", "json"], capture_output=True, text=True)
    assert cb.returncode == 0 and json.loads(cb.stdout)["seeds"] == 1, cb.stderr
    bad = subprocess.run([*cli, str(tmp_path / "missing")], capture_output=True, text=True, cwd=ROOT)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "no episodes.jsonl" in bad.stderr
