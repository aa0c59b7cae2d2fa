"""The packages' import graph, read from the source: no module imports itself back through
others (no cycle), and the layers run one way: ``server`` over ``model`` and ``assist``,
both over ``opticalflow``; ``scenes`` (the synthetic videos) under ``model`` and ``server``
(issue 18). Function-level imports count: a lazy import is still a dependency."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("server", "assist", "model", "opticalflow", "scenes")
ALLOWED = {  # package -> the other project packages it may import
    "server": {"model", "assist", "opticalflow", "scenes"},
    "model": {"opticalflow", "scenes"},
    "assist": {"opticalflow"},
    "opticalflow": set(),
    "scenes": set(),
}


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            found[".".join(parts)] = path
    return found


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (``from a.b import c`` names ``a.b.c`` when
    that is a module, else ``a.b``)."""
    modules = _modules()

    def known(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for name, path in modules.items():
        deps: set[str] = set()
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [f"{base}.{alias.name}" for alias in node.names] or [base]
            else:
                continue
            deps.update(m for m in map(known, targets) if m is not None and m != name)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules, or ``None`` (depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = 1
        path.append(module)
        for dep in sorted(graph[module]):
            if state.get(dep) == 1:
                return path[path.index(dep) :] + [dep]
            if dep not in state and (found := visit(dep)):
                return found
        path.pop()
        state[module] = 2
        return None

    for module in sorted(graph):
        if module not in state and (found := visit(module)):
            return found
    return None


def test_the_graph_sees_known_imports() -> None:
    graph = _graph()
    assert "opticalflow.fields" in graph["assist.track"]
    assert "scenes.render" in graph["scenes.gentle"]


def test_no_import_cycle() -> None:
    assert _cycle(_graph()) is None


def test_a_cycle_is_found() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_layers_run_one_way() -> None:
    wrong = sorted(
        f"{module} imports {dep}"
        for module, deps in _graph().items()
        for dep in deps
        if (a := module.split(".")[0]) != (b := dep.split(".")[0]) and b not in ALLOWED[a]
    )
    assert wrong == []
