"""Sphinx configuration of the skcam documentation.

Build from the repository root (one command, warnings are errors)::

    .venv/bin/python -m sphinx -W --keep-going -b html docs docs/_build/html

The gallery scripts in ``examples/`` run during the build, on small simulated data.
No network access is needed: intersphinx is not configured, so references to
scikit-learn, NumPy or PyTorch objects render as plain text.
"""

import os
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

# The examples run in this process: one OpenMP thread (torch, scikit-learn's gradient
# boosting), since a build machine's cores may be shared and small fits oversubscribed
# run many times slower; a non-interactive matplotlib backend.
os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import gallery_order  # noqa: E402
from sphinx_gallery.sorting import ExplicitOrder  # noqa: E402

import skcam  # noqa: E402

project = "skcam"
author = "skcam developers"
copyright = "skcam developers, BSD-3-Clause"
release = skcam.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "myst_parser",
    "sphinxarg.ext",
    "results",  # docs/_ext/results.py: tables rendered from benchmarks/results/
]

exclude_patterns = ["_build", "generated/api_sections.rst", "**.ipynb_checkpoints",
                    "persistence_and_io_notes.md",  # included by persistence_and_io.rst
                    "auto_examples/*.md5", "auto_examples/*.py", "auto_examples/*.ipynb",
                    "auto_examples/*.zip"]
# Markdown pages (docs/design.md) are read by myst-parser.
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_heading_anchors = 3
root_doc = "index"
default_role = "literal"
nitpicky = False  # no intersphinx inventories: sklearn/numpy names stay plain text

# -- autodoc / autosummary / numpydoc ----------------------------------------------------
autosummary_generate = False  # docs/_ext/apigen.py writes the stubs
autosummary_imported_members = True
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"
autodoc_member_order = "bysource"
numpydoc_show_class_members = False
numpydoc_show_inherited_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False


# -- docstring rendering fixes -------------------------------------------------------------
# Both run after numpydoc (priority 600 > numpydoc's 500) on the reStructuredText it
# produced, and change nothing in a docstring that already renders cleanly.
_TYPE_LINE = re.compile(r"^(\s*\*\*[^*]+\*\* : )(.*)$")
_TRAILING_UNDERSCORE = re.compile(r"(?<![`\w\\])([A-Za-z]\w*?)_(?=[,)\]\s]|$)")
_BORDER = re.compile(r"^(\s*)(=+(?:  +=+)+)\s*$")


def _escape_type_underscores(lines):
    """``ndarray of shape (n_features_in_,)``: a word ending in ``_`` is an rst reference.

    scikit-learn writes such shapes as ``(`n_features_in_`,)``; plain names in a
    parameter's type line are escaped here so that they render as text.
    """
    for i, line in enumerate(lines):
        m = _TYPE_LINE.match(line)
        if m and "`" not in m.group(2):
            lines[i] = m.group(1) + _TRAILING_UNDERSCORE.sub(r"\1\\_", m.group(2))


def _realign_simple_tables(lines):
    """Re-draw a simple table whose cell text runs past its column borders."""
    i = 0
    while i < len(lines):
        m = _BORDER.match(lines[i])
        if not m:
            i += 1
            continue
        indent, n_cols = m.group(1), len(m.group(2).split())
        block = [i]
        j = i + 1
        while j < len(lines) and lines[j].strip() and len(block) < 3:
            if _BORDER.match(lines[j]):
                block.append(j)
            j += 1
        if len(block) < 3:
            i += 1
            continue
        end = block[2]
        rows = [k for k in range(i + 1, end) if not _BORDER.match(lines[k])]
        cells = [re.split(r"\s{2,}", lines[k].strip(), maxsplit=n_cols - 1) for k in rows]
        widths = [max(len(c[col]) if col < len(c) else 0 for c in cells)
                  for col in range(n_cols)]
        border = indent + "  ".join("=" * max(w, 1) for w in widths)
        for k in block:
            lines[k] = border
        for k, c in zip(rows, cells, strict=True):
            c = c + [""] * (n_cols - len(c))
            lines[k] = (indent + "  ".join(v.ljust(w) for v, w in zip(c, widths, strict=True))
                        ).rstrip()
        i = end + 1


def _fix_docstring(app, what, name, obj, options, lines):
    _escape_type_underscores(lines)
    _realign_simple_tables(lines)


def _skip_member(app, what, name, obj, skip, options):
    # sklearn's generated ``set_{method}_request`` methods document metadata routing
    # with references into sklearn's own user guide; they are sklearn's API, not ours.
    if name.startswith("set_") and name.endswith("_request"):
        return True
    return skip


# -- sphinx-gallery ----------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    # Every plot_*.py is executed during the build: each is sized to run in seconds.
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"__init__\.py|/_",
    "subsection_order": ExplicitOrder([f"../examples/{s}" for s in gallery_order.SECTIONS]),
    "within_subsection_order": "gallery_order.ExampleOrder",
    "doc_module": ("skcam",),
    "backreferences_dir": "generated/backreferences",
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "remove_config_comments": True,
    "write_computation_times": True,
    "min_reported_time": 0,
    "show_memory": False,
    "download_all_examples": False,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "log_level": {"backreference_missing": "debug"},
}

# -- HTML ---------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"skcam {release}"
html_static_path = ["_static"]
html_css_files = ["skcam.css"]
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 5,
    "use_edit_page_button": False,
    # the results pages' tables are wide: give them the page's width
    "secondary_sidebar_items": {"**": ["page-toc"], **{
        f"results/{page}": [] for page in
        ("index", "models", "simulator", "study", "online", "performance")}},
}
html_sidebars = {"index": [], "install": [], "quickstart": []}
html_show_sourcelink = False


def setup(app):
    app.connect("autodoc-skip-member", _skip_member)
    app.connect("autodoc-process-docstring", _fix_docstring, priority=600)


# -- API reference: generated from the packages' __all__ at each build -------------------
import apigen  # noqa: E402

apigen.write_api(DOCS / "generated" / "api_sections.rst")
