"""Scene documents: one versioned JSON file that fully describes a model.

Two formats (both load; the IPOL model is written as version 1, a model read from a
vendor product as version 2, see ``docs/scene_format.md``).

Version 1 (``"pbsensor_scene": 1``; see the README for every field)::

    {
      "pbsensor_scene": 1,
      "name": "demo",
      "instrument": {"preset": "pleiades"},          # or explicit values (+ overrides)
      "earth": {"model": "sphere", "radius_m": 6378000.0, ...},   # optional
      "orbit": {"model": "circular", "altitude_m": 694000.0, "inclination_deg": 98.2,
                "node_lon_deg": 30.0, "initial_position_deg": 180.0},
      "attitude": {"guidance": {"roll_deg": 5, "pitch_deg": 1, "heading_deg": 192}},
                  # or {"roll": [...], "pitch": [...], "yaw": [...]}  (rad, powers of t)
      "duration_s": 2.5,                              # and/or "n_rows"
      "start_time": "2015-07-11T10:00:00Z"            # optional, UTC
    }

Version 2 (``"pbsensor_scene": 2``): a self-contained product model, every component
written by its own ``to_dict()`` and read back by its loader::

    {
      "pbsensor_scene": 2,
      "name": "...", "sensor": "WV02", "product_path": "/data/x.XML",
      "epoch_utc": "2013-05-08T14:53:13.000000Z",   # t = 0 of every time below
      "start_time": "...", "duration_s": 1.0, "n_rows": 22528,
      "model": {
        "type": "product",
        "camera": {...}, "platform": {...}, "attitude": {...}, "timing": {...},
        "earth": {"model": "wgs84"},
        "corrections": {"aberration": true, "refraction": true},
        "attitude_correction": null        # or {"roll": [...], "pitch": [...], "yaw": [...]}
      }
    }

``load_scene`` also takes a product metadata file (detected by content,
:func:`pbsensor.readers.detect_product`) and reads it with
:func:`pbsensor.readers.read_product`.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import math
import os
from pathlib import Path
from typing import Any, Union, cast

from .._limits import (
    ALTITUDE_MAX_M,
    ALTITUDE_MIN_M,
    DWELL_MAX_S,
    DWELL_MIN_S,
    MAX_DEGREE,
    check_height,
    check_resource,
    check_scene_size,
    instrument_problem,
    loads_json,
    parse_number,
)
from ..attitude.guidance import guidance
from ..attitude.polynomial import PolynomialAttitude
from ..errors import SceneError
from ..geodesy.sphere import SphericalEarth
from ..platforms.circular import CircularOrbit, sun_synchronous_inclination_deg
from ..readers import SUPPORTED, detect_product, read_product
from ..readers._xml import parse_xml, read_head
from ..sensor.instrument import PRESETS, Instrument, preset
from ..sensor.model import PushbroomModel
from ..sensor.scene import Scene, is_ipol_model
from .atomic import write_atomic
from .scene_models import (
    attitude_from_dict,
    earth_from_dict,
    ephemeris_from_dict,
    kepler_from_dict,
    polynomial_from_dict,
    product_model_from_dict,
    product_model_to_dict,
)

__all__ = [
    "Scene",
    "load_scene",
    "product_scene",
    "save_scene",
    "scene_from_dict",
    "scene_to_dict",
    "demo_scene",
    "EARTH_MODELS",
    "PLATFORM_MODELS",
    "ATTITUDE_MODELS",
    "FORMAT_VERSION",
    "PRODUCT_FORMAT_VERSION",
    "DEMO",
]

#: version of the documents of the IPOL model
FORMAT_VERSION = 1
#: version of the documents of a product model (:class:`ProductModel`)
PRODUCT_FORMAT_VERSION = 2


#: Earth models known to scene files: name -> from_dict(d, ctx) ("sphere" is built in)
EARTH_MODELS: dict = {"wgs84": earth_from_dict}
#: Platform models known to scene files: name -> from_dict(d, ctx, earth) ("circular"
#: is built in)
PLATFORM_MODELS: dict = {
    "state_vectors": ephemeris_from_dict,
    "ucl_kepler": kepler_from_dict,
    "polynomial": polynomial_from_dict,
}
#: Attitude models known to scene files ({"model": name, ...}): name -> from_dict(d, ctx)
ATTITUDE_MODELS: dict = {"orbit_attitude": attitude_from_dict}


DEMO = {
    "pbsensor_scene": 1,
    "name": "demo",
    "instrument": {"preset": "pleiades"},
    "orbit": {
        "model": "circular",
        "altitude_m": 694000.0,
        "inclination_deg": 98.2,
        "node_lon_deg": 30.0,
        "initial_position_deg": 180.0,
    },
    "attitude": {
        "guidance": {"roll_deg": 5.0, "pitch_deg": 1.0, "heading_deg": 192.0, "degree": 3}
    },
    "duration_s": 2.5,
}


class _Ctx:
    def __init__(self, path):
        self.path = path

    def fail(self, field, message):
        raise SceneError(message, path=self.path, field=field)

    def number(
        self, d, key, prefix, *, default=None, positive=False, required=True, lo=None, hi=None
    ):
        field = f"{prefix}.{key}" if prefix else key
        if key not in d:
            if default is not None or not required:
                return default
            self.fail(field, "missing; expected a number")
        v = parse_number(d[key], path=self.path, field=field, text_ok=False, error=SceneError)
        if positive and v <= 0:
            self.fail(field, f"expected a positive number, got {v!r}")
        if lo is not None and v < lo or hi is not None and v > hi:
            self.fail(field, f"expected a number in [{lo}, {hi}], got {v!r}")
        return v

    def coeffs(self, d, key, prefix):
        field = f"{prefix}.{key}"
        if key not in d:
            self.fail(field, "missing; expected a list of polynomial coefficients (rad)")
        v = d[key]
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v]
        if (
            not isinstance(v, list)
            or not v
            or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in v
            )
        ):
            self.fail(field, f"expected a non-empty list of finite numbers, got {json.dumps(v)}")
        return [float(x) for x in v]

    def obj(self, d, key, prefix="", required=True):
        field = f"{prefix}.{key}" if prefix else key
        if key not in d:
            if required:
                self.fail(field, "missing; expected an object")
            return None
        v = d[key]
        if not isinstance(v, dict):
            self.fail(field, f"expected an object, got {json.dumps(v)[:60]}")
        return v

    def check_keys(self, d, allowed, prefix):
        extra = sorted(set(d) - set(allowed))
        if extra:
            self.fail(
                f"{prefix}.{extra[0]}" if prefix else extra[0],
                f"unknown key; expected one of {', '.join(sorted(allowed))}",
            )


def _parse_instrument(d, ctx):
    keys = (
        "preset",
        "focal_length_m",
        "pixel_size_m",
        "n_cols",
        "dwell_time_s",
        "principal_point_col",
        "name",
    )
    ctx.check_keys(d, keys, "instrument")
    base = {}
    name = ""
    if "preset" in d:
        try:
            p = preset(str(d["preset"]))
        except KeyError:
            ctx.fail(
                "instrument.preset",
                f"unknown preset {d['preset']!r}; expected one of {', '.join(PRESETS)}",
            )
        base = p["instrument"].to_dict()
        name = p["instrument"].name
    vals = {}
    for key in ("focal_length_m", "pixel_size_m", "dwell_time_s"):
        vals[key] = ctx.number(
            d, key, "instrument", positive=True, default=base.get(key), required=not base
        )
    if not DWELL_MIN_S <= vals["dwell_time_s"] <= DWELL_MAX_S:
        ctx.fail(
            "instrument.dwell_time_s",
            f"expected a line period in [{DWELL_MIN_S:g}, {DWELL_MAX_S:g}] s, "
            f"got {vals['dwell_time_s']!r}",
        )
    nc = ctx.number(
        d, "n_cols", "instrument", positive=True, default=base.get("n_cols"), required=not base
    )
    if nc != int(nc):
        ctx.fail("instrument.n_cols", f"expected a positive integer, got {nc!r}")
    vals["n_cols"] = int(nc)
    for key in ("focal_length_m", "pixel_size_m", "n_cols"):
        problem = instrument_problem(key, vals[key])
        if problem:
            ctx.fail(f"instrument.{key}", problem)
    if "principal_point_col" in d:
        vals["principal_point_col"] = ctx.number(d, "principal_point_col", "instrument")
    elif base and vals["n_cols"] == base["n_cols"]:
        vals["principal_point_col"] = base["principal_point_col"]
    name = str(d.get("name", name))
    return Instrument(**vals, name=name)


def _parse_earth(d, ctx):
    if d is None:
        return SphericalEarth()
    model = d.get("model", "sphere")
    if model == "sphere":
        ctx.check_keys(d, ("model", "radius_m", "mu", "sidereal_day_s", "j2"), "earth")
        ref = SphericalEarth()
        return SphericalEarth(
            ctx.number(d, "radius_m", "earth", positive=True, default=ref.radius_m),
            ctx.number(d, "mu", "earth", positive=True, default=ref.mu),
            ctx.number(d, "sidereal_day_s", "earth", positive=True, default=ref.sidereal_day_s),
            ctx.number(d, "j2", "earth", default=ref.j2),
        )
    if isinstance(model, str) and model in EARTH_MODELS:
        return EARTH_MODELS[model](d, ctx)
    ctx.fail(
        "earth.model",
        f"unknown Earth model {model!r}; expected one of {', '.join(['sphere', *EARTH_MODELS])}",
    )


def _parse_orbit(d, ctx, earth, preset_entry):
    model = d.get("model", "circular")
    if model != "circular":
        if isinstance(model, str) and model in PLATFORM_MODELS:
            return PLATFORM_MODELS[model](d, ctx, earth)
        ctx.fail(
            "orbit.model",
            f"unknown platform model {model!r}; expected one of "
            f"{', '.join(['circular', *PLATFORM_MODELS])}",
        )
    ctx.check_keys(
        d,
        (
            "model",
            "altitude_m",
            "inclination_deg",
            "sun_synchronous",
            "node_lon_deg",
            "initial_position_deg",
        ),
        "orbit",
    )
    pe = preset_entry or {}
    alt = ctx.number(
        d,
        "altitude_m",
        "orbit",
        default=pe.get("altitude_m"),
        lo=ALTITUDE_MIN_M,
        hi=ALTITUDE_MAX_M,
    )
    if d.get("sun_synchronous", False) is True:
        if "inclination_deg" in d:
            ctx.fail(
                "orbit.inclination_deg",
                "give either inclination_deg or sun_synchronous: true, not both",
            )
        try:
            inc = sun_synchronous_inclination_deg(alt, earth)
        except ValueError as exc:
            ctx.fail("orbit.sun_synchronous", str(exc))
    elif "sun_synchronous" in d and d["sun_synchronous"] is not False:
        ctx.fail("orbit.sun_synchronous", "expected true or false")
    else:
        inc = ctx.number(
            d, "inclination_deg", "orbit", default=pe.get("inclination_deg"), lo=0.0, hi=180.0
        )
    return CircularOrbit(
        alt,
        inc,
        ctx.number(d, "node_lon_deg", "orbit", default=0.0),
        ctx.number(d, "initial_position_deg", "orbit", default=0.0),
    )


def scene_from_dict(doc: dict, path: Union[str, os.PathLike[str], None] = None) -> Scene:
    """Build a :class:`Scene` from a parsed scene document (raises :class:`SceneError`)."""
    ctx = _Ctx(path)
    if not isinstance(doc, dict):
        ctx.fail(None, "a scene document must be a JSON object")
    version = doc.get("pbsensor_scene")
    if version is None:
        ctx.fail(
            "pbsensor_scene",
            "missing; this does not look like a pbsensor scene "
            f'(expected "pbsensor_scene": {FORMAT_VERSION})',
        )
    if version == PRODUCT_FORMAT_VERSION and not isinstance(version, bool):
        return _product_scene_from_dict(doc, ctx)
    if version != FORMAT_VERSION or isinstance(version, bool):
        ctx.fail(
            "pbsensor_scene",
            f"unsupported version {version!r}; expected {FORMAT_VERSION} or "
            f"{PRODUCT_FORMAT_VERSION}",
        )
    ctx.check_keys(
        doc,
        (
            "pbsensor_scene",
            "name",
            "instrument",
            "earth",
            "orbit",
            "attitude",
            "n_rows",
            "duration_s",
            "start_time",
            "description",
        ),
        "",
    )
    ins_d = ctx.obj(doc, "instrument")
    instrument = _parse_instrument(ins_d, ctx)
    preset_entry = preset(str(ins_d["preset"])) if "preset" in ins_d else None
    earth = _parse_earth(ctx.obj(doc, "earth", required=False), ctx)
    orbit = _parse_orbit(ctx.obj(doc, "orbit"), ctx, earth, preset_entry)

    dt = instrument.dwell_time_s
    duration = ctx.number(doc, "duration_s", "", positive=True, required=False)
    n_rows = ctx.number(doc, "n_rows", "", positive=True, required=False)
    if n_rows is None and duration is None:
        ctx.fail("n_rows", "missing; give n_rows or duration_s")
    if n_rows is not None and n_rows != int(n_rows):
        ctx.fail("n_rows", f"expected a positive integer, got {n_rows!r}")
    if n_rows is None:
        n_rows = max(1, int(round(duration / dt)))
    n_rows = int(n_rows)
    check_scene_size(n_rows, dt, duration, path=path, error=SceneError)
    if duration is not None and abs(n_rows * dt - duration) > dt:
        ctx.fail("n_rows", f"{n_rows} rows of {dt} s do not match duration_s = {duration}")

    att_d = ctx.obj(doc, "attitude")
    guid = None
    att_model = att_d.get("model")
    if att_model is not None:
        if not (isinstance(att_model, str) and att_model in ATTITUDE_MODELS):
            known = sorted(ATTITUDE_MODELS)
            ctx.fail(
                "attitude.model",
                f"unknown attitude model {att_model!r}; expected one of {', '.join(known)}",
            )
        attitude = ATTITUDE_MODELS[att_model](att_d, ctx)
    elif "guidance" in att_d:
        ctx.check_keys(att_d, ("guidance",), "attitude")
        g = ctx.obj(att_d, "guidance", "attitude")
        ctx.check_keys(
            g,
            ("roll_deg", "pitch_deg", "heading_deg", "degree", "h0", "n_samples"),
            "attitude.guidance",
        )
        guid = {
            "roll_deg": ctx.number(g, "roll_deg", "attitude.guidance", lo=-44.9, hi=44.9),
            "pitch_deg": ctx.number(g, "pitch_deg", "attitude.guidance", lo=-44.9, hi=44.9),
            "heading_deg": ctx.number(g, "heading_deg", "attitude.guidance"),
        }
        for key, default in (("degree", 3), ("n_samples", 20)):
            v = ctx.number(g, key, "attitude.guidance", default=default)
            if v != int(v) or v < (0 if key == "degree" else 2):
                ctx.fail(f"attitude.guidance.{key}", f"expected a non-negative integer, got {v!r}")
            guid[key] = int(v)
        check_resource(
            "guidance samples",
            guid["n_samples"],
            path=path,
            field="attitude.guidance.n_samples",
        )
        if guid["degree"] > MAX_DEGREE:
            ctx.fail("attitude.guidance.degree", f"expected a degree of at most {MAX_DEGREE}")
        if guid["n_samples"] < guid["degree"] + 1:
            ctx.fail("attitude.guidance.n_samples", "expected at least degree + 1 samples")
        guid["h0"] = ctx.number(g, "h0", "attitude.guidance", default=0.0)
        check_height(guid["h0"], path=path, field="attitude.guidance.h0", error=SceneError)
        try:
            attitude = guidance(
                instrument,
                orbit,
                earth,
                guid["roll_deg"],
                guid["pitch_deg"],
                guid["heading_deg"],
                duration if duration else n_rows * dt,
                guid["degree"],
                h0=guid["h0"],
                n_samples=guid["n_samples"],
            )
        except ValueError as exc:
            ctx.fail("attitude.guidance", str(exc))
    else:
        ctx.check_keys(att_d, ("roll", "pitch", "yaw"), "attitude")
        attitude = PolynomialAttitude(
            ctx.coeffs(att_d, "roll", "attitude"),
            ctx.coeffs(att_d, "pitch", "attitude"),
            ctx.coeffs(att_d, "yaw", "attitude"),
        )
    start = doc.get("start_time")
    if start is not None:
        if not isinstance(start, str):
            ctx.fail("start_time", "expected an ISO 8601 UTC time string")
        try:
            t = _dt.datetime.fromisoformat(start.replace("Z", "+00:00"))
        except ValueError:
            ctx.fail("start_time", f"expected an ISO 8601 UTC time, got {start!r}")
        if t.tzinfo is not None and t.utcoffset() != _dt.timedelta(0):
            ctx.fail("start_time", "expected a UTC time (suffix Z or +00:00)")
    name = doc.get("name", "")
    if not isinstance(name, str):
        ctx.fail("name", "expected a string")
    model = PushbroomModel(instrument, orbit, attitude, earth, n_rows=n_rows)
    preset_name = None
    if preset_entry is not None and preset_entry["instrument"] == instrument:
        preset_name = preset_entry["instrument"].name
    return Scene(
        model,
        name=name,
        start_time=start,
        duration_s=duration if duration is not None else n_rows * dt,
        guidance=guid,
        instrument_preset=preset_name,
    )


_PRODUCT_KEYS = (
    "pbsensor_scene",
    "name",
    "sensor",
    "product_path",
    "epoch_utc",
    "start_time",
    "duration_s",
    "n_rows",
    "model",
    "description",
)


def _utc_string(doc, key, ctx):
    v = doc.get(key)
    if v is None:
        return None
    if not isinstance(v, str):
        ctx.fail(key, "expected an ISO 8601 UTC time string")
    try:
        t = _dt.datetime.fromisoformat(v.replace("Z", "+00:00"))
    except ValueError:
        t = None
        try:  # more than 6 decimals of seconds: check the part Python can read
            head, frac = v.replace("Z", "").split(".")
            if frac.isdigit():
                t = _dt.datetime.fromisoformat(head)
        except ValueError:
            t = None
        if t is None:
            ctx.fail(key, f"expected an ISO 8601 UTC time, got {v!r}")
    if t is not None and t.tzinfo is not None and t.utcoffset() != _dt.timedelta(0):
        ctx.fail(key, "expected a UTC time (suffix Z or +00:00)")
    return v


def _optional_text(doc, key, ctx):
    v = doc.get(key)
    if v is not None and not isinstance(v, str):
        ctx.fail(key, "expected a string")
    return v


def _product_scene_from_dict(doc: dict, ctx: "_Ctx") -> Scene:
    """Version 2: a product model described component by component."""
    ctx.check_keys(doc, _PRODUCT_KEYS, "")
    n_rows = ctx.number(doc, "n_rows", "", positive=True)
    if n_rows != int(n_rows):
        ctx.fail("n_rows", f"expected a positive integer, got {n_rows!r}")
    duration = ctx.number(doc, "duration_s", "", positive=True, required=False)
    # the size limits of version 1, before the model is built for n_rows rows
    check_scene_size(int(n_rows), 0.0, duration, path=ctx.path, error=SceneError)
    check_scene_size(int(n_rows), 0.0, 0.0, path=ctx.path, error=SceneError)
    epoch = _utc_string(doc, "epoch_utc", ctx)
    start = _utc_string(doc, "start_time", ctx)
    model = product_model_from_dict(ctx.obj(doc, "model"), ctx, int(n_rows), epoch)
    name = _optional_text(doc, "name", ctx) or ""
    return Scene(
        model,
        name=name,
        start_time=start,
        duration_s=duration,
        sensor=_optional_text(doc, "sensor", ctx),
        product_path=_optional_text(doc, "product_path", ctx),
    )


def _product_scene_to_dict(scene: Scene) -> dict:
    doc: dict = {"pbsensor_scene": PRODUCT_FORMAT_VERSION, "name": scene.name}
    for key in ("sensor", "product_path"):
        if getattr(scene, key) is not None:
            doc[key] = str(getattr(scene, key))
    if scene.epoch_utc is not None:
        doc["epoch_utc"] = scene.epoch_utc
    if scene.start_time is not None:
        doc["start_time"] = scene.start_time
    doc["duration_s"] = float(cast(float, scene.duration_s))
    doc["n_rows"] = int(scene.n_rows)
    doc["model"] = product_model_to_dict(scene.model)
    return doc


def scene_to_dict(scene: Scene) -> dict:
    """The scene document of ``scene`` (inverse of :func:`scene_from_dict`): version 1
    for the IPOL model, version 2 for a product model."""
    if not is_ipol_model(scene.model):
        return _product_scene_to_dict(scene)
    m = scene.model
    doc = {"pbsensor_scene": FORMAT_VERSION, "name": scene.name}
    if scene.instrument_preset and preset(scene.instrument_preset)["instrument"] == m.instrument:
        ins = {"preset": scene.instrument_preset}
    else:
        ins = m.instrument.to_dict()
        if m.instrument.name:
            ins["name"] = m.instrument.name
    doc["instrument"] = ins
    doc["earth"] = m.earth.to_dict()
    doc["orbit"] = m.orbit.to_dict()
    if scene.guidance is not None:
        doc["attitude"] = {"guidance": dict(scene.guidance)}
    else:
        doc["attitude"] = m.attitude.to_dict()
    doc["n_rows"] = m.n_rows
    doc["duration_s"] = scene.duration_s
    if scene.start_time is not None:
        doc["start_time"] = scene.start_time
    return doc


def save_scene(scene: Scene, path: Union[str, os.PathLike[str]]) -> None:
    """Write ``scene`` as a JSON document (atomically).  ``load_scene`` reads it back
    to an identical scene."""
    write_atomic(path, json.dumps(scene_to_dict(scene), indent=2) + "\n")


def demo_scene() -> Scene:
    """The built-in demo: Pléiades, λ0 = 30°, α0 = 180°, 2.5 s, guidance (5°, 1°, 192°)."""
    return scene_from_dict(DEMO, path="<demo>")


def product_scene(path: Union[str, os.PathLike[str]], **options: Any) -> Scene:
    """:func:`pbsensor.readers.read_product`, with the product's path recorded in the
    scene (``product_path``) when the reader did not."""
    sc = read_product(path, **options)
    if getattr(sc, "product_path", None) is None:
        sc = dataclasses.replace(sc, product_path=os.fspath(path))
    return sc


def load_scene(path_or_name: Union[str, os.PathLike[str]], **product_options: Any) -> Scene:
    """Load a scene from a JSON file, a product metadata file, or the built-in scene
    ``"demo"``.

    A product metadata file (a WorldView ISD ``.XML``, a DIMAP V2 ``DIM_*.XML``, a SPOT
    1–5 ``METADATA.DIM``) is recognised by its content and read with
    :func:`pbsensor.readers.read_product` (``product_options``, e.g.
    ``aberration=False``, are passed to it; they are refused for a scene JSON).

    Raises
    ------
    SceneError
        One clear message naming the file, the field and what was expected.
    ProductError
        A product file that cannot be modelled (naming the file and the XML element).

    Examples
    --------
    >>> s = load_scene("demo")
    >>> s.n_rows, s.n_cols
    (35714, 30000)
    """
    if isinstance(path_or_name, Scene):
        return path_or_name
    if str(path_or_name) == "demo" and not product_options:
        return demo_scene()
    p = Path(path_or_name)
    if p.is_file() and detect_product(p) is not None:
        return product_scene(p, **product_options)
    if p.is_file() and read_head(p, 64).lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"<"):
        # XML that is no known product: say why (a DTD or entities, malformed, or
        # another kind of document), not "not valid JSON"
        parse_xml(p)
        raise SceneError(
            "not valid JSON: an XML document, but not a recognised product metadata "
            f"file; {SUPPORTED}",
            path=p,
        )
    if product_options:
        raise SceneError(
            f"options {', '.join(sorted(product_options))} apply to product metadata files only",
            path=p,
        )
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError("no such file (or use the built-in scene 'demo')", path=p) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"cannot read: {exc}", path=p) from None
    doc = loads_json(text, path=p, error=SceneError)  # bounded nesting and numbers
    return scene_from_dict(doc, path=p)
