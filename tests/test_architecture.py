"""The package's shape: imports run one way, no circles, no long functions.

Layers, lowest first: ``_core``/``errors``/``_arrays`` < ``runtime`` < ``model`` <
``controller_file`` < ``design`` < ``paper`` < ``cli`` and the package itself. A module may
import its own layer or lower ones, never a higher one, and the graph of explicit imports
(function-local imports included) has no cycle. Run this file as a script to print the graph.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import fdcontrol

PACKAGE = Path(fdcontrol.__file__).resolve().parent

#: Layer of each top-level part of the package (lower numbers are lower layers).
LAYERS = {
    "fdcontrol._core": 0,
    "fdcontrol.errors": 0,
    "fdcontrol._arrays": 0,
    "fdcontrol._interop": 0,
    "fdcontrol.runtime": 1,
    "fdcontrol.model": 2,
    "fdcontrol.controller_file": 3,
    "fdcontrol.design": 4,
    "fdcontrol.paper": 5,
    "fdcontrol.plots": 5,
    "fdcontrol.cli": 6,
    "fdcontrol": 6,
}

#: Longest function body allowed (lines of code, docstring excluded).
MAX_FUNCTION_LINES = 60
#: Functions allowed to be longer, each one table that reads better whole: (module, name).
LONG_FUNCTION_EXCEPTIONS: frozenset[tuple[str, str]] = frozenset()


def module_name(path: Path) -> str:
    """``fdcontrol.model.plant`` for ``.../fdcontrol/model/plant.py``; packages by ``__init__``."""
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    """Every Python module of the installed package, by dotted name."""
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name: str, known: set[str]) -> str:
    """The module of ``name``: itself if it is one, else its longest known parent."""
    while name not in known and "." in name:
        name = name.rsplit(".", 1)[0]
    return name


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """fdcontrol modules that ``name`` imports explicitly, anywhere in its file."""
    found: set[str] = set()
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            targets = [f"{base}.{alias.name}" for alias in node.names]
            targets = [t if t in known or t == "fdcontrol._core" else base for t in targets]
        else:
            continue
        for target in targets:
            if target == "fdcontrol" or target.startswith("fdcontrol."):
                found.add(target if target == "fdcontrol._core" else _resolve(target, known))
    found.discard(name)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the fdcontrol modules it imports."""
    found = modules()
    known = set(found)
    return {name: imports_of(name, path, known) for name, path in found.items()}


def layer(name: str) -> int:
    """Layer of a module: that of its longest listed prefix."""
    while name not in LAYERS:
        name = name.rsplit(".", 1)[0]
    return LAYERS[name]


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules, or ``None``."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def function_lengths() -> list[tuple[int, str, str]]:
    """(lines of code without the docstring, module, qualified name) of every function."""
    rows = []
    for name, path in modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = node.body
            first = body[0]
            start = first.lineno
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                start = body[1].lineno if len(body) > 1 else first.end_lineno
            rows.append((node.end_lineno - start + 1, name, node.name))
    return sorted(rows, reverse=True)


def test_every_module_is_in_a_layer():
    for name in modules():
        assert layer(name) >= 0, name


def test_imports_run_one_way():
    upward = [
        f"{src} (layer {layer(src)}) imports {dst} (layer {layer(dst)})"
        for src, targets in import_graph().items()
        for dst in targets
        if layer(dst) > layer(src)
    ]
    assert upward == []


def test_no_import_cycle():
    assert find_cycle(import_graph()) is None


def test_cycle_finder_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}
    assert find_cycle(graph) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_layer_check_sees_the_subpackages():
    graph = import_graph()
    assert "fdcontrol.runtime.observer" in graph["fdcontrol.runtime"]
    assert "fdcontrol._core" in graph["fdcontrol.runtime.discrete"]
    assert any(dst.startswith("fdcontrol.design") for dst in graph["fdcontrol.paper.reproduce"])


def test_no_long_functions():
    long = [
        f"{module}.{name}: {lines} lines"
        for lines, module, name in function_lengths()
        if lines > MAX_FUNCTION_LINES and (module, name) not in LONG_FUNCTION_EXCEPTIONS
    ]
    assert long == []


def test_public_names_resolve():
    for name in fdcontrol.__all__:
        assert getattr(fdcontrol, name) is not None, name
    for name in ("load_controller", "save_controller", "CusumResult", "Simulation"):
        assert name in fdcontrol.__all__


if __name__ == "__main__":
    graph = import_graph()
    for src in sorted(graph, key=lambda m: (layer(m), m)):
        targets = ", ".join(sorted(graph[src])) or "-"
        print(f"[{layer(src)}] {src} -> {targets}")
    print("cycle:", find_cycle(graph))
    for lines, module, name in function_lengths()[:5]:
        print(f"{lines:4d} {module}.{name}")
    sys.exit(0)
