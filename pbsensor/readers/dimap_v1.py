"""SPOT 1–5 DIMAP v1 level 1A products → physical model.

Reads a SPOT 1–5 ``METADATA.DIM`` (``METADATA_FORMAT`` version 1.x, profiles
``SPOTSCENE_1A``, ``SPOTSEGMENT_1A`` …, ``PROCESSING_LEVEL`` 1A: raw geometry, one
image column per detector) into a :class:`~pbsensor.sensor.product_model.ProductModel`
(see ``real_products.md``):

* **time** ``Data_Strip/Sensor_Configuration/Time_Stamp``: row ``r`` (0-based; DIMAP's
  line 1 is row 0) is imaged at
  ``SCENE_CENTER_TIME + (r + 1 − SCENE_CENTER_LINE) · LINE_PERIOD`` (seconds).  The
  scene's epoch (``t = 0``) is row 0's time rounded to the microsecond; the
  remainder stays in the line timing, so nothing is lost.
* **ephemeris** ``Data_Strip/Ephemeris/Points/Point`` (``Location`` m, ``Velocity``
  m/s, Earth-fixed, ``TIME``), Lagrange interpolation on 8 samples.
* **attitude**: yaw, pitch, roll (rad) of the look frame in the orbital frame built
  from P and V, interpolated linearly
  (:class:`~pbsensor.attitude.orbital_ypr.OrbitalYawPitchRoll`):

  - SPOT 5: ``Satellite_Attitudes/Corrected_Attitudes/Corrected_Attitude/Angles``
    (8 Hz), samples flagged ``OUT_OF_RANGE`` = Y left out;
  - SPOT 1–4 (no corrected attitudes): ``Raw_Attitudes/Aocs_Attitude``: the absolute
    ``Angles_List`` samples (two, at the start and end of the acquisition) and the
    ``Angular_Speeds_List``.  The speeds (valid ones, linear in between) are integrated
    with the trapezoidal rule from the first valid absolute sample, which gives the
    angle samples the model interpolates.  The other absolute sample is only a
    fallback; when no absolute sample is valid the integration starts from zero
    (nominal attitude), as COSI-Corr does.

* **line of sight** ``Instrument_Look_Angles/Look_Angles_List/Look_Angles``:
  ``DETECTOR_ID`` (1-based column), ``PSI_X`` along-track, ``PSI_Y`` across-track
  (rad), ``u1 = normalize(−tan ψY, tan ψX, −1)``; SPOT 5 lists every detector,
  SPOT 1–4 the first and the last; columns in between are interpolated linearly.
  Mirror steering is already in these angles.
* the model is valid over the image's pixel edges, rows -0.5 .. ``NROWS`` - 0.5:
  sample lists that stop short of them (by at most 4 sample steps; the fixture's
  corrected attitudes stop 0.02 s and 0.18 s short) get extrapolated end samples
  (ephemeris: Lagrange on the 4 end samples; angles: linear); a longer gap is refused.
* no velocity-aberration or refraction correction by default (the vendor model has
  none); ``aberration=True`` / ``refraction=True`` switch them on.

Not used: the ``Simplified_Location_Model`` polynomials and tie points (the physical
model is computed exactly), the raw star-tracker quaternions, the SPOT 2/4 HRV1
detector misalignment tables COSI-Corr applies (not in the metadata).

Refused, each with one :class:`~pbsensor.errors.ProductError` naming the file and the
element: processing levels other than 1A (1B and 2A/ortho products are resampled: a
detector model does not describe their pixels), other profiles or formats, missing
blocks, inconsistent counts (listed detectors that do not span columns 1..``NCOLS``,
as a SPOT 5 THR image of 24 000 columns with 12 000 detectors would), times that do not
strictly increase and numbers that are empty, not plain decimals or not finite.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from ..attitude.orbital_ypr import OrbitalYawPitchRoll
from ..errors import ProductError
from ..geodesy.wgs84 import WGS84Earth
from ..sensor.corrections import RayCorrections
from ..sensor.line_of_sight import TabulatedLookAngles
from ..sensor.line_timing import AffineLineTiming
from ..sensor.product_model import ProductModel
from ..sensor.scene import Scene
from ._xml import (
    Node,
    PathLike,
    as_product_error,
    check_increasing,
    column,
    ephemeris_covering,
    extend_samples,
    floats_tuple,
    format_utc_ns,
    parse_xml,
    seconds_between,
    times_ns,
)

__all__ = ["read_dimap_v1", "parse_dimap_v1", "DimapV1Product", "SUPPORTED_LEVELS"]

SUPPORTED_LEVELS = ("1A",)
"""``Data_Processing/PROCESSING_LEVEL`` values with raw (detector) geometry."""

_ROOT = "Dimap_Document"
_Angles = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_STRIP = _ROOT + "/Data_Strip"


@dataclass(frozen=True)
class DimapV1Product:
    """What a SPOT 1–5 DIMAP v1 product's metadata say, as arrays (times in seconds
    from ``epoch_ns``; rows and detector columns 0-based)."""

    path: str
    profile: str
    mission_index: int
    sensor: str
    name: str
    n_rows: int
    n_cols: int
    epoch_ns: int
    row0_s: float
    line_period_s: float
    eph_times_s: np.ndarray
    eph_positions: np.ndarray
    eph_velocities: np.ndarray
    att_times_s: np.ndarray
    yaw_rad: np.ndarray
    pitch_rad: np.ndarray
    roll_rad: np.ndarray
    attitude_source: str
    """``"corrected"`` (SPOT 5) or ``"aocs"`` (absolute samples + angular speeds)."""
    look_angles_path: str
    detector_cols: np.ndarray
    psi_x_rad: np.ndarray
    psi_y_rad: np.ndarray
    frame: Optional[np.ndarray]
    """``Dataset_Frame`` vertices then scene centre: rows of (lon_deg, lat_deg, row,
    col), row/col 0-based; None when the block is absent."""


# ---------------------------------------------------------------------- parsing
def _identify(root: Node) -> str:
    if root.tag != _ROOT:
        raise root.error(f"root element is <{root.tag}>, expected <{_ROOT}> (DIMAP v1)")
    ident = root.child("Metadata_Id")
    fmt = ident.child("METADATA_FORMAT")
    if fmt.text().upper() != "DIMAP":
        raise fmt.error(f"metadata format is {fmt.text()!r}, expected 'DIMAP'")
    version = fmt.attr("version")
    if version is not None and not version.startswith("1"):
        raise fmt.error(f"DIMAP version {version!r}, expected 1.x (SPOT 1-5 DIMAP v1)")
    prof = ident.child("METADATA_PROFILE")
    profile = prof.text().upper()
    if not profile.startswith("SPOT"):
        raise prof.error(f"profile {profile!r} is not a SPOT 1-5 product")
    if "ORTHO" in profile or "2A" in profile or "VIEW" in profile:
        raise prof.error(
            f"profile {profile!r} is a map-projected (level 2A/ortho) product: it has no "
            "physical sensor model; a level 1A scene or segment is needed"
        )
    proc = root.child("Data_Processing")
    lvl = proc.child("PROCESSING_LEVEL")
    level = lvl.text().upper()
    if level not in SUPPORTED_LEVELS:
        raise lvl.error(
            f"processing level {level!r}: only level 1A (raw geometry, one column per "
            "detector) has a detector model; 1B and 2A/ortho images are resampled"
        )
    geo = proc.find("GEOMETRIC_PROCESSING")
    if geo is not None and geo.text().upper() != "RAW":
        raise geo.error(f"geometric processing {geo.text()!r}, expected 'RAW' (level 1A)")
    return profile


def _ephemeris(strip: Node, epoch_ns: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    pts_node = strip.child("Ephemeris/Points")
    points = pts_node.children("Point")
    if len(points) < 2:
        raise pts_node.error(f"{len(points)} Point elements, at least 2 needed")
    pos = np.array([[p.number(f"Location/{k}") for k in "XYZ"] for p in points])
    vel = np.array([[p.number(f"Velocity/{k}") for k in "XYZ"] for p in points])
    tns = times_ns(points, "TIME")
    check_increasing(points, "TIME", tns)
    return seconds_between(tns, epoch_ns), pos, vel


def _has_samples(node: Optional[Node], tag: str) -> bool:
    return node is not None and len(node.children(tag)) >= 2


def _valid(nodes: List[Node]) -> List[Node]:
    """Nodes whose optional OUT_OF_RANGE flag is not Y."""
    out = []
    for n in nodes:
        flag = n.find("OUT_OF_RANGE")
        if flag is None or (flag.element.text or "").strip().upper() != "Y":
            out.append(n)
    return out


def _corrected_attitude(corr: Node, epoch_ns: int) -> _Angles:
    block = corr.child("Corrected_Attitude")
    samples = block.children("Angles")
    if len(samples) < 2:
        raise block.error(f"{len(samples)} Angles elements, at least 2 needed")
    tns = times_ns(samples, "TIME")
    check_increasing(samples, "TIME", tns)
    good = _valid(samples)
    if len(good) < 2:
        raise block.error("fewer than 2 attitude samples are not OUT_OF_RANGE")
    t = seconds_between(times_ns(good, "TIME"), epoch_ns)
    return t, column(good, "YAW"), column(good, "PITCH"), column(good, "ROLL")


def _aocs_attitude(aocs: Node, epoch_ns: int) -> _Angles:
    alist = aocs.child("Angles_List")
    absolute = alist.children("Angles")
    if not absolute:
        raise alist.error("missing element (absolute attitude samples)", "Angles")
    a_ns = times_ns(absolute, "TIME")
    check_increasing(absolute, "TIME", a_ns)
    slist = aocs.child("Angular_Speeds_List")
    speeds = slist.children("Angular_Speeds")
    if len(speeds) < 2:
        raise slist.error(f"{len(speeds)} Angular_Speeds elements, at least 2 needed")
    s_ns = times_ns(speeds, "TIME")
    check_increasing(speeds, "TIME", s_ns)
    good = _valid(speeds)
    if len(good) < 2:
        raise slist.error("fewer than 2 angular speed samples are not OUT_OF_RANGE")
    ts = seconds_between(times_ns(good, "TIME"), epoch_ns)
    rates = np.stack([column(good, k) for k in ("YAW", "PITCH", "ROLL")])  # (3, n)
    # trapezoidal integral of the piecewise-linear rates, zero at the first sample
    cum = np.concatenate(
        [np.zeros((3, 1)), np.cumsum(0.5 * (rates[:, 1:] + rates[:, :-1]) * np.diff(ts), axis=1)],
        axis=1,
    )
    valid_abs = _valid(absolute)
    if valid_abs:
        anchor = valid_abs[0]
        ta = seconds_between(anchor.utc_ns("TIME"), epoch_ns)
        a0 = np.array([anchor.number(k) for k in ("YAW", "PITCH", "ROLL")])
    else:  # no valid absolute sample: start from the nominal attitude (as COSI-Corr)
        ta, a0 = float(ts[0]), np.zeros(3)
    # integral at the anchor's time (constant end rates outside the speed samples)
    cum_a = np.empty(3)
    for k in range(3):
        if ta < ts[0]:
            cum_a[k] = -(ts[0] - ta) * rates[k, 0]
        elif ta > ts[-1]:
            cum_a[k] = cum[k, -1] + (ta - ts[-1]) * rates[k, -1]
        else:
            i = min(int(np.searchsorted(ts, ta, side="right")) - 1, ts.size - 2)
            dt = ta - ts[i]
            slope = (rates[k, i + 1] - rates[k, i]) / (ts[i + 1] - ts[i])
            cum_a[k] = cum[k, i] + rates[k, i] * dt + 0.5 * slope * dt * dt
    angles = a0[:, None] + cum - cum_a[:, None]
    return ts, angles[0], angles[1], angles[2]


def _look_angles(
    config: Node, band: Optional[int], n_cols: int
) -> Tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    lst = config.child("Instrument_Look_Angles_List")
    sets = lst.children("Instrument_Look_Angles")
    if not sets:
        raise lst.error("missing element", "Instrument_Look_Angles")
    ids = [s.integer("BAND_INDEX") if s.has("BAND_INDEX") else i + 1 for i, s in enumerate(sets)]
    if band is None:
        if len(sets) > 1:
            raise lst.error(
                f"look angles of {len(sets)} bands ({', '.join(map(str, ids))}): choose "
                "one with the reader's band option"
            )
        chosen = sets[0]
    else:
        if band not in ids:
            raise lst.error(f"band {band} not found; bands are {', '.join(map(str, ids))}")
        chosen = sets[ids.index(band)]
    la_list = chosen.child("Look_Angles_List")
    items = la_list.children("Look_Angles")
    if len(items) < 2:
        raise la_list.error(f"{len(items)} Look_Angles elements, at least 2 needed")
    det = np.array([n.integer("DETECTOR_ID") for n in items])
    check_increasing(items, "DETECTOR_ID", det)
    if det[0] < 1 or det[-1] > n_cols:
        k = 0 if det[0] < 1 else len(items) - 1
        raise items[k].error(
            f"detector {det[k]} outside the image's columns 1..{n_cols} (NCOLS)", "DETECTOR_ID"
        )
    if det[0] != 1 or det[-1] != n_cols:
        raise la_list.error(
            f"the look angles list detectors {det[0]}..{det[-1]} but the image has columns "
            f"1..{n_cols} (NCOLS): they must span them (SPOT 5 lists every detector, "
            "SPOT 1-4 the first and the last)"
        )
    return la_list.path, det - 1, column(items, "PSI_X"), column(items, "PSI_Y")


def _frame(root: Node) -> Optional[np.ndarray]:
    fr = root.find("Dataset_Frame")
    if fr is None:
        return None
    pts = fr.children("Vertex") + fr.children("Scene_Center")
    if not pts:
        return None
    return np.array(
        [
            [
                p.number("FRAME_LON"),
                p.number("FRAME_LAT"),
                p.number("FRAME_ROW") - 1,
                p.number("FRAME_COL") - 1,
            ]
            for p in pts
        ]
    )


def parse_dimap_v1(path: PathLike, *, band: Optional[int] = None) -> DimapV1Product:
    """Read every block a SPOT 1–5 level 1A product's model needs, checked, as arrays.

    Raises
    ------
    ProductError
        Naming the file and the element (see the module docstring).
    """
    path = os.fspath(path)
    root = parse_xml(path)
    profile = _identify(root)
    src = root.child("Dataset_Sources/Source_Information/Scene_Source")
    mission = src.integer("MISSION_INDEX")
    words = [(src.element.findtext(k) or "").strip() for k in ("INSTRUMENT", "INSTRUMENT_INDEX")]
    sensor = " ".join(w for w in [f"SPOT {mission}", *words] if w)  # provenance only
    if not 1 <= mission <= 5:
        raise src.error(f"SPOT mission {mission}, expected 1 to 5", "MISSION_INDEX")
    dims = root.child("Raster_Dimensions")
    n_rows, n_cols = dims.integer("NROWS"), dims.integer("NCOLS")
    for k, v in (("NROWS", n_rows), ("NCOLS", n_cols)):
        if v < 1:
            raise dims.error(f"{k} must be >= 1, got {v}", k)
    strip = root.child("Data_Strip")
    config = strip.child("Sensor_Configuration")
    stamp = config.child("Time_Stamp")
    period = stamp.number("LINE_PERIOD")
    if not period > 0:
        raise stamp.error(f"line period must be positive, got {period}", "LINE_PERIOD")
    center_ns = stamp.utc_ns("SCENE_CENTER_TIME")
    center_line = stamp.number("SCENE_CENTER_LINE")
    # row 0 at center + (1 - center_line) * period; epoch = that time rounded to 1 µs
    row0_from_center_s = (1.0 - center_line) * period
    epoch_ns = center_ns + int(round(row0_from_center_s * 1e6)) * 1000
    row0_s = seconds_between(center_ns, epoch_ns) + row0_from_center_s
    eph_t, eph_p, eph_v = _ephemeris(strip, epoch_ns)
    atts = strip.child("Satellite_Attitudes")
    corr = atts.find("Corrected_Attitudes")
    aocs = atts.find("Raw_Attitudes/Aocs_Attitude")
    corrected = corr.find("Corrected_Attitude") if corr is not None else None
    if corr is not None and (aocs is None or _has_samples(corrected, "Angles")):
        # SPOT 5 (an empty corrected block with AOCS data falls through to SPOT 1-4's way)
        at, yaw, pitch, roll = _corrected_attitude(corr, epoch_ns)
        source = "corrected"
    elif aocs is not None:
        at, yaw, pitch, roll = _aocs_attitude(aocs, epoch_ns)
        source = "aocs"
    else:
        raise atts.error(
            "missing element (neither Corrected_Attitudes nor Raw_Attitudes/Aocs_Attitude)",
            "Corrected_Attitudes",
        )
    la_path, det, psi_x, psi_y = _look_angles(config, band, n_cols)
    name_node = root.find("Dataset_Id/DATASET_NAME")
    name = name_node.text() if name_node is not None else os.path.basename(path)
    return DimapV1Product(
        path=path,
        profile=profile,
        mission_index=mission,
        sensor=sensor,
        name=name,
        n_rows=n_rows,
        n_cols=n_cols,
        epoch_ns=epoch_ns,
        row0_s=row0_s,
        line_period_s=period,
        eph_times_s=eph_t,
        eph_positions=eph_p,
        eph_velocities=eph_v,
        att_times_s=at,
        yaw_rad=yaw,
        pitch_rad=pitch,
        roll_rad=roll,
        attitude_source=source,
        look_angles_path=la_path,
        detector_cols=det.astype(float),
        psi_x_rad=psi_x,
        psi_y_rad=psi_y,
        frame=_frame(root),
    )


# ---------------------------------------------------------------------- model
def build_model(
    prod: DimapV1Product, *, aberration: bool = False, refraction: bool = False
) -> ProductModel:
    """The :class:`ProductModel` of a parsed SPOT 1–5 product."""
    # the image's rows span their pixels' edges, rows -0.5 .. n_rows - 0.5
    t_first = prod.row0_s - 0.5 * prod.line_period_s
    t_last = prod.row0_s + (prod.n_rows - 0.5) * prod.line_period_s
    platform = ephemeris_covering(
        prod.eph_times_s,
        prod.eph_positions,
        prod.eph_velocities,
        t_first,
        t_last,
        file=prod.path,
        field=_STRIP + "/Ephemeris/Points",
    )
    att_path = _STRIP + (
        "/Satellite_Attitudes/Corrected_Attitudes/Corrected_Attitude"
        if prod.attitude_source == "corrected"
        else "/Satellite_Attitudes/Raw_Attitudes/Aocs_Attitude/Angular_Speeds_List"
    )

    def att_error(message: str) -> ProductError:
        return ProductError(message, path=prod.path, field=att_path)

    ypr = np.stack([prod.yaw_rad, prod.pitch_rad, prod.roll_rad], axis=1)
    at, ypr = extend_samples(prod.att_times_s, ypr, t_first, t_last, error=att_error)
    with as_product_error(prod.path, att_path):
        attitude = OrbitalYawPitchRoll(
            floats_tuple(at),
            floats_tuple(ypr[:, 0]),
            floats_tuple(ypr[:, 1]),
            floats_tuple(ypr[:, 2]),
            platform,
        )
    with as_product_error(prod.path, prod.look_angles_path):
        camera = TabulatedLookAngles(
            prod.n_cols,
            floats_tuple(prod.detector_cols),
            floats_tuple(prod.psi_x_rad),
            floats_tuple(prod.psi_y_rad),
            axes="spot",
        )
    with as_product_error(prod.path, _STRIP + "/Sensor_Configuration/Time_Stamp"):
        timing = AffineLineTiming(prod.row0_s, prod.line_period_s)
    return ProductModel(
        camera,
        platform,
        attitude,
        timing,
        prod.n_rows,
        earth=WGS84Earth(),
        corrections=RayCorrections(bool(aberration), bool(refraction)),
        epoch_utc=format_utc_ns(prod.epoch_ns),
        name=prod.name,
    )


def read_dimap_v1(
    path: PathLike,
    *,
    band: Optional[int] = None,
    aberration: bool = False,
    refraction: bool = False,
) -> Scene:
    """Read a SPOT 1–5 DIMAP v1 level 1A product (``METADATA.DIM``).

    Parameters
    ----------
    path : str or path-like
    band : int, optional
        ``BAND_INDEX`` of the look angles to use, required only when the file lists
        several bands.
    aberration, refraction : bool
        Apply the velocity-aberration / atmospheric-refraction ray corrections (off:
        the vendor's model has none).

    Returns
    -------
    Scene
        Its model is a ``ProductModel``; ``start_time`` is row 0's time (to the µs).

    Raises
    ------
    ProductError
        Naming the file and the XML element (see the module docstring).
    """
    prod = parse_dimap_v1(path, band=band)
    model = build_model(prod, aberration=aberration, refraction=refraction)
    return Scene(
        model=model,
        name=prod.name,
        start_time=format_utc_ns(prod.epoch_ns),
        duration_s=prod.n_rows * prod.line_period_s,
        sensor=prod.sensor,
        product_path=prod.path,
    )
