"""Reusable click options, parameter types and output helpers for the pbsensor commands.

The error rule of every command: a bad option (syntax, range, a combination that does
not fit) is one of click's own exceptions (``click.BadParameter``, ``click.UsageError``,
or a click type such as :class:`FiniteFloat`), printed by click as a usage error with
exit status 2; anything found in the inputs (a bad file, record or value, an impossible
computation) is a :class:`~pbsensor.errors.PbsensorError`, which
:mod:`pbsensor.cli.main` prints as one line with exit status 2.
"""

from __future__ import annotations

import math
import sys

import click
import numpy as np

from .._limits import check_height, check_lon_lat
from ..enums import Status
from ..errors import InputError
from ..io.atomic import write_atomic
from ..io.points_csv import format_points_csv, read_points_csv, read_text
from ..io.scene import load_scene
from ..refine.options import BOUNDS, REJECTIONS


class FiniteFloat(click.FloatRange):
    """A finite float (``nan`` and ``inf`` refused), optionally within a range.

    Examples
    --------
    >>> FiniteFloat(min=0, min_open=True).convert("2.5", None, None)
    2.5
    >>> try:
    ...     FiniteFloat().convert("nan", None, None)
    ... except click.BadParameter as exc:
    ...     print(exc.message)
    'nan' is not a finite number.
    """

    name = "float"

    def convert(self, value, param, ctx):
        rv = click.FLOAT.convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return super().convert(rv, param, ctx)

    def _describe_range(self) -> str:  # the range shown by --help (none: nothing shown)
        if self.min is None and self.max is None:
            return ""
        return super()._describe_range()


def gcp_options(f):
    """``--gcp FILE`` (required) and ``--gcp-crs CRS``."""
    f = click.option(
        "--gcp-crs",
        default=None,
        metavar="CRS",
        help="CRS of the GCP coordinates, e.g. EPSG:32631 (needed for CSV x,y columns; "
        "overrides the file's).",
    )(f)
    return click.option(
        "--gcp",
        "gcp_path",
        required=True,
        metavar="FILE",
        help="GCPs: CSV (id,row,col,lon,lat,h or x,y), GeoJSON, Shapefile or GeoPackage.",
    )(f)


def rejection_option(f):
    """``--rejection noise|paper``: the outlier rule of the refinement (and simulator)."""
    return click.option(
        "--rejection",
        type=click.Choice(REJECTIONS),
        default="noise",
        show_default=True,
        help="Outlier rule: bound + noise-aware test, or the paper's |sample| > eta.",
    )(f)


def bound_option(f):
    """``--bound nodes|uniform``: the bound of the correction polynomials."""
    return click.option(
        "--bound",
        type=click.Choice(BOUNDS),
        default="nodes",
        show_default=True,
        help="Bound of the correction: Lambda_d eta (nodes) or eta (uniform, the paper's).",
    )(f)


def scene_option(f):
    """``--scene demo|FILE`` (default: the built-in demo scene): a scene JSON, a product
    metadata file or ``demo``."""
    return click.option(
        "--scene",
        "scene_path",
        default="demo",
        show_default=True,
        metavar="demo|FILE",
        help="Scene JSON, product metadata file (WorldView .XML, DIMAP DIM_*.XML, SPOT "
        "METADATA.DIM) or 'demo' (the built-in Pléiades scene).",
    )(f)


def output_option(f):
    """``-o/--output FILE`` (default: standard output)."""
    return click.option(
        "-o",
        "--output",
        "output",
        default=None,
        metavar="FILE",
        help="Write here (atomically) instead of standard output.",
    )(f)


def emit(text: str, output) -> None:
    """Write ``text`` to ``output`` atomically, or to stdout when ``output`` is None/'-'."""
    if output is None or output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    try:
        write_atomic(output, text)
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror or exc}", path=output) from None


def report_failures(status, what: str) -> None:
    """One warning line on stderr per failure reason (points are never dropped)."""

    status = np.asarray(status)
    bad = np.flatnonzero(status)
    if bad.size == 0:
        return
    for code in np.unique(status[bad]):
        recs = bad[status[bad] == code] + 1
        shown = ", ".join(str(r) for r in recs[:5]) + (", …" if recs.size > 5 else "")
        click.echo(
            f"Warning: {recs.size} {what} left empty: {Status.describe(code)} (records {shown})",
            err=True,
        )


def map_points_csv(scene_path, input_path, output, height_m, inputs, outputs, fmt, method):
    """The body of ``locate`` and ``project``: read CSV points (columns ``inputs`` + an
    optional ``h``), call ``scene.model.<method>``, report failed points on stderr and
    write the CSV with the ``outputs`` columns added."""

    check_height(height_m, field="height")
    scene = load_scene(scene_path)
    text, source = read_text(input_path)
    header, records, cols = read_points_csv(text, source, list(inputs), {"h": height_m})
    check_height(cols["h"], path=source, records=None)
    if method == "project":
        check_lon_lat(cols["lon"], cols["lat"], path=source)
    a, b, status = getattr(scene.model, method)(
        cols[inputs[0]], cols[inputs[1]], cols["h"], return_status=True
    )
    report_failures(status, "points")
    emit(format_points_csv(header, records, list(outputs), [a, b], [fmt, fmt]), output)
