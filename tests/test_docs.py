"""The README's and the documentation's snippets run, their internal links resolve, and the built site
lists every argument of the env and every option of the CLI.

Snippets: every fenced ``python`` block runs in a fresh interpreter, every ``bash`` / ``sh`` / ``console``
block under ``bash -e`` (``console``: the ``$ `` lines), every ``yaml`` block must parse. The blocks of one
page run in order in one scratch folder that links to the checkout's top-level files (so
``experiments/...`` and ``CITATION.cff`` resolve and outputs stay out of the checkout). A block preceded by
``<!-- snippet: skip (reason) -->`` is reported as skipped with that reason. Pages are ``README.md``,
``docs/**/*.md`` and every file those pages ``{include}``.
"""

from __future__ import annotations

import argparse
import inspect
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
SKIP = re.compile(r"^<!--\s*snippet:\s*skip\s*\((?P<reason>[^)]+)\)\s*-->\s*$")
FENCE = re.compile(r"^(?P<fence>`{3,}|~{3,})(?P<info>[^`]*)$")
INCLUDE = re.compile(r"^```\{(?:include|literalinclude)\}\s+(?P<path>\S+)\s*$")
RUN_LANGUAGES = {"python", "bash", "sh", "console", "yaml"}
# Scratch folders do not link these: outputs, caches and environments of the checkout.
NOT_LINKED = {".git", "runs", "data", "build", "dist", ".pytest_cache", ".ruff_cache", ".hypothesis"}
SNIPPET_TIMEOUT_S = 600

pytestmark = pytest.mark.skipif(not DOCS.is_dir(), reason="needs the source checkout's docs/")


@dataclass(frozen=True)
class Snippet:
    """One fenced block of a Markdown page."""

    page: Path
    line: int
    language: str
    code: str
    skip: str | None

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"


def markdown_pages() -> list[Path]:
    """README.md, docs/**/*.md and the Markdown files they include (each once)."""
    pages = [REPO / "README.md", *sorted(DOCS.rglob("*.md"))]
    pages = [p for p in pages if "_build" not in p.parts]
    seen: set[Path] = set()
    ordered: list[Path] = []
    while pages:
        page = pages.pop(0).resolve()
        if page in seen:
            continue
        seen.add(page)
        ordered.append(page)
        for line in page.read_text(encoding="utf-8").splitlines():
            match = INCLUDE.match(line.strip())
            if match and match["path"].endswith(".md"):
                pages.append((page.parent / match["path"]).resolve())
    return ordered


def snippets(page: Path) -> list[Snippet]:
    """The fenced blocks of ``page`` with their language and skip marker."""
    found: list[Snippet] = []
    lines = page.read_text(encoding="utf-8").splitlines()
    i = 0
    while i < len(lines):
        match = FENCE.match(lines[i].strip())
        if not match:
            i += 1
            continue
        fence, info = match["fence"], match["info"].strip()
        start = i
        body: list[str] = []
        i += 1
        while i < len(lines) and lines[i].strip() != fence:
            body.append(lines[i])
            i += 1
        i += 1
        indent = len(lines[start]) - len(lines[start].lstrip())
        code = "\n".join(line[indent:] for line in body) + "\n"
        before = [line.strip() for line in lines[:start] if line.strip()]
        marker = SKIP.match(before[-1]) if before else None
        language = info.split()[0].lower() if info else ""
        found.append(Snippet(page, start + 1, language, code, marker["reason"].strip() if marker else None))
    return found


ALL = [s for page in markdown_pages() for s in snippets(page)]
RUNNABLE = [s for s in ALL if s.language in RUN_LANGUAGES]


def test_snippets_were_found() -> None:
    languages = {s.language for s in RUNNABLE}
    assert {"python", "bash", "yaml"} <= languages, languages
    pages = {s.page for s in RUNNABLE}
    assert REPO / "README.md" in pages
    assert sum(s.skip is None for s in RUNNABLE if s.language != "yaml") >= 15


def test_skips_are_few_and_give_a_reason() -> None:
    skipped = [s for s in RUNNABLE if s.skip is not None]
    assert all(len(s.skip) >= 10 for s in skipped), [s.id for s in skipped]
    assert len(skipped) <= len(RUNNABLE) // 3, [s.id for s in skipped]


def test_skip_markers_stand_before_a_block() -> None:
    """A marker that is not followed by a fenced block (a typo, a moved block) skips nothing: an error."""
    for page in markdown_pages():
        lines = page.read_text(encoding="utf-8").splitlines()
        for n, line in enumerate(lines):
            if "snippet:" in line and line.strip().startswith("<!--"):
                assert SKIP.match(line.strip()), f"{page}:{n + 1}: malformed marker {line!r}"
                rest = [x.strip() for x in lines[n + 1 :] if x.strip()]
                assert rest and FENCE.match(rest[0]), f"{page}:{n + 1}: marker not followed by a block"


_SCRATCH: dict[Path, Path] = {}


def _scratch(page: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The page's scratch folder: links to the checkout's top-level entries (outputs excluded)."""
    if page not in _SCRATCH:
        folder = tmp_path_factory.mktemp("snippets")
        for entry in REPO.iterdir():
            if entry.name in NOT_LINKED or entry.name.startswith(".venv"):
                continue
            (folder / entry.name).symlink_to(entry, target_is_directory=entry.is_dir())
        _SCRATCH[page] = folder
    return _SCRATCH[page]


def _environment() -> dict[str, str]:
    env = {**os.environ}
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    env.setdefault("MARL_LAND_NO_VIDEO", "1")
    env["MPLBACKEND"] = "Agg"
    return env


def _console_commands(code: str) -> str:
    commands = [line[2:] for line in code.splitlines() if line.startswith("$ ")]
    assert commands, "a console block without `$ ` lines"
    return "\n".join(commands) + "\n"


@pytest.mark.slow
@pytest.mark.parametrize("snippet", RUNNABLE, ids=[s.id for s in RUNNABLE])
def test_snippet_runs(snippet: Snippet, tmp_path_factory: pytest.TempPathFactory) -> None:
    if snippet.skip is not None:
        pytest.skip(f"marked in the Markdown: {snippet.skip}")
    if snippet.language == "yaml":
        assert yaml.safe_load(snippet.code) is not None
        return
    cwd = _scratch(snippet.page, tmp_path_factory)
    if snippet.language == "python":
        argv = [sys.executable, "-c", snippet.code]
    else:
        code = _console_commands(snippet.code) if snippet.language == "console" else snippet.code
        bash = shutil.which("bash")
        assert bash is not None
        argv = [bash, "-e", "-o", "pipefail", "-c", code]
    proc = subprocess.run(
        argv, cwd=cwd, env=_environment(), capture_output=True, text=True, timeout=SNIPPET_TIMEOUT_S
    )
    assert proc.returncode == 0, (
        f"{snippet.id} exited {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    )


# ------------------------------------------------------------------------------------------------ links
LINK = re.compile(r"!?\[[^\]]*\]\((?P<target><[^>]+>|[^)\s]+)(?:\s+\"[^\"]*\")?\)")


def _without_code(text: str) -> str:
    """The page with fenced blocks and inline code removed (links there are not links)."""
    out, fenced = [], None
    for line in text.splitlines():
        match = FENCE.match(line.strip())
        if fenced is None and match:
            fenced = match["fence"]
            continue
        if fenced is not None:
            if line.strip() == fenced:
                fenced = None
            continue
        out.append(re.sub(r"`[^`]*`", "", line))
    return "\n".join(out)


def _anchors(page: Path) -> set[str]:
    """GitHub-style heading anchors of a Markdown page."""
    anchors = set()
    for line in _without_code(page.read_text(encoding="utf-8")).splitlines():
        if line.startswith("#"):
            title = line.lstrip("#").strip().lower()
            anchors.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return anchors


LINK_PAGES = [p for p in markdown_pages() if p.is_relative_to(REPO)]


@pytest.mark.parametrize("page", LINK_PAGES, ids=[str(p.relative_to(REPO)) for p in LINK_PAGES])
def test_internal_links_resolve(page: Path) -> None:
    text = page.read_text(encoding="utf-8")
    broken = []
    for match in LINK.finditer(_without_code(text)):
        target = match["target"].strip("<>")
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("//"):
            continue  # an external URL (mailto:, https:)
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f"{target}: no such file")
        elif anchor and file.suffix == ".md" and anchor.lower() not in _anchors(file):
            broken.append(f"{target}: no heading #{anchor}")
    assert not broken, f"{page.relative_to(REPO)}: {broken}"


def test_include_directives_resolve() -> None:
    """Every ``{include}`` / ``{literalinclude}`` of the docs names a file, and start/end markers exist."""
    for page in sorted(DOCS.rglob("*.md")):
        lines = page.read_text(encoding="utf-8").splitlines()
        for n, line in enumerate(lines):
            match = INCLUDE.match(line.strip())
            if not match:
                continue
            target = (page.parent / match["path"]).resolve()
            assert target.is_file(), f"{page}:{n + 1}: {match['path']} not found"
            text = target.read_text(encoding="utf-8")
            for option in lines[n + 1 :]:
                if not option.startswith(":"):
                    break
                key, _, value = option[1:].partition(":")
                if key in ("start-after", "end-before"):
                    marker = value.strip().strip('"')
                    assert marker in text, f"{page}:{n + 1}: {key} {marker!r} not in {match['path']}"


def test_toctree_names_every_page_and_the_architecture() -> None:
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    entries = set(re.findall(r"^([\w/\-]+)$", index, flags=re.M))
    pages = {str(p.relative_to(DOCS).with_suffix("")) for p in DOCS.rglob("*.md") if p.name != "index.md"}
    pages |= {str(p.relative_to(DOCS).with_suffix("")) for p in DOCS.rglob("*.rst")}
    assert pages - {"architecture"} <= entries, pages - entries
    assert "architecture" in entries


# ------------------------------------------------------------------------------------------- the site
def _site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The built HTML site: ``MARL_LAND_DOCS_HTML`` (what .ci/run built with -W), else built here."""
    given = os.environ.get("MARL_LAND_DOCS_HTML")
    if given:
        return Path(given)
    pytest.importorskip("sphinx", reason="the docs extra (pip install -e '.[docs]') builds the site")
    pytest.importorskip("myst_parser", reason="the docs extra (pip install -e '.[docs]') builds the site")
    pytest.importorskip("sphinxarg", reason="the docs extra (pip install -e '.[docs]') builds the site")
    pytest.importorskip("furo", reason="the docs extra (pip install -e '.[docs]') builds the site")
    if not (DOCS / "architecture.md").is_file():
        pytest.skip("docs/architecture.md (named by the toctree) is not written yet")
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(DOCS), str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-5000:]
    return out


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _site(tmp_path_factory)


@pytest.mark.slow
def test_env_page_lists_every_argument(site: Path) -> None:
    from marl_land.envs.landing import LandingEnv

    html = (site / "environment.html").read_text(encoding="utf-8")
    arguments = [name for name in inspect.signature(LandingEnv.__init__).parameters if name != "self"]
    # world, scenario, reward, max_cycles, render_mode, render_cameras, oracle_bbox
    assert len(arguments) >= 7
    missing = [name for name in arguments if f'<span class="n"><span class="pre">{name}</span>' not in html]
    assert not missing, missing


def _options(parser: argparse.ArgumentParser, prefix: str = "") -> list[tuple[str, str]]:
    """(command path, option string) for every option of every (sub)command."""
    found = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found += [(f"{prefix} {name}".strip(), "")]
                found += _options(sub, f"{prefix} {name}".strip())
        elif not isinstance(action, argparse._HelpAction):  # sphinx-argparse leaves -h/--help out
            found += [(prefix, option) for option in action.option_strings]
    return found


@pytest.mark.slow
def test_cli_page_lists_every_command_and_option(site: Path) -> None:
    from marl_land.cli import build_parser

    html = (site / "cli.html").read_text(encoding="utf-8")
    options = _options(build_parser())
    assert len(options) > 40
    missing = []
    for command, option in options:
        if option and option not in html:
            missing.append(f"{command} {option}")
        anchor = "marl-land-" + command.replace(" ", "-").replace("_", "-")
        if not option and f'id="{anchor}"' not in html:
            missing.append(command)
    assert not missing, missing
