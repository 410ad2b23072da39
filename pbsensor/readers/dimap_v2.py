"""Airbus DIMAP V2 sensor products → physical model: SPOT 6/7, Pléiades 1A/1B, Neo.

Reads a primary (sensor geometry) product's ``DIM_*.XML`` — profile ``S6_SENSOR``,
``S7_SENSOR``, ``PHR_SENSOR`` or ``PNEO_SENSOR`` — into a
:class:`~pbsensor.sensor.product_model.ProductModel` (see ``real_products.md``):

* **time**: ``Geometric_Data/Refined_Model/Time``: row ``r`` (0-based; DIMAP's row 1
  is row 0) is imaged at ``START + r · LINE_PERIOD``; the period's ``unit`` attribute
  is read (µs for SPOT 6/7 and Neo, ms for Pléiades 1A/1B; its absence means the
  profile's documented unit; any other unit is refused).  The scene's epoch
  (``t = 0``) is ``START``.
* **ephemeris**: ``Ephemeris/Point_List/Point`` (``LOCATION_XYZ`` m,
  ``VELOCITY_XYZ`` m/s, Earth-fixed, ``TIME``), sample times not necessarily uniform,
  Lagrange interpolation on 8 samples (clamped windows).
* **attitude**: ``Attitudes/Quaternion_List/Quaternion`` (``Q0`` scalar, body →
  Earth-fixed) for SPOT 6/7 and Neo; ``Attitudes/Polynomial_Quaternions`` for
  Pléiades 1A/1B: ``q_k(t) = Σ_n c_kn ((t − OFFSET)/SCALE)^n`` with ``OFFSET`` in
  seconds since midnight UTC of ``START``'s date (converted to the scene's axis).
* **line of sight**: ``Polynomial_Look_Angles`` of the band (``XLOS_k`` the
  across-track, ``YLOS_k`` the along-track tangent, any degree), in the body frame
  ``u = normalize(tan ψY, −tan ψX, 1)``, with ``c = col`` (0-based) for SPOT 6/7 and
  Neo and ``c = col − (FIRST_COL − 1)`` for Pléiades 1A/1B (``Swath_Range``), as ASP
  found against the products.
* rows and columns are 0-based image array indices, integer = pixel centre.  The
  model is valid over the image's pixel edges, rows -0.5 .. ``NROWS`` - 0.5: sample
  lists that stop short of them (by at most 4 sample steps, as Neo's often do) get
  extrapolated end samples (ephemeris: Lagrange on the 4 end samples; quaternions:
  linear, as ASP does); a longer gap is refused.
* no velocity-aberration or refraction correction by default (the vendor model has
  none); ``aberration=True`` / ``refraction=True`` switch them on.

Not used: DIMAP's ``Direct_Model`` / ``Inverse_Model`` polynomials (the physical model
is computed exactly instead of approximated), the RPC file, the
``Located_Geometric_Values`` (their times do not follow the line-time model) and the
``Instrument_Biases`` block (zero in the SPOT 6 fixture; ASP ignores it too).

Refused, each with one :class:`~pbsensor.errors.ProductError` naming the file and the
element: ortho-rectified or projected profiles (``*_ORTHO``, ``*_PROJECTED`` …), any
profile but the four above, a missing block, inconsistent counts (three values per
``LOCATION_XYZ``, ``DEGREE + 1`` polynomial coefficients, the line count against
``Time_Range``), times that do not strictly increase, and numbers that are empty, not
plain decimals or not finite.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

import numpy as np

from ..attitude.quaternion import PolynomialQuaternionAttitude, QuaternionAttitude
from ..geodesy.wgs84 import WGS84Earth
from ..sensor.corrections import RayCorrections
from ..sensor.line_of_sight import PolynomialLookAngles
from ..sensor.line_timing import AffineLineTiming
from ..sensor.product_model import ProductModel
from ..sensor.scene import Scene
from ._xml import (
    Node,
    PathLike,
    as_product_error,
    check_increasing,
    ephemeris_covering,
    extend_samples,
    floats_tuple,
    format_utc_ns,
    parse_xml,
    seconds_between,
    times_ns,
)

__all__ = ["read_dimap_v2", "parse_dimap_v2", "DimapV2Product", "PROFILES", "PROFILE_PREFIXES"]

PROFILES: Dict[str, Tuple[str, float]] = {
    "S6_SENSOR": ("SPOT 6", 1e-6),
    "S7_SENSOR": ("SPOT 7", 1e-6),
    "PHR_SENSOR": ("Pléiades 1A/1B", 1e-3),
    "PNEO_SENSOR": ("Pléiades Neo", 1e-6),
}
"""Supported ``METADATA_PROFILE`` → (sensor, line period unit in s when the
``LINE_PERIOD`` element has no ``unit`` attribute)."""

PROFILE_PREFIXES = ("S6_", "S7_", "PHR_", "PNEO_", "SPOT6", "SPOT7")
"""Profile prefixes of Airbus DIMAP V2 products (any level), for detection."""

_UNITS = {
    "s": 1.0,
    "sec": 1.0,
    "second": 1.0,
    "seconds": 1.0,
    "ms": 1e-3,
    "msec": 1e-3,
    "millisecond": 1e-3,
    "milliseconds": 1e-3,
    "us": 1e-6,
    "µs": 1e-6,
    "μs": 1e-6,
    "usec": 1e-6,
    "microsecond": 1e-6,
    "microseconds": 1e-6,
}

_ROOT = "Dimap_Document"
_MODEL = _ROOT + "/Geometric_Data/Refined_Model"


@dataclass(frozen=True)
class DimapV2Product:
    """What a DIMAP V2 sensor product's metadata say, as arrays (times in seconds
    from ``epoch_ns``, rows/cols 0-based)."""

    path: str
    profile: str
    sensor: str
    name: str
    n_rows: int
    n_cols: int
    epoch_ns: int
    end_s: float
    line_period_s: float
    eph_times_s: np.ndarray
    eph_positions: np.ndarray
    eph_velocities: np.ndarray
    quat_times_s: Optional[np.ndarray]
    quat_wxyz: Optional[np.ndarray]
    poly_offset_s: Optional[float]
    poly_scale_s: Optional[float]
    poly_coefs: Optional[np.ndarray]
    band: str
    look_angles_path: str
    first_col: float
    xlos: np.ndarray
    ylos: np.ndarray
    extent: Optional[np.ndarray]
    """``Dataset_Extent`` vertices then centre: rows of (lon_deg, lat_deg, row, col),
    row/col 0-based; None when the block is absent."""


# ---------------------------------------------------------------------- parsing
def _profile(root: Node) -> Tuple[str, str]:
    if root.tag != _ROOT:
        raise root.error(f"root element is <{root.tag}>, expected <{_ROOT}> (DIMAP V2)")
    ident = root.child("Metadata_Identification")
    fmt = ident.child("METADATA_FORMAT")
    if fmt.text().upper() != "DIMAP":
        raise fmt.error(f"metadata format is {fmt.text()!r}, expected 'DIMAP'")
    version = fmt.attr("version")
    if version is not None and not version.startswith(("2", "3")):
        raise fmt.error(f"DIMAP version {version!r}, expected 2.x (3.x for Pléiades Neo)")
    prof = ident.child("METADATA_PROFILE")
    profile = prof.text().upper()
    if profile not in PROFILES:
        if "ORTHO" in profile or "PROJECTED" in profile:
            why = (
                f"profile {profile!r} is an ortho-rectified or projected product: it has "
                "no physical sensor model (use the primary/sensor product)"
            )
        else:
            why = f"unsupported profile {profile!r}"
        raise prof.error(f"{why}; supported profiles are {', '.join(PROFILES)}")
    return profile, PROFILES[profile][0]


def _line_period_s(stamp: Node, profile: str) -> float:
    lp = stamp.child("LINE_PERIOD")
    value = lp.number()
    unit = lp.attr("unit")
    if unit is None:
        scale = PROFILES[profile][1]
    else:
        key = unit.strip().lower()
        if key not in _UNITS:
            raise lp.error(
                f"unknown unit {unit!r} of the line period; expected one of "
                "'microsecond', 'millisecond', 'second' (or us, ms, s)"
            )
        scale = _UNITS[key]
    period = value * scale
    if not period > 0:
        raise lp.error(f"line period must be positive, got {value}")
    return period


def _ephemeris(model: Node, epoch_ns: int) -> Tuple[Node, np.ndarray, np.ndarray, np.ndarray]:
    plist = model.child("Ephemeris/Point_List")
    points = plist.children("Point")
    if len(points) < 2:
        raise plist.error(f"{len(points)} Point elements, at least 2 needed")
    pos = np.empty((len(points), 3))
    vel = np.empty((len(points), 3))
    for i, p in enumerate(points):
        loc = p.child("LOCATION_XYZ")
        velo = p.child("VELOCITY_XYZ")
        for node, want in ((loc, "m"), (velo, "m/s")):
            unit = node.attr("unit")
            if unit is not None and unit != want:
                raise node.error(f"unit {unit!r}, expected {want!r}")
        pos[i] = loc.numbers(count=3)
        vel[i] = velo.numbers(count=3)
    tns = times_ns(points, "TIME")
    check_increasing(points, "TIME", tns)
    return plist, seconds_between(tns, epoch_ns), pos, vel


def _quaternion_list(att: Node, epoch_ns: int) -> Tuple[np.ndarray, np.ndarray]:
    qlist = att.child("Quaternion_List")
    quats = qlist.children("Quaternion")
    if len(quats) < 2:
        raise qlist.error(f"{len(quats)} Quaternion elements, at least 2 needed")
    q = np.array([[n.number(k) for k in ("Q0", "Q1", "Q2", "Q3")] for n in quats])
    norm = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
    if bad.size:
        k = int(bad[0])
        raise quats[k].error(f"quaternion norm {norm[k]:.6g}, expected 1")
    tns = times_ns(quats, "TIME")
    check_increasing(quats, "TIME", tns)
    return seconds_between(tns, epoch_ns), q / norm[:, None]


def _polynomial_quaternions(
    att: Node, start_ns: int, epoch_ns: int
) -> Tuple[float, float, np.ndarray]:
    poly = att.child("Polynomial_Quaternions")
    offset = poly.number("OFFSET")
    scale = poly.number("SCALE")
    if scale == 0.0:
        raise poly.error("SCALE must not be zero", "SCALE")
    rows: List[np.ndarray] = []
    for k in ("Q0", "Q1", "Q2", "Q3"):
        qk = poly.child(k)
        deg = qk.integer("DEGREE")
        if deg < 0:
            raise qk.error(f"degree {deg} must be >= 0", "DEGREE")
        rows.append(qk.numbers("COEFFICIENTS", count=deg + 1))
    width = max(r.size for r in rows)
    coefs = np.zeros((4, width))
    for i, r in enumerate(rows):
        coefs[i, : r.size] = r
    midnight_ns = (start_ns // 86_400_000_000_000) * 86_400_000_000_000
    offset_s = offset + seconds_between(midnight_ns, epoch_ns)
    return offset_s, scale, coefs


def _coefficients(node: Node, stem: str) -> np.ndarray:
    pat = re.compile(rf"{stem}_([0-9]+)\Z")
    found = {}
    for e in node.element:
        m = pat.match(e.tag)
        if m:
            found[int(m.group(1))] = e.tag
    if 0 not in found:
        raise node.error("missing element (look-angle polynomial)", f"{stem}_0")
    deg = max(found)
    for k in range(deg + 1):
        if k not in found:
            raise node.error(
                f"missing element: {stem}_{deg} is given, so every lower degree must be",
                f"{stem}_{k}",
            )
    return np.array([node.number(f"{stem}_{k}") for k in range(deg + 1)])


def _look_angle_text(band: Node) -> tuple:
    """The look-angle coefficients of a Band_Calibration as text (to compare bands)."""
    pla = band.find("Polynomial_Look_Angles")
    if pla is None:
        return ()
    return tuple((e.tag, (e.text or "").strip()) for e in pla.element)


def _look_angles(
    model: Node, profile: str, band: Optional[str]
) -> Tuple[str, str, float, np.ndarray, np.ndarray]:
    calib = model.child("Geometric_Calibration/Instrument_Calibration")
    blist = calib.find("Band_Calibration_List")
    if blist is not None:
        bands = blist.children("Band_Calibration")
        if not bands:
            raise blist.error("missing element", "Band_Calibration")
        ids = [b.text("BAND_ID") if b.has("BAND_ID") else str(i + 1) for i, b in enumerate(bands)]
        if band is None:
            if len(bands) > 1 and len({_look_angle_text(b) for b in bands}) > 1:
                raise blist.error(
                    f"{len(bands)} bands are calibrated differently ({', '.join(ids)}): "
                    "choose one with the reader's band option"
                )
            chosen, band_id = bands[0], ids[0]  # one band, or bands with equal angles
        else:
            if band not in ids:
                raise blist.error(f"band {band!r} not found; bands are {', '.join(ids)}")
            chosen, band_id = bands[ids.index(band)], band
        holder = chosen
    else:
        holder, band_id = calib, band or ""
    pla = holder.find("Polynomial_Look_Angles")
    if pla is None:
        pla = calib.find("Polynomial_Look_Angles")
    if pla is None:
        raise holder.error("missing element", "Polynomial_Look_Angles")
    xlos = _coefficients(pla, "XLOS")
    ylos = _coefficients(pla, "YLOS")
    first_col = 0.0
    if profile == "PHR_SENSOR":
        swath = holder.find("Swath_Range") or calib.find("Swath_Range")
        if swath is not None:
            first_col = float(swath.integer("FIRST_COL") - 1)
    return band_id, pla.path, first_col, xlos, ylos


def _mission(root: Node) -> Optional[str]:
    """``MISSION MISSION_INDEX`` of the first strip source (``"SPOT 6"``,
    ``"PLEIADES 1A"``); None when absent (provenance only: never an error)."""
    sources = root.find("Dataset_Sources")
    for src in sources.children("Source_Identification") if sources is not None else []:
        strip = src.find("Strip_Source")
        if strip is None:
            continue
        words = [(strip.element.findtext(k) or "").strip() for k in ("MISSION", "MISSION_INDEX")]
        if words[0]:
            return " ".join(w for w in words if w)
    return None


def _pixel_origin(root: Node) -> float:
    """``Geoposition/Raster_CRS/PIXEL_ORIGIN``: DIMAP's index of the first row/col (1
    when absent)."""
    node = root.find("Geoposition/Raster_CRS/PIXEL_ORIGIN")
    return 1.0 if node is None else float(node.integer())


def _extent(root: Node) -> Optional[np.ndarray]:
    ext = root.find("Dataset_Content/Dataset_Extent")
    if ext is None:
        return None
    pts = ext.children("Vertex") + ext.children("Center")
    if not pts:
        return None
    o = _pixel_origin(root)
    return np.array(
        [[p.number("LON"), p.number("LAT"), p.number("ROW") - o, p.number("COL") - o] for p in pts]
    )


def parse_dimap_v2(path: PathLike, *, band: Optional[str] = None) -> DimapV2Product:
    """Read every block a DIMAP V2 sensor product's model needs, checked, as arrays.

    Raises
    ------
    ProductError
        Naming the file and the element (see the module docstring).
    """
    path = os.fspath(path)
    root = parse_xml(path)
    profile, sensor = _profile(root)
    dims = root.child("Raster_Data/Raster_Dimensions")
    n_rows = dims.integer("NROWS")
    n_cols = dims.integer("NCOLS")
    for k, v in (("NROWS", n_rows), ("NCOLS", n_cols)):
        if v < 1:
            raise dims.error(f"{k} must be >= 1, got {v}", k)
    model = root.child("Geometric_Data/Refined_Model")
    time = model.child("Time")
    trange = time.child("Time_Range")
    start_ns = trange.utc_ns("START")
    end_ns = trange.utc_ns("END")
    if end_ns < start_ns:
        raise trange.error("END is before START", "END")
    period = _line_period_s(time.child("Time_Stamp"), profile)
    epoch_ns = start_ns
    end_s = seconds_between(end_ns, epoch_ns)
    span = (n_rows - 1) * period
    if abs(span - end_s) > 0.1 * max(span, end_s) + 10 * period:
        raise time.error(
            f"{n_rows} rows at a line period of {period:.9g} s last {span:.6g} s, but "
            f"Time_Range START..END lasts {end_s:.6g} s (wrong LINE_PERIOD unit or "
            "row count?)",
            "Time_Stamp/LINE_PERIOD",
        )
    _plist, eph_t, eph_p, eph_v = _ephemeris(model, epoch_ns)
    att = model.child("Attitudes")
    has_list, has_poly = att.has("Quaternion_List"), att.has("Polynomial_Quaternions")
    use_poly = has_poly and (profile == "PHR_SENSOR" or not has_list)
    qt = qw = None
    p_off = p_scale = p_coefs = None
    if use_poly:
        p_off, p_scale, p_coefs = _polynomial_quaternions(att, start_ns, epoch_ns)
    elif has_list:
        qt, qw = _quaternion_list(att, epoch_ns)
    else:
        want = "Polynomial_Quaternions" if profile == "PHR_SENSOR" else "Quaternion_List"
        raise att.error("missing element (attitude)", want)
    band_id, la_path, first_col, xlos, ylos = _look_angles(model, profile, band)
    name_node = root.find("Dataset_Identification/DATASET_NAME")
    name = name_node.text() if name_node is not None else os.path.basename(path)
    return DimapV2Product(
        path=path,
        profile=profile,
        sensor=_mission(root) or sensor,
        name=name,
        n_rows=n_rows,
        n_cols=n_cols,
        epoch_ns=epoch_ns,
        end_s=end_s,
        line_period_s=period,
        eph_times_s=eph_t,
        eph_positions=eph_p,
        eph_velocities=eph_v,
        quat_times_s=qt,
        quat_wxyz=qw,
        poly_offset_s=p_off,
        poly_scale_s=p_scale,
        poly_coefs=p_coefs,
        band=band_id,
        look_angles_path=la_path,
        first_col=first_col,
        xlos=xlos,
        ylos=ylos,
        extent=_extent(root),
    )


# ---------------------------------------------------------------------- model
def build_model(
    prod: DimapV2Product, *, aberration: bool = False, refraction: bool = False
) -> ProductModel:
    """The :class:`ProductModel` of a parsed product."""
    # the image's rows span their pixels' edges, rows -0.5 .. n_rows - 0.5
    t_first = -0.5 * prod.line_period_s
    t_last = (prod.n_rows - 0.5) * prod.line_period_s
    platform = ephemeris_covering(
        prod.eph_times_s,
        prod.eph_positions,
        prod.eph_velocities,
        t_first,
        t_last,
        file=prod.path,
        field=_MODEL + "/Ephemeris/Point_List",
    )
    attitude: Any
    if prod.poly_coefs is not None:
        assert prod.poly_offset_s is not None and prod.poly_scale_s is not None
        with as_product_error(prod.path, _MODEL + "/Attitudes/Polynomial_Quaternions"):
            attitude = PolynomialQuaternionAttitude(
                prod.poly_offset_s, prod.poly_scale_s, _tuples(prod.poly_coefs)
            )
    else:
        assert prod.quat_times_s is not None and prod.quat_wxyz is not None
        q_node = _node_at(prod.path, _MODEL + "/Attitudes/Quaternion_List")
        qt, qw = extend_samples(
            prod.quat_times_s, _aligned(prod.quat_wxyz), t_first, t_last, error=q_node.error
        )
        with as_product_error(prod.path, q_node.path):
            attitude = QuaternionAttitude(floats_tuple(qt), _tuples(qw))  # type: ignore[arg-type]
    with as_product_error(prod.path, prod.look_angles_path):
        camera = PolynomialLookAngles(
            prod.n_cols,
            prod.first_col,
            floats_tuple(prod.xlos),
            floats_tuple(prod.ylos),
            axes="dimap_v2",
        )
    with as_product_error(prod.path, _MODEL + "/Time/Time_Stamp/LINE_PERIOD"):
        timing = AffineLineTiming(0.0, prod.line_period_s)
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


def _tuples(a: np.ndarray) -> Tuple[Tuple[float, ...], ...]:
    return tuple(tuple(float(x) for x in r) for r in np.asarray(a))


def _aligned(q: np.ndarray) -> np.ndarray:
    """Quaternions with neighbour signs aligned (before extrapolating end samples)."""
    q = np.array(q, dtype=float)
    for k in range(1, q.shape[0]):
        if np.dot(q[k], q[k - 1]) < 0:
            q[k] = -q[k]
    return q


def _node_at(file: str, path: str) -> Node:
    """A node standing for an element path (for error messages only)."""
    return Node(None, path, file)  # type: ignore[arg-type]


def read_dimap_v2(
    path: PathLike,
    *,
    band: Optional[str] = None,
    aberration: bool = False,
    refraction: bool = False,
) -> Scene:
    """Read a DIMAP V2 sensor product (SPOT 6/7, Pléiades 1A/1B, Pléiades Neo).

    Parameters
    ----------
    path : str or path-like
        The ``DIM_*.XML`` file.
    band : str, optional
        ``BAND_ID`` of the band whose look angles to use, required only when the
        file calibrates several bands.
    aberration, refraction : bool
        Apply the velocity-aberration / atmospheric-refraction ray corrections
        (off: the vendor's model has none).

    Returns
    -------
    Scene
        Its model is a ``ProductModel``; ``start_time`` is ``START`` (row 0).

    Raises
    ------
    ProductError
        Naming the file and the XML element (see the module docstring).
    """
    prod = parse_dimap_v2(path, band=band)
    model = build_model(prod, aberration=aberration, refraction=refraction)
    return Scene(
        model=model,
        name=prod.name,
        start_time=format_utc_ns(prod.epoch_ns),
        duration_s=prod.n_rows * prod.line_period_s,
        sensor=prod.sensor,
        product_path=prod.path,
    )
