"""``pbsensor triangulate``: matched points of two views -> lon, lat, h, miss."""

from __future__ import annotations

import click

from ..gis.triangulate import triangulate as triangulate_points
from ..io.points_csv import format_points_csv, read_points_csv, read_text
from ..io.rpc_files import read_rpc
from ..io.scene import load_scene
from .options import emit, output_option, report_failures
from .safety import files


def _view(scene_path, rpc_path, which):
    if (scene_path is None) == (rpc_path is None):
        raise click.UsageError(f"give exactly one of --scene{which} or --rpc{which}")
    return read_rpc(rpc_path) if rpc_path is not None else load_scene(scene_path)


@click.command(short_help="Triangulate matched points of two views: lon, lat, h, miss.")
@click.option("--scene1", "scene1", default=None, metavar="demo|FILE", help="First view (scene).")
@click.option("--rpc1", "rpc1", default=None, metavar="FILE", help="First view (RPC).")
@click.option("--scene2", "scene2", default=None, metavar="demo|FILE", help="Second view (scene).")
@click.option("--rpc2", "rpc2", default=None, metavar="FILE", help="Second view (RPC).")
@output_option
@click.argument("input_path", metavar="[INPUT]", required=False, default="-")
@files(
    inputs={
        "--scene1": "scene1",
        "--rpc1": "rpc1",
        "--scene2": "scene2",
        "--rpc2": "rpc2",
        "INPUT": "input_path",
    },
    outputs={"-o": "output"},
)
def triangulate(scene1, rpc1, scene2, rpc2, output, input_path):
    """Triangulate matched image points of two views.

    INPUT is a CSV with row1, col1 (first image) and row2, col2 (second image); '-'
    or nothing reads standard input.  The output repeats every column and appends
    lon, lat (degrees), h (m above the first view's Earth model; WGS 84 for an RPC)
    and miss_m, the distance between the two lines of sight where they are closest
    (a large miss means a bad match).  Physical models and RPCs can be mixed.

    \b
    Example:
      pbsensor triangulate --rpc1 a.RPB --rpc2 b.RPB matches.csv -o points.csv
    """
    a = _view(scene1, rpc1, "1")
    b = _view(scene2, rpc2, "2")
    text, src = read_text(input_path)
    header, records, cols = read_points_csv(text, src, ["row1", "col1", "row2", "col2"])
    lon, lat, h, miss, status = triangulate_points(
        a, (cols["row1"], cols["col1"]), b, (cols["row2"], cols["col2"]), return_status=True
    )
    report_failures(status, "points")
    emit_text = format_points_csv(
        header,
        records,
        ["lon", "lat", "h", "miss_m"],
        [lon, lat, h, miss],
        ["%.9f", "%.9f", "%.4f", "%.4f"],
    )
    emit(emit_text, output)
