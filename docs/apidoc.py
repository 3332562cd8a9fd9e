"""The API reference's pages, generated from the package tree, and the check that every public
name has a docstring.

A module is public when no part of its dotted name starts with an underscore; its public names
are its ``__all__`` or, without one, the classes and functions it defines whose names do not
start with an underscore. A public class's public methods and properties are public too. So a
module added to the package appears in the reference on the next build, and the build fails
while one of its public names has no docstring.

Run as a script (``python docs/apidoc.py``) it prints the undocumented names and exits 1 when
there are any; ``docs/conf.py`` writes the pages and fails the build the same way.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil
import sys
import types
from pathlib import Path
from types import ModuleType

PACKAGE = "utm_toolkit"
#: Modules that are entry points, not an API (``python -m utm_toolkit.cli``).
SKIP = {"utm_toolkit.cli.__main__"}


def public_modules(package: str = PACKAGE) -> list[str]:
    """Every public module of ``package`` (itself included), sorted by name."""
    root = importlib.import_module(package)
    names = [package]
    for info in pkgutil.walk_packages(root.__path__, prefix=f"{package}."):
        if info.name in SKIP or any(p.startswith("_") for p in info.name.split(".")):
            continue
        names.append(info.name)
    return sorted(names)


def _is_api(obj: object) -> bool:
    return inspect.isclass(obj) or inspect.isfunction(obj)


def public_names(mod: ModuleType) -> tuple[list[str], list[str]]:
    """``(defined, reexported)``: the public classes and functions ``mod`` defines, and the
    names of its ``__all__`` that another module defines."""
    names = getattr(mod, "__all__", None)
    if names is None:
        names = [n for n, v in vars(mod).items()
                 if not n.startswith("_") and _is_api(v)
                 and getattr(v, "__module__", None) == mod.__name__]
    defined, reexported = [], []
    for name in sorted(names):
        obj = getattr(mod, name)
        if _is_api(obj) and getattr(obj, "__module__", None) == mod.__name__:
            defined.append(name)
        elif _is_api(obj) or isinstance(obj, ModuleType):
            reexported.append(name)
        else:
            defined.append(name)  # a constant: documented by a ``#:`` comment or the module
    return defined, reexported


def _own_doc(obj: object) -> str | None:
    doc = obj.__doc__ if inspect.isfunction(obj) else vars(obj).get("__doc__")
    if inspect.isclass(obj) and dataclasses.is_dataclass(obj) and doc is not None \
            and doc.startswith(f"{obj.__name__}("):
        return None  # the signature dataclasses writes when there is no docstring
    return doc if doc and doc.strip() else None


def members(cls: type) -> list[str]:
    """The public methods and properties ``cls`` itself defines."""
    out = []
    for name, value in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(value, (staticmethod, classmethod)):
            value = value.__func__
        if inspect.isfunction(value) or isinstance(value, property):
            out.append(name)
    return sorted(out)


def undocumented(package: str = PACKAGE) -> list[str]:
    """Dotted names of the public modules, classes, functions, methods and properties that
    have no docstring (a method may inherit its base class's)."""
    missing = []
    for modname in public_modules(package):
        mod = importlib.import_module(modname)
        if not (mod.__doc__ or "").strip():
            missing.append(modname)
        defined, _ = public_names(mod)
        for name in defined:
            obj = getattr(mod, name)
            if not _is_api(obj):
                continue
            if _own_doc(obj) is None:
                missing.append(f"{modname}.{name}")
            if inspect.isclass(obj):
                for m in members(obj):
                    if not inspect.getdoc(getattr(obj, m)):
                        missing.append(f"{modname}.{name}.{m}")
    return missing


#: Names still without a docstring in parts other engineers are rewriting (one per line);
#: the build fails on any other undocumented name. Remove a line once its name is documented.
EXCUSED = Path(__file__).with_name("undocumented.txt")


def excused() -> set[str]:
    """The names of ``docs/undocumented.txt`` (comments and blank lines skipped)."""
    if not EXCUSED.exists():
        return set()
    lines = (ln.split("#", 1)[0].strip() for ln in EXCUSED.read_text().splitlines())
    return {ln for ln in lines if ln}


def undocumented_unexcused(package: str = PACKAGE) -> list[str]:
    """:func:`undocumented` less the excused names."""
    allowed = excused()
    return [n for n in undocumented(package) if n not in allowed]


def _module_page(modname: str) -> str:
    mod = importlib.import_module(modname)
    title = f"``{modname}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {modname}", "   :no-members:", ""]
    defined, reexported = public_names(mod)
    subs = [m for m in public_modules(PACKAGE) if m.rpartition(".")[0] == modname]
    if subs:
        lines += [".. rubric:: Modules", ""] + [f"- :mod:`{m}`" for m in subs] + [""]
    if reexported:
        lines += [".. rubric:: Re-exported here", ""]
        for name in reexported:
            obj = getattr(mod, name)
            if isinstance(obj, ModuleType):
                lines.append(f"- :mod:`{obj.__name__}`")
            else:
                role = "class" if inspect.isclass(obj) else "func"
                lines.append(f"- ``{name}``: :{role}:`{obj.__module__}.{obj.__qualname__}`")
        lines.append("")
    api = [n for n in defined if _is_api(getattr(mod, n))]
    if api:
        lines += [".. rubric:: Contents", "", ".. autosummary::", ""]
        lines += [f"   {n}" for n in api] + [""]
    for name in defined:
        obj = getattr(mod, name)
        if inspect.isclass(obj):
            lines += [f".. autoclass:: {modname}.{name}", "   :members:",
                      "   :show-inheritance:", ""]
        elif inspect.isfunction(obj):
            lines += [f".. autofunction:: {modname}.{name}", ""]
        elif isinstance(obj, (types.GenericAlias, types.UnionType)):
            # A type alias: autodoc cannot format it as data; its definition says it all.
            lines += [f".. py:data:: {name}", f"   :value: {obj!r}", ""]
        else:
            lines += [f".. autodata:: {modname}.{name}", "   :no-value:", ""]
    return "\n".join(lines)


def write_pages(out: Path) -> list[str]:
    """Write ``out/<module>.rst`` for every public module and ``out/index.rst``; remove pages
    of modules that are gone. Returns the module names."""
    out.mkdir(parents=True, exist_ok=True)
    modules = public_modules(PACKAGE)
    keep = {f"{m}.rst" for m in modules} | {"index.rst"}
    for old in out.glob("*.rst"):
        if old.name not in keep:
            old.unlink()
    for modname in modules:
        _write_if_changed(out / f"{modname}.rst", _module_page(modname))
    index = ["API reference", "=============", "",
             "Every public module of the package, generated from its docstrings.", "",
             ".. toctree::", "   :maxdepth: 1", ""] + [f"   {m}" for m in modules]
    _write_if_changed(out / "index.rst", "\n".join(index) + "\n")
    return modules


def _write_if_changed(path: Path, text: str) -> None:
    # Unchanged pages keep their time stamps, so an incremental build rereads only new ones.
    if not path.exists() or path.read_text() != text:
        path.write_text(text)


if __name__ == "__main__":
    every = undocumented()
    allowed = excused()
    bad = [n for n in every if n not in allowed]
    for name in bad:
        print(f"undocumented public name: {name}")
    for name in sorted(allowed - set(every)):
        print(f"note: {name} is documented or gone; remove it from {EXCUSED.name}")
    print(f"{len(public_modules())} public modules, {len(bad)} undocumented public names "
          f"({len(allowed & set(every))} excused in {EXCUSED.name})")
    sys.exit(1 if bad else 0)
