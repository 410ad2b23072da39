"""``pbsensor ortho``: orthorectification by GDAL's warper (RPC + DEM)."""

from __future__ import annotations

import sys

import click

from ..gis.ortho import RESAMPLINGS, orthorectify
from ..io.atomic import check_writable
from .options import FiniteFloat
from .safety import files
from .sources import load_source, size_option, sized_rpc, source_options


@click.command(short_help="Orthorectify an image with GDAL's warper (RPC + DEM).")
@click.argument("image", metavar="IMAGE")
@source_options
@size_option
@click.option(
    "--dem",
    "dem",
    default=None,
    metavar="DEM.TIF",
    help="Terrain (heights above the ellipsoid, or a DEM with a vertical CRS).",
)
@click.option(
    "--res",
    "res",
    type=FiniteFloat(min=0, min_open=True),
    default=None,
    help="Output pixel size in the CRS's units [default: the GSD at the scene centre].",
)
@click.option(
    "--crs",
    "crs",
    default=None,
    metavar="EPSG:…",
    help="Output CRS [default: the UTM zone of the scene centre].",
)
@click.option(
    "--resampling",
    type=click.Choice(RESAMPLINGS),
    default="bilinear",
    show_default=True,
    help="GDAL's resampling.",
)
@click.option(
    "--nodata", type=FiniteFloat(), default=None, help="Output nodata value [default: 0]."
)
@click.option("--cog", is_flag=True, help="Write a Cloud Optimized GeoTIFF.")
@click.option(
    "--threads",
    type=click.IntRange(min=1),
    default=None,
    help="Warper threads [default: all CPUs].",
)
@click.option(
    "-o",
    "--output",
    "output",
    required=True,
    metavar="OUT.TIF",
    help="The orthoimage to write (atomically).",
)
@files(
    inputs={"IMAGE": "image", "--scene": "scene_path", "--rpc": "rpc_path", "--dem": "dem"},
    outputs={"-o": "output"},
)
def ortho(
    image, scene_path, rpc_path, size, dem, res, crs, resampling, nodata, cog, threads, output
):
    """Orthorectify IMAGE onto a map grid with GDAL's warper (gdal.Warp, multi-threaded).

    The geometry is the vendor RPC given with --rpc, or the RPC fitted to the exact
    model of --scene (~1e-4 px, over the DEM's heights); GDAL's RPC transformer
    intersects every line of sight with --dem (RPC_DEM).  Without --dem the image
    is put at the reference height.  A progress bar is shown on a terminal.  Bad
    input is one error line (exit status 2) and nothing is written.

    \b
    Examples:
      pbsensor ortho raw.tif --scene scene.json --dem dem.tif -o ortho.tif
      pbsensor ortho raw.tif --rpc raw_RPC.TXT --dem dem.tif --res 0.5 \\
          --crs EPSG:32631 --cog -o o.tif
    """
    if size is not None and rpc_path is None:
        raise click.UsageError("--size applies to --rpc only (a scene knows its size)")
    check_writable(output)
    source = load_source(scene_path, rpc_path, default=None)
    note = None
    if rpc_path is not None:
        source, note = sized_rpc(source, size, rpc_path)
    progress = None
    if sys.stderr.isatty():
        # osgeo: GDAL's own terminal progress bar (optional extra [gis])
        from osgeo import gdal

        progress = gdal.TermProgress_nocb
    rep = orthorectify(
        image,
        source,
        output,
        dem=dem,
        res=res,
        crs=crs,
        resampling=resampling,
        nodata=nodata,
        cog=cog,
        threads=threads,
        progress=progress,
    )
    click.echo(str(rep))
    if note is not None:
        click.echo(f"Warning: {note}", err=True)
