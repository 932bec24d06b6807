"""Sphinx configuration of the fastsim_panel documentation.

Build: ``bash scripts/docs.sh`` (``sphinx-build -W --keep-going -b html docs docs/_build/html``).
The workbook column reference and the command-line help are generated at build time from
``fastsim_panel.workbook.columns.COLUMNS`` and ``fastsim_panel.cli.build_parser()``
(extensions in ``docs/_ext``); the gallery in ``examples/gallery`` is executed.  MathJax is
bundled into the site (``sphinx-mathjax-offline``), so equations render offline.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(DOCS / "_ext"))
sys.path.insert(0, str(ROOT))
os.environ.setdefault("NUMBA_CACHE_DIR", str(ROOT / ".numba_cache"))
os.environ.setdefault("MPLBACKEND", "Agg")

import fastsim_panel  # noqa: E402

project = "fastsim_panel"
author = "fastsim_panel contributors"
copyright = "fastsim_panel contributors; vehicle data and cycles from NREL FASTSim (Apache-2.0)"
release = version = fastsim_panel.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.intersphinx",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax 3 copied into _static/mathjax (no CDN)
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "fp_cli_help",
    "fp_workbook_columns",
    "fp_api_docs",
    "fp_offline_math",
]

# the equations render without a network connection: MathJax from the sphinx-mathjax-offline
# package (docs extras), checked after the build by docs/_ext/fp_offline_math.py
mathjax_path = "mathjax/tex-chtml.js"

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "sg_execution_times.rst", "auto_examples/sg_execution_times.rst"]
root_doc = "index"

# --- API reference
autosummary_generate = True
autosummary_imported_members = False
# the module pages' summary tables list what automodule renders: ``__all__`` where a module has
# one (the engine kernel's step phases and other internals stay off the reference)
autosummary_ignore_module_all = False
autodoc_default_options = {"members": True, "show-inheritance": False}
autodoc_typehints = "none"  # numpydoc sections carry the types and units
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# Docstring check on every object the reference renders (warnings are errors, so the build
# fails): PR01 every parameter documented, PR02 no unknown parameter, PR06 type names spelled
# out, GL08 a docstring at all.  FP_DOCS_LAX=1 turns it off for a quick local build.
numpydoc_validation_checks = set() if os.environ.get("FP_DOCS_LAX") else {"PR01", "PR02", "PR06", "GL08"}


def _enum_class_names() -> set[str]:
    """Exact names of the Enum classes: numpydoc checks their parameters against Enum's functional
    API (value, names, module, qualname, type, start, boundary), which no docstring documents."""
    import enum
    import importlib
    import pkgutil
    import re

    names = set()
    for info in pkgutil.walk_packages(fastsim_panel.__path__, "fastsim_panel."):
        if info.name.split(".")[1] in {"dashboard", "cli", "__main__"}:
            continue
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if isinstance(obj, type) and issubclass(obj, enum.Enum) and obj.__module__ == info.name:
                names.add(re.escape(f"{info.name}.{name}") + "$")
                if "." in info.name[len("fastsim_panel."):]:  # re-exported by the parent package
                    names.add(re.escape(f"{info.name.rsplit('.', 1)[0]}.{name}") + "$")
    return names


numpydoc_validation_exclude = {
    r"\._[^.]+$",  # private names
    *_enum_class_names(),
    # docstrings pending: this subpackage is being reworked separately (by name, not with
    # numpydoc_validation_exclude_files, which also skips the numpydoc rendering of the docstring)
    r"^fastsim_panel\.dashboard\.",
}

# --- markdown pages of the repository (docs/*.md)
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3
# numpydoc "References" sections list sources without citing them in the text; several
# submodules share a name (engine.layout / thermal.layout) that short cross-references hit.
suppress_warnings = ["myst.header", "ref.citation", "ref.python"]

# --- executed examples
sphinx_gallery_conf = {
    "examples_dirs": [str(ROOT / "examples" / "gallery")],
    "gallery_dirs": ["auto_examples"],
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "show_memory": False,
    # the computation-times page loads its table scripts from a CDN: not written (offline site)
    "write_computation_times": False,
    "reference_url": {"fastsim_panel": None},
}

intersphinx_mapping = {}

# --- HTML
html_theme = "pydata_sphinx_theme"
html_title = f"fastsim_panel {version}"
html_static_path = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_show_sourcelink = False
nitpicky = False
