"""Atomic output: write to a temporary file beside the target, then rename.

A command that fails half-way never leaves a half-written file, and never replaces a
good file with a broken one.

Policies (the command line's output rule, see :mod:`pbsensor.io.outputs`):

* **symbolic links are followed**: writing ``link -> data/out.csv`` writes
  ``data/out.csv`` atomically (temporary beside the target, renamed onto it) and keeps
  the link;
* **a read-only file is refused**, never replaced (the rename would succeed in a
  writable folder: :func:`check_writable` refuses first);
* every live temporary file is listed in :data:`LIVE_TEMPORARIES`, so that a signal
  handler can remove them (:func:`remove_live_temporaries`);
* inside a :class:`~pbsensor.io.outputs.OutputGuard`, the renames are deferred and
  done together when the guard closes (``_DEFERRED``).
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator, List, Optional, Set, Union

from ..errors import InputError

__all__ = [
    "atomic_path",
    "write_atomic",
    "check_writable",
    "LIVE_TEMPORARIES",
    "remove_live_temporaries",
]

#: every temporary file :func:`atomic_path` created and has not yet renamed or removed
LIVE_TEMPORARIES: Set[str] = set()

#: stack of deferral hooks: ``hook(tmp, final)`` takes over the rename (an open guard)
_DEFERRED: List[Callable[[Path, Path], None]] = []


def remove_live_temporaries() -> None:
    """Delete every live temporary file (signal handlers and guards call it)."""
    for name in list(LIVE_TEMPORARIES):
        try:
            os.unlink(name)
        except OSError:
            pass
        LIVE_TEMPORARIES.discard(name)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(
    path: Union[str, os.PathLike[str]], *, suffix: Optional[str] = None
) -> Iterator[Path]:
    """Yield a temporary path in the folder of ``path``; rename it onto ``path`` when the
    block succeeds, delete it when the block raises.

    Parameters
    ----------
    path : str or Path
        The final file.
    suffix : str, optional
        Suffix of the temporary name (default: that of ``path``, so that drivers that
        pick a format from the extension, like GDAL's, see the right one).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "a.txt").read_text()
    'hello'
    """
    path = Path(os.path.realpath(path))  # a symbolic link is followed (module docstring)
    check_writable(path)
    try:
        fd, tmp_name = tempfile.mkstemp(
            prefix=f".{path.stem}.",
            suffix=path.suffix if suffix is None else suffix,
            dir=str(path.parent) if str(path.parent) else ".",
        )
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror or exc}", path=path) from None
    LIVE_TEMPORARIES.add(tmp_name)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        if _DEFERRED:
            _DEFERRED[-1](tmp, path)  # the guard renames it with the others, or removes it
        else:
            os.replace(tmp, path)
            LIVE_TEMPORARIES.discard(tmp_name)
    except BaseException:
        try:
            tmp.unlink()
        except OSError:
            pass
        LIVE_TEMPORARIES.discard(tmp_name)
        raise


def check_writable(*paths: Union[str, os.PathLike[str], None]) -> None:
    """Raise :class:`InputError` naming the first of ``paths`` that cannot be written
    (missing or read-only folder, a folder in the way).  ``None`` and ``"-"`` (standard
    output) are skipped.  Commands call it before writing anything, so that a bad last
    output does not leave the first ones written."""
    for p in paths:
        if p is None or str(p) == "-":
            continue
        shown = p
        p = Path(os.path.realpath(p)) if os.path.exists(p) else Path(p)
        folder = p.parent if str(p.parent) else Path(".")
        if p.is_dir():
            raise InputError("is a folder; expected a file name", path=shown)
        if os.path.lexists(p) and not p.exists():
            raise InputError("is a broken symbolic link; expected a file name", path=shown)
        if p.exists() and (not os.access(p, os.W_OK) or not p.stat().st_mode & 0o222):
            # the mode bits too: os.access says yes to root for a read-only file
            raise InputError("cannot write: the file is read-only (not replaced)", path=shown)
        if not folder.is_dir():
            raise InputError(f"cannot write: folder {str(folder)!r} does not exist", path=shown)
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"cannot write: no permission to write in {str(folder)!r}", path=shown)


def write_atomic(path: Union[str, os.PathLike[str]], data: Union[str, bytes]) -> None:
    """Write text (UTF-8) or bytes to ``path`` atomically."""
    with atomic_path(path, suffix=".tmp") as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
