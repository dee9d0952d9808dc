"""Sphinx configuration of the overwash docs site: the Markdown pages of docs/ through MyST, the
API from the package's docstrings through autodoc and napoleon.

    pip install ".[docs]" && sphinx-build -W -b html docs docs/_build/html
"""
from importlib.metadata import version as _version

project = "overwash"
author = "the overwash developers"
release = _version("overwash")
version = release

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown"}
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3
exclude_patterns = ["_build", "examples"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
# NamedTuple fields are documented in the class docstring's Attributes section
napoleon_use_ivar = True
html_theme = "pydata_sphinx_theme"
html_title = "overwash"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
