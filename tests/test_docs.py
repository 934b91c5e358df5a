"""The documentation is part of the contract: examples run, every parameter is documented."""

import doctest
import inspect
import re

import pytest

import obdsmc
import obdsmc.design
import obdsmc.models

PUBLIC_FUNCTIONS = [getattr(obdsmc, n) for n in obdsmc.__all__ if inspect.isfunction(getattr(obdsmc, n))]


@pytest.mark.parametrize("module", [obdsmc.design, obdsmc.models])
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
    exported = {n for n in dir(obdsmc) if not n.startswith("_")} - {"design", "models", "reproduce", "cli"}
    assert exported <= set(obdsmc.__all__) | {"annotations"}
