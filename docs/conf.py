"""Sphinx configuration of marl_land's documentation site.

Build it (from the checkout's root, with the ``docs`` extra installed)::

    sphinx-build -W -b html docs build/docs/html

Pages are Markdown (MyST); the API reference comes from the docstrings (autodoc + napoleon) and the
command-line reference from the CLI's argparse parser (sphinx-argparse).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import marl_land  # noqa: E402  (after the checkout is on the path)

project = "marl_land"
author = "marl_land developers"
copyright = "2026, marl_land developers"  # noqa: A001  (Sphinx's name for it)
version = release = marl_land.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "sphinxarg.ext",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "**/__pycache__"]

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
# Pages include the README's set-up section, the model cards and benchmarks/README.md, whose headings were
# written for GitHub and may skip a level.
# "ref.python": a relative reference such as :mod:`.train` that two packages could mean (the first match
# is linked).
suppress_warnings = ["myst.header", "ref.python"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
# Methods inherited from Gymnasium or PettingZoo keep their own docs there (another docstring style).
autodoc_inherit_docstrings = False
autodoc_default_options = {"members": True, "show-inheritance": True}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True

html_theme = "furo"
html_title = f"marl_land {release}"


# ------------------------------------------------------------------------------------ the API reference
def _modules() -> list[tuple[str, bool]]:
    """Every module of the package, sorted (a package before its modules), and whether it is a package."""
    names = []
    for path in sorted((ROOT / "marl_land").rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        package = parts[-1] == "__init__"
        if package:
            parts = parts[:-1]
        names.append((".".join(parts), package))
    return sorted(names)


def _setup_api(app: object) -> None:
    """Register ``.. marl-land-api::``: one section with ``automodule`` per module, found at build time
    (so that the reference cannot miss a module that was added or keep one that was removed)."""
    from docutils.parsers.rst import Directive
    from docutils.statemachine import StringList

    class ApiDirective(Directive):
        has_content = False

        def run(self) -> list:
            lines: list[str] = []
            for name, package in _modules():
                lines += [f"``{name}``", "-" * (len(name) + 4), "", f".. automodule:: {name}"]
                # A package's members are its modules' (re-exported): documented there, once.
                lines += ["   :no-members:", ""] if package else [""]
            source = self.state_machine.input_lines.source(self.lineno - self.state_machine.input_offset - 1)
            self.state_machine.insert_input(StringList(lines, source), source)
            return []

    app.add_directive("marl-land-api", ApiDirective)  # type: ignore[attr-defined]


def setup(app: object) -> dict[str, bool]:
    """Sphinx's hook: the API directive."""
    _setup_api(app)
    return {"parallel_read_safe": True}
