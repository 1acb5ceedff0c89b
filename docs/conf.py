"""Sphinx configuration of the skgp_ehsi documentation.

Build from the repository root with::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The build needs no network: intersphinx is off, so references to numpy, pandas or
scikit-learn objects render as plain names instead of links.
"""

import os
import sys
from pathlib import Path

import skgp_ehsi

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent

# The local extension (parameter tables, benchmark results) lives beside this file; the package
# itself comes from the environment (``pip install -e ".[docs]"``), so the API pages document
# what users import.
sys.path.insert(0, str(DOCS / "_ext"))

# Gallery examples draw with matplotlib; no display is needed or wanted during a build.
os.environ.setdefault("MPLBACKEND", "Agg")

project = "skgp_ehsi"
author = "skgp_ehsi developers"
copyright = "skgp_ehsi developers"
version = release = skgp_ehsi.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "skgp_docs",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
# The gallery sources are rendered by sphinx-gallery into auto_examples/; read as pages of
# their own they would be orphans.
exclude_patterns = ["_build", "examples", "examples/**", "**/.ipynb_checkpoints"]

# -- API reference -------------------------------------------------------------------------
autosummary_generate = True
autodoc_typehints = "none"  # the numpydoc sections already give the types, in words
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True

# -- Markdown pages written by others (docs/*.md) ------------------------------------------
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# -- HTML ------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"skgp_ehsi {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_show_sourcelink = False
# Single pages have no section navigation; an empty left sidebar would only take room.
single_pages = ("index", "getting_started", "paper_experiment", "benchmarks")
html_sidebars = {page: [] for page in single_pages}

# -- Gallery ---------------------------------------------------------------------------------
# The case study reads a measured record that is not part of the package (its docstring says
# where it comes from). A build without it leaves that page out instead of failing.
from skgp_docs import case_study_record  # noqa: E402

sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py" if case_study_record() else r"plot_hydraulic_actuator",
    # Reading order, from docs/_ext/skgp_docs.py (a dotted name keeps the config picklable).
    "within_subsection_order": "skgp_docs.GalleryOrder",
    "doc_module": ("skgp_ehsi",),
    "backreferences_dir": "gen_modules/backreferences",
    # A failing example must fail the build, not leave a page with a traceback.
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "download_all_examples": False,
    # The timing tables would be written into docs/ itself and show up as untracked files.
    "write_computation_times": False,
    "min_reported_time": 1,
    "show_signature": False,
    "remove_config_comments": True,
}
