"""Hostile product metadata and version-2 scene documents, made from the real fixtures.

The real product files (``shared/data/real_metadata``: a WorldView-2 ISD, a SPOT 6
DIMAP V2, a SPOT 5 DIMAP v1) are read at test time, never copied into the
repository; each maker below returns the bytes of one broken variant: truncated XML,
entity declarations ("billion laughs"), NaN / ``1e999`` / empty values, a missing
block, an ortho profile, a count that disagrees with its list, times that go back,
absurd but finite instrument values.  :data:`HUGE` names the variants made as sparse
files just over the metadata size cap (:data:`pbsensor.readers._xml.MAX_XML_BYTES`).

``V2_SCENES`` makes broken version-2 scene documents from the SPOT 6 and WorldView
product scenes (``scene_to_dict`` of the loaded product).
"""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path
from typing import Callable, Dict

from _shared import SHARED

REAL = Path(SHARED) / "data" / "real_metadata"
FIXTURES = {
    "wv": REAL / "worldview" / "wv_test1.xml",
    "s6": REAL / "dimap_v2" / "SPOT6.XML",
    "s5": REAL / "dimap_v1" / "spot_example1.xml",
}

LAUGHS = (
    '<!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(
        f'<!ENTITY lol{i} "{("&lol%s;" % ("" if i == 1 else i - 1)) * 10}">' for i in range(1, 10)
    )
    + "]>"
)


@lru_cache(maxsize=None)
def _text(key: str) -> str:
    return FIXTURES[key].read_bytes().decode("latin-1")  # byte-exact round trip


def _sub(key: str, pattern: str, repl: str, count: int = 1) -> Callable[[Path], bytes]:
    """The fixture with the first ``count`` matches of ``pattern`` replaced (must match)."""

    def make(lib: Path) -> bytes:
        text, n = re.subn(pattern, repl, _text(key), count=count, flags=re.S)
        assert n, (key, pattern)
        return text.encode("latin-1")

    return make


def _truncated(key: str) -> Callable[[Path], bytes]:
    return lambda lib: _text(key)[: len(_text(key)) // 2].encode("latin-1")


def _laughs(key: str) -> Callable[[Path], bytes]:
    """Entity declarations after the XML declaration, the root's first child using them."""

    def make(lib: Path) -> bytes:
        text = _text(key)
        decl_end = text.index("?>") + 2
        root = re.search(r"<(isd|Dimap_Document)[^>]*>", text)
        assert root
        return (
            text[:decl_end]
            + "\n"
            + LAUGHS
            + text[decl_end : root.end()]
            + "<X>&lol9;</X>"
            + text[root.end() :]
        ).encode("latin-1")

    return make


def _swap_first_two(key: str, tag: str) -> Callable[[Path], bytes]:
    """The values of the first two ``<tag>`` elements exchanged (times go back)."""

    def make(lib: Path) -> bytes:
        text = _text(key)
        m = list(re.finditer(rf"<{tag}>([^<]*)</{tag}>", text))[:2]
        a, b = m[0].group(1), m[1].group(1)
        out = (
            text[: m[0].start(1)] + b + text[m[0].end(1) : m[1].start(1)] + a + text[m[1].end(1) :]
        )
        return out.encode("latin-1")

    return make


#: hostile product files: kind -> bytes maker (all refused at load by every command)
PRODUCTS: Dict[str, Callable[[Path], bytes]] = {
    # WorldView-2 ISD
    "wv_truncated": _truncated("wv"),
    "wv_billion_laughs": _laughs("wv"),
    "wv_huge": lambda lib: _text("wv").encode("latin-1"),
    "wv_nan_principal_distance": _sub("wv", r"<PD>[^<]*</PD>", "<PD>NaN</PD>"),
    "wv_1e999_pitch": _sub("wv", r"<DETPITCH>[^<]*<", "<DETPITCH>1e999<"),
    "wv_empty_line_rate": _sub("wv", r"<AVGLINERATE>[^<]*<", "<AVGLINERATE><"),
    "wv_missing_att": _sub("wv", r"<ATT>.*?</ATT>", ""),
    "wv_count_mismatch": _sub("wv", r"<NUMPOINTS>1291<", "<NUMPOINTS>1290<"),
    "wv_ephemeris_backwards": lambda lib: _wv_ephem_swapped(),
    "wv_pitch_8m": _sub("wv", r"<DETPITCH>[^<]*<", "<DETPITCH>8.0e3<"),
    "wv_focal_1e9_mm": _sub("wv", r"<PD>[^<]*</PD>", "<PD>1.3e12</PD>"),
    "wv_columns_1e9": _sub("wv", r"<NUMCOLUMNS>[^<]*<", "<NUMCOLUMNS>1000000000<"),
    # SPOT 6 DIMAP V2
    "s6_truncated": _truncated("s6"),
    "s6_billion_laughs": _laughs("s6"),
    "s6_huge": lambda lib: _text("s6").encode("latin-1"),
    "s6_nan_quaternion": _sub("s6", r"<Q0>[^<]*<", "<Q0>NaN<"),
    "s6_1e999_period": _sub(
        "s6", r'<LINE_PERIOD unit="microsecond">[^<]*<', '<LINE_PERIOD unit="microsecond">1e999<'
    ),
    "s6_empty_location": _sub("s6", r'<LOCATION_XYZ unit="m">[^<]*<', '<LOCATION_XYZ unit="m"><'),
    "s6_missing_ephemeris": _sub("s6", r"<Ephemeris>.*?</Ephemeris>", ""),
    "s6_ortho_profile": _sub("s6", r"S6_SENSOR", "S6_ORTHO", count=0),
    "s6_count_mismatch": _sub(
        "s6", r'<LOCATION_XYZ unit="m">([^<]*)<', r'<LOCATION_XYZ unit="m">\1 1.0<'
    ),
    "s6_times_backwards": _swap_first_two("s6", "TIME"),
    "s6_period_1e9_us": _sub(
        "s6", r'<LINE_PERIOD unit="microsecond">[^<]*<', '<LINE_PERIOD unit="microsecond">1e9<'
    ),
    "s6_columns_1e9": _sub("s6", r"<NCOLS>[^<]*<", "<NCOLS>1000000000<"),
    # SPOT 5 DIMAP v1
    "s5_truncated": _truncated("s5"),
    "s5_billion_laughs": _laughs("s5"),
    "s5_huge": lambda lib: _text("s5").encode("latin-1"),
    "s5_nan_position": _sub("s5", r"<X>[^<]*</X>", "<X>NaN</X>"),
    "s5_1e999_period": _sub("s5", r"<LINE_PERIOD>[^<]*<", "<LINE_PERIOD>1e999<"),
    "s5_empty_time": _sub("s5", r"<TIME>[^<]*</TIME>", "<TIME></TIME>"),
    "s5_missing_attitude": _sub("s5", r"<Satellite_Attitudes>.*?</Satellite_Attitudes>", ""),
    "s5_ortho_profile": _sub("s5", r"SPOTSEGMENT_1A", "SPOTSCENE_ORTHO", count=0),
    "s5_count_mismatch": _sub("s5", r"<NCOLS>300<", "<NCOLS>301<"),
    "s5_times_backwards": _swap_first_two("s5", "TIME"),
    "s5_period_1e3_s": _sub("s5", r"<LINE_PERIOD>[^<]*<", "<LINE_PERIOD>1.0e3<"),
}

#: kinds written as sparse files one byte over the metadata size cap
HUGE = {k for k in PRODUCTS if k.endswith("_huge")}


def _wv_ephem_swapped() -> bytes:
    text = _text("wv")
    m = list(re.finditer(r"<EPHEMLIST>[^<]*</EPHEMLIST>", text))[:2]
    a, b = m[0].group(0), m[1].group(0)
    return (
        text[: m[0].start()] + b + text[m[0].end() : m[1].start()] + a + text[m[1].end() :]
    ).encode("latin-1")


@lru_cache(maxsize=None)
def _v2(key: str) -> str:
    import pbsensor
    from pbsensor.io.scene import scene_to_dict

    return json.dumps(scene_to_dict(pbsensor.load_scene(str(FIXTURES[key]))))


def _v2_mut(key: str, edit: Callable[[dict], None]) -> Callable[[Path], bytes]:
    def make(lib: Path) -> bytes:
        d = json.loads(_v2(key))
        edit(d)
        return json.dumps(d).encode()

    return make


def _at(path: str, value) -> Callable[[dict], None]:
    def edit(d):
        keys = path.split(".")
        for k in keys[:-1]:
            d = d[int(k)] if isinstance(d, list) else d[k]
        last = keys[-1]
        if value is _DELETE:
            del d[last]
        elif isinstance(d, list):
            d[int(last)] = value
        else:
            d[last] = value

    return edit


_DELETE = object()


def _swap_times(d):
    t = d["model"]["platform"]["times_s"]
    t[0], t[1] = t[1], t[0]


#: hostile version-2 scene documents: kind -> bytes maker
V2_SCENES: Dict[str, Callable[[Path], bytes]] = {
    "v2_missing_model": _v2_mut("s6", _at("model", _DELETE)),
    "v2_unknown_camera": _v2_mut("s6", _at("model.camera.model", "fisheye")),
    "v2_missing_platform_times": _v2_mut("s6", _at("model.platform.times_s", _DELETE)),
    "v2_quaternion_count": _v2_mut(
        "s6", lambda d: d["model"]["attitude"]["quaternions_wxyz"].pop()
    ),
    "v2_times_backwards": _v2_mut("s6", _swap_times),
    "v2_position_string": _v2_mut("s6", _at("model.platform.positions_m.0.0", "-2780854.1")),
    "v2_velocity_null": _v2_mut("s6", _at("model.platform.velocities_m_s.3", None)),
    "v2_zero_quaternion": _v2_mut(
        "s6", _at("model.attitude.quaternions_wxyz.0", [0.0, 0.0, 0.0, 0.0])
    ),
    "v2_period_zero": _v2_mut("s6", _at("model.timing.period_s", 0.0)),
    "v2_n_rows_1e12": _v2_mut("s6", _at("n_rows", 10**12)),
    "v2_bad_epoch": _v2_mut("s6", _at("epoch_utc", "yesterday")),
    "v2_unknown_key": _v2_mut("s6", _at("extra", 1)),
    "v2_columns_1e9": _v2_mut("s6", _at("model.camera.n_cols", 10**9)),
    "v2_pitch_8m": _v2_mut("wv", _at("model.camera.pitch_mm", 8000.0)),
    "v2_focal_1e12_mm": _v2_mut("wv", _at("model.camera.principal_distance_mm", 1.3e12)),
    "v2_nan_literal": lambda lib: (
        _v2("wv").replace('"pitch_mm": 0.008', '"pitch_mm": NaN', 1).encode()
    ),
    "v2_timing_rows_backwards": _v2_mut("wv", _at("model.timing.rows", [21756.0, 0.0])),
}
