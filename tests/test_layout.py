"""The package's shape (docs/ARCHITECTURE.md): no import cycles, and a module knows only what is below it.

Imports are read from the source (module-level and deferred ones inside functions; imports
under ``if TYPE_CHECKING:`` are annotations only and do not count).
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

import utm_toolkit

ROOT = Path(utm_toolkit.__file__).parent

#: Rank of each part of the package: a part may import only parts of lower rank (and itself).
#: ``<root>`` is the package ``__init__`` (its version and lazy export table).
#: ``io`` (the input/output layer) sits just above the errors: every part reads through it.
#: ``_registry`` (the one registry type of the extension points) sits on ``_plugins`` (safe
#: entry-point loading) and the errors, below every part that keeps a registry.
RANKS = {
    "errors": 0, "_version": 0, "_plugins": 0, "_lazy": 0, "_numba": 0,
    "io": 1, "options": 1, "_registry": 1,
    "<root>": 2, "geometry": 2, "dynamics": 2,
    "planners": 3, "control": 3,
    "sim": 4,
    "viz": 5, "compare": 5,
    "paper": 6, "traffic": 6,
    "studies": 7,
    "cli": 8,
    "demo": 9,
}


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = list(p.relative_to(ROOT.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_pkg else parts)] = (p, is_pkg)
    return out


def _targets(mod: str, is_pkg: bool, node: ast.ImportFrom, mods: dict) -> set[str]:
    if node.level:
        base = mod.split(".") if is_pkg else mod.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    # `from . import sub` needs the submodule, not the package's other names.
    subs = {f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods}
    if len(subs) < len(node.names):
        while target and target not in mods:
            target = target.rpartition(".")[0]
        if target:
            subs.add(target)
    return subs


def _imports(tree: ast.Module) -> list[ast.Import | ast.ImportFrom]:
    """Every import statement, at any depth, except those under ``if TYPE_CHECKING:``."""
    typing_only: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            typing_only |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return [n for n in ast.walk(tree)
            if isinstance(n, ast.Import | ast.ImportFrom) and id(n) not in typing_only]


def _import_graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, (p, is_pkg) in mods.items():
        for node in _imports(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom):
                graph[m] |= _targets(m, is_pkg, node, mods)
            else:
                graph[m] |= {a.name for a in node.names if a.name in mods}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def strong(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def _part(mod: str) -> str:
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else "<root>"


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return _import_graph()


def test_the_graph_sees_deferred_imports(graph: dict[str, set[str]]) -> None:
    # imports inside functions count: the CLI loads worlds inside its handlers
    assert "utm_toolkit.geometry.loaders" in graph["utm_toolkit.cli.world"]
    # imports under TYPE_CHECKING do not: ompl_log names ComparisonResult only in annotations
    assert "utm_toolkit.compare.results" not in graph["utm_toolkit.compare.ompl_log"]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycles(graph: dict[str, set[str]]) -> None:
    assert _cycles(graph) == []


def test_every_part_imports_only_what_is_below_it(graph: dict[str, set[str]]) -> None:
    bad = sorted(
        f"{a} -> {b}" for a, targets in graph.items() for b in targets
        if _part(a) != _part(b) and RANKS[_part(b)] >= RANKS[_part(a)]
    )
    assert bad == []


def test_every_part_has_a_rank(graph: dict[str, set[str]]) -> None:
    assert {_part(m) for m in graph} <= set(RANKS)


def test_world_does_not_know_its_loaders(graph: dict[str, set[str]]) -> None:
    below = {"utm_toolkit.geometry.world", "utm_toolkit.geometry.building",
             "utm_toolkit.geometry.grid", "utm_toolkit.geometry.raster"}
    for m in below:
        assert not any(t.startswith("utm_toolkit.geometry.loaders") for t in graph[m]), m


def test_console_script_and_module_entry() -> None:
    # the `utm` console script (utm_toolkit.cli:entry) and `python -m utm_toolkit.cli`
    script = Path(sys.executable).parent / "utm"
    commands = [[sys.executable, "-m", "utm_toolkit.cli"]]
    if script.exists():
        commands.append([str(script)])
    for cmd in commands:
        r = subprocess.run([*cmd, "--help"], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        listed = re.findall(r"^    (\S+)", r.stdout, flags=re.M)
        assert listed == ["plan", "planners", "reproduce-paper", "world", "regulations",
                          "constraints", "compare", "simulate", "vehicle", "view", "traffic", "network",
                          "sweep"], cmd
