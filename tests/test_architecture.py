"""The shape of the house: which room may import which, no import cycles, and modules small enough to read.

Read from the source with `ast` (nothing is imported), so a lazy import inside a function counts as much as
one at the top of a file: a cycle hidden in a function body is still a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("evil", "pipeline", "app")
MAX_CORE_LINES = 350
MAX_MAKE_TRAIN_LINES = 80


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def project_modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in PACKAGES for p in sorted((REPO / pkg).rglob("*.py"))}


def imported_modules(path: Path, modules: dict[str, Path]) -> set[str]:
    """Project modules that `path` imports anywhere in its body. `from a import b` names the module `a.b` when
    that is a module of its own, else the package `a`; relative imports are resolved against `path`'s package."""
    this = module_name(path)
    package = this if path.name == "__init__.py" else this.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
        else:
            continue
        for name in names:
            # The longest prefix that is a project module (`import evil.envs.gridworld as g` -> that module).
            parts = name.split(".")
            for n in range(len(parts), 0, -1):
                candidate = ".".join(parts[:n])
                if candidate in modules:
                    if candidate != this:
                        found.add(candidate)
                    break
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    modules = project_modules()
    return {name: imported_modules(path, modules) for name, path in modules.items()}


def room(module: str) -> str:
    return module.split(".")[0]


def test_the_graph_sees_imports(graph):
    # Guards the test itself: a parser that found nothing would pass every rule below.
    assert "evil.ppo" in graph["evil.es"]
    assert any(room(m) == "evil" for m in graph["pipeline.experts"])


@pytest.mark.parametrize(
    ("source", "forbidden"),
    [("evil", "pipeline"), ("evil", "app"), ("app", "pipeline")],
)
def test_rooms_import_only_downstream(graph, source, forbidden):
    bad = sorted(
        f"{m} -> {t}" for m, targets in graph.items() if room(m) == source for t in targets if room(t) == forbidden
    )
    assert not bad, f"{source}/ must not import {forbidden}/: {bad}"


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), each a list of module names."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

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
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_two_modules_import_each_other(graph):
    assert not cycles(graph), f"import cycles (directly or through others): {cycles(graph)}"


def test_core_modules_are_small():
    long = {
        str(p.relative_to(REPO)): n
        for p in sorted((REPO / "evil").rglob("*.py"))
        if (n := len(p.read_text().splitlines())) > MAX_CORE_LINES
    }
    assert not long, f"modules in evil/ over {MAX_CORE_LINES} lines: {long}"


def test_make_train_is_short():
    tree = ast.parse((REPO / "evil" / "ppo.py").read_text())
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "make_train")
    length = fn.end_lineno - fn.lineno + 1  # nested functions included
    assert length < MAX_MAKE_TRAIN_LINES, f"make_train is {length} lines"


def test_every_test_the_fault_table_names_exists():
    """tests/README.md's fault table names a test per row (`tests/x.py::name`, further ones of the same file as
    `::name`): each must be a test function of that file, so a renamed or removed test cannot leave a row unproven."""
    import re

    missing, named = [], 0
    for line in (REPO / "tests" / "README.md").read_text().splitlines():
        path = None
        for m in re.finditer(r"(tests/[\w/]+\.py)?::(\w+)", line):
            path = m.group(1) or path
            if path is None:
                continue
            tree = ast.parse((REPO / path).read_text())
            defined = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
            named += 1
            if m.group(2) not in defined:
                missing.append(f"{path}::{m.group(2)}")
    assert named > 50 and not missing, missing
