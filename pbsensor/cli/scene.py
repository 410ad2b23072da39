"""``pbsensor scene``: write a scene JSON from a sensor preset and a few angles, or from
a vendor product's metadata (``--product``)."""

from __future__ import annotations

import dataclasses
import json

import click
from click.core import ParameterSource

from ..attitude.guidance import ground_track_heading_deg
from ..errors import SceneError
from ..io.scene import product_scene, scene_from_dict, scene_to_dict
from ..sensor.instrument import PRESETS
from ..sensor.instrument import preset as get_preset
from .options import emit, output_option
from .safety import files


@click.command(short_help="Write a scene JSON from a preset and a pointing, or a product.")
@click.option(
    "--product",
    "product_path",
    default=None,
    metavar="FILE",
    help="Read a product's metadata instead (WorldView .XML/.IMD, DIMAP V2 DIM_*.XML, "
    "SPOT 1-5 METADATA.DIM) and write its self-contained scene (format version 2).",
)
@click.option(
    "--aberration/--no-aberration",
    default=None,
    help="With --product: velocity aberration correction of the rays (default: on "
    "where the vendor's model uses it, i.e. WorldView).",
)
@click.option(
    "--refraction/--no-refraction",
    default=None,
    help="With --product: atmospheric refraction correction (default: as --aberration).",
)
@click.option(
    "--preset",
    default="pleiades",
    show_default=True,
    type=click.Choice(list(PRESETS)),
    help="Sensor preset (instrument and nominal orbit; see the README for sources).",
)
@click.option("--focal-length-m", type=float, help="Override the preset's focal length (m).")
@click.option("--pixel-size-m", type=float, help="Override the pixel size (m).")
@click.option("--n-cols", type=int, help="Override the number of columns.")
@click.option("--dwell-time-s", type=float, help="Override the line period (s).")
@click.option("--principal-point-col", type=float, help="Override the principal point column.")
@click.option("--altitude-m", type=float, help="Orbit altitude (m); default: the preset's.")
@click.option("--inclination-deg", type=float, help="Orbit inclination; default: the preset's.")
@click.option(
    "--sun-synchronous",
    is_flag=True,
    help="Derive the inclination from J2 for a sun-synchronous orbit.",
)
@click.option(
    "--node-lon-deg",
    type=float,
    default=30.0,
    show_default=True,
    help="Longitude of the ascending node at row 0 (the IPOL demo uses 30°).",
)
@click.option(
    "--initial-position-deg",
    type=float,
    default=180.0,
    show_default=True,
    help="Angle on the orbit from the ascending node at row 0 (180°: descending "
    "node, as in the IPOL demo).",
)
@click.option(
    "--roll-deg",
    type=float,
    default=0.0,
    show_default=True,
    help="Initial pointing Ψx (across-track tilt), degrees.",
)
@click.option(
    "--pitch-deg",
    type=float,
    default=0.0,
    show_default=True,
    help="Initial pointing Ψy (along-track tilt), degrees.",
)
@click.option(
    "--heading-deg",
    type=float,
    default=None,
    help="Scan direction on the ground, clockwise from North (default: along the ground track).",
)
@click.option(
    "--degree",
    type=int,
    default=3,
    show_default=True,
    help="Degree of the attitude polynomials fitted by the guidance.",
)
@click.option(
    "--duration-s",
    type=float,
    default=None,
    help="Acquisition duration (default 2.5 s unless --n-rows is given).",
)
@click.option("--n-rows", type=int, default=None, help="Number of image rows.")
@click.option(
    "--start-time", default=None, help="UTC time of row 0 (ISO 8601, e.g. 2024-05-01T10:30:00Z)."
)
@click.option("--name", default="", help="Scene name.")
@output_option
@files(outputs={"-o": "output"})
def scene(
    product_path,
    aberration,
    refraction,
    preset,
    focal_length_m,
    pixel_size_m,
    n_cols,
    dwell_time_s,
    principal_point_col,
    altitude_m,
    inclination_deg,
    sun_synchronous,
    node_lon_deg,
    initial_position_deg,
    roll_deg,
    pitch_deg,
    heading_deg,
    degree,
    duration_s,
    n_rows,
    start_time,
    name,
    output,
):
    """Write a scene document (JSON) describing a full camera model.

    The attitude comes from the guidance algorithm of the IPOL paper (Appendix B):
    the optical axis first points at (roll, pitch) in the local orbital frame and the
    scan then moves on the ground along the heading, one ground pixel per row.

    \b
    Example (the built-in demo scene):
      pbsensor scene --preset pleiades --roll-deg 5 --pitch-deg 1 --heading-deg 192 \\
          --duration-s 2.5 -o demo.json
    \b
    From a product (WorldView, SPOT 6/7, Pléiades, Pléiades Neo, SPOT 1-5):
      pbsensor scene --product DIM_SPOT6_P_XXXX.XML -o spot6.json
    """
    if product_path is not None:
        _product_scene(product_path, aberration, refraction, name, output)
        return
    for flag, v in (("--aberration", aberration), ("--refraction", refraction)):
        if v is not None:
            raise click.UsageError(f"{flag}/--no-{flag[2:]} applies to --product only")

    p = get_preset(preset)
    ins = {"preset": preset}
    for key, v in (
        ("focal_length_m", focal_length_m),
        ("pixel_size_m", pixel_size_m),
        ("n_cols", n_cols),
        ("dwell_time_s", dwell_time_s),
        ("principal_point_col", principal_point_col),
    ):
        if v is not None:
            ins[key] = v
    orbit = {
        "model": "circular",
        "altitude_m": altitude_m if altitude_m is not None else p["altitude_m"],
        "node_lon_deg": node_lon_deg,
        "initial_position_deg": initial_position_deg,
    }
    if sun_synchronous:
        if inclination_deg is not None:
            raise click.UsageError("give --inclination-deg or --sun-synchronous, not both")
        orbit["sun_synchronous"] = True
    else:
        orbit["inclination_deg"] = (
            inclination_deg if inclination_deg is not None else p["inclination_deg"]
        )
    doc = {"pbsensor_scene": 1, "name": name, "instrument": ins, "orbit": orbit}
    if n_rows is not None:
        doc["n_rows"] = n_rows
    if duration_s is not None or n_rows is None:
        doc["duration_s"] = 2.5 if duration_s is None else duration_s
    if start_time is not None:
        doc["start_time"] = start_time
    if heading_deg is None:
        # validate the orbit first so that a bad altitude is reported as such
        tmp = _from_options({**doc, "attitude": {"roll": [0.0], "pitch": [0.0], "yaw": [0.0]}})
        heading_deg = round(ground_track_heading_deg(tmp.model.orbit, tmp.model.earth), 6)
    doc["attitude"] = {
        "guidance": {
            "roll_deg": roll_deg,
            "pitch_deg": pitch_deg,
            "heading_deg": heading_deg,
            "degree": degree,
        }
    }
    s = _from_options(doc)
    emit(json.dumps(scene_to_dict(s), indent=2) + "\n", output)


#: the options that build a scene from a preset (refused with --product)
_PRESET_OPTIONS = (
    "preset",
    "focal_length_m",
    "pixel_size_m",
    "n_cols",
    "dwell_time_s",
    "principal_point_col",
    "altitude_m",
    "inclination_deg",
    "sun_synchronous",
    "node_lon_deg",
    "initial_position_deg",
    "roll_deg",
    "pitch_deg",
    "heading_deg",
    "degree",
    "duration_s",
    "n_rows",
    "start_time",
)


def _product_scene(product_path, aberration, refraction, name, output):
    """``--product``: the product's scene, written as a version-2 document."""
    ctx = click.get_current_context()
    given = [
        p
        for p in ctx.command.params
        if p.name in _PRESET_OPTIONS
        and ctx.get_parameter_source(p.name) not in (ParameterSource.DEFAULT, None)
    ]
    if given:
        raise click.UsageError(
            f"{given[0].opts[-1]} does not apply to --product (the product gives the whole model)"
        )
    opts = {
        k: v for k, v in (("aberration", aberration), ("refraction", refraction)) if v is not None
    }
    sc = product_scene(product_path, **opts)
    if name:
        sc = dataclasses.replace(sc, name=name)
    emit(json.dumps(scene_to_dict(sc), indent=2) + "\n", output)


def _from_options(doc):
    """The scene of a document built from the options; a value it refuses is the usage
    error of the option it came from (the document's field ``orbit.altitude_m`` is the
    option ``--altitude-m``)."""
    ctx = click.get_current_context()
    try:
        return scene_from_dict(doc, path="<options>")
    except SceneError as exc:
        params = {p.name: p for p in ctx.command.params}
        param = params.get((exc.field or "").rsplit(".", 1)[-1])
        if param is None:
            raise click.UsageError(str(exc), ctx=ctx) from None
        raise click.BadParameter(exc.message, ctx=ctx, param=param) from None
