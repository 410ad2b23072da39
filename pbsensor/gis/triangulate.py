"""Two-view triangulation: the ground point seen at ``rc_a`` in one image and at
``rc_b`` in another.

Any image model works (physical, RPC, vendor product): each line of sight is taken
from ``localize`` at two heights (a chord in Earth-fixed Cartesian coordinates; exact
for the physical model, whose lines of sight are straight, and for an RPC the chord of
its curved "ray").  The point is the midpoint of the common perpendicular of the two
lines, which is then refined: the chords are re-taken at ±5 m around the current
height (so a curved RPC ray is followed locally) until the height moves by less than
``tol_m``.  The miss distance is the length of the common perpendicular.
"""

from __future__ import annotations

import numpy as np

from .._batch import finish, flatten
from ..enums import Status
from ..errors import InputError
from ._common import _earth_of, reference_height

__all__ = ["triangulate"]

#: half length (m of height) of the chords after the first pass
_DH_FINE_M = 5.0


def _ellipsoid(earth):
    """(semi-major axis m, flattening) of an Earth model, rounded to 1e-9 relative."""
    a = getattr(earth, "semi_major_axis_m", None)
    if a is None:
        return (round(float(earth.radius_m), 3), 0.0)
    return (round(float(a), 3), round(float(earth.flattening), 12))


def _describe(earth):
    a, f = _ellipsoid(earth)
    return f"sphere of radius {a:g} m" if f == 0.0 else f"ellipsoid a = {a:g} m, 1/f = {1 / f:.6g}"


def _chord(model, earth, r, c, h1, h2):
    lon1, lat1, s1 = model.localize(r, c, h1, return_status=True)
    lon2, lat2, s2 = model.localize(r, c, h2, return_status=True)
    X1 = np.asarray(earth.to_cartesian(lon1, lat1, h1), float).reshape(3, -1).T
    X2 = np.asarray(earth.to_cartesian(lon2, lat2, h2), float).reshape(3, -1).T
    st = np.where(np.asarray(s1) != 0, s1, s2).astype(np.int8)
    return X1, X2 - X1, st


def _closest(Pa, da, Pb, db):
    """Midpoint and length of the common perpendicular of lines P + s d."""
    w = Pa - Pb
    a = np.einsum("ij,ij->i", da, da)
    b = np.einsum("ij,ij->i", da, db)
    c = np.einsum("ij,ij->i", db, db)
    d = np.einsum("ij,ij->i", da, w)
    e = np.einsum("ij,ij->i", db, w)
    den = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        sa = (b * e - c * d) / den
        sb = (a * e - b * d) / den
        # nearly parallel lines: the conditioning of the 2 x 2 system
        parallel = den <= 1e-12 * a * c
    Qa = Pa + sa[:, None] * da
    Qb = Pb + sb[:, None] * db
    return 0.5 * (Qa + Qb), np.linalg.norm(Qa - Qb, axis=1), parallel


def triangulate(
    model_a,
    rc_a,
    model_b,
    rc_b,
    *,
    h0=None,
    dh_m: float = 500.0,
    tol_m: float = 1e-4,
    max_iter: int = 20,
    return_status: bool = False,
    errcheck: bool = False,
):
    """Triangulate matched image points of two views.

    Parameters
    ----------
    model_a, model_b : image models (or scenes)
        Anything with ``localize(row, col, h, return_status=True)``.
    rc_a, rc_b : (row, col) pairs of array_like
        The matched image points (broadcast together).
    h0 : float, optional
        Height (m) of the first chords (default: model_a's reference height); the
        chords span ``h0 ± dh_m``.
    dh_m : float
        Half length (m of height) of the chords.
    tol_m : float
        Stop when the height changes by less than this.
    max_iter : int
        Refinements before a point is declared not converged.
    return_status, errcheck : bool
        As for ``localize``.

    Raises
    ------
    InputError
        When the two models are on different Earth models (e.g. a sphere-Earth scene
        and an RPC, whose ground is WGS 84).

    Returns
    -------
    lon_deg, lat_deg, h, miss_m : float or ndarray
        Geodetic coordinates on model_a's Earth (WGS 84 for an RPC), and the distance
        between the two lines of sight at their closest (m).

    Examples
    --------
    >>> import pbsensor
    >>> m = pbsensor.load_scene("demo").model
    >>> out = triangulate(m, (100.0, 200.0), m, (100.0, 200.0), return_status=True)
    >>> Status(out[4]).name   # one view twice: parallel lines of sight
    'NOT_CONVERGED'

    (``tests/test_triangulate.py`` builds a stereo pair of demo-like scenes.)
    """
    ma = getattr(model_a, "model", model_a)
    mb = getattr(model_b, "model", model_b)
    try:
        ra, ca = rc_a
        rb, cb = rc_b
    except (TypeError, ValueError):
        raise InputError("rc_a and rc_b must be (row, col) pairs of arrays") from None
    (ra, ca, rb, cb), shape, scalar = flatten(ra, ca, rb, cb)
    n = ra.size
    earth_a, earth_b = _earth_of(ma), _earth_of(mb)
    if _ellipsoid(earth_a) != _ellipsoid(earth_b):
        raise InputError(
            "the two views are on different Earth models "
            f"({_describe(earth_a)} and {_describe(earth_b)}; an RPC's ground is WGS 84): "
            "their lines of sight cannot be intersected"
        )
    if h0 is None:
        h0 = reference_height(model_a)
    lon = np.full(n, np.nan)
    lat = np.full(n, np.nan)
    h = np.full(n, np.nan)
    miss = np.full(n, np.nan)
    status = np.zeros(n, dtype=np.int8)
    good = np.isfinite(ra) & np.isfinite(ca) & np.isfinite(rb) & np.isfinite(cb)
    status[~good] = Status.INVALID_INPUT
    act = np.flatnonzero(good)
    hc = np.full(n, float(h0))
    for it in range(max_iter + 1):
        if act.size == 0:
            break
        # the first chords long, then short ones around the current height (a curved
        # RPC "ray" is followed locally)
        dh = dh_m if it == 0 else min(dh_m, _DH_FINE_M)
        h1, h2 = hc[act] - dh, hc[act] + dh
        Pa, da, sa = _chord(ma, earth_a, ra[act], ca[act], h1, h2)
        Pb, db, sb = _chord(mb, earth_b, rb[act], cb[act], h1, h2)
        X, d, par = _closest(Pa, da, Pb, db)
        fail = (sa != 0) | (sb != 0)
        status[act[fail]] = np.where(sa[fail] != 0, sa[fail], sb[fail])
        status[act[~fail & par]] = Status.NOT_CONVERGED
        ok = ~fail & ~par
        lo_, la_, hh = earth_a.to_geodetic(X[ok].T) if ok.any() else (None, None, None)
        k = act[ok]
        if k.size:
            lon[k], lat[k], miss[k] = lo_, la_, d[ok]
            moved = np.abs(np.asarray(hh) - hc[k])
            h[k] = hh
            hc[k] = hh
            done = moved <= tol_m
            if it == max_iter:
                status[k[~done]] = Status.NOT_CONVERGED
            act = k[~done]
        else:
            act = k
    bad = status != 0
    lon[bad] = lat[bad] = h[bad] = miss[bad] = np.nan
    return finish(
        (lon, lat, h, miss), status, shape, scalar, return_status, errcheck, "triangulate"
    )
