"""JUnit XML for CI systems (GitHub Actions, GitLab, Jenkins show it natively).

One ``testsuite`` per run: a test case per checked expectation (classname ``expect.<policy>``) and one per
unsuccessful episode (classname ``episode.<policy>``, named with its index and seed, with the command that
replays it): a ``failure`` where the episode flew and did not succeed, an ``error`` (the exception's type
and message, the traceback file) where it failed to fly (an exception or a dead worker). Written with
:mod:`xml.etree.ElementTree` from the standard library.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from marl_land.runner.episode_record import FailedEpisode, parse_episode, parse_episodes
from marl_land.runner.expect import Outcome
from marl_land.runner.report import replay_command


def episode_failure(line: Mapping[str, Any]) -> str | None:
    """Why an episode (a record, or its dict) did not succeed (``None``: it succeeded)."""
    ep = parse_episode(line)
    if isinstance(ep, FailedEpisode):
        return f"{ep.error_type}: {ep.error}"
    if ep.success:
        return None
    why = []
    if ep.contact:
        why.append("drone-drone contact")
    for d in ("level1", "level2"):
        if ep.crashed(d):
            why.append(f"{d} crashed or left the arena")
        elif not ep.landed(d):
            why.append(f"{d} did not land within the episode")
        elif not ep.on_target(d):
            why.append(f"{d} landed off its target")
    return "; ".join(why) or "not successful"


def write_junit(
    path: Path, suite: str, outcomes: list[Outcome], episodes: Sequence[Mapping[str, Any]], run_dir: Path
) -> None:
    """Write the report to ``path`` (parents created; ``episodes``: the run's lines, records or dicts)."""
    failed_eps = [(ep, why) for ep in parse_episodes(episodes) if (why := episode_failure(ep))]
    errors = sum(isinstance(ep, FailedEpisode) for ep, _ in failed_eps)
    failures = sum(not o.passed for o in outcomes) + len(failed_eps) - errors
    tests = str(len(outcomes) + len(failed_eps))
    root = ET.Element("testsuites", name="marl_land", tests=tests, failures=str(failures),
                      errors=str(errors))  # fmt: skip
    ts = ET.SubElement(root, "testsuite", name=suite, tests=tests, failures=str(failures),
                       errors=str(errors), skipped="0")  # fmt: skip
    for o in outcomes:
        case = ET.SubElement(
            ts, "testcase", classname=f"expect.{o.policy}", name=str(o.expectation), time="0"
        )
        if not o.passed:
            actual = "not measured" if o.actual is None else f"{o.actual:.6g}"
            msg = f"{o.expectation.metric} = {actual}, expected {o.expectation.op} {o.expectation.value:g}"
            if o.failed:
                msg += f"; {o.failed} episode(s) failed to fly, so it cannot pass"
            ET.SubElement(case, "failure", message=msg, type="ExpectationFailed").text = msg
    for ep, why in sorted(failed_eps, key=lambda x: (x[0].variant, x[0].episode)):
        name = f"episode {ep.episode} (seed {ep.seed})"
        case = ET.SubElement(ts, "testcase", classname=f"episode.{ep.variant}", name=name,
                             time=str(ep.get("wall_time_s", 0)))  # fmt: skip
        replay = replay_command(run_dir, ep)
        if isinstance(ep, FailedEpisode):
            text = f"{why}\ntraceback: {run_dir / ep.traceback}\nreplay: {replay}"
            ET.SubElement(case, "error", message=why, type=ep.error_type).text = text
        else:
            ET.SubElement(
                case, "failure", message=why, type="EpisodeFailed"
            ).text = f"{why}\nreplay: {replay}"
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.indent(root)
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)
