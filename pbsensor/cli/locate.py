"""``pbsensor locate``: image (row, col, h) -> ground (lon, lat), or (row, col) ->
ground (lon, lat, h) on a DEM."""

from __future__ import annotations

import click

from .options import FiniteFloat, output_option
from .safety import files
from .sources import load_source, map_points, source_options


@click.command(short_help="Localize image points: row, col, h -> lon, lat (or on a DEM).")
@source_options
@click.option(
    "--height",
    "height_m",
    type=FiniteFloat(),
    default=None,
    help="Height (m above the Earth model) for records without an 'h' column [default: 0].",
)
@click.option(
    "--dem",
    "dem",
    default=None,
    metavar="DEM.TIF",
    help="Localize on this DEM (heights above the ellipsoid, any CRS): the first "
    "intersection of each line of sight with the terrain; adds an h column.",
)
@click.option(
    "--geoid",
    "geoid",
    default=None,
    metavar="egm96|egm2008|EPSG:N|GRID",
    help="With --dem: the DEM's heights refer to this geoid (default: the DEM's "
    "vertical CRS, if any).",
)
@output_option
@click.argument("input_path", metavar="[INPUT]", required=False, default="-")
@files(
    inputs={"--scene": "scene_path", "--rpc": "rpc_path", "--dem": "dem", "INPUT": "input_path"},
    outputs={"-o": "output"},
)
def locate(scene_path, rpc_path, height_m, dem, geoid, output, input_path):
    """Localize image points (the localization function L of the IPOL paper).

    INPUT is a CSV file with a header containing row, col and optionally h
    (metres above the Earth model); '-' or nothing reads standard input.  The
    output repeats every input column and appends lon and lat (degrees, WGS84-style
    longitude/latitude on the scene's Earth model).  Integer (row, col) are pixel
    centres; row is the along-track (time) index.  With --dem the height of each
    point is where its line of sight first meets the terrain, written as the h
    column (an input h column is replaced).

    \b
    Examples:
      printf 'row,col,h\\n0,0,0\\n17857,15000,250\\n' | pbsensor locate --scene demo
      pbsensor locate --rpc image_RPC.TXT --dem dem.tif points.csv
    """
    if geoid is not None and dem is None:
        raise click.UsageError("--geoid applies to --dem only")
    if height_m is not None and dem is not None:
        raise click.UsageError("give --height or --dem, not both")
    source = load_source(scene_path, rpc_path)
    map_points(
        source,
        input_path,
        output,
        0.0 if height_m is None else height_m,
        ("row", "col"),
        ("lon", "lat"),
        "%.12f",
        "localize",
        dem=dem,
        geoid=geoid,
    )
