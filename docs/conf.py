"""Sphinx configuration of the subpilot documentation (``python -m sphinx -W --keep-going -b html docs docs/_build/html``).

Sphinx with MyST: the pages are Markdown (the README's own dialect), the notebooks of
``examples/`` are rendered by MyST-NB with their stored outputs, and the API reference is
autodoc over the docstrings, which are written in reStructuredText with Sphinx's roles
(``:func:``, ``:data:``, double backticks), so they render as written: a docstring that
is not valid reStructuredText fails the build (``-W``) and ``tests/test_docs.py``.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))          # master, build.py; subpilot is installed (fmus/subpilot)

project = "subpilot"
author = "subpilot contributors"
copyright = "2024, subpilot contributors; the thesis: V. Nitsche and K. J. C. Luessow, NPS 1976"

extensions = [
    "myst_nb",                         # MyST Markdown pages and the notebooks of examples/ (it loads myst_parser)
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
]
# .rst first: autosummary writes its generated pages (reStructuredText) with the first suffix
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3               # [text](page.md#a-heading) links resolve (and are checked)
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
# the notebooks are stored with their outputs and executed by tests/test_notebooks.py (which
# compares the stored outputs with a fresh run): the site shows the stored outputs and
# needs neither the built FMUs nor a kernel
nb_execution_mode = "off"

autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
suppress_warnings = [
    # the docstrings' cross-references to numpy, fmpy, dask objects are not resolved
    # against those projects (no intersphinx: the build runs offline)
    "ref.python",
]

html_theme = "alabaster"
html_title = "subpilot"
html_static_path: list[str] = []
templates_path = ["_templates"]


def _copy_notebooks(app, config):
    """The notebooks live in ``examples/`` (where a user opens them); Sphinx reads only
    its source folder, so each is copied to ``docs/examples/`` (ignored by git) when it
    differs, as stored: with its outputs, which the pages show (no execution here)."""
    target = DOCS / "examples"
    target.mkdir(exist_ok=True)
    wanted = {nb.name: nb for nb in sorted((ROOT / "examples").glob("*.ipynb"))}
    for stale in target.glob("*.ipynb"):
        if stale.name not in wanted:
            stale.unlink()
    for name, nb in wanted.items():
        copy = target / name
        if not copy.exists() or copy.read_bytes() != nb.read_bytes():
            shutil.copyfile(nb, copy)


def setup(app):
    app.connect("config-inited", _copy_notebooks)   # before the sources are found
