"""Imports go one way: core < urdf < sim < ctrl | viz | ident < hw < emu < lab < gym < armlaws, with no cycle and
no import hidden in a function.

The source of every module is read with ``ast`` (nothing is imported), so the rule covers code
paths no test executes.

- ``core`` (errors, settings fields, registries, file I/O, size caps, process hygiene) is the
  bottom: it imports no other layer, and every layer may import it.
- A module may import its own layer and the layers below it; ``ctrl``, ``viz`` and ``ident`` are
  siblings that never import each other (Drake keeps controllers and simulator apart the same way).
- ``hw`` (the hardware layer: device, protocol, drivers, supervisor, runtime) imports no emulator
  and no experiment code, so an arm can be driven without the lab; ``emu`` (the emulators) sits
  above it and below ``lab``, which wires experiments to both.
- A first-party import inside a function is refused: it is how a cycle gets hidden. Registries
  load their entries by name through ``importlib`` instead.
- An import of a heavy optional third-party package inside a function is allowed (it keeps
  ``import armlaws.ctrl`` light) when a comment on that line, or the line above, says why.
- The module-level import graph has no cycle.
- ``armlaws`` itself (``api/__init__.py``, the front door) sits on top: it names the public
  objects by module path and imports them lazily; no module of a layer imports it (they import
  exact modules), except to reach a sub-package (``from armlaws import urdf``).
"""

from __future__ import annotations

import ast
import functools

import pytest
from helpers import FRONT, LAYERS, ROOT, modules

SIBLINGS = {frozenset({"ctrl", "viz"}), frozenset({"ctrl", "ident"}), frozenset({"viz", "ident"})}
# Heavy or optional third-party packages that may be imported inside a function.
LAZY_THIRD_PARTY = {"control", "slycot", "meshcat", "zmq", "umsgpack", "pinocchio.visualize", "matplotlib", "PIL",
                    "dask", "distributed", "playwright", "pyarrow", "tqdm", "yourdfpy", "scipy",
                    "pandas",  # the frames extra (armlaws.lab.result_tables)
                    "qpsolvers",  # with scipy.sparse: mpc-qp only, not every command's start-up
                    "importlib.metadata"}  # stdlib, but 30 ms: the front door's __version__ only


def _imports(tree: ast.Module, module: str, is_package: bool):
    """(node, imported module, inside a function, expanded) for every import of ``tree``;
    ``expanded`` marks ``X.name`` of ``from X import name`` (it may name a module)."""

    def absolute(node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = module.split(".")
        base = base if is_package else base[:-1]
        base = base[: len(base) - node.level + 1]
        return ".".join(base + ([node.module] if node.module else []))

    def walk(node, in_function):
        for child in ast.iter_child_nodes(node):
            inside = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            if isinstance(child, ast.Import):
                for alias in child.names:
                    yield child, alias.name, in_function, False
            elif isinstance(child, ast.ImportFrom):
                target = absolute(child)
                yield child, target, in_function, False
                for alias in child.names:  # from armlaws.sim import loop: a module too
                    yield child, f"{target}.{alias.name}", in_function, True
            else:
                yield from walk(child, inside)

    yield from walk(tree, False)


def _layer(module: str) -> str | None:
    parts = module.split(".")
    if parts == ["armlaws"] or (parts[0] == "armlaws" and len(parts) > 1 and parts[1] not in LAYERS):
        return FRONT
    return parts[1] if len(parts) > 1 and parts[0] == "armlaws" else None


def _first_party(target: str, known) -> str | None:
    """The first-party module ``target`` names (or its package), None for third-party."""
    while target:
        if target in known:
            return target
        target = target.rpartition(".")[0]
    return None


MODULES = modules()


def _graph():
    graph, problems = {}, []
    for module, path in MODULES.items():
        lines, imports = _read(module, path)
        layer = _layer(module)
        edges = graph.setdefault(module, set())
        for lineno, target, in_function, expanded, names in imports:
            where = f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path.name}:{lineno}"
            own = _first_party(target, MODULES)
            if own is None:
                top = target.split(".")[0]
                if in_function and not expanded:
                    comment = "#" in lines[lineno - 1] or "#" in lines[lineno - 2]
                    if top not in LAZY_THIRD_PARTY and target not in LAZY_THIRD_PARTY:
                        problems.append(f"{where}: {top} imported inside a function (not a heavy optional package)")
                    elif not comment:
                        problems.append(f"{where}: lazy import of {top} without a comment saying why")
                continue
            if own == module:
                continue
            if own == "armlaws" and not expanded and names is not None and \
                    all(f"armlaws.{name}" in MODULES for name in names):
                continue  # from armlaws import urdf: a sub-package (its expanded entry is checked)
            other = _layer(own)
            if in_function:
                problems.append(f"{where}: first-party import of {own} inside a function")
            if LAYERS[other] > LAYERS[layer] or frozenset({layer, other}) in SIBLINGS:
                problems.append(f"{where}: {layer} imports {own} ({other} is not below {layer})")
            if not in_function:
                edges.add(own)
    return graph, problems


@functools.cache
def _read(module: str, path):
    """A module's source lines and its imports, (line, imported module, inside a function,
    expanded, the names of a ``from`` import or None): parsed once a session, so that the tests
    planting a module parse only the planted one."""
    source = path.read_text()
    tree = ast.parse(source, filename=str(path))
    imports = tuple((node.lineno, target, in_function, expanded,
                     tuple(a.name for a in node.names) if isinstance(node, ast.ImportFrom) else None)
                    for node, target, in_function, expanded in _imports(tree, module, path.name == "__init__.py"))
    return source.splitlines(), imports


def _cycles(graph) -> list:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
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
            visit(v)
    return out


def _without_package_inits(graph):
    """Drop the edges from a package to its own submodules (re-exports in __init__)."""
    return {m: {t for t in ts if not t.startswith(m + ".")} for m, ts in graph.items()}


def test_every_layer_folder_is_read():
    assert {_layer(m) for m in MODULES} == set(LAYERS)
    assert len(MODULES) > 50


def test_imports_go_down_the_layers_and_never_hide_in_functions():
    _, problems = _graph()
    assert not problems, "\n".join(problems)


def test_no_import_cycle():
    graph, _ = _graph()
    assert _cycles(_without_package_inits(graph)) == []


@pytest.mark.parametrize("source, problem", [
    ("from armlaws.lab.experiment import run\n", "sim imports armlaws.lab.experiment"),
    ("from armlaws import Robot\n", "sim imports armlaws (api is not below sim)"),
    ("import armlaws\n", "sim imports armlaws (api is not below sim)"),
    ("def f():\n    from armlaws.core.errors import ConfigError\n", "inside a function"),
    ("def f():\n    import meshcat\n", "without a comment"),
    ("def f():\n    import json\n", "not a heavy optional package"),
])
def test_the_rule_catches_what_it_should(tmp_path, monkeypatch, source, problem):
    """The checker itself: a planted violation in a sim module is reported."""
    path = tmp_path / "planted.py"
    path.write_text(source)
    monkeypatch.setitem(MODULES, "armlaws.sim.planted", path)
    _, problems = _graph()
    assert any(problem in p and "planted.py" in p for p in problems), problems


def test_a_cycle_is_found():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("source, problem", [
    ("from armlaws.sim.loop import simulate\n", "core imports armlaws.sim.loop (sim is not below core)"),
    ("import armlaws.urdf\n", "core imports armlaws.urdf (urdf is not below core)"),
])
def test_core_imports_no_other_layer(tmp_path, monkeypatch, source, problem):
    path = tmp_path / "planted_core.py"
    path.write_text(source)
    monkeypatch.setitem(MODULES, "armlaws.core.planted_core", path)
    _, problems = _graph()
    assert any(problem in p and "planted_core.py" in p for p in problems), problems


@pytest.mark.parametrize("module, source, problem", [
    ("armlaws.hw.planted", "from armlaws.lab.experiment import Experiment\n", "hw imports armlaws.lab.experiment"),
    ("armlaws.hw.planted", "from armlaws.emu.twin import Twin\n", "hw imports armlaws.emu.twin"),
    ("armlaws.emu.planted", "from armlaws.lab import experiment\n", "emu imports armlaws.lab"),
    ("armlaws.ident.planted", "from armlaws.ctrl.pd import PD\n", "ident imports armlaws.ctrl.pd"),
])
def test_the_hardware_layer_and_the_emulators_import_no_lab(tmp_path, monkeypatch, module, source, problem):
    path = tmp_path / "planted.py"
    path.write_text(source)
    monkeypatch.setitem(MODULES, module, path)
    _, problems = _graph()
    assert any(problem in p and "planted.py" in p for p in problems), problems
