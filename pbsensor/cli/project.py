"""``pbsensor project``: ground (lon, lat, h) -> image (row, col)."""

from __future__ import annotations

import click

from .options import emit, output_option, report_failures, scene_option


@click.command(short_help="Project ground points: lon, lat, h -> row, col.")
@scene_option
@click.option("--height", "height_m", type=float, default=0.0, show_default=True,
              help="Height (m above the Earth model) for records without an 'h' column.")
@output_option
@click.argument("input_path", metavar="[INPUT]", required=False, default="-")
def project(scene_path, height_m, output, input_path):
    """Project ground points into the image (the projection function P).

    INPUT is a CSV file with a header containing lon, lat (degrees) and optionally
    h (metres above the Earth model); '-' or nothing reads standard input.  The
    output repeats every input column and appends row and col (pixel-centre
    convention: integer values are pixel centres).  Points that are behind the
    sensor, hidden by the Earth, or where the iteration does not converge get empty
    row/col fields and a warning on stderr.

    \b
    Example:
      printf 'lon,lat,h\\n-149.45,-0.30,100\\n' | pbsensor project --scene demo
    """
    from ..csvio import format_points_csv, read_points_csv, read_text
    from ..scene import load_scene

    scene = load_scene(scene_path)
    text, source = read_text(input_path)
    header, records, cols = read_points_csv(text, source, ["lon", "lat"], {"h": height_m})
    row, col, status = scene.model.project(cols["lon"], cols["lat"], cols["h"],
                                           return_status=True)
    report_failures(status, "points")
    emit(format_points_csv(header, records, ["row", "col"], [row, col],
                           ["%.6f", "%.6f"]), output)
