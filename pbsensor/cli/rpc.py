"""``pbsensor rpc``: fit an RPC00B to a scene and write it where GDAL/QGIS read it."""

from __future__ import annotations

import json
import math
from contextlib import ExitStack
from pathlib import Path

import click

from ..errors import RpcError
from ..gis.rpc_fit import fit_rpc
from ..io.atomic import atomic_path, check_writable
from ..io.rpc_files import (
    check_rpc_target,
    copy_with_rpc,
    format_rpb,
    format_rpc_txt,
    rpc_sidecars,
)
from ..io.scene import load_scene
from .options import scene_option
from .safety import files


def _height_range(ctx, param, value):
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter("expected two numbers LOW,HIGH (m), e.g. -500,9000") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise click.BadParameter(f"expected finite numbers, got {value}")
    if not hi > lo:
        raise click.BadParameter(f"expected LOW < HIGH, got {value}")
    return lo, hi


@click.command(short_help="Fit an RPC to a scene; write _RPC.TXT, .RPB or into a GeoTIFF.")
@scene_option
@click.option(
    "-o",
    "--output",
    "output",
    default=None,
    metavar="FILE_RPC.TXT",
    help="Write a GDAL _RPC.TXT sidecar.",
)
@click.option("--rpb", "rpb", default=None, metavar="FILE.RPB", help="Write an .RPB sidecar.")
@click.option(
    "--into",
    "into",
    default=None,
    metavar="IMAGE.TIF",
    help="Attach the RPC to this GeoTIFF's RPC tag (must be the scene's size, "
    "with no .RPB/_RPC.TXT sidecar beside it, which GDAL would read "
    "instead).  The tag, like GDAL's sidecar formats, has no room for "
    "MIN/MAX_LONG/LAT: they are lost.",
)
@click.option(
    "--height-range",
    "height_range",
    default=None,
    callback=_height_range,
    metavar="LOW,HIGH",
    help="Heights (m) covered by the fit's height layers  [default: -500,9000, or from --dem].",
)
@click.option(
    "--dem",
    "dem",
    default=None,
    metavar="DEM.TIF",
    help="Take the height range from this DEM: its min/max over the ground the "
    "scene sees (nodata ignored), plus a 10 % margin (at least 50 m).",
)
@click.option("--json", "as_json", is_flag=True, help="Print the fit report as JSON.")
@files(
    inputs={"--scene": "scene_path", "--dem": "dem"},
    outputs={"-o": "output", "--rpb": "rpb"},
    in_place={"--into": "into"},
)
def rpc(scene_path, output, rpb, into, height_range, dem, as_json):
    """Fit a terrain-independent RPC00B to the scene's physical model.

    The fit uses the image grid (outer pixel edges included) at 7 height layers over
    the height range, and is checked on an independent grid offset by half a step;
    the report gives max and RMS errors in pixels, ground->image and image->ground.
    Written RPCs follow GDAL's formats and pixel convention (GDAL adds 0.5).  Every
    output is checked before the fit and all are written together (temporary files
    renamed at the end): a bad one leaves nothing written.

    \b
    Examples:
      pbsensor rpc --scene demo -o demo_RPC.TXT
      pbsensor rpc --scene scene.json --rpb image.RPB --height-range 0,3000
      pbsensor rpc --scene scene.json --into image.tif --dem dem.tif
    """

    if not (output or rpb or into):
        raise click.UsageError(
            "give at least one of -o FILE_RPC.TXT, --rpb FILE.RPB, --into IMAGE.TIF"
        )
    if dem is not None and height_range is not None:
        raise click.UsageError("give --height-range or --dem, not both")
    given = [p for p in (output, rpb, into) if p]
    resolved = [Path(p).resolve() for p in given]
    if len(set(resolved)) < len(resolved):
        raise click.UsageError(
            f"the same file ({given[0]}) is given twice among -o, --rpb and --into"
        )
    # every output is validated before the fit, and before anything is written
    check_writable(output, rpb)
    scene = load_scene(scene_path)
    if into:
        # a sidecar written by this command holds the same RPC: no conflict
        _check_into(into, scene, replaced=[p for p in (output, rpb) if p])
    model, report = fit_rpc(scene, height_range=height_range, dem=dem)
    with ExitStack() as stack:
        if output:
            tmp = stack.enter_context(atomic_path(output, suffix=".tmp"))
            tmp.write_text(format_rpc_txt(model), encoding="utf-8")
        if rpb:
            tmp = stack.enter_context(atomic_path(rpb, suffix=".tmp"))
            tmp.write_text(format_rpb(model), encoding="utf-8")
        if into:
            tmp = stack.enter_context(atomic_path(into))
            copy_with_rpc(model, into, tmp)
    click.echo(json.dumps(report.to_dict(), indent=2) if as_json else str(report))
    if into and not as_json:
        click.echo(
            f"note: RPC written into {into}; a GeoTIFF's RPC tag (like GDAL's "
            "_RPC.TXT and .RPB formats) has no room for MIN/MAX_LONG/LAT, the "
            "validity domain: they are lost (readers fall back to LONG/LAT_OFF ± "
            "SCALE)"
        )


def _check_into(into, scene, replaced):
    """:func:`~pbsensor.io.rpc_files.check_rpc_target`, its refusal completed with the
    option that writes the sidecar it names (the library names the file only)."""
    try:
        check_rpc_target(into, n_rows=scene.n_rows, n_cols=scene.n_cols, replaced=replaced)
    except RpcError as exc:
        names = [p.name for p in rpc_sidecars(into)] + [f"{Path(into).stem}_RPC.TXT"]
        name = next((n for n in names if n in exc.message), None)
        if name is None:
            raise
        flag = "--rpb" if name.lower().endswith(".rpb") else "-o"
        raise RpcError(
            f"{exc.message} (with this command: {flag} {name})",
            path=exc.path,
            record=exc.record,
            field=exc.field,
        ) from None
