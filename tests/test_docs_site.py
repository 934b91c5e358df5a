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

DOCS = Path(__file__).resolve().parents[1] / "docs"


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
