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

PUBLIC_FUNCTIONS = [getattr(obdsmc, n) for n in obdsmc.__all__ if inspect.isfunction(getattr(obdsmc, n))]


@pytest.mark.parametrize("module", [obdsmc.design, obdsmc.models, obdsmc.control, obdsmc.analysis])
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
               "plots", "system"}
    exported = {n for n in dir(obdsmc) if not n.startswith("_")} - modules
    assert exported <= set(obdsmc.__all__) | {"annotations"}


def test_core_stubs_match_the_extension():
    """``_core.pyi`` declares exactly what ``_core`` exports (functions and exception classes)."""
    import ast
    from pathlib import Path

    from obdsmc import _core

    tree = ast.parse((Path(obdsmc.__file__).parent / "_core.pyi").read_text(encoding="utf-8"))
    stub_funcs = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
    stub_classes = {n.name for n in tree.body if isinstance(n, ast.ClassDef)}
    core_funcs = {n for n in dir(_core) if callable(getattr(_core, n)) and not isinstance(getattr(_core, n), type)
                  and not n.startswith("_")}
    core_classes = {n for n in dir(_core) if isinstance(getattr(_core, n), type)}
    assert stub_funcs == core_funcs
    assert stub_classes == core_classes
    for name in stub_funcs:
        stub = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == name)
        import inspect

        sig = inspect.signature(getattr(_core, name))
        assert [a.arg for a in stub.args.args] == list(sig.parameters), name
    assert (Path(obdsmc.__file__).parent / "py.typed").exists()
