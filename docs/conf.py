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
html_theme = "alabaster"
html_title = f"obdsmc {release}"
html_theme_options = {"description": "Observer-based discrete sliding mode control", "page_width": "1100px"}
