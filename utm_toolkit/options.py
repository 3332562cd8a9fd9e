"""Typed options of pluggable components (planners, traffic strategies): one definition,
one validation, one message format ("option 'x' of planner 'y': ...")."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InputError, unknown_name


@dataclass(frozen=True)
class Option:
    """A typed option (of a planner, a traffic strategy, ...) with its default and doc."""

    name: str
    type: type
    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    min: float | None = None
    max: float | None = None

    def validate(self, value: Any, owner: str) -> Any:
        """Coerce and check ``value``; raise InputError naming the option, its ``owner``
        (e.g. ``planner 'astar3d'``) and the range."""
        where = f"option {self.name!r} of {owner}"
        if self.type is bool:
            if isinstance(value, str):
                low = value.strip().lower()
                if low in ("1", "true", "yes", "on"):
                    value = True
                elif low in ("0", "false", "no", "off"):
                    value = False
                else:
                    raise InputError(f"{where}: {value!r} is not a boolean (true/false)")
            elif not isinstance(value, bool | np.bool_):
                raise InputError(f"{where}: {value!r} is not a boolean (true/false)")
            value = bool(value)
        elif self.type in (int, float):
            if isinstance(value, bool):
                raise InputError(f"{where}: expected {self.type.__name__}, got {value!r}")
            try:
                num = float(value)
            except (TypeError, ValueError):
                raise InputError(f"{where}: expected {self.type.__name__}, got {value!r}") from None
            if not math.isfinite(num):  # int(inf) would raise OverflowError
                raise InputError(f"{where}: expected a finite {self.type.__name__}, got {num}")
            if self.type is int:
                if num != int(num):
                    raise InputError(f"{where}: expected an integer, got {value!r}")
                value = int(num)
            else:
                value = num
            if self.min is not None and value < self.min:
                raise InputError(f"{where}: {value} is below the minimum {self.min}")
            if self.max is not None and value > self.max:
                raise InputError(f"{where}: {value} is above the maximum {self.max}")
        elif self.type is str and not isinstance(value, str):
            raise InputError(f"{where}: expected a string, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise InputError(
                f"{where}: {value!r} is not one of {', '.join(map(str, self.choices))}"
            )
        return value


def configure(options: Sequence[Option], given: Mapping[str, Any], owner: str
              ) -> dict[str, Any]:
    """Every option's value: the defaults, with ``given`` validated over them; an unknown
    name is an error listing the valid ones (``owner`` as in :meth:`Option.validate`)."""
    specs = {o.name: o for o in options}
    for k in given:
        if k not in specs:
            raise unknown_name(f"option of {owner}:", k, list(specs) or ["(none)"])
    cfg = {o.name: o.default for o in options}
    for k, v in given.items():
        cfg[k] = specs[k].validate(v, owner)
    return cfg
