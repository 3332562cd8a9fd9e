"""The documentation's machinery (docs/): every public name has a docstring, the reference
covers every public module, and the tutorial runner reads each kind of step of a page.

``make docs`` runs the tutorials and builds the pages; these checks are the fast part of it,
so ``make test`` catches an undocumented name before the docs build does.
"""

from __future__ import annotations

import importlib.util
import pkgutil
import re
import sys
from pathlib import Path
from types import ModuleType

import utm_toolkit

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"_docs_{name}", DOCS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


apidoc = _load("apidoc")
runner = _load("run_tutorials")


def test_every_public_name_has_a_docstring() -> None:
    missing = apidoc.undocumented_unexcused()
    assert not missing, f"public names without a docstring: {missing}"


def test_the_reference_covers_every_module_without_an_underscore() -> None:
    found = {m.name for m in pkgutil.walk_packages(utm_toolkit.__path__, "utm_toolkit.")}
    public = {m for m in found if not any(p.startswith("_") for p in m.split("."))}
    assert set(apidoc.public_modules()) == (public | {"utm_toolkit"}) - apidoc.SKIP
    assert "utm_toolkit.planners.ompl.planner" in public  # subpackages are walked too


def test_the_check_finds_a_missing_docstring(tmp_path: Path) -> None:
    pkg = tmp_path / "docpkg"
    (pkg / "_private").mkdir(parents=True)
    (pkg / "__init__.py").write_text('"""A package."""\n')
    (pkg / "_private" / "__init__.py").write_text("def hidden():\n    pass\n")
    (pkg / "mod.py").write_text(
        '"""A module."""\nimport dataclasses\n\n\ndef documented():\n    """Yes."""\n\n\n'
        "def bare():\n    pass\n\n\n@dataclasses.dataclass\nclass Point:\n    x: float\n\n"
        "    @property\n    def norm(self):\n        return abs(self.x)\n\n"
        "    def _private(self):\n        pass\n")
    sys.path.insert(0, str(tmp_path))
    try:
        assert apidoc.public_modules("docpkg") == ["docpkg", "docpkg.mod"]
        assert apidoc.undocumented("docpkg") == [
            "docpkg.mod.Point", "docpkg.mod.Point.norm", "docpkg.mod.bare"]
    finally:
        sys.path.remove(str(tmp_path))
        for name in [m for m in sys.modules if m == "docpkg" or m.startswith("docpkg.")]:
            del sys.modules[name]


def test_the_runner_reads_every_kind_of_step(tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text("\n".join([
        "# A page", "", "```python", "x = 1", "```", "",
        "```console", "$ utm planners", "$ utm plan --world helsinki \\", "    --json", "```",
        "", "```{code-block} toml", ":caption: pkg/pyproject.toml", "", "[project]", "```",
        "", "```toml", "shown = true", "```", "",
        "% screenshot: scene.html -> scene.png", "",
    ]))
    steps = runner.parse(page)
    assert [s["kind"] for s in steps] == ["python", "shell", "shell", "file", "screenshot"]
    assert steps[0]["code"] == "x = 1\n" and steps[0]["line"] == 4
    assert steps[2]["code"] == "utm plan --world helsinki --json"
    assert steps[3]["name"] == "pkg/pyproject.toml" and steps[3]["code"] == "[project]\n"
    assert (steps[4]["scene"], steps[4]["image"]) == ("scene.html", "scene.png")


def test_a_missing_browser_leaves_a_placeholder_image(tmp_path: Path) -> None:
    out = tmp_path / "shot.png"
    note = runner._placeholder(out, "no browser")
    assert note == "screenshot skipped: no browser"
    from matplotlib.image import imread

    assert imread(out).shape[:2] == (40, 320)


def test_every_tutorial_is_in_the_index_and_shows_only_its_own_pictures() -> None:
    tutorials = DOCS / "tutorials"
    index = (tutorials / "index.md").read_text()
    pages = sorted(p for p in tutorials.glob("*.md") if p.name != "index.md")
    assert len(pages) >= 5
    for page in pages:
        assert f"\n{page.stem}\n" in index, f"{page.name} is not in tutorials/index.md"
        text = page.read_text()
        made = {s["image"] for s in runner.parse(page) if s["kind"] == "screenshot"}
        for image in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
            assert image.startswith(f"_generated/{page.stem}/"), image
            name = image.rsplit("/", 1)[1]
            # every picture is written by the page's own code or by its screenshot step
            assert name in made or f'"{name}"' in text, f"{page.name}: nothing makes {name}"


def test_a_blocks_output_is_shown_under_it(tmp_path: Path) -> None:
    conf = _load("conf")
    (tmp_path / "page").mkdir()
    (tmp_path / "page" / "outputs.json").write_text('{"4": "42\\n", "8": "$ utm x\\nok\\n"}')
    text = "# P\n\n```python\nprint(42)\n```\n\n```console\n$ utm x\n```\nafter"
    shown = conf.with_outputs("tutorials/page", text, tmp_path).split("\n")
    assert shown[shown.index("print(42)") + 2:shown.index("print(42)") + 7] == [
        "", "````{code-block} text", ":class: tutorial-output", "", "42"]
    assert shown[-4:] == ["$ utm x", "ok", "````", "after"]
    assert conf.with_outputs("api/x", text, tmp_path) == text
