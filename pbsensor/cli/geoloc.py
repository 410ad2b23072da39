"""``pbsensor geoloc``: lon/lat geolocation arrays + a VRT for ``gdalwarp -geoloc``."""

from __future__ import annotations

import click

from ..gis.geoloc import lonlat_path, write_geolocation
from ..io.scene import load_scene
from .options import FiniteFloat, scene_option
from .safety import files


@click.command(short_help="Geolocation arrays (lon/lat grid) and a GDAL GEOLOCATION VRT.")
@scene_option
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
    help="Height (m); default the scene's reference height.",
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
    inputs={"--scene": "scene_path", "--image": "image"},
    outputs={"-o": "output", "-o (its grid)": lambda kw: lonlat_path(kw["output"])},
)
def geoloc(scene_path, step, height_m, image, output):
    """Write lon/lat tie-point grids and a VRT with GDAL's GEOLOCATION metadata.

    Reports the bilinear interpolation error of the grid against exact localization
    at every cell centre.  To orthorectify, give the image with --image: the VRT then
    exposes its bands with the geolocation, and gdalwarp warps it.  Without --image
    the VRT carries the geolocation only (gdalwarp would give an empty raster); its
    <stem>_lonlat.tif grid can still be attached to any raster's VRT.  A scene across
    the antimeridian gets longitudes in 0..360 (continuous, as GDAL needs them).

    \b
    Example:
      pbsensor geoloc --scene scene.json --image image.tif --step 32 -o geoloc.vrt
      gdalwarp -geoloc -t_srs EPSG:4326 geoloc.vrt ortho.tif
    """

    scene = load_scene(scene_path)
    grid = write_geolocation(scene, output, step=step, h=height_m, image=image)
    click.echo(grid.report())
    if image is None:
        click.echo(
            "note: no --image given: the VRT carries the geolocation only (no "
            "pixel data); give --image IMAGE.TIF to warp it with gdalwarp -geoloc"
        )
