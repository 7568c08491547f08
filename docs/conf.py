"""Sphinx configuration: the user guide (Markdown, MyST), the tutorial notebook and the public API.

Build (warnings are errors; ``tests/test_docs.py`` runs the same)::

    pip install -e ".[docs]"
    sphinx-build -W --keep-going -b html docs docs/_build/html

The notebook is rendered as stored (without outputs): the tests execute it
(``tests/test_tutorial.py``), the docs build never runs LAMMPS.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # document this checkout, installed or not

import lmpgran

project = "lmpgran"
author = "the lmpgran authors"
copyright = "the lmpgran authors, GPL-2.0-or-later"
release = version = lmpgran.__version__

extensions = [
    "myst_nb",  # Markdown pages (it brings myst-parser) and the notebook
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx.ext.mathjax",
]

source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints", "**/*.py", "report_*/collapse.md"]  # a section of the report, not a page

# MyST: `$…$` maths, ::: fences, heading anchors so that [text](page.md#heading) links resolve
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3

# the notebook is shown as stored; tests/test_tutorial.py executes it
nb_execution_mode = "off"

# autodoc + numpydoc: only what docs/api.md names (the names of lmpgran.__all__)
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False

html_theme = "alabaster"
html_title = f"lmpgran {release}"
html_static_path: list[str] = []
