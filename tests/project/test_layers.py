"""The package's modules form layers: their imports of each other are acyclic, made at the top of the module
(none put inside a function to dodge a cycle), and no module reaches into another's private helpers.

The imports are read from the source with ``ast``, so a cycle is found even where Python's import order would
hide it (a function-local import, or a module imported first by ``obdsmc/__init__.py``).

The Rust core's modules are held to the same rule at file granularity (``rust/sim/step.rs`` is ``sim::step``,
``rust/python/`` the binding layer): the paths their library code names (``use crate::…``, ``crate::…``,
``super::…``) form an acyclic graph apart from a module and its own child naming each other, ``rust/numeric.rs``
is a leaf, and the numerical core never uses the bindings.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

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


# ----------------------------------------------------------------------------------------------------------------
# The Rust core's modules: the same guard at file granularity
# ----------------------------------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[2]
RUST = ROOT / "rust"
_in_tree = pytest.mark.skipif(not RUST.is_dir(), reason="not a source tree (the Rust sources are not installed)")

_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
_LITERAL = re.compile(r"'(?:\\.|[^'\\\n])'|\"(?:\\.|[^\"\\])*\"", re.S)
_CFG_TEST = re.compile(r"#\[cfg\(test\)\]")
_USE = re.compile(r"\buse\s+([^;]+);")
_PATH = re.compile(r"\b(crate|super|self)((?:\s*::\s*[A-Za-z_]\w*)+)")


def rust_module(path: str) -> tuple[str, ...]:
    """The module a source file defines: ``rust/lib.rs`` is the crate root ``()``, ``rust/sim/mod.rs`` is
    ``("sim",)``, ``rust/sim/step.rs`` is ``("sim", "step")``."""
    parts = Path(path).with_suffix("").parts[1:]
    if parts in (("lib",), ()):
        return ()
    return tuple(parts[:-1]) if parts[-1] == "mod" else tuple(parts)


def _strip(text: str) -> str:
    """The code without comments, string and char literals, and items gated by ``#[cfg(test)]`` (tests may use
    any module; the layers are those of the library)."""
    text = _LITERAL.sub('""', _COMMENT.sub("", text))
    while (m := _CFG_TEST.search(text)) is not None:
        i = m.end()
        semi, brace = text.find(";", i), text.find("{", i)
        if brace == -1 or (semi != -1 and semi < brace):
            end = semi + 1
        else:
            depth, end = 0, brace
            while True:
                depth += {"{": 1, "}": -1}.get(text[end], 0)
                end += 1
                if depth == 0:
                    break
        text = text[:m.start()] + text[end:]
    return text


def _split_top(s: str) -> list[str]:
    out, depth, cur = [], 0, ""
    for ch in s:
        depth += {"{": 1, "}": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    return [p.strip() for p in out + [cur] if p.strip()]


def _use_paths(tree: str) -> list[list[str]]:
    """The paths a ``use`` tree names: ``crate::a::{b::{self, C}, d}`` is ``crate::a::b``, ``crate::a::b::C``,
    ``crate::a::d`` (an ``as`` rename and a glob keep the path before them)."""
    tree = re.sub(r"\s+", "", tree)
    i = tree.find("{")
    if i == -1:
        path = re.sub(r"as\w+$", "", tree.replace("::*", ""))
        return [path.split("::")]
    prefix = [p for p in tree[:i].split("::") if p]
    out = []
    for part in _split_top(tree[i + 1:tree.rindex("}")]):
        for sub in _use_paths(part):
            out.append(prefix if sub == ["self"] else prefix + sub)
    return out


def rust_module_graph(files: dict[str, str]) -> dict[tuple[str, ...], set[tuple[str, ...]]]:
    """The crate's module dependency graph from ``{path: source}``: an edge ``a -> b`` where the library code of
    ``a`` names a path into ``b`` (``use crate::b::…``, ``crate::b::f(…)``, ``super::…``, ``self::…`` and a child
    module's name in a ``use``). A path to an item that a module re-exports (``pub use``) leads to the module the
    item comes from, so ``crate::Error`` is ``error``. The crate root, which only declares and re-exports, has no
    edges of its own; a module and its own child (``mod`` declarations, re-exports, ``super::``) may name each
    other."""
    code = {rust_module(p): _strip(t) for p, t in files.items()}
    modules = set(code)

    def absolute(here, segs):
        segs = list(segs)
        base = list(here)
        if segs and segs[0] == "crate":
            base, segs = [], segs[1:]
        elif segs and segs[0] in ("self", "super"):
            while segs and segs[0] in ("self", "super"):
                if segs.pop(0) == "super":
                    base = base[:-1]
        elif not (segs and tuple(here) + (segs[0],) in modules):
            return None  # another crate (nalgebra, std, pyo3)
        return base + segs

    reexports: dict[tuple[str, ...], dict[str, list[str]]] = {}
    for mod, text in code.items():
        table = reexports.setdefault(mod, {})
        for m in re.finditer(r"\bpub(?:\([^)]*\))?\s+use\s+([^;]+);", text):
            for path in _use_paths(m.group(1)):
                full = absolute(mod, path)
                if full is not None:
                    table[full[-1]] = full

    def target(segs, depth=0):
        """The module a full path (from the crate root) leads to."""
        for k in range(len(segs), -1, -1):
            if tuple(segs[:k]) in modules:
                mod, rest = tuple(segs[:k]), segs[k:]
                if rest and rest[0] in reexports.get(mod, {}) and depth < 10:
                    origin = reexports[mod][rest[0]]
                    if origin != segs:
                        return target(origin + rest[1:], depth + 1)
                return mod
        return ()

    graph = {mod: set() for mod in modules}
    for mod, text in code.items():
        if mod == ():
            continue
        paths = [p for m in _USE.finditer(text) for p in _use_paths(m.group(1))]
        paths += [[m.group(1)] + re.sub(r"\s+", "", m.group(2)).split("::")[1:] for m in _PATH.finditer(text)]
        for path in paths:
            full = absolute(mod, path)
            if full is None:
                continue
            dep = target(full)
            if dep != mod and dep != () and dep[:-1] != mod and mod[:-1] != dep:
                graph[mod].add(dep)
    return graph


def rust_cycles(graph) -> list[list[tuple[str, ...]]]:
    """One cycle (a list of modules, first == last) through each strongly connected part of the graph that holds
    more than one module, in a stable order."""
    index, low, stack, on, parts = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = set()
            while True:
                w = stack.pop()
                on.discard(w)
                part.add(w)
                if w == v:
                    break
            if len(part) > 1:
                parts.append(part)

    for v in sorted(graph):
        if v not in index:
            strong(v)
    cycles = []
    for part in parts:
        start = min(part)
        # the shortest way back to the start inside the part (breadth first)
        prev, queue = {start: None}, [start]
        while queue:
            v = queue.pop(0)
            nxt = [w for w in sorted(graph[v]) if w in part]
            if start in nxt:
                path = [v]
                while prev[path[-1]] is not None:
                    path.append(prev[path[-1]])
                cycles.append(path[::-1] + [start])
                break
            for w in nxt:
                if w not in prev:
                    prev[w] = v
                    queue.append(w)
    return sorted(cycles)


def _name(mod):
    return "::".join(mod) or "crate"


def _rust_sources():
    return {str(p.relative_to(ROOT)): p.read_text(encoding="utf-8") for p in sorted(RUST.rglob("*.rs"))}


@_in_tree
def test_rust_modules_are_acyclic():
    cycles = rust_cycles(rust_module_graph(_rust_sources()))
    assert not cycles, "module cycle in rust/: " + "; ".join(" -> ".join(map(_name, c)) for c in cycles)


@_in_tree
def test_rust_numeric_is_a_leaf_and_the_core_does_not_reach_the_bindings():
    graph = rust_module_graph(_rust_sources())
    assert graph[("numeric",)] == set(), f"rust/numeric.rs imports {sorted(map(_name, graph[('numeric',)]))}"
    core = {m: deps for m, deps in graph.items() if m[:1] != ("python",)}
    reach = sorted(f"{_name(m)} -> {_name(d)}" for m, deps in core.items() for d in deps if d[:1] == ("python",))
    assert not reach, "the numerical core uses the binding layer rust/python/: " + ", ".join(reach)


@_in_tree
def test_the_rust_graph_sees_the_modules_and_their_imports():
    """The parser reads what the crate holds: every file a node, and imports known to exist found."""
    files = _rust_sources()
    graph = rust_module_graph(files)
    assert set(graph) == {rust_module(p) for p in files}
    assert ("sim", "step") in graph and ("python", "convert") in graph
    assert ("error",) in graph[("design", "riccati")] and ("numeric",) in graph[("design", "riccati")]
    assert ("sim", "kernel") in graph[("sim", "metrics")] or ("sim", "lanes") in graph[("sim", "metrics")]


def test_the_rust_check_names_a_cycle():
    """The check fails on a crate with a circle, naming it; parent and child may name each other, tests may use
    anything, and a re-export leads to the module the item comes from."""
    crate = {
        "rust/lib.rs": "pub mod a;\npub mod b;\npub mod sim;\npub use b::Thing;\n#[cfg(test)]\nmod testutil;\n",
        "rust/a.rs": "use crate::{Thing, sim::step::{self, dot}};\n// use crate::b; in a comment\n",
        "rust/b.rs": "pub struct Thing;\nfn f() { let s = \"crate::a\"; }\n",
        "rust/sim/mod.rs": "pub mod step;\npub use step::Loop;\n",
        "rust/sim/step.rs": "use super::Loop;\npub fn dot() { crate::b::f() }\n"
                            "#[cfg(test)]\nmod tests {\n    use crate::a;\n}\n",
        "rust/testutil.rs": "use crate::a;\n",
    }
    graph = rust_module_graph(crate)
    assert graph[("a",)] == {("b",), ("sim", "step")}
    assert graph[("sim", "step")] == {("b",)} and graph[("b",)] == set()
    assert rust_cycles(graph) == []
    crate["rust/b.rs"] = "use crate::a::g;\n"
    assert [" -> ".join(map(_name, c)) for c in rust_cycles(rust_module_graph(crate))] == ["a -> b -> a"]
    crate["rust/a.rs"] = "use crate::b::g;\n"
    crate["rust/b.rs"] = "pub fn g() { crate::sim::step::dot() }\n"
    crate["rust/sim/step.rs"] = "pub fn dot() { crate::a::h() }\n"
    assert [" -> ".join(map(_name, c)) for c in rust_cycles(rust_module_graph(crate))] == ["a -> b -> sim::step -> a"]
