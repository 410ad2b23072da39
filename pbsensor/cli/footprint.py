"""``pbsensor footprint``: the scene's ground outline as RFC 7946 GeoJSON."""

from __future__ import annotations

import warnings

import click

from .._limits import check_height
from ..gis.dem import dem_sampler
from ..gis.footprint import footprint_geojson
from ..io.atomic import check_writable
from ..io.rpc_files import read_rpc
from ..io.scene import load_scene
from .options import FiniteFloat, emit, output_option
from .safety import files
from .sources import size_option
from .words import in_cli_words


@click.command(short_help="Scene footprint as GeoJSON (RFC 7946).")
@click.option(
    "--scene",
    "scene_path",
    default=None,
    metavar="demo|FILE",
    help="Scene JSON, product metadata file (WorldView .XML, DIMAP DIM_*.XML, SPOT "
    "METADATA.DIM) or 'demo'.",
)
@click.option(
    "--rpc",
    "rpc_path",
    default=None,
    metavar="FILE_OR_TIFF",
    help="An RPC instead of a scene: raster with RPC metadata, _RPC.TXT, .RPB "
    "or vendor file (DIMAP, DigitalGlobe XML, IKONOS text).",
)
@click.option(
    "--height",
    "height_m",
    type=FiniteFloat(),
    default=None,
    help="Constant height (m); default the scene's reference height or the RPC's HEIGHT_OFF.",
)
@click.option(
    "--dem",
    "dem",
    default=None,
    metavar="DEM.TIF",
    help="Iterate every border vertex to the height of this DEM.",
)
@click.option(
    "--dem-crs",
    "dem_crs",
    default=None,
    metavar="CRS",
    help="The DEM's CRS (e.g. EPSG:4326) when its file has none (never guessed).",
)
@click.option(
    "--tolerance-px",
    "tol_px",
    type=FiniteFloat(min=0, min_open=True),
    default=0.05,
    show_default=True,
    help="Largest distance (px) between the polygon and the true border.",
)
@size_option
@output_option
@files(
    inputs={"--scene": "scene_path", "--rpc": "rpc_path", "--dem": "dem"}, outputs={"-o": "output"}
)
def footprint(scene_path, rpc_path, height_m, dem, dem_crs, tol_px, size, output):
    """Write the footprint of a scene or an RPC as GeoJSON.

    The outline follows the outer edges of the border pixels, densified until the
    polygon stays within the tolerance of the true border; WGS84 lon/lat, a
    counter-clockwise exterior, cut at the antimeridian into a MultiPolygon, 7
    decimals, a bbox.  Properties: sensor, start/end time, rows, cols, height,
    GSD, incidence and azimuth at the scene centre.

    A scene whose image folds over itself (e.g. a scan across a pole), a border
    through a pole, or a tolerance that cannot be met is an error, never a wrong
    polygon.

    \b
    Examples:
      pbsensor footprint --scene demo -o demo.geojson
      pbsensor footprint --scene DIM_SPOT6_P_201809151832.XML -o spot6.geojson
      pbsensor footprint --rpc image.tif --dem dem.tif
      pbsensor footprint --rpc image_RPC.TXT --size 35714x30000
    """

    if (scene_path is None) == (rpc_path is None):
        raise click.UsageError("give exactly one of --scene or --rpc")
    if height_m is not None and dem is not None:
        raise click.UsageError("give --height or --dem, not both")
    if dem_crs is not None and dem is None:
        raise click.UsageError("--dem-crs applies to --dem only")
    if size is not None and rpc_path is None:
        raise click.UsageError("--size applies to --rpc only (a scene knows its size)")
    check_writable(output)
    if height_m is not None:
        check_height(height_m, field="height")
    if scene_path is not None:
        source = load_scene(scene_path)
    else:
        source = read_rpc(rpc_path)
    if dem_crs is not None:
        dem = dem_sampler(dem, dem_crs=dem_crs)  # a DEM file without CRS: the CRS given
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        text = footprint_geojson(source, h=height_m, dem=dem, tol_px=tol_px, size=size)
    for w in caught:
        click.echo(f"Warning: {in_cli_words(str(w.message))}", err=True)
    emit(text, output)
