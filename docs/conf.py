"""Sphinx configuration of the pkm_pin documentation (Sphinx + MyST-NB).

Build (offline, warnings as errors), from the repository root::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The tutorials are the notebooks of ``notebooks/``, copied here at build time and executed by
MyST-NB on the short settings (``PKM_PIN_QUICK=1``, as the test suite runs them; set
``PKM_PIN_DOCS_FULL=1`` for the full ones). Executions are cached by jupyter-cache in
``docs/_build/.jupyter_cache``: a rebuild re-executes only a notebook that changed.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent
sys.path.insert(0, str(REPO / "src"))  # the API reference documents this checkout
# The kernels that execute the notebooks import this checkout too.
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(REPO / "src"), *filter(None, [os.environ.get("PYTHONPATH")])])

import pkm_pin  # noqa: E402

if os.environ.get("PKM_PIN_DOCS_FULL") != "1":
    os.environ["PKM_PIN_QUICK"] = "1"
os.environ["MPLBACKEND"] = "Agg"
os.environ["TQDM_DISABLE"] = "1"  # no progress bars in the pages
os.environ["PKM_PIN_DOCS"] = "1"  # the explorers show their static figures (no live kernel)

# -- the tutorials: notebooks/*.ipynb, copied (the notebooks stay where users find them) -----
TUTORIALS = DOCS / "tutorials"
for nb in sorted((REPO / "notebooks").glob("*.ipynb")):
    dst = TUTORIALS / nb.name
    if not dst.exists() or dst.read_bytes() != nb.read_bytes():
        shutil.copyfile(nb, dst)

project = "pkm_pin"
author = "pkm_pin developers"
copyright = "pkm_pin developers, BSD-3-Clause"
release = version = pkm_pin.__version__

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "jupyter_execute"]

# -- MyST / MyST-NB ------------------------------------------------------------------------
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "cache"
nb_execution_cache_path = str(DOCS / "_build" / ".jupyter_cache")
nb_execution_timeout = 600
nb_execution_raise_on_error = True  # a failing tutorial fails the build
nb_merge_streams = True
nb_output_stderr = "remove"  # kernel notices and IPython's iframe advice are not page content
nb_ipywidgets_js = {}  # no widget manager from a CDN: the pages work offline

# -- API reference -------------------------------------------------------------------------
autosummary_generate = True
# Each object is documented where it is defined (ignore-module-all): the facade's re-exports
# link there instead of repeating it.
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True  # a dataclass's "Attributes:" are fields of its entry, not duplicates
# The docstrings name types in prose (``N x 3 array``, ``callable``): not cross-references.
nitpicky = False
suppress_warnings = ["myst.header"]

# -- HTML: offline (no CDN; formulas are Unicode, so no MathJax) ---------------------------
html_theme = "furo"
html_title = f"pkm_pin {release}"


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write norms as ``|q̇|``, which reST reads as a substitution: escape each bar
    outside literals and tables."""
    import re

    for i, line in enumerate(lines):
        if line.lstrip().startswith(("+", "|", "=")):
            continue
        parts = re.split(r"(``.*?``)", line)
        lines[i] = "".join(p if p.startswith("``") else p.replace("|", r"\|") for p in parts)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
