"""Sphinx configuration of the utm-toolkit documentation (``make docs``)."""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import apidoc  # noqa: E402  (beside this file)

import utm_toolkit  # noqa: E402

project = "utm-toolkit"
author = "utm-toolkit contributors"
copyright = "utm-toolkit contributors; map data © OpenStreetMap contributors (ODbL)"
release = version = utm_toolkit.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "ARCHITECTURE.md", "tutorials/_generated/**/*.md",
                    "**/README.md"]
root_doc = "index"

# The reference documents what the package defines; every page is generated from the
# package tree on each build, so a new module appears without editing anything here.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"exclude-members": "__init__, __new__"}
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

myst_heading_anchors = 3
html_theme = "alabaster"
html_title = f"utm-toolkit {release}"


def _generate(app: object) -> None:
    apidoc.write_pages(HERE / "api")
    missing = apidoc.undocumented_unexcused()
    if missing:
        raise RuntimeError(
            f"{len(missing)} public names without a docstring (python docs/apidoc.py lists "
            f"them): {', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''}")


def setup(app: object) -> None:
    app.connect("builder-inited", _generate)  # type: ignore[attr-defined]
