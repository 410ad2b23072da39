"""``pbsensor locate``: image (row, col, h) -> ground (lon, lat)."""

from __future__ import annotations

import click

from .options import FiniteFloat, map_points_csv, output_option, scene_option
from .safety import files


@click.command(short_help="Localize image points: row, col, h -> lon, lat.")
@scene_option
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
@files(inputs={"--scene": "scene_path", "INPUT": "input_path"}, outputs={"-o": "output"})
def locate(scene_path, height_m, output, input_path):
    """Localize image points (the localization function L of the IPOL paper).

    INPUT is a CSV file with a header containing row, col and optionally h
    (metres above the Earth model); '-' or nothing reads standard input.  The
    output repeats every input column and appends lon and lat (degrees, WGS84-style
    longitude/latitude on the scene's Earth model).  Integer (row, col) are pixel
    centres; row is the along-track (time) index.

    \b
    Example:
      printf 'row,col,h\\n0,0,0\\n17857,15000,250\\n' | pbsensor locate --scene demo
    """
    map_points_csv(
        scene_path,
        input_path,
        output,
        height_m,
        ("row", "col"),
        ("lon", "lat"),
        "%.12f",
        "localize",
    )
