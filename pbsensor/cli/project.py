"""``pbsensor project``: ground (lon, lat, h) -> image (row, col)."""

from __future__ import annotations

import click

from .options import FiniteFloat, output_option
from .safety import files
from .sources import load_source, map_points, source_options


@click.command(short_help="Project ground points: lon, lat, h -> row, col.")
@source_options
@click.option(
    "--height",
    "height_m",
    type=FiniteFloat(),
    default=0.0,
    show_default=True,
    help="Height (m above the Earth model) for records without an 'h' column.",
)
@output_option
@click.argument("input_path", metavar="[INPUT]", required=False, default="-")
@files(
    inputs={"--scene": "scene_path", "--rpc": "rpc_path", "INPUT": "input_path"},
    outputs={"-o": "output"},
)
def project(scene_path, rpc_path, height_m, output, input_path):
    """Project ground points into the image (the projection function P).

    INPUT is a CSV file with a header containing lon, lat (degrees) and optionally
    h (metres above the Earth model); '-' or nothing reads standard input.  The
    output repeats every input column and appends row and col (pixel-centre
    convention: integer values are pixel centres).  Points that are behind the
    sensor, hidden by the Earth, or where the iteration does not converge get empty
    row/col fields and a warning on stderr.

    \b
    Examples:
      printf 'lon,lat,h\\n-149.45,-0.30,100\\n' | pbsensor project --scene demo
      pbsensor project --rpc image.tif points.csv
    """
    source = load_source(scene_path, rpc_path)
    map_points(
        source, input_path, output, height_m, ("lon", "lat"), ("row", "col"), "%.6f", "project"
    )
