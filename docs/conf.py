"""Sphinx configuration: silowf's reference documentation, generated from the docstrings (``make docs``).

The Markdown pages of ``docs/`` are read by myst-parser; the API pages under ``docs/reference/`` by autodoc
(napoleon for the few NumPy-style sections). The package is imported from the environment Sphinx
runs in (the editable install of ``make setup``), so the compiled cores (``cg._core``, the reference engine)
are the installed ones. Build: ``sphinx-build -W --keep-going -b html docs build/docs``.
"""

from __future__ import annotations

import importlib

from sphinx.ext.napoleon.docstring import NumpyDocstring

import silowf

project = "silowf"
author = "the silowf authors"
release = silowf.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"

# Docstrings are plain prose with ``literals``; a few have NumPy-style sections (``Parameters`` over a
# ``----------`` rule), which napoleon turns into reST. Napoleon's own handler is off (both styles False):
# _numpy_sections below applies it to all but data and attribute docstrings, whose first line napoleon would
# read as "type: description" wherever it has a colon.
napoleon_google_docstring = False
napoleon_numpy_docstring = False
napoleon_use_rtype = False

# pydantic's own members of the scene models are not silowf's API
autodoc_default_options = {"members": True, "show-inheritance": True,
                           "exclude-members": "model_config, model_post_init, model_fields, model_computed_fields"}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True

# Markdown headings become link targets, so pages can link to ``file.md#a-heading``.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
html_title = f"silowf {release}"


def _bind_lazy_names(module_names: tuple[str, ...]) -> None:
    """Bind the names that a module imports on first use (its module ``__getattr__``) as attributes.

    autodoc lists a module's members from its ``__dict__``, so without this the lazily imported names of
    ``__all__`` (``silowf.ExportResult``, ``silowf.export.export``, …) would be left out of the reference.
    """
    for module_name in module_names:
        module = importlib.import_module(module_name)
        for name in getattr(module, "__all__", ()):
            if name not in vars(module):
                setattr(module, name, getattr(module, name))


_bind_lazy_names(("silowf", "silowf.export"))


def _numpy_sections(app, what, name, obj, options, lines) -> None:
    """autodoc-process-docstring: NumPy-style sections to reST, except in data and attribute docstrings."""
    if what not in ("attribute", "data", "property"):
        lines[:] = NumpyDocstring(lines, app.config, app, what, name, obj, options).lines()


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _numpy_sections)
