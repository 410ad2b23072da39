"""Exception hierarchy of pbsensor.

Every error a user can cause with bad input derives from :class:`PbsensorError`;
the command line turns them into one line on stderr and exit status 2.
Programming errors stay ordinary Python exceptions.
"""

from __future__ import annotations

__all__ = [
    "PbsensorError",
    "SceneError",
    "InputError",
    "GcpError",
    "RpcError",
    "ProjectionError",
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

    def __init__(self, message: str, *, path=None, record=None, field=None):
        self.message = message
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


class ProjectionError(PbsensorError):
    """Raised by ``errcheck=True`` when some points could not be computed."""
