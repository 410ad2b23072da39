"""View geometry of an image point: incidence, azimuth and ground sampling distances."""

from __future__ import annotations

import math

import numpy as np

from ._common import _earth_of, _localize

__all__ = ["view_angles", "image_angles", "stereo_angles"]


def view_angles(model, row, col, h, *, dh: float = 100.0):
    """Incidence angle (deg from the local vertical) and azimuth (deg clockwise from
    north, ground -> satellite) of the line of sight of (row, col) at height ``h``,
    from two localizations of the same image point at ``h`` and ``h + dh`` (exact for
    a straight ray), plus the ground sampling distances (m) along rows and columns.

    Examples
    --------
    >>> import pbsensor
    >>> s = pbsensor.load_scene("demo")
    >>> inc, az, gsd_row, gsd_col = view_angles(s.model, 17856.5, 15000.0, 0.0)
    >>> 0 < inc < 10 and 0.6 < gsd_col < 0.8
    True
    """
    earth = _earth_of(model)
    lon1, lat1 = _localize(
        model,
        np.array([row, row, row + 1.0, row]),
        np.array([col, col, col, col + 1.0]),
        np.array([h, h + dh, h, h]),
    )
    X = earth.to_cartesian(lon1, lat1, np.array([h, h + dh, h, h]))
    v = X[:, 1] - X[:, 0]
    v /= np.linalg.norm(v)
    E, N, U = earth.enu_basis(lon1[0], lat1[0])
    inc = math.degrees(math.acos(max(-1.0, min(1.0, float(v @ U)))))
    az = math.degrees(math.atan2(float(v @ E), float(v @ N))) % 360.0
    gsd_row = float(np.linalg.norm(X[:, 2] - X[:, 0]))
    gsd_col = float(np.linalg.norm(X[:, 3] - X[:, 0]))
    return inc, az, gsd_row, gsd_col


def _look_vectors(model, row, col, h, dh):
    """Unit vectors ground -> satellite (Earth-fixed) of image points at height h, and
    the ground points: from localizations at h and h + dh (exact for a straight ray)."""
    earth = _earth_of(model)
    row, col, h = np.broadcast_arrays(*(np.asarray(v, float) for v in (row, col, h)))
    lon1, lat1, s1 = model.localize(row, col, h, return_status=True)
    lon2, lat2, s2 = model.localize(row, col, h + dh, return_status=True)
    X1 = np.asarray(earth.to_cartesian(lon1, lat1, h), float).reshape(3, -1)
    X2 = np.asarray(earth.to_cartesian(lon2, lat2, h + dh), float).reshape(3, -1)
    v = X2 - X1
    v /= np.linalg.norm(v, axis=0)
    st = np.where(np.asarray(s1) != 0, s1, s2).reshape(-1)
    return v, X1, np.asarray(lon1, float).reshape(-1), np.asarray(lat1, float).reshape(-1), st


def image_angles(model, row, col, h, *, dh: float = 100.0):
    """View angles of image points at height ``h`` (vectorized, any image model).

    Returns a dict of arrays (the broadcast shape of row, col, h):

    * ``incidence_deg`` — the line of sight's angle from the local vertical (the
      view zenith angle; rpcm's "zenith");
    * ``azimuth_deg`` — clockwise from north, ground -> satellite;
    * ``off_nadir_deg`` — at the satellite, between the line of sight and the
      geodetic nadir (NaN for a model without ``ray``, e.g. an RPC, which does not
      know where the satellite is);
    * ``lon_deg``, ``lat_deg`` — the ground point.

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> a = image_angles(m, 17856.5, 15000.0, 0.0)
    >>> inc, az, _, _ = view_angles(m, 17856.5, 15000.0, 0.0)
    >>> bool(abs(a["incidence_deg"] - inc) < 1e-9 and abs(a["azimuth_deg"] - az) < 1e-9)
    True
    >>> 0 < float(a["off_nadir_deg"]) < float(a["incidence_deg"])
    True
    """
    shape = np.broadcast(np.asarray(row), np.asarray(col), np.asarray(h)).shape
    earth = _earth_of(model)
    v, X, lon, lat, st = _look_vectors(model, row, col, h, dh)
    E, N, U = (np.asarray(b, float).reshape(3, -1) for b in earth.enu_basis(lon, lat))
    with np.errstate(invalid="ignore"):
        inc = np.degrees(np.arccos(np.clip((v * U).sum(axis=0), -1.0, 1.0)))
        az = np.degrees(np.arctan2((v * E).sum(axis=0), (v * N).sum(axis=0))) % 360.0
    off = np.full(inc.shape, np.nan)
    if hasattr(model, "ray"):
        S, _u = model.ray(np.broadcast_to(row, shape).ravel(), np.broadcast_to(col, shape).ravel())
        S = np.asarray(S, float).reshape(-1, 3).T
        lon_s, lat_s, _ = earth.to_geodetic(S)
        Us = np.asarray(earth.enu_basis(lon_s, lat_s)[2], float).reshape(3, -1)
        with np.errstate(invalid="ignore"):
            off = np.degrees(np.arccos(np.clip((v * Us).sum(axis=0), -1.0, 1.0)))
    bad = st != 0
    for a in (inc, az, off, lon, lat):
        a[bad] = np.nan
    out = {
        "incidence_deg": inc,
        "azimuth_deg": az,
        "off_nadir_deg": off,
        "lon_deg": lon,
        "lat_deg": lat,
    }
    if shape == ():
        return {k: float(a[0]) for k, a in out.items()}
    return {k: a.reshape(shape) for k, a in out.items()}


def stereo_angles(model_a, model_b, lon_deg, lat_deg, h, *, dh: float = 100.0):
    """Convergence angle and base-to-height ratio of two views of ground points.

    The convergence angle is the angle between the two lines of sight at the ground
    point; the base-to-height ratio is ``2 tan(convergence / 2)`` (the base of an
    isosceles pair at unit height; equal to the usual B/H for symmetric views).

    Returns
    -------
    convergence_deg, base_to_height : ndarray (NaN where a point is outside a view)

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> lon, lat = m.localize(100.0, 100.0, 0.0)
    >>> conv, bh = stereo_angles(m, m, lon, lat, 0.0)
    >>> round(float(conv), 5), round(float(bh), 5)   # one view twice: no stereo
    (0.0, 0.0)
    """
    shape = np.broadcast(np.asarray(lon_deg), np.asarray(lat_deg), np.asarray(h)).shape
    vs = []
    for m in (model_a, model_b):
        r, c, st = m.project(lon_deg, lat_deg, h, return_status=True)
        v, _, _, _, st2 = _look_vectors(m, r, c, h, dh)
        v[:, (np.asarray(st).reshape(-1) != 0) | (st2 != 0)] = np.nan
        vs.append(v)
    with np.errstate(invalid="ignore"):
        cos = np.clip((vs[0] * vs[1]).sum(axis=0), -1.0, 1.0)
        conv = np.arccos(cos)
    bh = 2.0 * np.tan(conv / 2.0)
    conv = np.degrees(conv)
    if shape == ():
        return float(conv[0]), float(bh[0])
    return conv.reshape(shape), bh.reshape(shape)
