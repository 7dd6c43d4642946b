"""Sphinx configuration of the subpilot documentation (``python -m sphinx -W --keep-going -b html docs docs/_build/html``).

Sphinx with MyST: the pages are Markdown (the README's own dialect), and the API
reference is autodoc over the docstrings, which are written in reStructuredText with
Sphinx's roles (``:func:``, ``:data:``, double backticks), so they render as written.
"""
from __future__ import annotations

import re
import sys
import types
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))          # master, build.py; subpilot is installed (fmus/subpilot)

project = "subpilot"
author = "subpilot contributors"
copyright = "2024, subpilot contributors; the thesis: V. Nitsche and K. J. C. Luessow, NPS 1976"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3               # [text](page.md#a-heading) links resolve (and are checked)
exclude_patterns = ["_build"]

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

# ``master/__main__.py`` runs the command line when imported: autosummary's walk over
# the package imports every module, so it gets a stand-in (its one line is documented
# in the user guide's command line page)
_main_stub = types.ModuleType("master.__main__", "``python -m master``: the command line, :func:`master.cli.main`.")
sys.modules.setdefault("master.__main__", _main_stub)

_SPHINX_ONLY = ("Unknown interpreted text role", "Unknown directive type", "No role entry",
                "No directive entry", 'Unknown target name')


def _docutils_problems(text: str) -> list[str]:
    """What plain docutils says of a docstring, less what Sphinx itself resolves (its roles)."""
    import docutils.core
    import docutils.utils
    messages: list[str] = []
    settings = {"report_level": 5, "halt_level": 5, "warning_stream": False}
    # the roles are Sphinx's (resolved by the build, needing its environment): checked as literals
    text = re.sub(r":[a-z]+(?::[a-z]+)?:`([^`]+)`", r"``\1``", text)
    doctree = docutils.core.publish_doctree(text, settings_overrides=settings)
    for node in doctree.traverse(docutils.nodes.system_message):
        message = node.astext()
        if node["level"] >= 2 and not any(s in message for s in _SPHINX_ONLY):
            messages.append(message)
    # an undefined |substitution| is reported by a transform, outside the tree
    messages += [node.astext() for node in doctree.traverse(docutils.nodes.problematic)]
    return messages


def _plain_text_docstrings(app, what, name, obj, options, lines):
    """A docstring that is not valid reStructuredText (``|x|`` for a magnitude, a table
    drawn by hand, a numpy-style ``Parameters`` heading, which napoleon would misread
    in these docstrings' ``name:`` form) is shown as written, as a literal block, instead of failing the build:
    the text stays the docstring's own; the API page only loses its markup."""
    import docutils.nodes  # noqa: F401  (used by _docutils_problems)
    text = "\n".join(lines)
    if text.strip() and _docutils_problems(text):
        lines[:] = ["::", ""] + ["    " + line for line in lines] + [""]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_text_docstrings)
