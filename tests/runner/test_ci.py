"""Headless CI use: expectations and exit codes, JUnit XML, replay, quiet logs, MARL_LAND_* variables."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from marl_land.cli import main
from marl_land.runner import expect as ex
from marl_land.runner.rundir import read_episodes


def _quick(tmp_path: Path, **overrides: object) -> Path:
    """Two short headless episodes (no rendering): runner mechanics, not flight quality."""
    spec = {
        "name": "quick_ci",
        "agents": {"level_1": "level1_tag_follower", "level_2": "level2_no_avoidance"},
        "episodes": 2,
        "seed": 3,
        "max_time": 2.0,
        "env": {"render_cameras": False},
        "video": False,
        **overrides,
    }
    path = tmp_path / "quick_ci.yaml"
    path.write_text(yaml.safe_dump(spec), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """One recorded run: 2 s episodes end before anything lands, so success_rate is 0."""
    tmp = tmp_path_factory.mktemp("ci")
    path = _quick(tmp)
    run_dir = tmp / "run"
    assert main(["run", str(path), "--out", str(run_dir), "--json"]) == 0
    return path, run_dir


@pytest.mark.slow
def test_exit_0_when_expectations_hold_and_1_when_one_fails(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ok = _quick(tmp_path, episodes=1, expect={"collision_rate": {"max": 0}})
    assert main(["run", str(ok), "--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "PASS" in out and "1/1 expectations hold" in out
    junit = tmp_path / "report.xml"
    rc = main(
        [
            "run",
            str(ok),
            "--out",
            str(tmp_path / "b"),
            "--expect",
            "success_rate>=0.95",
            "--junit",
            str(junit),
        ]
    )
    assert rc == 1
    out = capsys.readouterr().out
    assert "FAIL" in out and "success_rate >= 0.95" in out and "1 FAILED" in out
    # The JUnit file parses with the standard library and names the failing expectation and episode.
    root = ET.parse(junit).getroot()
    cases = root.findall(".//testcase")
    failing = [c for c in cases if c.find("failure") is not None]
    names = {c.get("name") for c in failing}
    assert "success_rate >= 0.95" in names
    episode = next(c for c in failing if c.get("classname", "").startswith("episode."))
    assert "seed 3" in episode.get("name") and "marl-land replay" in episode.find("failure").text
    assert int(root.find("testsuite").get("failures")) == len(failing)


@pytest.mark.slow
def test_exit_2_for_usage_and_file_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _quick(tmp_path, episodes=1)
    assert main(["run", str(path), "--check", "--out", str(tmp_path / "c")]) == 2
    assert "no expect: block" in capsys.readouterr().err
    assert main(["run", str(path), "--expect", "colision_rate<=0"]) == 2
    assert "unknown metric 'colision_rate'" in capsys.readouterr().err
    assert main(["run", str(path), "--expect", "collision_rate<<0"]) == 2
    capsys.readouterr()
    bad = _quick(tmp_path, expect={"success_rate": {"least": 1}})
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "expect: success_rate" in err and str(bad) in err


@pytest.mark.slow
def test_replayed_episode_has_the_recorded_metrics(recorded: tuple[Path, Path], capsys) -> None:
    _, run_dir = recorded
    capsys.readouterr()
    assert main(["replay", str(run_dir), "--episode", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["recorded"] and result["matches"] and result["differences"] == []
    line = next(e for e in read_episodes(run_dir) if e["episode"] == 1)
    assert result["metrics"]["seed"] == line["seed"] == 4
    out = Path(result["output_dir"])
    assert list((out / "videos").glob("*.mp4")) and (out / "summary.md").is_file()
    assert main(["replay", str(run_dir), "--episode", "5"]) == 2
    assert "outside 0..1" in capsys.readouterr().err


@pytest.mark.slow
def test_quiet_log_lines_and_environment_variables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _quick(tmp_path, episodes=3)
    monkeypatch.setenv("MARL_LAND_EPISODES", "2")
    monkeypatch.setenv("MARL_LAND_OUT", str(tmp_path / "env_run"))
    monkeypatch.setenv("MARL_LAND_EXPECT", "collision_rate<=0; level2_no_avoidance:intrusion_s>=0")
    assert main(["run", str(path)]) == 0
    captured = capsys.readouterr()
    # Not a TTY: one line per episode on stderr, no progress bar.
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("episode ")]
    assert len(lines) == 2 and "\r" not in captured.err
    assert "2/2 expectations hold" in captured.out
    assert len(read_episodes(tmp_path / "env_run")) == 2
    monkeypatch.setenv("MARL_LAND_WORKERS", "zero")
    assert main(["run", str(path), "--out", str(tmp_path / "w")]) == 2
    assert "MARL_LAND_WORKERS" in capsys.readouterr().err


@given(
    metric=st.sampled_from(ex.METRICS),
    op=st.sampled_from(list(ex.OPS)),
    value=st.floats(-1e6, 1e6, allow_nan=False),
    policy=st.one_of(st.none(), st.from_regex(r"[a-z][a-z0-9_]{0,12}", fullmatch=True)),
)
def test_rule_round_trip(metric: str, op: str, value: float, policy: str | None) -> None:
    rule = ex.parse_rule(f"{policy + ':' if policy else ''}{metric}{op}{value!r}")
    assert (rule.metric, rule.op, rule.value, rule.policy) == (metric, op, value, policy)


def test_check_semantics() -> None:
    policies = {"a": {"policy": "p", "collision_rate": 0.0, "decision_latency_s": None}}
    rules = [ex.parse_rule("collision_rate<=0"), ex.parse_rule("p:decision_latency_s>=0")]
    first, second = ex.check(rules, policies)
    assert first.passed and not second.passed and second.actual is None  # not measured fails
    with pytest.raises(ValueError, match="no policy 'q'"):
        ex.check([ex.parse_rule("q:collision_rate<=0")], policies)
