"""Sphinx directives of the obdsmc documentation: code that runs during the build, and the figures that
``obdsmc reproduce`` writes during the build (into the build tree, never into the sources).

``.. obdsmc-run::`` executes its Python code in one namespace per document (blocks run in order, as a reader runs
them), shows the code and what it printed, and with ``:figure: NAME`` saves the matplotlib figure the block left in
the variable ``fig`` as ``NAME.png``. An exception is a build error, so a tutorial that stops working fails the
build (``-W``) as well as ``tests/project/test_docs_site.py``, which runs the same blocks without Sphinx.

``.. reproduce-figure:: fig_4_3.png`` shows a figure of ``obdsmc reproduce --out <build>/reproduce``, run once per
build when the first such directive is read.
"""

from __future__ import annotations

import contextlib
import io
import os
import time
import traceback
from pathlib import Path
from typing import Any

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.application import Sphinx
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

logger = logging.getLogger(__name__)


def _image(directive: SphinxDirective, path: Path, alt: str) -> nodes.image:
    """An image node for a file of the build tree: its path relative to the document's folder in the sources
    (Sphinx resolves image paths that way and copies the file into ``_images``)."""
    src_dir = Path(directive.env.srcdir) / Path(directive.env.docname).parent
    uri = Path(os.path.relpath(path, src_dir)).as_posix()
    return nodes.image(uri=uri, alt=alt, candidates={"*": uri})


class RunPython(SphinxDirective):
    has_content = True
    option_spec = {"figure": directives.unchanged, "hide-output": directives.flag}

    def run(self) -> list[nodes.Node]:
        code = "\n".join(self.content)
        namespaces = self.env.temp_data.setdefault("obdsmc_run_namespaces", {})
        ns: dict[str, Any] = namespaces.setdefault(self.env.docname, {"__name__": "__tutorial__"})
        ns.pop("fig", None)
        out = io.StringIO()
        try:
            with contextlib.redirect_stdout(out):
                exec(compile(code, f"<{self.env.docname}, line {self.lineno}>", "exec"), ns)
        except Exception:
            raise self.error(f"obdsmc-run: the code raised\n{traceback.format_exc()}") from None
        result: list[nodes.Node] = [nodes.literal_block(code, code, language="python")]
        printed = out.getvalue().rstrip()
        if printed and "hide-output" not in self.options:
            result.append(nodes.literal_block(printed, printed, language="none", classes=["obdsmc-output"]))
        name = self.options.get("figure")
        if name:
            fig = ns.get("fig")
            if fig is None:
                raise self.error(f"obdsmc-run: :figure: {name} but the code left no figure in `fig`")
            path = Path(self.env.app.outdir) / "_generated" / f"{name}.png"
            path.parent.mkdir(parents=True, exist_ok=True)
            fig.savefig(path, dpi=90)
            result.append(_image(self, path, name))
        return result


def _reproduce(app: Sphinx) -> Path:
    """What ``obdsmc reproduce --quiet --out <build>/reproduce`` does, once per build."""
    out = Path(app.outdir) / "reproduce"
    if getattr(app, "_obdsmc_reproduced", False):
        return out
    import matplotlib

    matplotlib.use("Agg")
    from obdsmc.reproduce import reproduce

    t0 = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        reproduce(out, echo=lambda *_: None)
    logger.info(f"obdsmc reproduce: {out} in {time.perf_counter() - t0:.1f} s")
    app._obdsmc_reproduced = True  # type: ignore[attr-defined]
    return out


class ReproduceFigure(SphinxDirective):
    required_arguments = 1
    has_content = True

    def run(self) -> list[nodes.Node]:
        path = _reproduce(self.env.app) / self.arguments[0]
        if not path.is_file():
            raise self.error(f"reproduce-figure: obdsmc reproduce wrote no {self.arguments[0]}")
        fig = nodes.figure()
        fig += _image(self, path, self.arguments[0])
        if self.content:
            caption = nodes.caption()
            text = "\n".join(self.content)
            parsed, _messages = self.state.inline_text(text, self.lineno)
            caption.extend(parsed)
            fig += caption
        return [fig]


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("obdsmc-run", RunPython)
    app.add_directive("reproduce-figure", ReproduceFigure)
    return {"parallel_read_safe": False, "parallel_write_safe": True}
