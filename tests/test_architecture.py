"""The packages' shape: imports run one way, no circles, modules of a readable size.

Layers, lowest first: ``_core``/``errors``/``_arrays``/``_statespace``/``_cpus`` < ``runtime`` <
``systems`` < ``analysis`` < ``controller_file``/``detection`` < ``synthesis`` < ``weighted``
< ``tuning`` < ``sweep``/``plots``/``fleet`` < ``cli`` (and ``fleet.cli``) and the package
itself < the railway application (``fdcontrol_railway``). A module may import its own layer
or lower ones, never a higher one, and the graph of explicit imports (function-local imports
included) has no cycle. Run this file as a script to print the graph.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import fdcontrol
import fdcontrol_railway

PACKAGE = Path(fdcontrol.__file__).resolve().parent
RAILWAY = Path(fdcontrol_railway.__file__).resolve().parent

#: Layer of each top-level part of the packages (lower numbers are lower layers).
LAYERS = {
    "fdcontrol._core": 0,
    "fdcontrol.errors": 0,
    "fdcontrol._arrays": 0,
    "fdcontrol._statespace": 0,
    "fdcontrol._cpus": 0,
    "fdcontrol.runtime": 1,
    "fdcontrol.systems": 2,
    "fdcontrol.analysis": 3,
    "fdcontrol.controller_file": 4,
    "fdcontrol.detection": 4,
    "fdcontrol.synthesis": 5,
    "fdcontrol.weighted": 6,
    "fdcontrol.tuning": 7,
    "fdcontrol.goals": 7,
    "fdcontrol.sweep": 8,
    "fdcontrol.plots": 8,
    "fdcontrol.fleet": 8,
    "fdcontrol.fleet.cli": 9,
    "fdcontrol.cli": 9,
    "fdcontrol": 9,
    "fdcontrol_railway": 10,
}

#: Longest library module (lines); the railway application's modules too.
MAX_MODULE_LINES = 800
#: Optional dependencies the library must import without (extras ``dask``, ``plots``,
#: ``fleet``).
OPTIONAL = ("distributed", "dask", "matplotlib", "pyarrow")


def module_name(path: Path) -> str:
    """``fdcontrol.systems.plant`` for ``.../fdcontrol/systems/plant.py``; packages by
    ``__init__``."""
    parts = list(path.relative_to(path_root(path)).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def path_root(path: Path) -> Path:
    """The folder that holds the package of ``path`` (fdcontrol's or the railway's)."""
    return (RAILWAY if RAILWAY in path.parents else PACKAGE).parent


def modules() -> dict[str, Path]:
    """Every Python module of the installed packages, by dotted name."""
    files = sorted(PACKAGE.rglob("*.py")) + sorted(RAILWAY.rglob("*.py"))
    return {module_name(p): p for p in files}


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
            if target.split(".")[0] in ("fdcontrol", "fdcontrol_railway"):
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
    assert "fdcontrol._core" in graph["fdcontrol.runtime.discrete_controller"]
    reproduce = graph["fdcontrol_railway.reproduce"]
    assert any(dst.startswith("fdcontrol.synthesis") for dst in reproduce)
    assert "fdcontrol_railway.vehicle" in reproduce
    assert "fdcontrol_railway.vehicle" in graph["fdcontrol_railway.reproduce"]


def test_no_long_modules():
    long = [
        f"{name}: {lines} lines"
        for name, path in modules().items()
        if (lines := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES
    ]
    assert long == []


def test_library_never_imports_the_application():
    graph = import_graph()
    upward = [
        f"{src} -> {dst}"
        for src, targets in graph.items()
        if not src.startswith("fdcontrol_railway")
        for dst in targets
        if dst.startswith("fdcontrol_railway")
    ]
    assert upward == []


def import_blocked(names: list[str], extra_path: str | None = None):
    """Import the modules ``names`` in a fresh interpreter with :data:`OPTIONAL` blocked
    (``sys.modules[name] = None``, so importing one raises ImportError)."""
    script = textwrap.dedent(
        f"""
        import importlib, sys
        for blocked in {OPTIONAL!r}:
            sys.modules[blocked] = None
        for name in {names!r}:
            importlib.import_module(name)
        print("ok")
        """
    )
    env = dict(os.environ)
    if extra_path is not None:
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [extra_path, env.get("PYTHONPATH")]))
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env)


def test_library_imports_without_the_optional_dependencies():
    """Every library module imports with distributed and matplotlib unavailable, as after
    ``pip install .`` without extras."""
    names = sorted(n for n in modules() if not n.startswith("fdcontrol_railway"))
    out = import_blocked(names)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_the_blocking_of_optional_dependencies_works(tmp_path):
    """The check above is real: a module that imports matplotlib at the top fails under it."""
    (tmp_path / "needs_matplotlib.py").write_text("import matplotlib\n")
    out = import_blocked(["needs_matplotlib"], str(tmp_path))
    assert out.returncode != 0 and "matplotlib" in out.stderr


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
    sys.exit(0)


def test_a_riccati_design_does_not_import_cvxpy():
    """The problem type lives outside the cvxpy module: the Riccati path never loads cvxpy
    (about a second to import)."""
    script = textwrap.dedent(
        """
        import sys
        import fdcontrol
        from fdcontrol.systems.examples import mass_spring
        design = fdcontrol.synthesize(mass_spring())
        print(design.diagnostics.method, "cvxpy" in sys.modules)
        """
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["riccati-regularized", "False"]
