"""``pbsensor angles``: view angles of image points (and of a stereo pair)."""

from __future__ import annotations

import click
import numpy as np

from ..gis._common import image_size, reference_height
from ..gis.angles import image_angles, stereo_angles
from ..io.points_csv import format_points_csv, read_points_csv, read_text
from ..io.rpc_files import read_rpc
from ..io.scene import load_scene
from .options import FiniteFloat, emit, output_option
from .safety import files
from .sources import load_source, model_of, source_options


@click.command(short_help="View angles: incidence, azimuth, off-nadir; convergence, B/H.")
@source_options
@click.option(
    "--scene2",
    "scene2_path",
    default=None,
    metavar="demo|FILE",
    help="The second view of a stereo pair (scene).",
)
@click.option("--rpc2", "rpc2_path", default=None, metavar="FILE", help="The second view (RPC).")
@click.option(
    "--height",
    "height_m",
    type=FiniteFloat(),
    default=None,
    help="Height (m) for records without an 'h' column [default: the reference height].",
)
@output_option
@click.argument("input_path", metavar="[INPUT]", required=False, default=None)
@files(
    inputs={
        "--scene": "scene_path",
        "--rpc": "rpc_path",
        "--scene2": "scene2_path",
        "--rpc2": "rpc2_path",
        "INPUT": "input_path",
    },
    outputs={"-o": "output"},
)
def angles(scene_path, rpc_path, scene2_path, rpc2_path, height_m, output, input_path):
    """View angles of the line of sight (like rpcm angle).

    Per point of INPUT (a CSV with row, col and optionally h; '-' reads standard
    input), or at the scene centre without INPUT: incidence_deg (the view zenith
    angle at the ground), azimuth_deg (clockwise from north, ground to satellite),
    off_nadir_deg (at the satellite; empty for an RPC, which does not know where
    the satellite is).  With a second view (--scene2 or --rpc2): the convergence
    angle of the two lines of sight at the ground point and the base-to-height
    ratio 2 tan(convergence / 2).

    \b
    Examples:
      pbsensor angles --scene demo
      pbsensor angles --rpc a_RPC.TXT --rpc2 b_RPC.TXT points.csv
    """
    source = load_source(scene_path, rpc_path)
    second = None
    if scene2_path is not None and rpc2_path is not None:
        raise click.UsageError("give --scene2 or --rpc2, not both")
    if scene2_path is not None:
        second = model_of(load_scene(scene2_path))
    elif rpc2_path is not None:
        second = read_rpc(rpc2_path)
    model = model_of(source)
    h_default = reference_height(source) if height_m is None else height_m
    if input_path is None:
        n_rows, n_cols = image_size(source)
        header = ["row", "col", "h"]
        rows = [[f"{0.5 * (n_rows - 1):g}", f"{0.5 * (n_cols - 1):g}", f"{h_default:g}"]]
        cols = {
            "row": np.array([0.5 * (n_rows - 1)]),
            "col": np.array([0.5 * (n_cols - 1)]),
            "h": np.array([h_default]),
        }
    else:
        text, src = read_text(input_path)
        header, rows, cols = read_points_csv(text, src, ["row", "col"], {"h": h_default})
    a = image_angles(model, cols["row"], cols["col"], cols["h"])
    names = ["lon", "lat", "incidence_deg", "azimuth_deg", "off_nadir_deg"]
    vals = [a["lon_deg"], a["lat_deg"], a["incidence_deg"], a["azimuth_deg"], a["off_nadir_deg"]]
    fmts = ["%.9f", "%.9f", "%.6f", "%.6f", "%.6f"]
    if second is not None:
        conv, bh = stereo_angles(model, second, a["lon_deg"], a["lat_deg"], cols["h"])
        names += ["convergence_deg", "base_to_height"]
        vals += [conv, bh]
        fmts += ["%.6f", "%.6f"]
    emit(format_points_csv(header, rows, names, vals, fmts), output)
