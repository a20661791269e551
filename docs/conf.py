"""Sphinx configuration of the robot-cosim documentation site.

Build (no warning allowed, as ``tests/test_docs.py`` builds it)::

    python -m sphinx -W -b html docs docs/_build/html

External links are not checked by the tests (CI has no network); by hand::

    python -m sphinx -b linkcheck docs /tmp/linkcheck
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # autodoc imports the checkout's packages, installed or not

project = "robot-cosim"
author = "robot-cosim contributors"
copyright = "robot-cosim contributors, MIT licence"  # noqa: A001 - Sphinx's name

extensions = [
    "myst_nb",                 # MyST markdown pages and text notebooks executed at build time
    "sphinx.ext.autodoc",      # the API reference from the docstrings
    "sphinx.ext.napoleon",     # numpy-style sections in those docstrings
    "sphinx.ext.viewcode",
    "sphinxcontrib.mermaid",   # the end point's state machine (how-to "Friction and contact as events")
]

# Pages are the MyST files; the rest of docs/ is data the pages and the tests read (figures,
# the controller study's and the linearisations' outputs), kept where they were.
exclude_patterns = ["_build", "controller_study/**", "linearize_*/**", "tutorials/_*"]
source_suffix = {".md": "myst-nb"}
root_doc = "index"

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3          # [text](page.md#a-heading) links resolve (checked with -W)

# Every tutorial runs at every build: a build is what the tests check, and a cache would hide a
# notebook that no longer runs. Commands in %%bash cells fail the build on a non-zero exit.
nb_execution_mode = "force"
nb_execution_timeout = int(os.environ.get("COSIM_DOCS_CELL_TIMEOUT", "600"))
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = False
napoleon_numpy_docstring = True

html_theme = "pydata_sphinx_theme"
html_title = "robot-cosim"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
}
html_static_path: list[str] = []
mermaid_output_format = "raw"
myst_fence_as_directive = ["mermaid"]  # ```mermaid renders on GitHub and here alike
