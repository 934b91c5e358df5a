"""Sphinx configuration of the obdsmc documentation (build: ``sphinx-build -W --keep-going -b html docs
build/docs``)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

import obdsmc  # noqa: E402  (the installed package, or the source tree on PYTHONPATH)

project = "obdsmc"
author = "obdsmc contributors"
copyright = "the obdsmc contributors"
release = version = obdsmc.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc", "obdsmc_docs"]

# The API reference comes from the numpydoc docstrings, which give every parameter's type and shape; the
# signatures show names and defaults (the annotations are for type checkers: numpy.typing's unions would fill
# lines here).
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

exclude_patterns = ["_build", "_ext"]
templates_path: list[str] = []
html_static_path = ["_static"]
html_css_files = ["obdsmc.css"]
# The PyData theme, as NumPy, SciPy and pandas use it: navigation bar over the sections, a page table of contents.
html_theme = "pydata_sphinx_theme"
html_title = f"obdsmc {release}"
html_theme_options = {
    "navbar_align": "left",
    "show_toc_level": 2,
    "navigation_with_keys": False,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_sidebars = {"index": [], "install": [], "tutorial": [], "reading": [], "gallery": []}
