"""The release files: one version everywhere, a valid CITATION.cff, the license the pyproject declares,
and an example workflow whose ``marl-land`` commands parse with the CLI."""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib
import yaml

import marl_land
from marl_land.cli import build_parser

REPO = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.skipif(
    not (REPO / "pyproject.toml").is_file(), reason="needs the source checkout's release files"
)


def _pyproject() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def _changelog_versions() -> list[tuple[str, str | None]]:
    """(version, date) of every ``## [x.y.z] - YYYY-MM-DD`` section, newest first ("Unreleased" left out)."""
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    return re.findall(r"^## \[(\d+\.\d+\.\d+)\](?: - (\d{4}-\d{2}-\d{2}))?\s*$", text, flags=re.M)


def test_one_version_in_pyproject_package_cli_changelog_and_citation() -> None:
    version = _pyproject()["project"]["version"]
    assert marl_land.__version__ == version
    cli = subprocess.run(
        [sys.executable, "-m", "marl_land.cli", "--version"], capture_output=True, text=True, timeout=120
    )
    assert cli.returncode == 0, cli.stderr
    assert cli.stdout.split() == ["marl_land", version]
    released = _changelog_versions()
    assert released, "CHANGELOG.md has no released version"
    assert released[0][0] == version, f"newest released section {released[0][0]}, package {version}"
    citation = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert str(citation["version"]) == version
    assert str(citation["date-released"]) == released[0][1]


def test_changelog_follows_keep_a_changelog() -> None:
    text = (REPO / "CHANGELOG.md").read_text(encoding="utf-8")
    assert text.startswith("# Changelog\n") and "keepachangelog.com" in text
    headings = re.findall(r"^## (.+)$", text, flags=re.M)
    assert headings[0] == "[Unreleased]"
    versions = [tuple(int(x) for x in v.split(".")) for v, _ in _changelog_versions()]
    assert versions == sorted(versions, reverse=True) and len(set(versions)) == len(versions)
    kinds = set(re.findall(r"^### (.+)$", text, flags=re.M))
    assert kinds <= {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}, kinds


def test_license_is_the_one_the_pyproject_declares() -> None:
    declared = _pyproject()["project"]["license"]
    assert declared == {"text": "MIT"}
    text = (REPO / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n")
    assert "Copyright (c) 2026 marl_land developers" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS"' in text


def test_citation_cites_the_software_and_the_paper() -> None:
    citation = yaml.safe_load((REPO / "CITATION.cff").read_text(encoding="utf-8"))
    assert citation["cff-version"] == "1.2.0" and citation["type"] == "software"
    assert citation["license"] == "MIT"
    (paper,) = citation["references"]
    assert (
        paper["title"] == "Autonomous Vision-based UAV Landing with Collision Avoidance using Deep Learning"
    )
    assert [a["family-names"] for a in paper["authors"]] == ["Liao", "Haridevan", "Liu", "Shan"]


def test_citation_is_valid_cff() -> None:
    cffconvert = shutil.which("cffconvert") or str(Path(sys.executable).parent / "cffconvert")
    if not Path(cffconvert).is_file():
        pytest.skip("cffconvert is not installed (the [test] extra installs it)")
    proc = subprocess.run(
        [cffconvert, "--validate", "-i", str(REPO / "CITATION.cff")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "valid" in proc.stdout


# ------------------------------------------------------------------------------------ example workflow
WORKFLOW = REPO / "examples" / "github-actions.yml"


def _run_lines() -> list[str]:
    """Every line of every ``run:`` of the workflow (comments and blank lines dropped)."""
    workflow = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    lines = []
    for job in workflow["jobs"].values():
        for step in job["steps"]:
            for line in str(step.get("run", "")).splitlines():
                line = line.split(" #", 1)[0].strip()
                if line and not line.startswith("#"):
                    lines.append(line)
    return lines


def test_workflow_installs_what_exists() -> None:
    lines = _run_lines()
    installs = [line for line in lines if line.startswith("pip install")]
    assert installs[0].startswith("pip install torch==2.13.0"), installs
    assert "pip install ." in installs, installs
    assert not [line for line in installs if re.search(r"pip install (-U )?marl[_-]land\b", line)], installs
    workflow = yaml.safe_load(WORKFLOW.read_text(encoding="utf-8"))
    steps = workflow["jobs"]["landing"]["steps"]
    assert steps[0]["uses"].startswith("actions/checkout@")


def test_every_marl_land_command_of_the_workflow_parses() -> None:
    parser = build_parser()
    commands = [line for line in _run_lines() if line.startswith("marl-land")]
    assert len(commands) >= 2, commands
    for command in commands:
        argv = shlex.split(command)[1:]
        try:
            args = parser.parse_args(argv)
        except SystemExit as err:  # argparse's error exit
            raise AssertionError(f"{command!r} does not parse (exit {err.code})") from None
        assert hasattr(args, "func"), command
