"""Sphinx configuration of the utm-toolkit documentation (``make docs``)."""

from __future__ import annotations

import json
import re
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
html_static_path = ["_static"]


def _generate(app: object) -> None:
    apidoc.write_pages(HERE / "api")
    missing = apidoc.undocumented_unexcused()
    if missing:
        raise RuntimeError(
            f"{len(missing)} public names without a docstring (python docs/apidoc.py lists "
            f"them): {', '.join(missing[:10])}{' ...' if len(missing) > 10 else ''}")


#: Lines of a block's output shown on its page; the rest is elided.
MAX_OUTPUT_LINES = 40


def with_outputs(docname: str, text: str,
                 generated: Path = HERE / "tutorials" / "_generated") -> str:
    """A tutorial's source with what each block printed (``outputs.json`` of the tutorial
    runner, keyed by the block's first line) shown under the block."""
    stem = docname.rpartition("/")[2]
    found = generated / stem / "outputs.json"
    if not docname.startswith("tutorials/") or not found.exists():
        return text
    outputs = json.loads(found.read_text())
    lines = text.split("\n")
    for first in sorted((int(k) for k in outputs), reverse=True):
        fence = re.match(r"`*", lines[first - 2]).group(0)  # type: ignore[union-attr]
        end = first - 1
        while end < len(lines) and not lines[end].startswith(fence):
            end += 1
        shown = outputs[str(first)].rstrip("\n").split("\n")
        if len(shown) > MAX_OUTPUT_LINES:
            shown = shown[:MAX_OUTPUT_LINES] + [f"... ({len(shown) - MAX_OUTPUT_LINES} more lines)"]
        block = ["", "````{code-block} text", ":class: tutorial-output", "", *shown, "````"]
        lines[end + 1:end + 1] = block
    return "\n".join(lines)


def _source_read(app: object, docname: str, source: list[str]) -> None:
    if docname.startswith("tutorials/"):
        # A new run of the tutorial rebuilds its page.
        found = HERE / "tutorials" / "_generated" / docname.rpartition("/")[2] / "outputs.json"
        app.env.note_dependency(str(found))  # type: ignore[attr-defined]
    source[0] = with_outputs(docname, source[0])


def setup(app: object) -> None:
    app.connect("builder-inited", _generate)  # type: ignore[attr-defined]
    app.connect("source-read", _source_read)  # type: ignore[attr-defined]
    app.add_css_file("tutorials.css")  # type: ignore[attr-defined]
