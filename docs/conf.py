"""Sphinx configuration of the HyTL suite's documentation site.

Build it (the ``docs`` extra) with warnings as errors, as ``.ci/run`` does::

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(DOCS.parent))  # this checkout's packages, installed or not

import hytl_envs  # noqa: E402

project = "HyTL suite"
author = "HyTL suite developers"
copyright = "HyTL suite developers"
release = version = hytl_envs.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "hytl_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_ext", "**/.ipynb_checkpoints"]

# Markdown pages (MyST): ```{directive} and ::: fences, definition lists, and heading anchors
# for links such as getting-started.md#the-main-job (GitHub's anchor form, so that the links
# work on the site and on the repository's pages alike).
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 4

# The API reference, from the docstrings (Google style: Args/Returns/Raises/Attributes).
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_preserve_defaults = True
autoclass_content = "class"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # Attributes: sections as fields (a NamedTuple's fields are documented once)
napoleon_attr_annotations = True

html_theme = "furo"
html_title = f"HyTL suite {release}"
html_static_path: list[str] = []
pygments_style = "sphinx"
