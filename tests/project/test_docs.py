"""The documentation is part of the contract: examples run, every parameter is documented."""

import doctest
import inspect
import re

import pytest

import obdsmc
import obdsmc.analysis
import obdsmc.chapter5
import obdsmc.control
import obdsmc.delay
import obdsmc.design
import obdsmc.forms
import obdsmc.lti
import obdsmc.models
import obdsmc.observers
import obdsmc.plots
import obdsmc.references
import obdsmc.sweeps
import obdsmc.system
import obdsmc.trajectory_metrics

PUBLIC_FUNCTIONS = [getattr(obdsmc, n) for n in obdsmc.__all__ if inspect.isfunction(getattr(obdsmc, n))]


@pytest.mark.parametrize("module", [obdsmc.lti, obdsmc.forms, obdsmc.design, obdsmc.observers, obdsmc.models,
                                    obdsmc.control, obdsmc.analysis, obdsmc.references, obdsmc.system, obdsmc.sweeps,
                                    obdsmc.trajectory_metrics, obdsmc.delay, obdsmc.chapter5, obdsmc.plots])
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
               "reproduce_mimo", "lti", "forms", "observers", "references",
               "trajectory_metrics", "config", "export", "certify"}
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


# The README is the front door: the two commands byte for byte (.ci/run greps for the second), examples that run
# and print what it shows, links that resolve, and no history (that is CHANGELOG.md's) or benchmark logs
# (benches/README.md's).
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
_in_tree = pytest.mark.skipif(not (ROOT / "docs").is_dir(), reason="not a source tree (an sdist)")


def _readme() -> str:
    return README.read_text(encoding="utf-8")


@_in_tree
def test_readme_shows_the_two_commands():
    text = _readme()
    assert "```bash\npython3 -m pip install . && obdsmc reproduce --out obdsmc-results\n```" in text
    assert ('```bash\npython3 -m pip install ".[test]" && cargo test --release --locked && python3 -m pytest\n```'
            in text)


@_in_tree
def test_readme_examples_print_what_it_shows(capsys):
    """Each ```python block followed by 'prints' and a ```text block runs (in a fresh namespace) and prints
    exactly that text; one example has one channel, another several."""
    text = _readme()
    examples = re.findall(r"```python\n(.*?)```\n\nprints\n\n```text\n(.*?)```", text, re.S)
    assert len(examples) >= 2
    assert any("channel_metrics" in code and "(2, 4)" in code for code, _ in examples)
    for code, shown in examples:
        exec(compile(code, "README.md", "exec"), {"__name__": "__readme__"})
        assert capsys.readouterr().out == shown


@_in_tree
def test_readme_links_resolve():
    for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", _readme()):
        if not target.startswith(("http://", "https://")):
            assert (ROOT / target).exists(), target


@_in_tree
def test_readme_is_a_front_door():
    text = _readme()
    assert len(text.splitlines()) <= 200
    for section in ("## The two commands", "## Documentation", "## Architecture", "## Benchmarks and history"):
        assert section in text
    assert "benches/README.md" in text and "CHANGELOG.md" in text
    # Measurements live in benches/README.md, the user guide in docs/.
    assert "sample-steps/s" not in text and "µs" not in text


@_in_tree
def test_no_traces_of_how_the_work_was_organised():
    """README, the docs and the benchmarks' README speak of the project only; its history is CHANGELOG.md's."""
    files = [README, ROOT / "benches" / "README.md", *sorted((ROOT / "docs").glob("**/*.rst")),
             *sorted((ROOT / "docs").glob("**/*.py"))]
    pattern = re.compile(r"issue [0-9]|\bissues?\b|session|\bbranch\b|today's|as before|obdsmc ≤ 0\.3|helper",
                         re.I)
    hits = [f"{f.relative_to(ROOT)}:{i}: {line.strip()}" for f in files
            for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1) if pattern.search(line)]
    assert hits == []


@_in_tree
def test_changelog_and_benchmarks_exist():
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert changelog.startswith("# Changelog") and "## 0.1.0" in changelog
    benches = (ROOT / "benches" / "README.md").read_text(encoding="utf-8")
    # Each benchmark section says how to rerun it and when it was measured.
    for section in re.split(r"\n## ", benches)[2:]:
        assert "```sh" in section, section.splitlines()[0]
        assert re.search(r"2026-\d\d-\d\d", section), section.splitlines()[0]
