"""The documentation is part of the contract: examples run, every parameter is documented."""

import doctest
import inspect
import re

import pytest

import obdsmc
import obdsmc.analysis
import obdsmc.control
import obdsmc.design
import obdsmc.models
import obdsmc.reference
import obdsmc.system

PUBLIC_FUNCTIONS = [getattr(obdsmc, n) for n in obdsmc.__all__ if inspect.isfunction(getattr(obdsmc, n))]


@pytest.mark.parametrize("module", [obdsmc.design, obdsmc.models, obdsmc.control, obdsmc.analysis, obdsmc.reference,
                                    obdsmc.system])
def test_docstring_examples_run(module):
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


@pytest.mark.parametrize("func", PUBLIC_FUNCTIONS, ids=lambda f: f.__name__)
def test_every_parameter_is_documented(func):
    doc = inspect.getdoc(func) or ""
    for section in ("Parameters", "Returns", "Raises", "Examples"):
        assert re.search(rf"^{section}\n-+$", doc, re.M), f"{func.__name__}: no {section} section"
    params = doc.split("Parameters\n----------")[1].split("Returns\n-------")[0]
    documented = set()
    for line in params.splitlines():
        m = re.match(r"^([A-Za-z_][\w, ]*) :", line)
        if m:
            documented |= {p.strip() for p in m.group(1).split(",")}
    for name in inspect.signature(func).parameters:
        assert name in documented, f"{func.__name__}: parameter {name} is not documented"


def test_all_is_complete():
    # The package's submodules (attributes of obdsmc once imported) other than models are not part of __all__.
    modules = {"design", "control", "analysis", "sweeps", "reproduce", "reproduce_analysis", "reproduce_sweep", "cli",
               "plots", "system", "reference", "delay", "reproduce_delay", "chapter5", "reproduce_chapter5",
               "reproduce_mimo"}
    exported = {n for n in dir(obdsmc) if not n.startswith("_")} - modules
    assert exported <= set(obdsmc.__all__) | {"annotations"}


def test_core_stubs_match_the_extension():
    """``_core.pyi`` declares exactly what ``_core`` exports: functions with their parameters, classes, the
    exception classes of ``_core.ERRORS`` (name, parent and docstring, in table order) and the constants."""
    import ast
    import inspect
    from pathlib import Path

    from obdsmc import _core

    tree = ast.parse((Path(obdsmc.__file__).parent / "_core.pyi").read_text(encoding="utf-8"))
    stub_funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
    # TypedDicts (the scenario) describe arguments; they are not exported.
    stub_classes = {n.name for n in classes if not any(ast.unparse(b) == "TypedDict" for b in n.bases)}
    core_funcs = {n for n in dir(_core) if callable(getattr(_core, n)) and not isinstance(getattr(_core, n), type)
                  and not n.startswith("_")}
    core_classes = {n for n in dir(_core) if isinstance(getattr(_core, n), type)}
    assert stub_funcs == core_funcs
    assert stub_classes == core_classes
    for name in stub_funcs:
        stub = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
        sig = inspect.signature(getattr(_core, name))
        assert [a.arg for a in stub.args.args] == list(sig.parameters), name

    errors = [(n.name, ast.unparse(n.bases[0]), ast.get_docstring(n)) for n in classes
              if n.name in {row[0] for row in _core.ERRORS}]
    assert errors == [tuple(row) for row in _core.ERRORS]
    assert errors[0][:2] == ("ObdsmcError", "ValueError")
    assert all(parent == "ObdsmcError" for _, parent, _ in errors[1:])
    for name, parent, doc in _core.ERRORS:
        cls = getattr(_core, name)
        assert cls.__mro__[1].__name__ == parent and cls.__doc__ == doc and getattr(obdsmc, name) is cls

    stub_consts = {n.target.id for n in tree.body if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)}
    core_consts = {n for n in dir(_core) if not n.startswith("_") and not callable(getattr(_core, n))
                   and not inspect.ismodule(getattr(_core, n))}
    assert stub_consts == core_consts | {"__version__"}
    assert (Path(obdsmc.__file__).parent / "py.typed").exists()
