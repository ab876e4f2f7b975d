"""The model card's diagnoses of the learned Level II (marl_land/baseline/diagnostics.py): ``marl-land
baseline decide-diag``, ``watch-diag`` and ``eval-summary``, against the outputs kept in results/."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from marl_land.baseline.diagnostics import decide_diag, eval_summary, watch_diag

ROOT = Path(__file__).resolve().parents[2]
DECISION = ROOT / "results" / "ppo_learned_decision"
WATCH = ROOT / "results" / "ppo_watch_features"


def _eval_file(path: Path, rows: list[dict]) -> Path:
    path.write_text(
        json.dumps(
            {"per_episode": rows, "landing_time_slope": 0.5, "landing_time_r": 0.9, "wall_time_s": 3.0}
        )
    )
    return path


def test_eval_summary_counts_with_intervals(tmp_path: Path) -> None:
    row = {
        "success": True, "level2_first": False, "premature": False, "collision": False,
        "level2_on_target": True, "level2_landed": True, "decision_s": 30.0, "level1_landed_s": 28.0,
        "level2_landed_s": 40.0,
    }  # fmt: skip
    never = {**row, "success": False, "level2_landed": False, "level2_landed_s": None, "decision_s": None}
    (line,) = eval_summary([_eval_file(tmp_path / "eval_x.json", [row, row, never])])
    assert line.startswith("eval_x: n 3, success 2 [0.21, 0.94], L2 first 0 [0.00, 0.56],")
    assert "never landed 1, L2 touch-down mean 40.0 s, decision after L1 down: median 2.0 s" in line
    assert line.endswith("slope 0.5 (r 0.9), wall 3.0 s")
    with pytest.raises(ValueError, match="no per_episode"):
        eval_summary([_eval_file(tmp_path / "eval_y.json", [])])


def test_eval_summary_of_the_records_is_the_model_cards_table() -> None:
    """The model card's emulated table of the learned decision: stress, 36 [0.77, 0.96] successes, ..."""
    stress, late = eval_summary([DECISION / "eval_decide_stress.json", DECISION / "eval_decide_late.json"])
    assert "success 36 [0.77, 0.96], L2 first 1 [0.00, 0.13]" in stress
    assert "L2 touch-down mean 69.3 s, decision after L1 down: median 4.3 s (range -8.3 to 66.7)" in stress
    assert "success 35 [0.74, 0.95], L2 first 2 [0.01, 0.17]" in late


def test_the_cli_summarises_eval_files() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "marl_land.cli",
            "baseline",
            "eval-summary",
            str(DECISION / "eval_decide_late.json"),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0 and out.stdout.startswith("eval_decide_late: n 40, success 35"), out.stderr


@pytest.mark.slow
def test_decide_diag_repeats_the_kept_output() -> None:
    """The first episode of decide_diag_late.txt (``decide-diag --config level2_ppo_decide_train``) again,
    to the digit: the model's draws are seeded as ``baseline eval`` seeds them."""
    kept = (DECISION / "decide_diag_late.txt").read_text().splitlines()
    lines = decide_diag("level2_ppo_decide_train", episodes=1)
    assert lines[0] == kept[0]
    assert all(line.startswith("since L1 down in [") for line in lines[1:])


@pytest.mark.slow
def test_watch_diag_repeats_the_kept_output() -> None:
    kept = (WATCH / "watch_diag_watch_late.txt").read_text().splitlines()
    assert watch_diag("level2_ppo_watch_train", "level2_ppo_watch_train", episodes=1) == kept[:1]


def test_diagnoses_refuse_no_episodes() -> None:
    with pytest.raises(ValueError, match="--episodes"):
        decide_diag("level2_ppo_decide_train", episodes=0)
    with pytest.raises(ValueError, match="--episodes"):
        watch_diag("level2_ppo_watch_train", "level2_ppo_watch_train", episodes=0)
