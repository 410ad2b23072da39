"""The output-safety layer of every command: inputs and outputs declared up front.

A command opens an :class:`OutputGuard` with every file it reads and every file it
writes (derived ones included: a report's ``.summary.json``, a VRT's ``_lonlat.tif``
grid, a plot).  Opening the guard, before any work:

1. resolves every path (``os.path.realpath``: symbolic links followed, ``..`` and
   relative parts removed) and compares files by identity (device, inode), so that a
   hard link or a second spelling of the same file is caught;
2. refuses an output that is also an input (the input would be destroyed), unless the
   command declares it as an *in-place* update (``rpc --into``, ``refine-rpc`` without
   ``-o``: the file is rewritten whole, atomically), and an output given twice;
3. checks that every output can be written (:func:`pbsensor.io.atomic.check_writable`:
   its folder exists and is writable, it is not a folder, not a read-only file, not a
   broken link).

While the guard is open, every :func:`~pbsensor.io.atomic.atomic_path` write goes to a
temporary file beside its target and is *not* renamed; when the block ends without an
exception, the guard renames all of them together (:func:`_commit`: existing targets
are moved aside to backups first, and put back if any rename fails), so that a
failing command leaves nothing written and no output half replaced.  On any exception (including
:class:`~pbsensor.errors.Interrupted`, raised by the command line on SIGINT/SIGTERM) it
removes every temporary.

Messages name the files with the labels the caller gives (the command line passes its
option names); the library's own words never name a flag.

Examples
--------
>>> import os, tempfile
>>> from pbsensor.io.atomic import write_atomic
>>> d = tempfile.mkdtemp()
>>> a, b = os.path.join(d, "a.txt"), os.path.join(d, "b.txt")
>>> with OutputGuard(outputs={"first": a, "second": b}):
...     write_atomic(a, "1")
...     write_atomic(b, "2")
...     os.path.exists(a)  # not yet renamed
False
>>> sorted(os.listdir(d))
['a.txt', 'b.txt']
>>> try:
...     OutputGuard(inputs={"points": a}, outputs={"output": a}).check()
... except InputError as exc:
...     print(exc.message)
is also an input (points); refusing to overwrite an input
"""

from __future__ import annotations

import os
import signal
from pathlib import Path
from typing import Any, Iterable, List, Mapping, Optional, Set, Tuple, Union

from ..errors import InputError
from . import atomic

__all__ = ["OutputGuard", "same_file", "COMMITTED"]

#: targets whose new content a guard has committed (renamed into place) in this
#: process; the command line clears it before a command, and an interruption after a
#: commit says the outputs were written instead of "no output written"
COMMITTED: List[str] = []

PathLike = Union[str, "os.PathLike[str]"]

#: path spellings that are not files: standard input/output, the built-in scene
NOT_FILES = {"-", "demo"}


def _key(path: PathLike) -> Tuple:
    """Identity of a file: (device, inode) when it exists, else its resolved path."""
    real = os.path.realpath(path)
    try:
        st = os.stat(real)
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("path", real)


def same_file(a: PathLike, b: PathLike) -> bool:
    """True if ``a`` and ``b`` name the same file (links and spellings resolved).

    >>> same_file("/tmp/../tmp/x.csv", "/tmp/x.csv")
    True
    """
    return _key(a) == _key(b) or os.path.realpath(a) == os.path.realpath(b)


def _items(mapping: Optional[Mapping[str, object]]) -> List[Tuple[str, str]]:
    out = []
    for label, value in (mapping or {}).items():
        values: Iterable = value if isinstance(value, (list, tuple)) else [value]
        for v in values:
            if v is None or str(v) in NOT_FILES:
                continue
            out.append((label, str(v)))
    return out


class OutputGuard:
    """Declare a command's inputs and outputs; check them; write all outputs together.

    Parameters
    ----------
    inputs : mapping label -> path (or list of paths, or None)
        Files the command reads.  ``None``, ``"-"`` and ``"demo"`` are skipped.
    outputs : mapping label -> path (or list of paths, or None)
        Files the command writes, derived ones included.
    in_place : mapping label -> path, optional
        Files the command rewrites on purpose (read, then replaced whole and
        atomically); they may be inputs, but no other output may be them.
    """

    def __init__(
        self,
        *,
        inputs: Optional[Mapping[str, object]] = None,
        outputs: Optional[Mapping[str, object]] = None,
        in_place: Optional[Mapping[str, object]] = None,
    ) -> None:
        self.inputs = _items(inputs)
        self.outputs = _items(outputs)
        self.in_place = _items(in_place)
        self._pending: List[Tuple[Path, Path]] = []

    def check(self) -> None:
        """Raise :class:`InputError` for the first output that collides or cannot be
        written (see the module docstring); nothing is created."""

        in_place_keys = {_key(p) for _, p in self.in_place}
        seen: dict = {}
        for label, path in self.outputs + self.in_place:
            key = _key(path)
            if key in seen:
                other = seen[key]
                raise InputError(
                    f"is given twice as an output (as {other} and as {label}); "
                    "each output needs its own file",
                    path=path,
                )
            seen[key] = label
            if key not in in_place_keys:
                for in_label, in_path in self.inputs:
                    if _key(in_path) == key:
                        raise InputError(
                            f"is also an input ({in_label}); refusing to overwrite an input",
                            path=path,
                        )
        atomic.check_writable(*(p for _, p in self.outputs + self.in_place))

    # the deferral hook of pbsensor.io.atomic.atomic_path
    def _defer(self, tmp: Path, final: Path) -> None:
        self._pending.append((tmp, final))

    def __enter__(self) -> "OutputGuard":
        self.check()
        atomic._DEFERRED.append(self._defer)
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        atomic._DEFERRED.remove(self._defer)
        pending, self._pending = self._pending, []
        if exc_type is None:
            _commit(pending)
            return
        for tmp, _ in pending:
            _unlink(tmp)


def _commit(pending: List[Tuple[Path, Path]]) -> None:
    """Rename every temporary onto its target, all or none (the guard's commit).

    1. every existing target is moved aside to a backup in its own folder (a rename,
       so it costs nothing and stays on the same file system);
    2. every temporary is renamed onto its target;
    3. the backups are deleted.

    If a rename of step 1 or 2 fails (a target turned into a folder, a full or
    read-only file system ...), the targets already renamed are put back: the
    backups are renamed onto them (a target that did not exist is removed), the
    temporaries are deleted, and :class:`InputError` names the target that failed.
    SIGINT and SIGTERM are held during the commit (a few renames), so that an
    interruption never lands between a backup and its restoration.
    """
    if not pending:
        return
    backups: List[Tuple[Path, Path]] = []  # (backup, target)
    done: List[Path] = []  # targets now holding the new content
    final = pending[0][1]
    blocked = _hold_signals()
    try:
        for _, final in pending:
            if os.path.lexists(final) and not os.path.isdir(final):
                backup = _backup_name(final)
                os.replace(final, backup)
                backups.append((backup, final))
        for tmp, final in pending:
            os.replace(tmp, final)
            atomic.LIVE_TEMPORARIES.discard(str(tmp))
            done.append(final)
    except OSError as err:
        restored = {t for _, t in backups}
        for target in done:
            if target not in restored:
                _remove(target)  # it did not exist before the command
        for backup, target in reversed(backups):
            try:
                os.replace(backup, target)
            except OSError:  # pragma: no cover - the folder itself went away
                pass
        for tmp, _ in pending:
            _unlink(tmp)
        _release_signals(blocked)
        raise InputError(
            f"cannot write: {err.strerror or err}; no output replaced", path=final
        ) from None
    for backup, _ in backups:
        _remove(backup)
    COMMITTED.extend(str(t) for t in done)
    _release_signals(blocked)


def _backup_name(target: Path) -> Path:
    """A new name beside ``target`` for its backup (not created)."""
    for k in range(1000):
        cand = target.with_name(f".{target.name}.{os.getpid()}.{k}.bak")
        if not os.path.lexists(cand):
            return cand
    raise OSError(f"no free backup name beside {target}")  # pragma: no cover


def _remove(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _hold_signals() -> Optional[Set[int]]:
    """Block SIGINT and SIGTERM in this thread (where possible); the previous mask."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - Windows
        return None
    return set(signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM}))


def _release_signals(previous: Optional[Set[int]]) -> None:
    if previous is not None:  # a signal that came during the commit is delivered now
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _unlink(tmp: Path) -> None:
    try:
        tmp.unlink()
    except OSError:
        pass
    atomic.LIVE_TEMPORARIES.discard(str(tmp))
