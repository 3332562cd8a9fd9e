"""Lazy re-exports for package ``__init__`` modules: ``import utm_toolkit`` (or a
subpackage) imports nothing heavy; a name's module is imported on first access."""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Any


def lazy_exports(package: str, exports: dict[str, str], namespace: dict[str, Any]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for a package whose public names are ``exports``
    (``name -> "module"`` or ``"module:attribute"``, relative to ``package``); a resolved
    name is stored in ``namespace`` (the package's globals) so it is looked up once."""

    def getattr_(name: str) -> Any:
        target = exports.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        mod, _, attr = target.partition(":")
        value = getattr(import_module(f".{mod}", package), attr or name)
        namespace[name] = value
        return value

    def dir_() -> list[str]:
        return sorted(list(namespace) + list(exports))

    return getattr_, dir_
