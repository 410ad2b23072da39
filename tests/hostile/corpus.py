"""Tables of hostile inputs and the cases they make (see the package docstring).

A *case* is one command line: a command of ``COMMANDS``, its baseline arguments, with
one slot (an input option, an output option or a number/text option) replaced by a
hostile value.  Files are generated at test time (:func:`build_library`) in a library
folder; each case copies the files it uses into its own folder, so that what the
command leaves there can be checked (:func:`run_case`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import click
import numpy as np

from . import products

REPO = Path(__file__).resolve().parents[2]
MAX_XML_BYTES = 256 * 1024 * 1024  # pbsensor.readers._xml.MAX_XML_BYTES (checked by a test)
EXAMPLES = REPO / "examples" / "cbers2b_hrc"

#: option (or argument) name -> the role of the file it reads
INPUT_ROLES = {
    "--scene": "scene",
    "--gcp": "gcp",
    "--check": "gcp",
    "--rpc": "rpc",
    "--scene1": "scene",
    "--scene2": "scene",
    "--rpc1": "rpc",
    "--rpc2": "rpc",
    "--dem": "dem",
    "--image": "raster",
    "--into": "raster",
    "INPUT": "points",
}

#: options that write a file
OUTPUT_OPTIONS = ("-o", "--report", "--plot", "--rpb")

# -- the baseline command lines -------------------------------------------------
# values: a role name in <...> is replaced by that role's good file (copied into the
# case folder); an output option's value is a file name in the case folder.

BASELINE: Dict[str, List[str]] = {
    "locate": ["--scene", "<scene>", "<points>", "-o", "out.csv"],
    "project": ["--scene", "<scene>", "<points>", "-o", "out.csv"],
    "scene": ["--preset", "pleiades", "-o", "out.json"],
    "refine": ["--scene", "<scene>", "--gcp", "<gcp>", "-o", "out.json", "--report", "r.csv"],
    "refine-rpc": ["--rpc", "<rpc>", "--gcp", "<gcp>", "-o", "out_RPC.TXT", "--report", "r.json"],
    "bundle": ["--scene", "<kepler>", "--gcp", "<gcp35>", "-o", "out.json", "--report", "r.json"],
    "simulate": ["--n-gcp", "4", "--trials", "3", "--seed", "1"],
    "rpc": ["--scene", "<scene>", "-o", "out_RPC.TXT"],
    "footprint": ["--scene", "<scene>", "-o", "out.geojson"],
    "geoloc": ["--scene", "<scene>", "--step", "2048", "-o", "out.vrt"],
    "catalog": ["<scene>", "-o", "cat", "--scheduler", "serial", "--no-rpc"],
    "ortho": ["<raster>", "--scene", "<scene>", "--res", "200", "-o", "out.tif"],
    "triangulate": ["--scene1", "<stereo_a>", "--scene2", "<stereo_b>", "<matches>", "-o", "o.csv"],
}

#: more baselines of a command (another mode): label -> (command, arguments)
ALT_BASELINES: Dict[str, Tuple[str, List[str]]] = {
    "footprint-rpc": ("footprint", ["--rpc", "<rpc>", "-o", "out.geojson"]),
    "refine-rpc-into": ("refine-rpc", ["--rpc", "<raster_rpc>", "--gcp", "<gcp>"]),
}

#: slots whose file a run rewrites on purpose when it succeeds (in-place updates)
IN_PLACE_SLOTS = {"refine-rpc-into": ["--rpc"]}

#: optional input slots a command gets hostile files in, on top of its baseline's
OPTIONAL_SLOTS = {
    "rpc": ["--dem", "--into"],
    "footprint": ["--dem"],
    "geoloc": ["--image"],
    "bundle": ["--check"],
}

#: the good file of a role for a command, when not the role's own (bundle: Kepler)
ROLE_FOR = {
    ("bundle", "--scene"): "kepler",
    ("bundle", "--gcp"): "gcp35",
    ("bundle", "--check"): "gcp35",
    ("triangulate", "--scene1"): "stereo_a",
    ("triangulate", "--scene2"): "stereo_b",
}

# -- hostile files ----------------------------------------------------------------


def _scene_doc():
    import pbsensor

    return pbsensor.io.scene.scene_to_dict(pbsensor.load_scene("demo"))


def _mut_scene(f: Callable[[dict], None]) -> Callable[[Path], bytes]:
    def make(lib: Path) -> bytes:
        d = _scene_doc()
        f(d)
        return json.dumps(d).encode()

    return make


def _text(s: str) -> Callable[[Path], bytes]:
    return lambda lib: s.encode("utf-8")


def _set(path: str, value):
    def f(d):
        keys = path.split(".")
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value

    return f


BIG_INT = "9" * 5000

#: hostile files for any role: name -> bytes maker (``None``: a special path)
GENERIC = {
    "missing": None,
    "directory": None,
    "empty": _text(""),
    "junk": lambda lib: bytes(np.random.default_rng(1).integers(0, 256, 4096, dtype=np.uint8)),
    "nul_bytes": lambda lib: b"\x00" * 1000,
    "not_utf8": lambda lib: b"row,col\n\xff\xfe\xfa,1\n",
    "long_line": _text("x" * 200_000 + "\n"),
    "json_deep": _text("[" * 100_000 + "]" * 100_000),
    "json_bigint": _text('{"pbsensor_scene": ' + BIG_INT + "}"),
    "broken_link": None,
}

GEOJSON = {
    "type": "FeatureCollection",
    "features": [
        {
            "type": "Feature",
            "properties": {"id": "a", "row": 100.0, "col": 200.0, "h": 0.0},
            "geometry": {"type": "Point", "coordinates": [-149.4, -0.2]},
        }
    ],
}


def _geojson(**change):
    def make(lib):
        doc = json.loads(json.dumps(GEOJSON))
        for k, v in change.items():
            if k == "crs":
                doc["crs"] = v
            elif k == "coords":
                doc["features"][0]["geometry"]["coordinates"] = v
            else:
                doc["features"][0]["properties"][k] = v
        return json.dumps(doc).encode()

    return make


def _gcp_rows(lib: Path, n: int) -> List[str]:
    return (lib / "gcp.csv").read_text().splitlines()[: n + 1]


def _rpc_text(edit: Callable[[List[str]], List[str]]) -> Callable[[Path], bytes]:
    def make(lib):
        lines = (lib / "rpc_RPC.TXT").read_text().splitlines()
        return ("\n".join(edit(lines)) + "\n").encode()

    return make


def _replace_key(key: str, value: str):
    def edit(lines):
        return [f"{key}: {value}" if ln.split(":")[0] == key else ln for ln in lines]

    return edit


def _raster(kind: str) -> Callable[[Path], bytes]:
    def make(lib):
        import rasterio
        from rasterio.transform import from_origin

        p = lib / f"_tmp_{kind}.tif"
        kw = dict(driver="GTiff", width=20, height=20, count=1, dtype="float32")
        if kind != "no_crs":
            kw.update(crs="EPSG:4326", transform=from_origin(-150.0, 0.5, 0.05, 0.05))
        with rasterio.open(p, "w", **kw) as ds:
            ds.write(np.full((1, 20, 20), 3.4e38 if kind == "3e38" else 100.0, "float32"))
        data = p.read_bytes()
        p.unlink()
        return data

    return make


#: hostile files of each role: role -> name -> bytes maker
HOSTILE: Dict[str, Dict[str, Callable[[Path], bytes]]] = {
    "scene": {
        "n_rows_1e12": _mut_scene(lambda d: (d.pop("duration_s", None), _set("n_rows", 10**12)(d))),
        "duration_1e9": _mut_scene(lambda d: (d.pop("n_rows", None), _set("duration_s", 1e9)(d))),
        "dwell_1e-300": _mut_scene(_set("instrument.dwell_time_s", 1e-300)),
        "altitude_1e300": _mut_scene(_set("orbit.altitude_m", 1e300)),
        "n_samples_1e8": _mut_scene(_set("attitude.guidance.n_samples", 10**8)),
        "degree_1000": _mut_scene(_set("attitude.guidance.degree", 1000)),
        "number_as_string": _mut_scene(_set("orbit.altitude_m", "694000")),
        "bool_as_number": _mut_scene(_set("orbit.altitude_m", True)),
        "nan_literal": lambda lib: (
            json.dumps(_scene_doc()).replace('"node_lon_deg": 30.0', '"node_lon_deg": NaN').encode()
        ),
        "1e999": lambda lib: (
            json.dumps(_scene_doc())
            .replace('"node_lon_deg": 30.0', '"node_lon_deg": 1e999')
            .encode()
        ),
        "bigint_value": lambda lib: (
            json.dumps(_scene_doc())
            .replace('"node_lon_deg": 30.0', '"node_lon_deg": ' + BIG_INT)
            .encode()
        ),
        "duplicate_key": lambda lib: json.dumps(_scene_doc())[:-1].encode() + b', "name": "again"}',
        "kepler_zero_velocity": lambda lib: _kepler(lib, velocity=[0.0, 0.0, 0.0]),
        "kepler_inside_earth": lambda lib: _kepler(lib, position=[1000.0, 0.0, 0.0]),
        "polynomial_all_zero": lambda lib: _polynomial_zero(lib),
        "unknown_key": _mut_scene(_set("extra", 1)),
        "wrong_version": _mut_scene(_set("pbsensor_scene", 99)),
        "top_level_array": _text("[1, 2, 3]"),
        "guidance_h0_below_centre": _mut_scene(_set("attitude.guidance.h0", -1e7)),
        # absurd but finite instrument values (pbsensor._limits.INSTRUMENT_LIMITS)
        "focal_1e9": _mut_scene(_set("instrument.focal_length_m", 1e9)),
        "pixel_1e-12": _mut_scene(_set("instrument.pixel_size_m", 1e-12)),
        "n_cols_1e8": _mut_scene(_set("instrument.n_cols", 10**8)),
        # hostile product metadata and version-2 scenes, made from the real fixtures
        **products.PRODUCTS,
        **products.V2_SCENES,
    },
    "points": {
        "h_below_centre": _text("row,col,lon,lat,h\n0,0,-149.4,-0.2,-10000000\n"),
        "h_nan": _text("row,col,lon,lat,h\n0,0,-149.4,-0.2,nan\n"),
        "underscore_number": _text("row,col,lon,lat,h\n1_000,0,-149.4,-0.2,0\n"),
        "degrees_north": _text("row,col,lon,lat,h\n0,0,-149.4,12.5 degrees north,0\n"),
        "dup_columns": _text("row,col,col,lon,lat,lat,h\n0,0,1,-149.4,-0.2,-0.3,0\n"),
        "inf_value": _text("row,col,lon,lat,h\ninf,0,-149.4,-0.2,0\n"),
        "lat_beyond_pole": _text("row,col,lon,lat,h\n0,0,-149.4,-90.0098,0\n"),
        "lon_500000": _text("row,col,lon,lat,h\n0,0,500000,-0.2,0\n"),
        "bigint_field": _text("row,col,lon,lat,h\n" + BIG_INT + ",0,-149.4,-0.2,0\n"),
        "field_200k": _text("row,col,lon,lat,h\n0," + "1" * 200_000 + ",-149.4,-0.2,0\n"),
        "header_only": _text("row,col,lon,lat,h\n"),
        "ragged": _text("row,col,lon,lat,h\n0,0\n"),
        "unclosed_quote": _text('row,col,lon,lat,h\n"0,0,-149.4,-0.2,0\n'),
    },
    "gcp": {
        "lon_500000": lambda lib: "\n".join(
            [_gcp_rows(lib, 1)[0], "x,100,200,500000,-0.2,0"] + _gcp_rows(lib, 8)[2:]
        ).encode(),
        "h_below_centre": lambda lib: "\n".join(
            _gcp_rows(lib, 8) + ["deep,100,200,-149.4,-0.2,-1e7"]
        ).encode(),
        "two_gcps": lambda lib: "\n".join(_gcp_rows(lib, 2)).encode(),
        "one_gcp": lambda lib: "\n".join(_gcp_rows(lib, 1)).encode(),
        "dup_columns": _text("id,row,col,lon,lat,h,h\na,1,2,-149.4,-0.2,0,1\n"),
        "string_number_csv": _text("id,row,col,lon,lat,h\na,1_000,2,-149.4,-0.2,0\n"),
        "nan_csv": _text("id,row,col,lon,lat,h\na,1,2,-149.4,nan,0\n"),
        "field_200k": _text("id,row,col,lon,lat,h\n" + "a" * 200_000 + ",1,2,-149.4,-0.2,0\n"),
        "geojson_string_number": _geojson(row="100"),
        "geojson_legacy_crs_string": _geojson(crs="EPSG:4326"),
        "geojson_bigint": lambda lib: _geojson()(lib).replace(
            b'"row": 100.0', b'"row": ' + BIG_INT.encode()
        ),
        "geojson_1e999": lambda lib: _geojson()(lib).replace(b'"row": 100.0', b'"row": 1e999'),
        "geojson_deep": lambda lib: (
            b'{"type": "FeatureCollection", "features": ' + b"[" * 5000 + b"]" * 5000 + b"}"
        ),
        "geojson_lon_500000": _geojson(coords=[500000.0, -0.2]),
    },
    "rpc": {
        "duplicate_key": _rpc_text(lambda ln: ln + [ln[0]]),
        "nan_coefficient": _rpc_text(_replace_key("LINE_NUM_COEFF_1", "NaN")),
        "1e999_coefficient": _rpc_text(_replace_key("LINE_NUM_COEFF_1", "1e999")),
        "bigint_coefficient": _rpc_text(_replace_key("LINE_NUM_COEFF_1", BIG_INT)),
        "empty_coefficient": _rpc_text(_replace_key("SAMP_DEN_COEFF_3", "")),
        "zero_denominator": _rpc_text(
            lambda ln: [
                (ln_.split(":")[0] + ": 0") if ln_.startswith("LINE_DEN_COEFF") else ln_
                for ln_ in ln
            ]
        ),
        "unit_garbage": _rpc_text(_replace_key("LAT_OFF", "12.5 degrees north")),
        "missing_key": _rpc_text(lambda ln: [x for x in ln if not x.startswith("LAT_SCALE")]),
        "xml_garbage": _text("<?xml version='1.0'?><Dimap_Document><Rational_Function_Model/>"),
        "dimap_nan": lambda lib: _dimap("NaN"),
        "dimap_empty": lambda lib: _dimap(""),
        "dimap_1e999": lambda lib: _dimap("1e999"),
        "dimap_bigint": lambda lib: _dimap(BIG_INT),
    },
    "dem": {
        "no_crs": _raster("no_crs"),
        "values_3e38": _raster("3e38"),
        "text_as_tif": _text("not a raster\n"),
    },
    "raster": {
        "text_as_tif": _text("not a raster\n"),
        "wrong_size": _raster("ok"),
    },
}

#: the suffix of a role's file in the case folder
SUFFIX = {
    "scene": ".json",
    "kepler": ".json",
    "points": ".csv",
    "gcp": ".csv",
    "gcp35": ".csv",
    "rpc": "_RPC.TXT",
    "dem": ".tif",
    "raster": ".tif",
    "raster_rpc": ".tif",
    "stereo_a": ".json",
    "stereo_b": ".json",
    "matches": ".csv",
}


def suffix_of(role: str, kind: str) -> str:
    """The file suffix of a role's hostile file (XML kinds of an RPC: ``.XML``)."""
    if role == "rpc" and kind.startswith(("dimap_", "xml_")):
        return ".XML"
    if role == "scene" and kind in products.PRODUCTS:
        return ".XML"
    return SUFFIX.get(role, "")


def _dimap(value: str) -> bytes:
    """The shared Pléiades DIMAP RPC (read, never copied into the repository) with its
    first line-numerator coefficients (direct and inverse) replaced by ``value``."""
    import re

    from _shared import VENDOR_DIR

    text = Path(VENDOR_DIR, "rpc_PLEIADES.xml").read_text(encoding="utf-8")
    return re.sub(r"<LINE_NUM_COEFF_1>[^<]*<", f"<LINE_NUM_COEFF_1>{value}<", text).encode()


def _kepler(lib: Path, **change) -> bytes:
    d = json.loads((EXAMPLES / "scene_kepler.json").read_text())
    for k, v in change.items():
        d["orbit"][f"{k}_m" if k == "position" else "velocity_m_s"] = v
    return json.dumps(d).encode()


def _polynomial_zero(lib: Path) -> bytes:
    d = json.loads((EXAMPLES / "scene_polynomial.json").read_text())
    d["orbit"]["position_m"] = [[0.0] * len(r) for r in d["orbit"]["position_m"]]
    d["orbit"]["velocity_m_s"] = [[0.0] * len(r) for r in d["orbit"]["velocity_m_s"]]
    return json.dumps(d).encode()


# -- hostile option values --------------------------------------------------------

NUMBER_VALUES = ["nan", "inf", "-inf", "1e400", "-1e7", "1e12", "1_000", "12.5 degrees north"]
TEXT_VALUES = ["nan,inf", "-9e6,-8e6", "1e400,2", "", "a" * 5000]

#: option values never tried (they pick a mode, not a number: covered by their tests)
SKIP_OPTIONS = {"--seed"}


def build_library(lib: Path) -> Path:
    """Write the good file of every role, then every hostile file, into ``lib``."""
    import rasterio
    from rasterio.transform import from_origin

    import pbsensor
    from pbsensor.io.rpc_files import write_rpc, write_rpc_into_raster
    from pbsensor.io.scene import save_scene, scene_from_dict, scene_to_dict

    lib.mkdir(parents=True, exist_ok=True)
    demo = pbsensor.load_scene("demo")
    save_scene(demo, lib / "scene.json")
    r = np.array([100.0, 30000.0, 17857.0, 5000.0, 25000.0, 33000.0, 2000.0, 12000.0])
    c = np.array([200.0, 29000.0, 15000.0, 25000.0, 4000.0, 14000.0, 9000.0, 21000.0])
    lon, lat = demo.model.localize(r, c, 0.0)
    rows = ["id,row,col,lon,lat,h"] + [
        f"g{i},{float(r[i])!r},{float(c[i])!r},{float(lon[i])!r},{float(lat[i])!r},0"
        for i in range(r.size)
    ]
    (lib / "gcp.csv").write_text("\n".join(rows) + "\n")
    pts = ["row,col,lon,lat,h"] + [
        f"{float(r[i])!r},{float(c[i])!r},{float(lon[i])!r},{float(lat[i])!r},0" for i in range(3)
    ]
    (lib / "points.csv").write_text("\n".join(pts) + "\n")
    rpc, _ = pbsensor.fit_rpc(demo)
    write_rpc(rpc, lib / "rpc_RPC.TXT")
    shutil.copy(EXAMPLES / "scene_kepler.json", lib / "kepler.json")
    shutil.copy(EXAMPLES / "gcp35.csv", lib / "gcp35.csv")
    w, s, e, n = (
        float(lon.min()) - 0.3,
        float(lat.min()) - 0.3,
        float(lon.max()) + 0.3,
        float(lat.max()) + 0.3,
    )
    with rasterio.open(
        lib / "dem.tif",
        "w",
        driver="GTiff",
        width=60,
        height=60,
        count=1,
        dtype="float32",
        crs="EPSG:4326",
        transform=from_origin(w, n, (e - w) / 60, (n - s) / 60),
    ) as ds:
        ds.write(np.full((1, 60, 60), 250.0, "float32"))
    with rasterio.open(
        lib / "raster.tif",
        "w",
        driver="GTiff",
        width=demo.n_cols,
        height=demo.n_rows,
        count=1,
        dtype="uint8",
        tiled=True,
        sparse_ok=True,
    ):
        pass
    shutil.copyfile(lib / "raster.tif", lib / "raster_rpc.tif")
    # a stereo pair (10 deg forward and backward) and matched points, for triangulate
    d = scene_to_dict(demo)
    for name, pitch, dpos in (("stereo_a", 10.0, -1.0), ("stereo_b", -10.0, 1.21)):
        orbit = {**d["orbit"], "initial_position_deg": 180.0 + dpos}
        att = {"guidance": {**d["attitude"]["guidance"], "pitch_deg": pitch}}
        save_scene(scene_from_dict({**d, "orbit": orbit, "attitude": att}), lib / f"{name}.json")
    sa = pbsensor.load_scene(lib / "stereo_a.json")
    sb = pbsensor.load_scene(lib / "stereo_b.json")
    ra, ca = np.array([10000.0, 20000.0]), np.array([8000.0, 21000.0])
    lon_m, lat_m = sa.model.localize(ra, ca, 321.0)
    rb, cb = sb.model.project(lon_m, lat_m, 321.0)
    (lib / "matches.csv").write_text(
        "id,row1,col1,row2,col2\n"
        + "".join(
            f"p{k},{float(ra[k])!r},{float(ca[k])!r},{float(rb[k])!r},{float(cb[k])!r}\n"
            for k in range(2)
        )
    )
    write_rpc_into_raster(rpc, lib / "raster_rpc.tif")
    for role, table in HOSTILE.items():
        for name, make in table.items():
            target = lib / f"{role}.{name}{suffix_of(role, name)}"
            target.write_bytes(make(lib))
            if name in products.HUGE:  # sparse: one byte over the cap, costs no disk
                os.truncate(target, MAX_XML_BYTES + 1)
    for name, make in GENERIC.items():
        if make is not None:
            (lib / f"generic.{name}").write_bytes(make(lib))
    return lib


# -- cases --------------------------------------------------------------------------


@dataclass
class Case:
    """One command line and what the check needs to know about it."""

    id: str
    command: str
    args: List[str]
    files: Dict[str, str]  # name in the case folder -> library file (or a special)
    outputs: List[str]  # names the command may write (on success)
    in_place: List[str] = field(default_factory=list)  # names it may rewrite on success
    slow: bool = False
    must_fail: bool = False  # an output collision or an unwritable output


def _params(command: str):
    import importlib

    from pbsensor.cli.main import COMMANDS

    mod, attr = COMMANDS[command].split(":")
    return getattr(importlib.import_module(mod), attr).params


def _option_names(p) -> List[str]:
    return list(p.opts) if isinstance(p, click.Option) else ["INPUT"]


def _suffix_of(metavar: Optional[str]) -> str:
    m = (metavar or "").upper()
    if m.endswith("_RPC.TXT"):
        return "_RPC.TXT"
    if "." in m:
        return "." + (metavar or "").rsplit(".", 1)[1]
    return ".out"


def _baseline(command: str) -> List[str]:
    """The baseline of ``command``; for a command the table does not know, its required
    inputs (a good file of their role) and outputs."""
    if command in BASELINE:
        return list(BASELINE[command])
    args: List[str] = []
    for p in _params(command):
        if not p.required:
            continue
        names = _option_names(p)
        role = next((INPUT_ROLES[n] for n in names if n in INPUT_ROLES), None)
        value = f"<{role}>" if role else None
        if any(n in OUTPUT_OPTIONS for n in names):
            value = "out" + _suffix_of(getattr(p, "metavar", None))
        if value is None:
            continue
        args += [value] if isinstance(p, click.Argument) else [names[0], value]
    return args


def _materialise(command: str, args: List[str]) -> Tuple[List[str], Dict[str, str]]:
    """``<role>`` placeholders -> file names in the case folder, and the files to copy."""
    files: Dict[str, str] = {}
    out = []
    prev = None
    for a in args:
        if a.startswith("<") and a.endswith(">"):
            role = ROLE_FOR.get((command, prev), a[1:-1])
            name = f"in_{(prev or 'INPUT').strip('-')}{SUFFIX[role]}"
            files[name] = f"{role}{SUFFIX[role]}" if role != "gcp35" else "gcp35.csv"
            if role == "kepler":
                files[name] = "kepler.json"
            out.append(name)
        else:
            out.append(a)
        prev = a
    return out, files


def _outputs(args: List[str]) -> List[str]:
    outs = []
    for i, a in enumerate(args[:-1]):
        if a in OUTPUT_OPTIONS:
            outs.append(args[i + 1])
    derived = []
    for o in outs:
        if o.endswith(".csv"):
            derived.append(o[:-4] + ".summary.json")
        if o.endswith(".vrt"):
            derived.append(o[:-4] + "_lonlat.tif")
    return outs + derived


def _slot_index(args: List[str], slot: str) -> Optional[int]:
    if slot == "INPUT":
        return next((i for i, a in enumerate(args) if a.startswith("in_INPUT")), None)
    return args.index(slot) + 1 if slot in args else None


def _with_slot(args: List[str], slot: str, value: str) -> List[str]:
    args = list(args)
    i = _slot_index(args, slot)
    if i is None:
        return args + ([value] if slot == "INPUT" else [slot, value])
    args[i] = value
    return args


def cases() -> List[Case]:
    """Every case: commands from ``COMMANDS`` x (input slots x hostile files, output
    collisions, hostile option values)."""
    from pbsensor.cli.main import COMMANDS

    out: List[Case] = []
    runs = [(c, c, _baseline(c)) for c in sorted(COMMANDS)]
    runs += [(lab, c, list(a)) for lab, (c, a) in ALT_BASELINES.items() if c in COMMANDS]
    for label, command, baseline in runs:
        base, files = _materialise(command, baseline)
        params = _params(command)
        names = {n for p in params for n in _option_names(p)}
        # every input option of the command: in the baseline, optional, or added later
        slots = [s for s in INPUT_ROLES if s in names and (_slot_index(base, s) is not None)]
        slots += [s for s in OPTIONAL_SLOTS.get(command, []) if s in names and s not in slots]
        slots += [s for s in INPUT_ROLES if s in names and s not in slots]
        in_place_slots = {"--into"}
        outs = _outputs(base) + [
            base[i] for s_ in IN_PLACE_SLOTS.get(label, []) if (i := _slot_index(base, s_))
        ]
        out.append(Case(f"{label}-baseline", command, base, dict(files), outs, slow=True))
        # 1. hostile files in every input slot
        for slot in slots:
            role = INPUT_ROLES[slot]
            kinds = [(f"generic.{k}", k) for k in GENERIC] + [
                (f"{role}.{k}{suffix_of(role, k)}", k) for k in HOSTILE.get(role, {})
            ]
            for lib_name, kind in kinds:
                name = f"bad_{slot.strip('-')}" + (
                    "" if kind in ("directory", "missing") else suffix_of(role, kind)
                )
                fs = dict(files)
                fs[name] = {
                    "missing": "<missing>",
                    "directory": "<directory>",
                    "broken_link": "<broken_link>",
                }.get(kind, lib_name)
                args = _with_slot(base, slot, name)
                ip = [name] if slot in in_place_slots else []
                out.append(
                    Case(
                        f"{label}-{slot.strip('-')}-{kind}",
                        command,
                        args,
                        fs,
                        outs,
                        ip,
                        slow=kind in SLOW_KINDS,
                        must_fail=role == "scene" and kind in MUST_FAIL_SCENES,
                    )
                )
        # 2. an output onto an input, onto another output, into trouble
        out_slots = [o for o in OUTPUT_OPTIONS if o in names]
        for o in out_slots:
            for slot in slots:
                i = _slot_index(base, slot)
                target = base[i] if i is not None else None
                if target is None:
                    continue
                out.append(
                    Case(
                        f"{label}-{o.strip('-')}-onto-{slot.strip('-')}",
                        command,
                        _with_slot(base, o, target),
                        dict(files),
                        outs,
                        must_fail=True,
                    )
                )
            for o2 in out_slots:
                if o2 != o and _slot_index(base, o2) is not None:
                    out.append(
                        Case(
                            f"{label}-{o.strip('-')}-same-as-{o2.strip('-')}",
                            command,
                            _with_slot(base, o, base[_slot_index(base, o2)]),
                            dict(files),
                            outs,
                            must_fail=True,
                        )
                    )
            for trouble, name in (
                ("no-folder", "nofolder/x.out"),
                ("is-folder", "adir"),
                ("read-only", "ro.out"),
                ("link-to-input", "link.out"),
            ):
                fs = dict(files)
                if trouble == "is-folder":
                    fs["adir"] = "<directory>"
                if trouble == "read-only":
                    fs["ro.out"] = "<read-only>"
                if trouble == "link-to-input":
                    first = next(iter(files), None)
                    if first is None:
                        continue
                    fs["link.out"] = f"<link:{first}>"
                out.append(
                    Case(
                        f"{label}-{o.strip('-')}-{trouble}",
                        command,
                        _with_slot(base, o, name),
                        fs,
                        outs,
                        must_fail=True,
                    )
                )
        for o, derived in (("-o", "r.summary.json"), ("--plot", "r.summary.json")):
            if command == "refine" and o in names:
                out.append(
                    Case(
                        f"{label}-{o.strip('-')}-onto-derived-summary",
                        command,
                        _with_slot(base, o, derived),
                        dict(files),
                        outs,
                        must_fail=True,
                    )
                )
        if command == "geoloc":
            out.append(
                Case(
                    "geoloc-o-grid-onto-input",
                    command,
                    _with_slot(
                        _with_slot(base, "--image", "in_scene_lonlat.tif"), "-o", "in_scene.vrt"
                    ),
                    {**files, "in_scene_lonlat.tif": "raster.tif"},
                    outs,
                    must_fail=True,
                )
            )
        # 3. hostile values of number and text options (once per command)
        for p in params if label == command else []:
            if not isinstance(p, click.Option) or p.is_flag or p.opts[0] in SKIP_OPTIONS:
                continue
            if set(p.opts) & (set(INPUT_ROLES) | set(OUTPUT_OPTIONS)):
                continue
            if isinstance(p.type, click.Choice):
                values = ["no-such-choice"]
            elif isinstance(p.type, (click.types.FloatParamType, click.types.IntParamType)):
                values = NUMBER_VALUES
            elif p.name in ("gcp_crs", "preset", "name", "start_time", "method", "rejection"):
                values = ["", "EPSG:999999", "x" * 5000]
            else:
                values = TEXT_VALUES
            for v in values:
                out.append(
                    Case(
                        f"{label}-{p.opts[-1].strip('-')}={v[:20]}",
                        command,
                        _with_slot(base, p.opts[-1], v),
                        dict(files),
                        outs,
                        slow=command in SLOW_COMMANDS,
                    )
                )
    return out


#: hostile scenes every command refuses (exit 2): products, version 2, instruments
MUST_FAIL_SCENES = {
    *products.PRODUCTS,
    *products.V2_SCENES,
    "focal_1e9",
    "pixel_1e-12",
    "n_cols_1e8",
}
#: kinds that take longer (a full command run on a file that turns out valid enough)
SLOW_KINDS = {"wrong_size", "broken_link"}
#: commands whose accepted option values run a full fit or simulation
SLOW_COMMANDS = {"rpc", "refine-rpc", "simulate", "bundle", "geoloc", "refine"}


#: files larger than this (the sparse ones over the size cap) are copied sparse and
#: digested by size, modification time and their first MiB
BIG_FILE = 16 << 20


def digest(folder: Path) -> Dict[str, str]:
    """name -> sha256 of every file in ``folder`` (links: ``link:`` + target)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.is_symlink():
            out[rel] = "link:" + os.readlink(p)
        elif p.is_file() and p.stat().st_size > BIG_FILE:
            st = p.stat()
            with open(p, "rb") as fh:
                head = hashlib.sha256(fh.read(1 << 20)).hexdigest()
            out[rel] = f"big:{st.st_size}:{st.st_mtime_ns}:{head}"
        elif p.is_file():
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
        elif p.is_dir():
            out[rel] = "dir"
    return out


def prepare(case: Case, lib: Path, folder: Path) -> None:
    """Copy the case's files into ``folder`` (and make its special paths)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, src in case.files.items():
        dst = folder / name
        if src == "<missing>":
            continue
        if src == "<directory>":
            dst.mkdir()
        elif src == "<broken_link>":
            os.symlink(folder / "nowhere", dst)
        elif src == "<read-only>":
            dst.write_text("precious\n")
            dst.chmod(0o444)
        elif src.startswith("<link:"):
            os.symlink(folder / src[6:-1], dst)
        elif (lib / src).stat().st_size > BIG_FILE:  # a sparse file: its head, then holes
            with open(lib / src, "rb") as fh:
                dst.write_bytes(fh.read(1 << 20))
            os.truncate(dst, (lib / src).stat().st_size)
        else:
            shutil.copyfile(lib / src, dst)
