"""Layers point down: no import circle, no library module importing the package face or the
CLI, and no lower layer importing a higher one (read from the source with ``ast``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "eeso"

#: Layers from the bottom; a module may import only its own layer and those below it at
#: module level. ``eeso`` itself (the package face) and ``eeso.cli`` sit on top.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("_rows", "_types", "_jit", "_version", "_constants", "_io", "_user", "_startup", "model"),
    ("references", "disturbances", "observers", "controllers", "plants"),
    ("scenario",),
    ("sim", "metrics"),
    ("embedded", "analysis", "export", "sweep", "response", "plotting", "api"),
    ("bench", "gym", "ros", "reproduce", "explore", "plants.mujoco", "plants.mjcf"),
    ("cli", "__main__"),
)
#: Lazy imports allowed to point up (inside a function): name -> what it may import.
LAZY_UP = {"eeso.sim.result": ("eeso.plotting",)}


def _modules() -> dict[str, Path]:
    out = {}
    for p in SRC.rglob("*.py"):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


MODULES = _modules()


def _imports(name: str, lazy: bool) -> set[str]:
    """Modules ``name`` imports (module level, or with ``lazy`` inside functions too);
    ``TYPE_CHECKING`` blocks are skipped."""
    path = MODULES[name]
    out: set[str] = set()

    def visit(node: ast.AST, in_function: bool) -> None:
        for ch in ast.iter_child_nodes(node):
            if isinstance(ch, ast.If) and "TYPE_CHECKING" in ast.unparse(ch.test):
                continue
            inner = in_function or isinstance(ch, ast.FunctionDef | ast.AsyncFunctionDef)
            take = inner if lazy else not inner
            if isinstance(ch, ast.Import) and take:
                out.update(a.name for a in ch.names if a.name.split(".")[0] == "eeso")
            elif isinstance(ch, ast.ImportFrom) and take and not ch.level:
                mod = ch.module or ""
                if mod.split(".")[0] == "eeso":
                    subs = [f"{mod}.{a.name}" for a in ch.names if f"{mod}.{a.name}" in MODULES]
                    out.update(subs)
                    if len(subs) < len(ch.names):
                        out.add(mod)
            visit(ch, inner)

    visit(ast.parse(path.read_text()), False)
    return out


def _layer(name: str) -> int:
    if name == "eeso":
        return len(LAYERS)
    parts = name.split(".")[1:]
    for depth in (2, 1):  # a module's own entry (plants.mujoco) before its package's
        for i, layer in enumerate(LAYERS):
            if ".".join(parts[:depth]) in layer and len(parts) >= depth:
                return i
    raise AssertionError(f"{name}: put its package in a layer of LAYERS")


def test_every_module_has_a_layer() -> None:
    for name in MODULES:
        _layer(name)


def test_no_import_circle() -> None:
    graph = {n: {d for d in _imports(n, False) if d in MODULES and d != n} for n in MODULES}
    state: dict[str, int] = {}
    path: list[str] = []

    def walk(v: str) -> None:
        state[v] = 1
        path.append(v)
        for w in sorted(graph[v]):
            if state.get(w) == 1:
                cycle = path[path.index(w) :] + [w]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if w not in state:
                walk(w)
        path.pop()
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            walk(v)


def test_no_import_circle_with_the_imports_inside_functions() -> None:
    graph = {
        n: {
            d for d in _imports(n, False) | _imports(n, True)
            if d in MODULES and d != n and not any(d.startswith(a) for a in LAZY_UP.get(n, ()))
        }
        for n in MODULES
    }  # fmt: skip
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles = set()

    def strong(v: str) -> None:  # Tarjan: the strongly connected parts of the graph
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = {stack.pop()}
            while v not in part:
                part.add(stack.pop())
            if len(part) > 1:
                circles.add(frozenset(part))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    assert not circles, sorted(map(sorted, circles))


@pytest.mark.parametrize("lazy", [False, True])
def test_no_library_module_imports_the_face_or_the_cli(lazy: bool) -> None:
    bad = []
    for name in MODULES:
        if name == "eeso" or _layer(name) == len(LAYERS) - 1:
            continue
        for dep in _imports(name, lazy):
            if dep == "eeso" or dep.startswith("eeso.cli"):
                bad.append(f"{name} imports {dep}")
    assert not bad, bad


def test_layers_point_down() -> None:
    bad = []
    for name in MODULES:
        for dep in _imports(name, False) | _imports(name, True):
            if dep not in MODULES or dep == "eeso":
                continue
            lazy_ok = any(dep.startswith(a) for a in LAZY_UP.get(name, ()))
            if _layer(dep) > _layer(name) and not lazy_ok:
                bad.append(f"{name} (layer {_layer(name)}) imports {dep} (layer {_layer(dep)})")
    assert not bad, "\n".join(bad)


def test_the_reader_sees_imports() -> None:
    """The import reader is not blind: module-level and lazy imports both show."""
    assert "eeso.sim.kernels" in _imports("eeso.sim.loop", False)
    assert any(d.startswith("eeso.plotting") for d in _imports("eeso.sim.result", True))
    assert not any(d.startswith("eeso.plotting") for d in _imports("eeso.sim.result", False))
