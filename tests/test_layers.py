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
#: The package's subpackages: each is a module (its ``__init__``) and holds modules ``sub.name``.
SUBPACKAGES = ("reproduce",)
MODULES = sorted([p.stem for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__")]
                 + list(SUBPACKAGES)
                 + [f"{sub}.{p.stem}" for sub in SUBPACKAGES for p in (PACKAGE / sub).glob("*.py")
                    if p.stem != "__init__"])


def _path(name):
    if name in SUBPACKAGES:
        return PACKAGE / name / "__init__.py"
    return PACKAGE / (name.replace(".", "/") + ".py")


def _tree(name):
    return ast.parse(_path(name).read_text(encoding="utf-8"))


def _module(dotted):
    """The package module a dotted path below ``obdsmc`` names: the longest prefix that is one
    (``reproduce.mimo``, ``design``; ``sweeps.sweep`` is ``sweeps``)."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in MODULES + ["_core"]:
            return ".".join(parts[:k])
    return parts[0]


def _imported_modules(node):
    """The package modules an ``import`` / ``from ... import`` statement brings in (the most specific: a module of
    a subpackage depends on its siblings it names, not on the subpackage's ``__init__``)."""
    out = set()
    if isinstance(node, ast.Import):
        for alias in node.names:
            parts = alias.name.split(".")
            if parts[0] == "obdsmc" and len(parts) > 1:
                out.add(_module(".".join(parts[1:])))
    elif isinstance(node, ast.ImportFrom) and node.module is not None:
        parts = node.module.split(".")
        if node.level == 0 and parts[0] == "obdsmc":
            base = ".".join(parts[1:])
            for a in node.names:
                # from obdsmc import design / from obdsmc.reproduce import mimo: a module, else a name of the
                # package's __init__ (or of the module named)
                sub = f"{base}.{a.name}" if base else a.name
                if sub in MODULES + ["_core"]:
                    out.add(sub)
                else:
                    out.add(_module(base) if base else "__init__")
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


def test_the_studies_and_the_command_line_are_the_top_layer():
    """No module of the library imports the ``reproduce`` studies or the command line (``cli``, ``config``);
    the studies import no command."""
    graph = _graph()
    top = {m for m in graph if m.split(".")[0] in ("reproduce", "cli", "config", "__main__")}
    below = {m: deps & top for m, deps in graph.items() if m not in top and m != "__init__"}
    assert not any(below.values()), below
    assert not any(d in ("cli", "config") for m in top if m.startswith("reproduce") for d in graph[m])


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
            if (isinstance(node, ast.ImportFrom) and node.level == 0 and node.module
                    and node.module.split(".")[0] == "obdsmc"):
                base = ".".join(node.module.split(".")[1:])
                for a in node.names:
                    sub = f"{base}.{a.name}" if base else a.name
                    if sub in MODULES:
                        aliases[a.asname or a.name] = sub
                    elif base and a.name.startswith("_") and _module(base) != "_core":
                        bad.append(f"{name}: from obdsmc.{base} import {a.name}")
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                mod = aliases[node.value.id]
                if mod != name:
                    bad.append(f"{name}: {node.value.id}.{node.attr} (line {node.lineno})")
    assert not bad, "; ".join(bad)
