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


class OutputError(InputError):
    """A file or folder the user asked for could not be written (read-only, full disk, a
    path that is not a file, a folder holding another run)."""


class WorldError(InputError):
    """A world source (SDF, mesh, city spec) could not be loaded."""


class PlanningError(UTMError):
    """A planning problem is ill-posed (start/goal outside, in an obstacle, in the margin)."""


class InvalidEndpointError(PlanningError):
    """The start or the goal (``which``) cannot be planned from or to: outside the world or
    its grid, in an obstacle, inside the margin, or with no certified way onto the free
    space. A planner reports it as the status ``invalid_start`` / ``invalid_goal``."""

    def __init__(self, which: str, message: str) -> None:
        super().__init__(message)
        self.which = "goal" if which == "goal" else "start"


class UnknownNameError(InputError, KeyError):
    """An unknown planner, heuristic, vehicle, regulation, ... ; the message lists valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ResourceError(UTMError, MemoryError):
    """A request would exceed memory or another resource; the message gives the estimate."""


class SimulationError(UTMError):
    """A simulation diverged or was configured outside what is stable or reachable."""


class Terminated(BaseException):  # noqa: N818 - a signal, like KeyboardInterrupt
    """SIGTERM (or SIGHUP) arrived. The ``utm`` command raises it in the main thread, as
    Python raises KeyboardInterrupt for SIGINT, so ``finally`` blocks run, finished work is
    kept and the command exits with status 128 + ``signum``. Not an error of the input."""

    def __init__(self, signum: int = 15) -> None:
        super().__init__(signum)
        self.signum = int(signum)


def interruption(exc: BaseException | None) -> BaseException | None:
    """The KeyboardInterrupt or :class:`Terminated` that ``exc`` is or was caused by (its
    ``__cause__``/``__context__`` chain), else None: native code (numba's object mode, for
    one) may turn an interrupt into a SystemError, which must still end the command."""
    seen = 0
    while exc is not None and seen < 50:
        if isinstance(exc, KeyboardInterrupt | Terminated):
            return exc
        exc = exc.__cause__ or exc.__context__
        seen += 1
    return None


def unknown_name(kind: str, name: str, valid: list[str] | tuple[str, ...]) -> UnknownNameError:
    """Build the standard 'unknown X' error listing the valid names."""
    return UnknownNameError(f"unknown {kind} {name!r}; expected one of: {', '.join(sorted(valid))}")
