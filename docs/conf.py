"""Sphinx configuration of the ns-granular documentation.

Build: ``sphinx-build -n -W -b html docs docs/_build/html`` (warnings are errors and
every cross-reference must resolve, so a stale reference or a malformed docstring
fails; ``tests/test_docs.py`` runs it).
"""

from __future__ import annotations

import sys
from pathlib import Path

from ns_granular.core.version import version as _version

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "ns-granular"
author = "the ns-granular developers"
release = _version()
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    # MathJax served from the built site itself (it works offline, and no page loads a
    # script from the network)
    "sphinx-mathjax-offline",
    "sphinx.ext.intersphinx",
    "numpydoc",
    "studies_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_ext", "data", "figures/*.txt"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
# every cross-reference of the docstrings and pages must resolve (sphinx -n)
nitpicky = True
# py-pde and numba publish no inventory this offline build can read: their names stay
# unlinked (every other reference must resolve, so that a stale one fails the build)
nitpick_ignore_regex = [(r"py:.*", r"(pde|numba)(\..*)?")]

intersphinx_mapping: dict[str, tuple[str, None]] = {}

html_theme = "pydata_sphinx_theme"
html_title = "ns-granular"
html_theme_options = {
    "navigation_depth": 2,
    "show_toc_level": 2,
    "show_nav_level": 2,
    "header_links_before_dropdown": 4,
}
# every page's left sidebar lists the whole site (a flat site leaves the theme's own
# section navigation empty)
templates_path = ["_templates"]
html_sidebars = {"**": ["site-nav.html"]}
html_static_path = ["_static"]
html_css_files = ["ns-granular.css"]

# every documented object has a docstring (numpydoc's GL08), and a build with -W fails
# on one without
numpydoc_validation_checks = {"GL08"}
