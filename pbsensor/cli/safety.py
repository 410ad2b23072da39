"""The command line's safety net: one error line, signals, standard output, warnings.

:func:`run` is what ``pbsensor`` runs around every command (``LazyGroup.main`` calls
it), and :func:`guard` is the one call a command makes to declare its files.  The rules:

* **one line per error, exit status 2**: a usage error (click's ``Usage: … Try … Error:``
  block) becomes ``Error: <message> (see: pbsensor CMD --help)``; a
  :class:`~pbsensor.errors.PbsensorError` becomes ``Error: <file>, record <n>, field
  '<f>': <what>``; an ``OverflowError``, ``RecursionError``, ``MemoryError`` or
  ``ValueError`` escaping from hostile input becomes ``Error: invalid input: …``
  (``PBSENSOR_TRACEBACK=1`` shows the traceback instead, for debugging);
* **signals**: SIGINT and SIGTERM raise :class:`~pbsensor.errors.Interrupted`, so every
  temporary file is removed on the way out (:mod:`pbsensor.io.outputs`); exit status
  130 (SIGINT) or 143 (SIGTERM), one line ``Error: interrupted by SIGTERM; nothing
  written``;
* **standard output**: a full or failing stdout (``> /dev/full``, EIO) is one error
  line and exit status 2; a closed pipe (``pbsensor locate … | head -1``) ends the
  command silently with exit status 141 (128 + SIGPIPE), the Unix convention of
  ``yes | head``;
* **warnings**: a Python warning (rasterio's ``NotGeoreferencedWarning``, numpy's
  ``RuntimeWarning``, …) never reaches stderr as the two-line Python format: the
  georeferencing notices of rasterio/GDAL are dropped (pbsensor checks the CRS itself),
  any other becomes one ``Warning: …`` line.
"""

from __future__ import annotations

import copy
import errno
import functools
import os
import re
import signal
import sys
import warnings
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Mapping, Optional, Union

import click
import numpy as np

from ..errors import GcpError, Interrupted, PbsensorError
from ..io.atomic import remove_live_temporaries
from ..io.outputs import COMMITTED, OutputGuard
from .words import in_cli_words

__all__ = ["run", "guard", "files", "one_line", "strict_numbers", "check_degree"]

_SIGNAL_NAMES = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}

#: warnings that say a raster has no georeferencing: pbsensor decides that itself
#: warnings that are not the user's business: rasterio's "no geotransform" for the
#: rasters we write ourselves, and deprecation notices meant for developers (e.g.
#: rasterio's own use of affine's `*`)
_QUIET_WARNINGS = ("NotGeoreferencedWarning", "DeprecationWarning", "PendingDeprecationWarning")


def one_line(text: str) -> str:
    """``text`` on one line (its lines joined with ``"; "``), never empty.

    >>> one_line("a\\n\\n  b ")
    'a; b'
    """
    parts = [p.strip() for p in str(text).splitlines() if p.strip()]
    return "; ".join(parts) or "(no message)"


_INT_TEXT = re.compile(r"\s*[+-]?\d+\s*")
_FLOAT_TEXT = re.compile(r"\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*")


def _strict(param_type: click.ParamType) -> click.ParamType:
    """A copy of a click number type that refuses what Python's ``int()``/``float()``
    take but a number is not: ``1_000``, ``nan``, ``inf``, `` ١٢ `` (other digits)."""
    is_int = isinstance(param_type, click.types.IntParamType)
    pattern = _INT_TEXT if is_int else _FLOAT_TEXT
    new = copy.copy(param_type)
    convert = param_type.convert

    def strict_convert(value, param, ctx):
        if isinstance(value, str) and not pattern.fullmatch(value):
            kind = "an integer" if is_int else "a finite number"
            new.fail(f"{value[:40]!r} is not {kind}.", param, ctx)
        return convert(value, param, ctx)

    new.convert = strict_convert  # type: ignore[method-assign]
    new._pbsensor_strict = True  # type: ignore[attr-defined]
    return new


def strict_numbers(command: click.Command) -> click.Command:
    """Make every number option and argument of ``command`` strict (:func:`_strict`);
    ``LazyGroup.get_command`` calls it, so commands added later are covered too."""
    for p in command.params:
        t = p.type
        if isinstance(t, (click.types.IntParamType, click.types.FloatParamType)) and not getattr(
            t, "_pbsensor_strict", False
        ):
            p.type = _strict(t)
    return command


def check_degree(report: Any, gcp_path: Any, option: str = "--degree") -> None:
    """The fitted correction degree against the one asked for (a refinement report's
    ``degree_requested`` and ``degree``).

    When the GCPs cannot fit the degree (a degree-d polynomial needs GCPs at d + 1
    distinct rows), the library lowers it and says so in the report.  On the command
    line: a degree the user gave explicitly is refused, one line naming the limit and
    the GCP file (exit status 2, nothing written: the check runs before the outputs
    are renamed); the default degree is lowered with one ``Warning:`` line.
    """
    asked, fitted = int(report.degree_requested), int(report.degree)
    if fitted >= asked:
        return
    rows = int(np.unique(np.asarray(report.row)[np.asarray(report.used, dtype=bool)]).size)
    limit = (
        f"a degree-{asked} correction needs GCPs at {asked + 1} distinct rows, "
        f"{rows} usable ({option} {fitted} or lower fits them)"
    )
    ctx = click.get_current_context(silent=True)
    source = ctx.get_parameter_source("degree") if ctx is not None else None
    if source == click.core.ParameterSource.COMMANDLINE:
        raise GcpError(f"{limit}; add GCPs at other rows, or lower {option}", path=gcp_path)
    click.echo(f"Warning: degree lowered from {asked} to {fitted}: {limit}", err=True)


def guard(
    inputs: Optional[Mapping[str, object]] = None,
    outputs: Optional[Mapping[str, object]] = None,
    in_place: Optional[Mapping[str, object]] = None,
) -> OutputGuard:
    """The :class:`~pbsensor.io.outputs.OutputGuard` of a command, labels being its
    option names (``{"-o": output, "--report": report}``): open it first, with every
    file the command reads and writes."""
    return OutputGuard(inputs=inputs, outputs=outputs, in_place=in_place)


#: parameter names that always hold an input file, declared or not
IMPLICIT_INPUTS = (
    "scene_path",
    "gcp_path",
    "check_path",
    "rpc_path",
    "dem",
    "dem_path",
    "image",
    "image_path",
    "input_path",
    "product_path",
)

#: a parameter name of the command, or a function of its parameters (a derived file)
FileSpec = Union[str, Callable[[Mapping[str, Any]], object]]


def files(
    inputs: Optional[Mapping[str, FileSpec]] = None,
    outputs: Optional[Mapping[str, FileSpec]] = None,
    in_place: Optional[Mapping[str, FileSpec]] = None,
):
    """Decorator of a command's function: run it inside :func:`guard` with the files
    named by its parameters.

    Each mapping goes from a label (the option, e.g. ``"-o"``) to the name of the
    function's parameter holding the path, or to a function of all the parameters
    (for derived files: ``lambda kw: summary_path(kw["report_path"])``).

    Examples
    --------
    >>> @files(inputs={"INPUT": "src"}, outputs={"-o": "dst"})
    ... def copy(src, dst):
    ...     return dst
    >>> try:
    ...     copy(src="/tmp/x.csv", dst="/tmp/../tmp/x.csv")
    ... except PbsensorError as exc:
    ...     print(exc.message)
    is also an input (INPUT); refusing to overwrite an input
    """

    def pick(spec_map, kw):
        out = {}
        for label, spec in (spec_map or {}).items():
            value = spec(kw) if callable(spec) else kw.get(spec)
            if value is not None:
                out[label] = value
        return out

    def decorate(func):
        @functools.wraps(func)
        def wrapper(*args, **kw):
            ins = pick(inputs, kw)
            declared = set((inputs or {}).values()) | set((in_place or {}).values())
            for name in IMPLICIT_INPUTS:  # an input option added later is guarded too
                if name in kw and name not in declared and kw[name] is not None:
                    ins[_option_label(name)] = kw[name]
            with guard(ins, pick(outputs, kw), pick(in_place, kw)):
                return func(*args, **kw)

        return wrapper

    return decorate


def _option_label(name: str) -> str:
    """How the user wrote the parameter ``name``: its longest option (``--product``) or
    its metavar (``POINTS``) when a click command is running, else ``name`` itself."""
    ctx = click.get_current_context(silent=True)
    for param in ctx.command.params if ctx is not None else ():
        if param.name == name:
            if isinstance(param, click.Option):
                return max(param.opts, key=len)
            return param.human_readable_name
    return name


def _raise_interrupted(signum, frame):
    remove_live_temporaries()  # also those created but not yet under a handler
    raise Interrupted(signum)


@contextmanager
def _signals() -> Iterator[None]:
    old = {}
    for sig in _SIGNAL_NAMES:
        try:
            old[sig] = signal.signal(sig, _raise_interrupted)
        except ValueError:  # not the main thread (e.g. a test runner's worker)
            pass
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def _showwarning(message, category, filename, lineno, file=None, line=None):
    if category.__name__ in _QUIET_WARNINGS:
        return
    click.echo(f"Warning: {one_line(in_cli_words(str(message)))}", err=True)


#: longest error line (a 5000-character option value is not echoed whole)
MAX_LINE = 1000


def _error(text: str) -> None:
    line = one_line(text)
    if len(line) > MAX_LINE:
        line = line[: MAX_LINE - 30] + " … (" + f"{len(line)} characters)"
    try:
        click.echo(f"Error: {line}", err=True)
    except OSError:  # stderr gone too: nothing left to tell
        pass


def _stdout_failed(exc: OSError) -> int:
    try:  # no second failure (and message) when Python flushes stdout at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass
    if exc.errno == errno.EPIPE:
        return 128 + signal.SIGPIPE
    _error(f"cannot write to standard output: {exc.strerror or exc}")
    return 2


def _usage_line(exc: click.UsageError) -> str:
    msg = exc.format_message()
    ctx = exc.ctx
    if ctx is not None:
        msg = f"{one_line(msg)} (see: {ctx.command_path} --help)"
    return msg


def run(main, args, prog_name, complete_var, extra) -> None:
    """Run the click entry point ``main`` (``click.Group.main`` bound to the group) with
    the rules of the module docstring; exits with the status."""

    debug = bool(os.environ.get("PBSENSOR_TRACEBACK"))
    status = 0
    COMMITTED.clear()
    with warnings.catch_warnings(), _signals():
        warnings.showwarning = _showwarning
        warnings.simplefilter("default")
        try:
            rv = main(
                args=args,
                prog_name=prog_name,
                complete_var=complete_var,
                standalone_mode=False,
                **extra,
            )
            status = rv if isinstance(rv, int) else 0
            sys.stdout.flush()
        except Interrupted as exc:
            remove_live_temporaries()
            name = _SIGNAL_NAMES.get(exc.signum, str(exc.signum))
            written = f"{len(COMMITTED)} output(s) already written" if COMMITTED else ""
            _error(f"interrupted by {name}; {written or 'no output written'}")
            status = 128 + exc.signum
        except KeyboardInterrupt:  # SIGINT outside our handler (e.g. a C extension)
            remove_live_temporaries()
            _error("interrupted by SIGINT; no output written")
            status = 130
        except click.exceptions.Abort:
            _error("aborted")
            status = 1
        except click.exceptions.Exit as exc:
            status = exc.exit_code
        except click.UsageError as exc:
            _error(_usage_line(exc))
            status = 2
        except click.ClickException as exc:
            _error(exc.format_message())
            status = exc.exit_code if exc.exit_code else 2
        except PbsensorError as exc:
            _error(in_cli_words(str(exc)))
            status = 2
        except OSError as exc:
            if exc.errno in (errno.EPIPE, errno.ENOSPC, errno.EIO) and _is_stdout(exc):
                status = _stdout_failed(exc)
            else:
                if debug:
                    raise
                name = f"{exc.filename}: " if exc.filename else ""
                _error(f"{name}{exc.strerror or exc}")
                status = 2
        except (OverflowError, RecursionError, MemoryError, ValueError) as exc:
            if debug:
                raise
            what = {
                RecursionError: "nested too deeply",
                MemoryError: "too large for this machine's memory",
            }.get(type(exc), str(exc))
            _error(f"invalid input: {in_cli_words(what)}")
            status = 2
    sys.exit(status)


def _is_stdout(exc: OSError) -> bool:
    """An OSError with no file name is one of standard output's (click.echo, flush)."""
    return exc.filename is None
