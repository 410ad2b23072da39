"""``pbsensor geoloc``: lon/lat geolocation arrays + a VRT for ``gdalwarp -geoloc``."""

from __future__ import annotations

import click

from ..gis.geoloc import lonlat_path, write_geolocation
from .options import FiniteFloat
from .safety import files
from .sources import load_source, size_option, sized_rpc, source_options


@click.command(short_help="Geolocation arrays (lon/lat grid) and a GDAL GEOLOCATION VRT.")
@source_options
@size_option
@click.option(
    "--step",
    type=click.IntRange(min=1),
    default=32,
    show_default=True,
    help="Grid spacing in pixels.",
)
@click.option(
    "--height",
    "height_m",
    type=FiniteFloat(),
    default=None,
    help="Height (m); default the scene's reference height or the RPC's HEIGHT_OFF.",
)
@click.option(
    "--dem",
    "dem",
    default=None,
    metavar="DEM.TIF",
    help="Localize every grid node on this DEM (heights above the ellipsoid) instead "
    "of at one height.",
)
@click.option(
    "--image",
    "image",
    default=None,
    metavar="IMAGE.TIF",
    help="Raster of the scene's size whose bands the VRT exposes (needed for "
    "gdalwarp -geoloc; without it the VRT has no pixel data).",
)
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    metavar="GEOLOC.VRT",
    help="The VRT to write (the grid goes to <stem>_lonlat.tif beside it).",
)
@files(
    inputs={"--scene": "scene_path", "--rpc": "rpc_path", "--dem": "dem", "--image": "image"},
    outputs={"-o": "output", "-o (its grid)": lambda kw: lonlat_path(kw["output"])},
)
def geoloc(scene_path, rpc_path, size, step, height_m, dem, image, output):
    """Write lon/lat tie-point grids and a VRT with GDAL's GEOLOCATION metadata.

    Reports the bilinear interpolation error of the grid against exact localization
    at every cell centre.  To orthorectify, give the image with --image: the VRT then
    exposes its bands with the geolocation, and gdalwarp warps it.  Without --image
    the VRT carries the geolocation only (gdalwarp would give an empty raster); its
    <stem>_lonlat.tif grid can still be attached to any raster's VRT.  A scene across
    the antimeridian gets longitudes in 0..360 (continuous, as GDAL needs them).
    The VRT names the image and the lon/lat grid by paths relative to itself, so
    the folder can be moved or shared as a whole.

    \b
    Examples:
      pbsensor geoloc --scene scene.json --image image.tif --step 32 -o geoloc.vrt
      pbsensor geoloc --rpc image_RPC.TXT --size 35714x30000 --dem dem.tif -o g.vrt
      gdalwarp -geoloc -t_srs EPSG:4326 geoloc.vrt ortho.tif
    """
    if size is not None and rpc_path is None:
        raise click.UsageError("--size applies to --rpc only (a scene knows its size)")
    if height_m is not None and dem is not None:
        raise click.UsageError("give --height or --dem, not both")
    source = load_source(scene_path, rpc_path)
    note = None
    if rpc_path is not None:
        source, note = sized_rpc(source, size, rpc_path)
    grid = write_geolocation(source, output, step=step, h=height_m, image=image, dem=dem)
    click.echo(grid.report())
    if note is not None:
        click.echo(f"Warning: {note}", err=True)
    if image is None:
        click.echo(
            "note: no --image given: the VRT carries the geolocation only (no "
            "pixel data); give --image IMAGE.TIF to warp it with gdalwarp -geoloc"
        )
