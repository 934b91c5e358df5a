"""The package's modules form layers: their imports of each other are acyclic, made at the top of the module
(none put inside a function to dodge a cycle), and no module reaches into another's private helpers.

The imports are read from the source with ``ast``, so a cycle is found even where Python's import order would
hide it (a function-local import, or a module imported first by ``obdsmc/__init__.py``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import obdsmc

PACKAGE = Path(obdsmc.__file__).parent
MODULES = sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__"))


def _tree(name):
    return ast.parse((PACKAGE / f"{name}.py").read_text(encoding="utf-8"))


def _imported_modules(node):
    """The package modules an ``import`` / ``from ... import`` statement brings in."""
    out = set()
    if isinstance(node, ast.Import):
        for alias in node.names:
            parts = alias.name.split(".")
            if parts[0] == "obdsmc" and len(parts) > 1:
                out.add(parts[1])
    elif isinstance(node, ast.ImportFrom) and node.module is not None:
        parts = node.module.split(".")
        if node.level == 0 and parts[0] == "obdsmc":
            if len(parts) > 1:
                out.add(parts[1])
            else:  # from obdsmc import design, sweep: a module, or a name of the package's __init__
                out.update(a.name if a.name in MODULES + ["_core"] else "__init__" for a in node.names)
        elif node.level == 1:
            out.add(parts[0])
    return out - {"_core"}


def _graph():
    graph = {}
    for name in MODULES:
        deps = set()
        for node in ast.walk(_tree(name)):
            deps |= _imported_modules(node)
        graph[name] = deps
    graph["__init__"] = set().union(*(_imported_modules(n) for n in ast.walk(ast.parse(
        (PACKAGE / "__init__.py").read_text(encoding="utf-8")))))
    return graph


def test_module_imports_are_acyclic():
    graph = _graph()
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for dep in sorted(graph.get(m, ())):
            if state.get(dep) == "open":
                cycle = stack[stack.index(dep):] + [dep]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if dep not in state:
                visit(dep)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_system_is_the_bottom_layer():
    graph = _graph()
    assert graph["_validate"] == set()
    assert graph["system"] == {"_validate"}
    assert "control" not in graph["models"] and "control" not in graph["plots"]


def test_no_function_imports_another_module_of_the_package():
    """Imports of the package's own modules sit at the top of each module (third-party ones, such as matplotlib,
    may be imported where they are used, to keep them optional)."""
    lazy = []
    for name in MODULES:
        for fn in ast.walk(_tree(name)):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, (ast.Import, ast.ImportFrom)) and _imported_modules(node):
                        lazy.append(f"{name}.{fn.name} (line {node.lineno})")
    assert not lazy, "function-local imports of package modules: " + ", ".join(lazy)


def test_no_module_uses_another_modules_private_names():
    """``from obdsmc.x import _helper`` and ``x._helper`` across modules: a shared helper is public in the module
    it belongs to."""
    bad = []
    for name in MODULES:
        tree = _tree(name)
        aliases = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module == "obdsmc":
                for a in node.names:
                    if a.name in MODULES:
                        aliases[a.asname or a.name] = a.name
            elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("obdsmc."):
                mod = node.module.split(".")[1]
                for a in node.names:
                    if a.name.startswith("_") and mod != "_core":
                        bad.append(f"{name}: from obdsmc.{mod} import {a.name}")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                mod = aliases[node.value.id]
                if mod != name:
                    bad.append(f"{name}: {node.value.id}.{node.attr} (line {node.lineno})")
    assert not bad, "; ".join(bad)
