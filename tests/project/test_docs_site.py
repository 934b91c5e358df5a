"""The documentation site's tutorial runs: its ``.. obdsmc-run::`` blocks are executed in order in one namespace,
as the docs build does (``docs/_ext/obdsmc_docs.py``), so that a change of the API that breaks the tutorial fails
the test suite too, not only the docs build."""

from __future__ import annotations

import contextlib
import io
import re
import textwrap
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _blocks(text: str) -> list[tuple[str, str | None]]:
    """``(code, figure name)`` of each ``obdsmc-run`` directive of a reStructuredText page."""
    out = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() == ".. obdsmc-run::":
            i += 1
            figure = None
            while i < len(lines) and re.match(r"^\s+:[\w-]+:", lines[i]):
                m = re.match(r"^\s+:figure:\s*(\S+)", lines[i])
                figure = m.group(1) if m else figure
                i += 1
            body = []
            while i < len(lines) and (not lines[i].strip() or lines[i].startswith("   ")):
                body.append(lines[i])
                i += 1
            out.append((textwrap.dedent("\n".join(body)).strip("\n"), figure))
        else:
            i += 1
    return out


@pytest.mark.skipif(not (DOCS / "tutorial.rst").is_file(), reason="the docs are not in this tree (an sdist)")
def test_the_tutorial_runs():
    import matplotlib

    matplotlib.use("Agg")
    blocks = _blocks((DOCS / "tutorial.rst").read_text(encoding="utf-8"))
    assert len(blocks) >= 6
    ns: dict = {"__name__": "__tutorial__"}
    printed = io.StringIO()
    for code, figure in blocks:
        ns.pop("fig", None)
        with contextlib.redirect_stdout(printed):
            exec(compile(code, "tutorial.rst", "exec"), ns)
        if figure:
            assert ns.get("fig") is not None, figure
    text = printed.getvalue()
    # What the tutorial's prose relies on.
    assert "Theorem 1               holds" in text
    assert "DelayMargin(observer delay: margin" in text
    assert ns["tr"].diverged is False and ns["tr2"].diverged is False
    assert ns["res"].shape == (9, 4)


GUIDE_PAGES = sorted(p.relative_to(DOCS).as_posix() for p in DOCS.glob("**/*.rst")
                     if p.name != "tutorial.rst" and ".. obdsmc-run::" in p.read_text(encoding="utf-8"))


@pytest.mark.skipif(not DOCS.is_dir(), reason="the docs are not in this tree (an sdist)")
@pytest.mark.parametrize("page", GUIDE_PAGES)
def test_the_guide_examples_run(page):
    """The user guide's examples (``.. obdsmc-run::`` blocks outside the tutorial) run as the docs build runs
    them, in order in one namespace per page, and print something: a page's code cannot rot unseen."""
    import matplotlib

    matplotlib.use("Agg")
    if page == "guide/interop.rst":
        pytest.importorskip("control")
        pytest.importorskip("pandas")
    blocks = _blocks((DOCS / page).read_text(encoding="utf-8"))
    assert blocks, page
    ns: dict = {"__name__": "__guide__"}
    printed = io.StringIO()
    for code, _figure in blocks:
        with contextlib.redirect_stdout(printed):
            exec(compile(code, page, "exec"), ns)
    assert printed.getvalue().strip(), page


def test_the_guide_has_examples_that_run():
    # The pages whose examples the docs build executes: the design, the loop and interop pages at least.
    assert {"guide/design.rst", "guide/loop.rst", "guide/interop.rst"} <= set(GUIDE_PAGES)


def _autodoc_targets() -> set[str]:
    """Every name an ``auto…::`` directive of docs/api documents, qualified by its ``currentmodule``."""
    names = set()
    for page in (DOCS / "api").glob("*.rst"):
        module = "obdsmc"
        for line in page.read_text(encoding="utf-8").splitlines():
            m = re.match(r"^\.\. currentmodule:: (\S+)", line)
            if m:
                module = m.group(1)
            m = re.match(r"^\.\. auto(?:function|class|exception|data):: (\S+)", line)
            if m:
                names.add(f"{module}.{m.group(1)}")
    return names


@pytest.mark.skipif(not DOCS.is_dir(), reason="the docs are not in this tree (an sdist)")
def test_the_api_reference_documents_every_public_name():
    """Each name of ``obdsmc.__all__`` and of the public plants and plots has its autodoc entry in the API
    reference by topic (docs/api), exactly once."""
    import obdsmc
    import obdsmc.models
    import obdsmc.plots

    documented = _autodoc_targets()
    public = {f"obdsmc.{n}" for n in obdsmc.__all__ if n not in {"__version__", "models"}}
    public |= {f"obdsmc.models.{n}" for n in ("flexible_beam", "flexible_beam_continuous", "reduced_beam",
                                              "reduced_beam_matrices", "quadruple_tank_continuous",
                                              "QUADRUPLE_TANK")}
    public |= {f"obdsmc.plots.{n}" for n in ("plot_trajectory", "plot_beam_frequency_response",
                                             "beam_frequency_response")}
    assert public - documented == set()
    counts: dict[str, int] = {}
    for page in (DOCS / "api").glob("*.rst"):
        for m in re.finditer(r"^\.\. auto(?:function|class|exception|data):: (\S+)", page.read_text(encoding="utf-8"),
                             re.M):
            counts[m.group(1)] = counts.get(m.group(1), 0) + 1
    assert [n for n, c in counts.items() if c > 1] == []


@pytest.mark.skipif(not DOCS.is_dir(), reason="the docs are not in this tree (an sdist)")
def test_the_api_pages_state_shapes():
    """Every API page by topic with functions opens with the shapes they take (the m, p >= 1 policy)."""
    for page in sorted((DOCS / "api").glob("*.rst")):
        text = page.read_text(encoding="utf-8")
        if ".. autofunction::" in text and page.name not in {"errors.rst"}:
            assert ".. list-table::" in text.split(".. autofunction::")[0], page.name
