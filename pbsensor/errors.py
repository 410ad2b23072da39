"""Exception hierarchy of pbsensor.

Every error a user can cause with bad input derives from :class:`PbsensorError`;
the command line turns them into one line on stderr and exit status 2.
Programming errors stay ordinary Python exceptions.

This module is the lowest layer with :mod:`pbsensor.enums`: every exception class of
the package lives here, so that any layer can raise any of them without importing a
layer above it.  Messages describe the input (file, record, field, value and what was
expected), never a command-line flag: the CLI adds those.

The tree::

    PbsensorError
    ├── InputError            bad input record (file, record, field)
    │   ├── SceneError        scene document
    │   ├── GcpError          ground control point record
    │   ├── RpcError          RPC model or file
    │   ├── EphemerisError    state vectors (also a ValueError)
    │   └── BundleError       bundle adjustment cannot be done
    ├── ProjectionError       errcheck=True and some points failed
    ├── OptionError           a function's options that do not fit (also a ValueError)
    ├── Cancelled             a progress callback asked to stop
    └── LimitError            an input past a physical or resource limit (also a ValueError)

    Interrupted (a BaseException, like KeyboardInterrupt): SIGINT or SIGTERM arrived;
    raised by the command line's signal handler so that every temporary file is removed
    on the way out (exit status 128 + signal number).
"""

from __future__ import annotations

import os

__all__ = [
    "PbsensorError",
    "InputError",
    "SceneError",
    "GcpError",
    "RpcError",
    "ProductError",
    "EphemerisError",
    "BundleError",
    "ProjectionError",
    "OptionError",
    "Cancelled",
    "LimitError",
    "Interrupted",
    "MissingDependencyError",
]


class PbsensorError(Exception):
    """Base class of every error caused by bad input or an impossible request."""


class InputError(PbsensorError):
    """A bad input record, naming the file, the record and the field.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : str, optional
        The file the record came from.
    record : int or str, optional
        The record (1-based data line, feature id, GCP id ...).
    field : str, optional
        The field (column, JSON key path ...).
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | os.PathLike[str] | None = None,
        record: int | str | None = None,
        field: str | None = None,
    ) -> None:
        # one line, always: a newline quoted from the input is shown as \n
        self.message = message.replace("\r", "\\r").replace("\n", "\\n")
        self.path = None if path is None else str(path)
        self.record = record
        self.field = field
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.path is not None:
            where.append(self.path)
        if self.record is not None:
            where.append(f"record {self.record}")
        if self.field is not None:
            where.append(f"field '{self.field}'")
        prefix = ", ".join(where)
        return f"{prefix}: {self.message}" if prefix else self.message


class SceneError(InputError):
    """An invalid scene document (names the JSON field and what was expected)."""


class GcpError(InputError):
    """An invalid ground control point record."""


class RpcError(InputError):
    """An invalid or incomplete RPC model."""


class ProductError(InputError):
    """A vendor product metadata file (WorldView ISD, DIMAP V2, DIMAP v1) that cannot
    give a physical model: unsupported level or profile, missing or inconsistent
    element, non-monotonic times.  ``field`` is the XML element path."""


class ProjectionError(PbsensorError):
    """Raised by ``errcheck=True`` when some points could not be computed."""


class EphemerisError(InputError, ValueError):
    """Invalid state vectors (non-monotonic times, too few samples, bad shapes ...)."""


class BundleError(InputError):
    """The adjustment cannot be done (singular normal matrix, too few GCPs ...)."""


class OptionError(PbsensorError, ValueError):
    """A function's options that do not fit together, or a value outside its range.

    Raised by the options dataclasses (``RefineOptions``, ``SimulationOptions``,
    ``RpcFitOptions``, ``FootprintOptions``) when they validate the arguments of the
    public functions; also a ``ValueError``, as a bad argument always was.
    """


class Cancelled(PbsensorError):
    """A long computation was cancelled through its ``progress`` callback."""


class LimitError(InputError, ValueError):
    """An input past a limit of :mod:`pbsensor._limits`: a number too long, a nesting
    too deep, a height below the Earth's centre, a grid too large for the machine ...
    The message names the limit and, where it is legitimate to go past it, how."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived during a command (not an ``Exception``: nothing may
    catch it by accident; the temporary files are removed on the way out).

    Parameters
    ----------
    signum : int
        The signal number (2 SIGINT, 15 SIGTERM).
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(f"interrupted by signal {signum}")


class MissingDependencyError(PbsensorError, ImportError):
    """An optional package a function needs is not installed (names it and the extra
    that installs it, e.g. ``pip install 'pbsensor[catalog]'``)."""
