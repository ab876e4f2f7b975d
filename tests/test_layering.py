"""The one-way data flow of docs/architecture.md, checked on the imports of every module.

Imports are read with :mod:`ast` (nothing is imported), function-local ones included: a cycle or a
forbidden edge hidden inside a function still runs the moment that function does.
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "marl_land"

# The layers above every library layer: training, benchmarks, the Tello twin and the command line compose
# the layers below them and are imported by nothing below.
ABOVE = ("marl_land.runner", "marl_land.baseline", "marl_land.bench", "marl_land.tello", "marl_land.cli")

# package folder -> imports it must never make
FORBIDDEN = {
    "sim": ("marl_land.perception", "marl_land.detection", "marl_land.policies", "marl_land.envs", *ABOVE),
    "perception": ("marl_land.sim", "marl_land.envs", "marl_land.policies", "pybullet", *ABOVE),
    "policies": ("marl_land.sim", "marl_land.envs", "pybullet", *ABOVE),
    "detection": ("marl_land.sim", "marl_land.envs", "marl_land.policies", "pybullet", *ABOVE),
    # The environment simulates and senses; deciding is the policies' (a runner or a learner composes both).
    "envs": ("marl_land.policies", *ABOVE),
    # The specs are data: they validate the files and know no layer that reads them.
    "config": (
        "marl_land.sim",
        "marl_land.perception",
        "marl_land.detection",
        "marl_land.policies",
        "marl_land.envs",
        "pybullet",
        *ABOVE,
    ),
    # The runner flies experiments; training, benchmarks, the twin and the CLI sit on top of it.
    "runner": ("marl_land.baseline", "marl_land.bench", "marl_land.tello", "marl_land.cli"),
    "baseline": ("marl_land.bench", "marl_land.tello", "marl_land.cli"),
    "bench": ("marl_land.baseline", "marl_land.tello", "marl_land.cli"),
    "tello": ("marl_land.baseline", "marl_land.bench", "marl_land.cli"),
}


# Data generation renders in the simulator by design; the detector at run time never imports it.
EXEMPT = {"detection/dataset.py"}

# Module -> modules it must not import, directly or through any chain of imports.
NEVER_REACHES = {
    "marl_land.config": ("marl_land.runner",),
    # The environment's core (the PettingZoo env and its sensors) never reaches a policy.
    "marl_land.envs.landing": ("marl_land.policies",),
    "marl_land.envs.sensors": ("marl_land.policies",),
    # Inference must not import training (torch's optimisers, SB3's trainers, the training data).
    "marl_land.detection.detector": ("marl_land.detection.train", "marl_land.baseline.train"),
    **{
        f"marl_land.policies.{f.stem}": ("marl_land.detection.train", "marl_land.baseline.train")
        for f in sorted((PACKAGE / "policies").glob("*.py"))
        if f.stem != "__init__"
    },
    "marl_land.policies": ("marl_land.detection.train", "marl_land.baseline.train"),
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _import_statements(path: Path, name: str) -> list[tuple[str, str | None]]:
    """Every ``import`` / ``from ... import`` in ``path`` (module ``name``), function-local ones included, as
    ``(module, None)`` for ``import module`` and ``(module, name)`` for ``from module import name``; relative
    modules are resolved to absolute ones."""
    found: list[tuple[str, str | None]] = []
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found += [(alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            found += [(module, alias.name) for alias in node.names]
    return found


def _imports(path: Path) -> set[str]:
    """The modules ``path`` imports from (``from X import y``: ``X``), as the folder rules read them."""
    return {module for module, _ in _import_statements(path, _module_name(path))}


@cache
def _graph() -> dict[str, frozenset[str]]:
    """marl_land's module import graph: module -> the marl_land modules it imports (a package's
    ``__init__`` is the package's module; ``from pkg import name`` is an edge to ``pkg.name`` if that is a
    module, else to ``pkg``)."""
    modules = _modules()

    def owner(dotted: str) -> str | None:
        while dotted and dotted not in modules:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    graph = {}
    for name, path in modules.items():
        targets = set()
        for module, imported in _import_statements(path, name):
            if module.split(".")[0] != "marl_land":
                continue
            full = f"{module}.{imported}" if imported else module
            targets.add(full if full in modules else owner(module))
        graph[name] = frozenset(t for t in targets if t is not None and t != name)
    return graph


def _cycles(graph: dict[str, frozenset[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each as one closed path."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_closed_path(graph, c) for c in components]


def _closed_path(graph: dict[str, frozenset[str]], component: set[str]) -> list[str]:
    """One cycle through the component's first module, as ``[a, b, ..., a]`` (breadth-first: shortest)."""
    start = min(component)
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & component):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start} in {sorted(component)}")


def _reaches(graph: dict[str, frozenset[str]], source: str) -> dict[str, str]:
    """Every module ``source`` imports directly or transitively -> the module that imports it on the way."""
    via: dict[str, str] = {}
    frontier = [source]
    while frontier:
        v = frontier.pop()
        for w in sorted(graph[v]):
            if w not in via and w != source:
                via[w] = v
                frontier.append(w)
    return via


def _chain(via: dict[str, str], source: str, target: str) -> str:
    path = [target]
    while path[-1] != source:
        path.append(via[path[-1]])
    return " -> ".join(reversed(path))


@pytest.mark.parametrize("folder", sorted(FORBIDDEN))
def test_layer_does_not_import_what_it_must_not(folder):
    files = [f for f in sorted((PACKAGE / folder).rglob("*.py")) if str(f.relative_to(PACKAGE)) not in EXEMPT]
    assert files, f"marl_land/{folder}/ has no module: a rule for a folder that is gone (renamed?)"
    bad = [
        f"{f.relative_to(PACKAGE)} imports {name}"
        for f in files
        for name in sorted(_imports(f))
        if any(name == banned or name.startswith(banned + ".") for banned in FORBIDDEN[folder])
    ]
    assert not bad, bad


@pytest.mark.slow
def test_no_import_cycles_between_modules():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


@pytest.mark.parametrize("source", sorted(NEVER_REACHES))
def test_module_never_reaches_what_it_must_not(source):
    graph = _graph()
    assert source in graph, f"{source}: no such module (update NEVER_REACHES)"
    via = _reaches(graph, source)
    bad = [_chain(via, source, target) for target in NEVER_REACHES[source] if target in via]
    assert not bad, bad


def test_the_checks_see_cycles_and_chains():
    # The graph helpers on a made-up graph: a test of the guard itself, so that a silent bug in it cannot
    # pass every real check above.
    graph = {
        "a": frozenset({"b"}),
        "b": frozenset({"c", "d"}),
        "c": frozenset({"a"}),
        "d": frozenset(),
        "e": frozenset({"e2"}),
        "e2": frozenset({"e"}),
    }
    assert sorted(_cycles(graph)) == [["a", "b", "c", "a"], ["e", "e2", "e"]]
    via = _reaches(graph, "a")
    assert set(via) == {"b", "c", "d"} and _chain(via, "a", "d") == "a -> b -> d"
    assert _cycles({"a": frozenset({"b"}), "b": frozenset()}) == []


def test_the_graph_sees_function_local_and_relative_imports(tmp_path):
    source = tmp_path / "marl_land" / "pkg" / "mod.py"
    source.parent.mkdir(parents=True)
    source.write_text(
        "import os\nfrom . import sibling\nfrom .. import config\n"
        "def f():\n    from marl_land.runner.run import run_experiment\n",
        encoding="utf-8",
    )
    found = _import_statements(source, "marl_land.pkg.mod")
    assert set(found) == {
        ("os", None),
        ("marl_land.pkg", "sibling"),
        ("marl_land", "config"),
        ("marl_land.runner.run", "run_experiment"),
    }


MAX_LINES = 600


def test_a_module_over_600_lines_says_why_in_its_docstring():
    """Small modules with one job: a longer one carries a ``Size:`` paragraph saying why it is one module."""
    unexplained = []
    for f in sorted(PACKAGE.rglob("*.py")):
        lines = f.read_text(encoding="utf-8").count("\n")
        doc = ast.get_docstring(ast.parse(f.read_text(encoding="utf-8"))) or ""
        if lines > MAX_LINES and not any(line.startswith("Size: ") for line in doc.splitlines()):
            unexplained.append(f"{f.relative_to(ROOT)} ({lines} lines)")
    assert not unexplained, "over 600 lines without a 'Size:' reason: " + ", ".join(unexplained)
