"""The toolkit's exceptions: one base class, messages that name the input and what was expected."""

from __future__ import annotations


class UTMError(Exception):
    """Base class of every error the toolkit raises on purpose.

    The message is one line that names the offending input (file, field, option or value) and
    what was expected. The CLI prints it and exits with status 2.
    """


class InputError(UTMError, ValueError):
    """A file, option or value given by the user is malformed or out of range."""


class MapFormatError(InputError):
    """A map file (YAML, PGM, NPY) could not be read or is inconsistent."""


class WorldError(InputError):
    """A world source (SDF, mesh, city spec) could not be loaded."""


class PlanningError(UTMError):
    """A planning problem is ill-posed (start/goal outside, in an obstacle, in the margin)."""


class UnknownNameError(InputError, KeyError):
    """An unknown planner, heuristic, vehicle, regulation, ... ; the message lists valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ResourceError(UTMError, MemoryError):
    """A request would exceed memory or another resource; the message gives the estimate."""


class SimulationError(UTMError):
    """A simulation diverged or was configured outside what is stable or reachable."""


def unknown_name(kind: str, name: str, valid: list[str] | tuple[str, ...]) -> UnknownNameError:
    """Build the standard 'unknown X' error listing the valid names."""
    return UnknownNameError(f"unknown {kind} {name!r}; expected one of: {', '.join(sorted(valid))}")
