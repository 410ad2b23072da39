"""``pbsensor rpc``: fit an RPC00B to a scene and write it where GDAL/QGIS read it."""

from __future__ import annotations

import click

from .options import scene_option


def _height_range(ctx, param, value):
    from ..errors import InputError
    try:
        lo, hi = (float(v) for v in value.split(","))
    except ValueError:
        raise click.BadParameter(
            "expected two numbers LOW,HIGH (m), e.g. -500,9000") from None
    if not hi > lo:
        raise InputError(f"expected LOW < HIGH, got {value}", field="--height-range")
    return lo, hi


@click.command(short_help="Fit an RPC to a scene; write _RPC.TXT, .RPB or into a GeoTIFF.")
@scene_option
@click.option("-o", "--output", "output", default=None, metavar="FILE_RPC.TXT",
              help="Write a GDAL _RPC.TXT sidecar.")
@click.option("--rpb", "rpb", default=None, metavar="FILE.RPB", help="Write an .RPB sidecar.")
@click.option("--into", "into", default=None, metavar="IMAGE.TIF",
              help="Attach the RPC to this raster's RPC metadata (must be the scene's size).")
@click.option("--height-range", "height_range", default="-500,9000", show_default=True,
              callback=_height_range, metavar="LOW,HIGH",
              help="Heights (m) covered by the fit's height layers.")
@click.option("--json", "as_json", is_flag=True, help="Print the fit report as JSON.")
def rpc(scene_path, output, rpb, into, height_range, as_json):
    """Fit a terrain-independent RPC00B to the scene's physical model.

    The fit uses the image grid (outer pixel edges included) at 7 height layers over
    the height range, and is checked on an independent grid offset by half a step;
    the report gives max and RMS errors in pixels, ground->image and image->ground.
    Written RPCs follow GDAL's formats and pixel convention (GDAL adds 0.5).

    \b
    Examples:
      pbsensor rpc --scene demo -o demo_RPC.TXT
      pbsensor rpc --scene scene.json --rpb image.RPB --height-range 0,3000
      pbsensor rpc --scene scene.json --into image.tif
    """
    import json

    from ..errors import InputError
    from ..rpc import fit_rpc
    from ..rpc_io import raster_size, write_rpc, write_rpc_into_raster
    from ..scene import load_scene

    if not (output or rpb or into):
        raise InputError("give at least one of -o FILE_RPC.TXT, --rpb FILE.RPB, "
                         "--into IMAGE.TIF")
    scene = load_scene(scene_path)
    if into:
        ny, nx = raster_size(into)  # fail early, before the fit
        if (ny, nx) != (scene.n_rows, scene.n_cols):
            raise InputError(f"raster is {ny} rows x {nx} cols but the scene is "
                             f"{scene.n_rows} x {scene.n_cols}; refusing to attach the RPC",
                             path=into)
    from pathlib import Path
    for p in (output, rpb):
        if p and not Path(p).parent.exists():
            raise InputError("output folder does not exist", path=p)
    model, report = fit_rpc(scene, height_range=height_range)
    if output:
        write_rpc(model, output, fmt="txt")
    if rpb:
        write_rpc(model, rpb, fmt="rpb")
    if into:
        write_rpc_into_raster(model, into)
    click.echo(json.dumps(report.to_dict(), indent=2) if as_json else str(report))
