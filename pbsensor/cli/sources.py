"""The image model of a command: ``--scene demo|FILE`` or ``--rpc FILE`` (a vendor RPC
file or a raster with RPC metadata), and the point-mapping body of ``locate`` and
``project`` for either, with ``--dem`` for ``locate``."""

from __future__ import annotations

import click

from .._limits import check_height, check_lon_lat
from ..errors import InputError
from ..io.points_csv import format_points_csv, read_points_csv, read_text
from ..io.rpc_files import read_rpc
from ..io.scene import load_scene
from ..sensor.terrain import localize_on_dem
from .options import emit, report_failures


def source_options(f):
    """``--scene demo|FILE`` and ``--rpc FILE`` (at most one; neither: the demo)."""
    f = click.option(
        "--rpc",
        "rpc_path",
        default=None,
        metavar="FILE",
        help="An RPC instead of a scene: _RPC.TXT, .RPB, DIMAP RPC XML, DigitalGlobe "
        "XML, IKONOS text, or a raster with RPC metadata.",
    )(f)
    return click.option(
        "--scene",
        "scene_path",
        default=None,
        metavar="demo|FILE",
        help="Scene JSON, product metadata file (WorldView .XML, DIMAP DIM_*.XML, SPOT "
        "METADATA.DIM), or 'demo' for the built-in Pléiades scene (the default when no "
        "--rpc is given).",
    )(f)


def load_source(scene_path, rpc_path, *, default="demo"):
    """The Scene of ``--scene`` or the RPC of ``--rpc`` (a usage error when both)."""
    if scene_path is not None and rpc_path is not None:
        raise click.UsageError("give --scene or --rpc, not both")
    if rpc_path is not None:
        return read_rpc(rpc_path)
    if scene_path is None:
        if default is None:
            raise click.UsageError("give --scene or --rpc")
        scene_path = default
    return load_scene(scene_path)


def model_of(source):
    """The image model of a scene (its ``model``) or an RPC (itself)."""
    return getattr(source, "model", source)


def map_points(
    source, input_path, output, height_m, inputs, outputs, fmt, method, dem=None, geoid=None
):
    """Read CSV points (columns ``inputs`` + an optional ``h``), call the model's
    ``method`` (``localize`` on the DEM when ``dem``: the heights then come from it and
    an ``h`` column is added or replaced), report failed points on stderr and write the
    CSV with the ``outputs`` columns added."""
    check_height(height_m, field="height")
    model = model_of(source)
    text, src = read_text(input_path)
    if dem is not None:
        header, records, cols = read_points_csv(text, src, list(inputs))
        # any model (a vendor product model too): the generic intersection
        a, b, h, status = localize_on_dem(
            model, cols[inputs[0]], cols[inputs[1]], dem, geoid=geoid, return_status=True
        )
        report_failures(status, "points")
        emit(
            format_points_csv(
                header, records, list(outputs) + ["h"], [a, b, h], [fmt, fmt, "%.4f"]
            ),
            output,
        )
        return
    header, records, cols = read_points_csv(text, src, list(inputs), {"h": height_m})
    check_height(cols["h"], path=src, records=None)
    if method == "project":
        check_lon_lat(cols["lon"], cols["lat"], path=src)
    a, b, status = getattr(model, method)(
        cols[inputs[0]], cols[inputs[1]], cols["h"], return_status=True
    )
    report_failures(status, "points")
    emit(format_points_csv(header, records, list(outputs), [a, b], [fmt, fmt]), output)


def _parse_size(ctx, param, text):
    """A click callback: ``"35714x30000"`` -> ``(35714, 30000)``."""
    if text is None:
        return None
    parts = text.lower().replace(",", "x").split("x")
    try:
        rows, cols = (int(p) for p in parts)
    except ValueError:
        rows = cols = 0
    if len(parts) != 2 or rows < 1 or cols < 1:
        raise click.BadParameter(
            f"expected ROWSxCOLS (two positive integers, e.g. 35714x30000), got {text!r}"
        )
    return rows, cols


def size_option(f):
    """``--size ROWSxCOLS``: the image size of an RPC that does not carry it."""
    return click.option(
        "--size",
        "size",
        default=None,
        callback=_parse_size,
        metavar="ROWSxCOLS",
        help="Image size for --rpc when the RPC does not carry it (a bare _RPC.TXT "
        "or .RPB); otherwise it is guessed as 2*LINE_OFF+1 x 2*SAMP_OFF+1, "
        "with a warning.",
    )(f)


def sized_rpc(rpc, size, path=None):
    """``(rpc, note)``: the RPC with its image size, ``size`` when given, else its own;
    an RPC without one gets the guess 2 * LINE_OFF + 1 x 2 * SAMP_OFF + 1 (an error
    below 2 x 2 px) and ``note`` says so (None otherwise), for the command to print
    once it has succeeded (an error stays one line)."""
    if size is not None:
        return rpc.replace(n_rows=size[0], n_cols=size[1]), None
    if rpc.n_rows is not None and rpc.n_cols is not None:
        return rpc, None
    n_rows, n_cols = rpc.extent_rows, rpc.extent_cols
    if n_rows < 2 or n_cols < 2:
        raise InputError(
            f"the RPC does not give the image size, and the size guessed from it "
            f"(2 * LINE_OFF + 1, 2 * SAMP_OFF + 1) is {n_rows} x {n_cols} px, below "
            "2 x 2: give --size ROWSxCOLS",
            path=path,
        )
    note = (
        f"the RPC does not give the image size: assumed {n_rows} rows x "
        f"{n_cols} cols (2 * LINE_OFF + 1, 2 * SAMP_OFF + 1); give --size ROWSxCOLS "
        "if it differs"
    )
    return rpc.replace(n_rows=n_rows, n_cols=n_cols), note
