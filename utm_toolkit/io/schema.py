"""The shape of a document read back (a manifest, a journal line) checked before any of its
fields is used: required keys, types, finite numbers within bounds.

A shape is a small tree of the classes below; :func:`check_shape` walks the document along
it (the walk follows the shape, never the document, so a 100 000-deep document costs no
more than the shape's depth) and raises one line naming the file, the key and what was
expected::

    LINE = Obj({"scenario": Str(), "run": Int(0, MAX_RUNS), "time_ms": Num(0, 1e12)},
               optional={"message": Str()})
    check_shape(doc, LINE, "routes.jsonl line 3")
    # InputError: routes.jsonl line 3: run: expected an integer from 0 to 1000000,
    #             got inf
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..errors import InputError
from .inputs import ErrorType, shown


class _Mismatch(Exception):  # noqa: N818 - internal, never escapes check_shape
    def __init__(self, at: str, expected: str, value: Any, missing: bool = False) -> None:
        super().__init__(at)
        self.at, self.expected, self.value, self.missing = at, expected, value, missing


def _join(at: str, key: str | int) -> str:
    if isinstance(key, int):
        return f"{at}[{key}]"
    return f"{at}.{key}" if at else key


def describe(value: Any) -> str:
    """A short description of a JSON value for a message (``a list``, ``the string 'x'``)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list | tuple):
        return "a list"
    if isinstance(value, str):
        return f"the string {shown(value)}"
    return shown(value)


class Shape:
    """What a value must be; subclasses say what (``what``) and check it (``check``)."""

    what = "anything"

    def check(self, value: Any, at: str) -> None:
        """Raise :class:`_Mismatch` unless ``value`` has this shape."""

    def fail(self, at: str, value: Any) -> _Mismatch:
        """The mismatch error of ``value`` at ``at``."""
        return _Mismatch(at, self.what, value)


class Anything(Shape):
    """Any value (for data that is only compared or copied, never read field by field)."""


class Str(Shape):
    """A string, optionally one of ``choices`` and at most ``max_chars`` long."""

    def __init__(self, choices: Sequence[str] | None = None, max_chars: int = 1 << 20
                 ) -> None:
        self.choices = tuple(choices) if choices is not None else None
        self.max_chars = max_chars
        self.what = ("one of " + ", ".join(repr(c) for c in self.choices) if self.choices
                     else "a string")

    def check(self, value: Any, at: str) -> None:
        if not isinstance(value, str) or len(value) > self.max_chars or (
                self.choices is not None and value not in self.choices):
            raise self.fail(at, value)


class Bool(Shape):
    """A JSON boolean."""
    what = "true or false"

    def check(self, value: Any, at: str) -> None:
        if not isinstance(value, bool):
            raise self.fail(at, value)


class Int(Shape):
    """An integer (not a boolean, not a float) in ``[lo, hi]``."""

    def __init__(self, lo: int, hi: int) -> None:
        self.lo, self.hi = lo, hi
        self.what = f"an integer from {lo} to {hi}"

    def check(self, value: Any, at: str) -> None:
        if isinstance(value, bool) or not isinstance(value, int) or \
                not self.lo <= value <= self.hi:
            raise self.fail(at, value)


class Num(Shape):
    """A finite number (not a boolean) in ``[lo, hi]``."""

    def __init__(self, lo: float, hi: float) -> None:
        self.lo, self.hi = lo, hi
        self.what = f"a finite number from {lo:g} to {hi:g}"

    def check(self, value: Any, at: str) -> None:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(at, value)
        try:
            f = float(value)
        except OverflowError:  # an integer beyond float range
            raise self.fail(at, value) from None
        if not (math.isfinite(f) and self.lo <= f <= self.hi):
            raise self.fail(at, value)


class Opt(Shape):
    """``shape`` or null."""

    def __init__(self, shape: Shape) -> None:
        self.shape = shape
        self.what = f"{shape.what} or null"

    def check(self, value: Any, at: str) -> None:
        if value is not None:
            try:
                self.shape.check(value, at)
            except _Mismatch as m:
                if m.at == at:  # the value itself, not one inside it
                    raise self.fail(at, value) from None
                raise


class List(Shape):
    """A list of ``min_items`` to ``max_items`` values of shape ``item`` (exactly ``size``
    if given)."""

    def __init__(self, item: Shape, max_items: int = 1 << 24, size: int | None = None,
                 min_items: int = 0) -> None:
        self.item, self.max_items, self.size, self.min_items = item, max_items, size, min_items
        self.what = (f"a list of {size} ({item.what})" if size is not None
                     else f"a list of at least {min_items} ({item.what})" if min_items
                     else f"a list of ({item.what})")

    def check(self, value: Any, at: str) -> None:
        if not isinstance(value, list) or not self.min_items <= len(value) <= self.max_items \
                or (self.size is not None and len(value) != self.size):
            raise self.fail(at, value)
        if isinstance(self.item, Anything):
            return
        check = self.item.check
        for k, v in enumerate(value):
            check(v, _join(at, k))


class Map(Shape):
    """A mapping of string keys to values of shape ``values`` (any keys)."""

    def __init__(self, values: Shape | None = None, max_items: int = 1 << 20) -> None:
        self.values = values or Anything()
        self.max_items = max_items
        self.what = "a mapping"

    def check(self, value: Any, at: str) -> None:
        if not isinstance(value, dict) or len(value) > self.max_items:
            raise self.fail(at, value)
        if isinstance(self.values, Anything):
            return
        for k, v in value.items():
            self.values.check(v, _join(at, str(k)))


class Obj(Shape):
    """A mapping with the ``required`` keys and, when present, the ``optional`` ones, each
    of its shape; other keys are allowed (a newer writer may add some)."""

    def __init__(self, required: Mapping[str, Shape],
                 optional: Mapping[str, Shape] | None = None) -> None:
        self.required = dict(required)
        self.optional = dict(optional or {})
        self.what = "a mapping with " + ", ".join(self.required) if self.required else \
            "a mapping"

    def check(self, value: Any, at: str) -> None:
        if not isinstance(value, dict):
            raise self.fail(at, value)
        for k, shape in self.required.items():
            if k not in value:
                raise _Mismatch(_join(at, k), shape.what, None, missing=True)
            shape.check(value[k], _join(at, k))
        for k, shape in self.optional.items():
            if k in value:
                shape.check(value[k], _join(at, k))

    def extend(self, required: Mapping[str, Shape] | None = None,
               optional: Mapping[str, Shape] | None = None) -> Obj:
        """This shape with more keys."""
        return Obj({**self.required, **(required or {})},
                   {**self.optional, **(optional or {})})


def check_shape(value: Any, shape: Shape, where: str, error: ErrorType = InputError) -> Any:
    """``value`` if it has ``shape``; else one line ``"<where>: <key>: expected ..., got
    ..."`` (``"<where>: <key> is missing (expected ...)"``) as ``error``."""
    try:
        shape.check(value, "")
    except _Mismatch as m:
        at = m.at or "the document"
        if m.missing:
            raise error(f"{where}: {at} is missing (expected {m.expected})") from None
        raise error(f"{where}: {at}: expected {m.expected}, got {describe(m.value)}"
                    ) from None
    return value
