"""Sphinx configuration of the tt-envs docs (`make docs`: HTML in docs/_build/html, warnings are errors).

The env pages (envs/TargetTrack-*.md) are written at build time from the env classes' docstrings by
the local extension _ext/tt_docs.py, so their tables have one source, the code; the API reference is
autodoc over the installed packages.
"""

from __future__ import annotations

import sys
from pathlib import Path

import tt_envs

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "tt-envs"
author = "tt-envs contributors"
release = tt_envs.__version__  # one source: tt_envs.__version__ (pyproject reads it too)
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "tt_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
# _fragments/ holds the hand-written parts that the generated env pages include.
exclude_patterns = ["_build", "_fragments", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

html_theme = "furo"
html_title = f"tt-envs {release}"

# MyST: `{role}` and ```{directive}``` syntax; heading anchors so that design.md's `(#conventions)` links
# (written for GitHub) resolve on the site too.
myst_enable_extensions = ["colon_fence", "deflist", "substitution"]
myst_heading_anchors = 3
myst_substitutions = {"version": release}

# autodoc: the docstrings are reStructuredText (Sphinx roles, simple tables); members in source order.
autosummary_generate = True
# ignore-module-all: a package's __init__ re-exports its modules' classes; each is documented once, where
# it is defined (two entries would make every cross-reference to it ambiguous).
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
# Methods without a docstring of their own would show Gymnasium's or SB3's text, written for their docs.
autodoc_inherit_docstrings = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_preserve_defaults = True
# Missing cross-reference targets (numpy, gymnasium types in hints) are not errors: the site links what it has.
nitpicky = False
