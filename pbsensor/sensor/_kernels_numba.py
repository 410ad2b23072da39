"""The numba kernels of :mod:`pbsensor.sensor._compiled` (imported only when numba is
installed; see there).  Module-level functions, so that numba caches their machine
code on disk (``cache=True``): a new process loads it instead of compiling."""

import math

import numba
import numpy as np

from ..enums import Status

OK = int(Status.OK)
MISSED = int(Status.MISSED_EARTH)
BEHIND = int(Status.BEHIND_SENSOR)
OCCLUDED = int(Status.OCCLUDED)
NOT_CONVERGED = int(Status.NOT_CONVERGED)
INVALID = int(Status.INVALID_INPUT)
FB = 127  # _compiled.FALLBACK
# row-table rows (see model.py): S, e_x, e_y, e_z, q_x, q_y, q_z
S0, EX0, EY0, EZ0, QX, QY, QZ = 0, 3, 6, 9, 12, 13, 14
DEG = 180.0 / math.pi
RAD = math.pi / 180.0

#: largest offset (rad) from the near reference for the series below
NEAR = 0.05


def _njit(signature=None):
    """numba's ``njit`` with every kernel's options: no GIL, machine code cached on
    disk, numpy's float errors (inf/NaN, no exceptions), no bounds checks."""
    return numba.njit(signature, nogil=True, cache=True, error_model="numpy", boundscheck=False)


jit = _njit()

# The kernels' signatures, compiled when this module is imported (or loaded from
# numba's cache): read-only inputs (a writeable array is accepted as read-only;
# pbsensor's flattened inputs are read-only views), C-contiguous throughout.
_t = numba.types
_IN1 = _t.Array(_t.float64, 1, "C", readonly=True)
_IN2 = _t.Array(_t.float64, 2, "C", readonly=True)
_IN3 = _t.Array(_t.float64, 3, "C", readonly=True)
_OUT = _t.Array(_t.float64, 1, "C")
_ST = _t.Array(_t.int8, 1, "C")
_F, _I = _t.float64, _t.int64
_LOCALIZE = _I(_IN1, _IN1, _IN1, _IN2, _F, _F, _I, _F, _F, _F, _IN1, _OUT, _OUT, _ST)
_IN1I = _t.Array(_t.intp, 1, "C", readonly=True)
_LOCALIZE_WGS84 = _I(
    _IN1,
    _IN1,
    _IN1,
    _IN1,
    _IN1,
    _IN2,
    _t.boolean,
    _F,
    _F,
    _I,
    _IN1I,
    _F,
    _IN1,
    _IN1,
    _t.boolean,
    _t.boolean,
    _F,
    _F,
    _F,
    _IN1,
    _OUT,
    _OUT,
    _ST,
)
_PROJECT = _I(
    _IN1, _IN1, _IN1, _IN2, _F, _F, _I, _F, _F, _IN3, _IN1, _IN1, _F, _F, _F, _I, _OUT, _OUT, _ST
)


@jit
def _atan_small(t):
    """atan(t) for |t| <= NEAR by its series (error < 3e-21)."""
    t2 = t * t
    p = 1.0 / 13.0
    p = p * t2 - 1.0 / 11.0
    p = p * t2 + 1.0 / 9.0
    p = p * t2 - 1.0 / 7.0
    p = p * t2 + 1.0 / 5.0
    p = p * t2 - 1.0 / 3.0
    return t + t * t2 * p


@jit
def _series_angle(y, x, a0_deg, c0, s0):
    """The angle of ``(x, y)`` in degrees from the reference angle ``a0_deg`` (cosine
    ``c0``, sine ``s0``) by :func:`_atan_small`, and 1.0 where the point is within NEAR
    of the reference (the series holds), else 0.0 (the caller takes atan2).  No
    branch: it vectorizes."""
    u = x * c0 + y * s0
    v = y * c0 - x * s0
    ok = (u > 0.0) & (abs(v) <= NEAR * u)
    return a0_deg + _atan_small(v / u) * DEG, 1.0 if ok else 0.0


@jit
def _sin_cos_small(d):
    """(sin d, cos d) for |d| <= NEAR by their series (errors < 1e-19)."""
    d2 = d * d
    s = 1.0 / 362880.0
    s = s * d2 - 1.0 / 5040.0
    s = s * d2 + 1.0 / 120.0
    s = s * d2 - 1.0 / 6.0
    c = 1.0 / 40320.0
    c = c * d2 - 1.0 / 720.0
    c = c * d2 + 1.0 / 24.0
    c = c * d2 - 0.5
    return d + d * d2 * s, 1.0 + d2 * c


@jit
def _cell(row, lo, inv_step, n_cells):
    """(cell, fraction), cell -1 outside the table (or NaN)."""
    u = (row - lo) * inv_step
    fi = math.floor(u)
    if not (fi >= 0.0 and fi < n_cells):
        return -1, 0.0
    return int(fi), u - fi


@jit
def _at(T, c, i, f):
    o = T[i, 30 + c] * f
    o += T[i, 15 + c]
    o *= f
    return o + T[i, c]


#: points per block of the phased kernels (their scratch rows stay in L1)
BLOCK = 256


@_njit(_LOCALIZE)
def localize_sphere(r, c, h, T, lo, inv_step, n_cells, pp_col, tan_pp, radius, ref, lon, lat, st):
    """Rows, columns, heights -> lon_deg, lat_deg, status; returns the number of
    FALLBACK points.  ``ref``: the near reference (lon0_deg, lat0_deg, cos lon0,
    sin lon0, cos lat0, sin lat0, flag: 1 when there is one).

    Blocks of BLOCK points in three passes: the row-table gathers (point by point),
    the intersection and the angles by the near series without a branch (so the
    compiler vectorizes it), then the statuses and the rare points the series does
    not cover (direct atan2)."""
    n_fb = 0
    near = ref[6] > 0.0
    c0, s0, c1, s1 = ref[2], ref[3], ref[4], ref[5]
    w = np.empty((7, BLOCK))
    n = r.size
    for b0 in range(0, n, BLOCK):
        m = min(BLOCK, n - b0)
        for q in range(m):  # the ray S + t d of every point
            k = b0 + q
            rk, ck = r[k], c[k]
            code = OK
            if not (math.isfinite(rk) and math.isfinite(ck) and math.isfinite(h[k])):
                code = INVALID
                i, f = 0, 0.0
            else:
                i, f = _cell(rk, lo, inv_step, n_cells)
                if i < 0:
                    code = FB
                    i = 0
            st[k] = code
            sc = (ck - pp_col) * tan_pp
            w[0, q] = _at(T, S0, i, f)
            w[1, q] = _at(T, S0 + 1, i, f)
            w[2, q] = _at(T, S0 + 2, i, f)
            w[3, q] = _at(T, EY0, i, f) * sc + _at(T, EZ0, i, f)
            w[4, q] = _at(T, EY0 + 1, i, f) * sc + _at(T, EZ0 + 1, i, f)
            w[5, q] = _at(T, EY0 + 2, i, f) * sc + _at(T, EZ0 + 2, i, f)
        for q in range(m):  # no branch: vectorized
            k = b0 + q
            Sx, Sy, Sz = w[0, q], w[1, q], w[2, q]
            dx, dy, dz = w[3, q], w[4, q], w[5, q]
            b = Sx * dx + Sy * dy + Sz * dz
            a = dx * dx + dy * dy + dz * dz
            rh = h[k] + radius
            cc = (Sx * Sx + Sy * Sy + Sz * Sz - rh * rh) * a
            disc = b * b - cc
            t = -((math.sqrt(disc) + b) / a)
            X = Sx + dx * t
            Y = Sy + dy * t
            Z = Sz + dz * t
            rho = math.sqrt(X * X + Y * Y)
            lon[k], ok1 = _series_angle(Y, X, ref[0], c0, s0)
            lat[k], ok2 = _series_angle(Z, rho, ref[1], c1, s1)
            w[0, q], w[1, q], w[2, q] = X, Y, Z
            w[3, q] = disc
            w[4, q] = t
            w[5, q] = ok1 * ok2
        for q in range(m):  # statuses, NaN for the failures, atan2 off the series
            k = b0 + q
            code = st[k]
            if code == OK:
                if not w[3, q] >= 0.0:
                    code = MISSED
                elif not w[4, q] > 0.0:
                    code = BEHIND
                st[k] = code
            if code == FB:
                n_fb += 1
            elif code != OK:
                lon[k] = np.nan
                lat[k] = np.nan
            elif not (near and w[5, q] > 0.0):
                X, Y, Z = w[0, q], w[1, q], w[2, q]
                lat[k] = math.atan2(Z, math.sqrt(X * X + Y * Y)) * DEG
                lon[k] = math.atan2(Y, X) * DEG
    return n_fb


@jit
def _horner(K, x, y, z, D):
    """``sum K[i, j, m] x^i y^j z^m`` by nested Horner (zero-padded ``K``); called
    with a literal ``D`` (see :func:`project_sphere`), so the compiler unrolls it."""
    out = 0.0
    for i in range(D, -1, -1):
        acc = 0.0
        for j in range(D, -1, -1):
            rz = 0.0
            for m in range(D, -1, -1):
                rz = rz * z + K[i, j, m]
            acc = acc * y + rz
        out = out * x + acc
    return out


@jit
def _first_row(lon_k, lat_k, h_k, K, p0, D):
    """The initial-projection polynomial of degree ``D``
    (:meth:`_InitialProjection.compiled_params`)."""
    # p0: row_c, lon_c, lat_c, 1/sx, 1/sy, hc, 1/sh, degree (-1: constant row_c)
    if D < 0:
        return p0[0]
    x = lon_k - p0[1]
    x -= np.rint(x * (1.0 / 360.0)) * 360.0
    x *= p0[3]
    y = (lat_k - p0[2]) * p0[4]
    z = (h_k - p0[5]) * p0[6]
    return _horner(K, x, y, z, D)


@jit
def _ground_block(lon, lat, h, b0, m, radius, ref, w):
    """Cartesian X, Y, Z of the block's points by the near series, and whether the
    series covers them (rows 0-2 and 4 of ``w``); no branch: vectorized."""
    for q in range(m):
        k = b0 + q
        rh = radius + h[k]
        dp = (lat[k] - ref[1]) * RAD
        dl = (lon[k] - ref[0]) * RAD
        sd, cd = _sin_cos_small(dp)
        sp = ref[5] * cd + ref[4] * sd
        cp = ref[4] * cd - ref[5] * sd
        sd, cd = _sin_cos_small(dl)
        sl = ref[3] * cd + ref[2] * sd
        cl = ref[2] * cd - ref[3] * sd
        cp *= rh
        w[0, q] = cp * cl
        w[1, q] = cp * sl
        w[2, q] = sp * rh
        w[4, q] = 1.0 if (abs(dp) <= NEAR) & (abs(dl) <= NEAR) else 0.0


@_njit(_PROJECT)
def project_sphere(
    lon,
    lat,
    h,
    T,
    lo,
    inv_step,
    n_cells,
    step,
    radius,
    K,
    p0,
    ref,
    pp_col,
    tan_pp,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
):
    """lon_deg, lat_deg, h -> raw row, column, status (NaN row for the points that
    did not converge; the caller flags rows outside the platform's range and
    blanks the failures); returns the number of FALLBACK points."""
    n_fb = 0
    eps = tol_px / step
    near = ref[6] > 0.0
    D = int(p0[7])
    w = np.empty((5, BLOCK))
    n = lon.size
    for b0 in range(0, n, BLOCK):
        m = min(BLOCK, n - b0)
        _ground_block(lon, lat, h, b0, m, radius, ref, w)
        if D == 2:  # a literal degree: the compiler unrolls and vectorizes
            for q in range(m):
                w[3, q] = _first_row(lon[b0 + q], lat[b0 + q], h[b0 + q], K, p0, 2)
        elif D == 3:
            for q in range(m):
                w[3, q] = _first_row(lon[b0 + q], lat[b0 + q], h[b0 + q], K, p0, 3)
        else:
            for q in range(m):
                w[3, q] = _first_row(lon[b0 + q], lat[b0 + q], h[b0 + q], K, p0, D)
        for q in range(m):
            k = b0 + q
            X, Y, Z, row = w[0, q], w[1, q], w[2, q], w[3, q]
            near_k = near and w[4, q] > 0.0
            lk, bk, hk = lon[k], lat[k], h[k]
            if not (math.isfinite(lk) and math.isfinite(bk) and math.isfinite(hk)):
                row_out[k] = np.nan
                col_out[k] = np.nan
                st[k] = INVALID
                continue
            if not near_k:  # off the series: directly
                rh = radius + hk
                pl = bk * RAD
                lr = lk * RAD
                cp = math.cos(pl) * rh
                X = cp * math.cos(lr)
                Y = cp * math.sin(lr)
                Z = math.sin(pl) * rh
            conv = False
            fell = False
            for _ in range(max_iter):
                i, f = _cell(row, lo, inv_step, n_cells)
                if i < 0:
                    fell = True
                    break
                G0 = -T[i, QX] + T[i, EX0] * X + T[i, EX0 + 1] * Y + T[i, EX0 + 2] * Z
                G1 = -T[i, 15 + QX] + T[i, 18] * X + T[i, 19] * Y + T[i, 20] * Z
                G2 = -T[i, 30 + QX] + T[i, 33] * X + T[i, 34] * Y + T[i, 35] * Z
                disc = G0 * G2 * -4.0 + G1 * G1
                no_root = disc < 0.0
                sq = math.copysign(math.sqrt(max(disc, 0.0)), G1)
                qq = (G1 + sq) * -0.5
                if no_root:  # Newton from f
                    root = f - (G0 + f * (G1 + f * G2)) / (G1 + 2.0 * f * G2)
                else:
                    root = G0 / qq
                inside = root >= -eps and root <= 1.0 + eps and not no_root
                row += (root - f) * step
                if not (math.isfinite(row) and abs(row) < 1e12):
                    break
                if inside:
                    conv = True
                    break
            if fell:
                st[k] = FB
                n_fb += 1
                continue
            if not conv:
                row_out[k] = np.nan if not math.isfinite(row) else row
                col_out[k] = np.nan
                st[k] = NOT_CONVERGED
                continue
            i, f = _cell(row, lo, inv_step, n_cells)
            if i < 0:
                st[k] = FB
                n_fb += 1
                continue
            eyx = _at(T, EY0, i, f)
            eyy = _at(T, EY0 + 1, i, f)
            eyz = _at(T, EY0 + 2, i, f)
            ezx = _at(T, EZ0, i, f)
            ezy = _at(T, EZ0 + 1, i, f)
            ezz = _at(T, EZ0 + 2, i, f)
            vy = -_at(T, QY, i, f) + eyx * X + eyy * Y + eyz * Z
            vz = -_at(T, QZ, i, f) + ezx * X + ezy * Y + ezz * Z
            # the ray must enter the sphere at X: (X - S) . X < 0 (see model.py)
            facing = (eyx * X + eyy * Y + eyz * Z) * vy + (ezx * X + ezy * Y + ezz * Z) * vz
            code = OK
            if facing > 0.0:
                code = OCCLUDED
            if not vz > 0.0:
                code = BEHIND
            row_out[k] = row
            col_out[k] = vy / vz / tan_pp + pp_col
            st[k] = code
    return n_fb


# -- ProductModel on WGS 84 (pbsensor/sensor/product_model.py) ----------------------
S_P, E0_P, EY_P, EX_P = 0, 3, 6, 9  # the columns of the selection (see _atp)
ONE_STEP_H_M = 12.5e3  # WGS84Earth.intersect's closed-form height step (wgs84.py)
SECOND_ORDER_MAX_M = 1e-7  # and the largest second-order term it trusts


@jit
def _atp(T, c, i, f):
    """Column ``c`` of a cell-major selection of the product row table: per cell the
    C0 of its 12 columns (S, the boresight E0, e_across, e_along), then C1, C2."""
    o = T[i, 24 + c] * f
    o += T[i, 12 + c]
    o *= f
    return o + T[i, c]


@_njit(_LOCALIZE_WGS84)
def localize_wgs84(
    r,
    h,
    hr,
    A,
    B,
    T,
    uniform,
    lo,
    inv_step,
    n_cells,
    lut,
    ustep,
    edges,
    inv_size,
    use_a,
    raised,
    a_m,
    b_m,
    e2,
    ref,
    lon,
    lat,
    st,
):
    """:meth:`ProductModel._localize_fast` after the camera: rows, the per-point chart
    ratios ``A`` (along; only if ``use_a``) and ``B`` (across), heights ``h`` ->
    lon_deg, lat_deg, status; returns the number of FALLBACK points.

    The ray ``S + u d``, ``d = E0 + A e_along + B e_across`` (``T``: the row table's
    S, E0 — the boresight or the boresight with the camera's constant ratios — e_across
    and e_along, cell by cell) meets the ellipsoid raised by ``hr`` (``raised``: the
    correction field's height offset added, that quadric alone; the caller's points
    lie in the field's box, -1 to 10 km) or by ``h`` and then takes
    WGS84Earth.intersect's closed-form height step with its second-order term; rays it
    does not trust (grazing, |h| > 12.5 km) and rows outside the table are FALLBACK.
    Longitude and latitude by surface_lonlat_deg's relation ``tan(lat) = Z (N + h) /
    (U (N (1 - e^2) + h))`` (exact to < 1e-14 rad up to 120 km), the angles by the near
    series (``ref`` as for :func:`localize_sphere`).  Blocks of BLOCK points in three
    passes as there: gathers, the geometry without a branch (vectorized), statuses."""
    n_fb = 0
    near = ref[6] > 0.0
    c0, s0, c1, s1 = ref[2], ref[3], ref[4], ref[5]
    nlut = lut.size
    k2 = -2.0 * (a_m - b_m) ** 2
    step_on = 0.0 if raised else 1.0
    lon0, lat0 = ref[0], ref[1]
    w = np.empty((13, BLOCK))
    n = r.size
    for b0 in range(0, n, BLOCK):
        m = min(BLOCK, n - b0)
        for q in range(m):  # the cell and the ray S + t d, point by point
            k = b0 + q
            rk = r[k]
            code = OK
            i, f = 0, 0.0
            if uniform:
                i, f = _cell(rk, lo, inv_step, n_cells)
                if i < 0:
                    i = 0
                    code = FB
            else:
                fj = math.floor((rk - lo) / ustep)
                if fj >= 0.0 and fj < nlut:
                    i = lut[int(fj)]
                    if i + 1 < edges.size and rk >= edges[i + 1]:
                        i += 1
                    if i < n_cells:
                        f = (rk - edges[i]) * inv_size[i]
                    else:
                        i = 0
                        code = FB
                else:
                    code = FB
            if not raised and not abs(h[k]) <= ONE_STEP_H_M:
                code = FB
            st[k] = code
            bk = B[k]
            dx = _atp(T, E0_P, i, f)
            dy = _atp(T, E0_P + 1, i, f)
            dz = _atp(T, E0_P + 2, i, f)
            if use_a:
                ak = A[k]
                dx += ak * _atp(T, EX_P, i, f)
                dy += ak * _atp(T, EX_P + 1, i, f)
                dz += ak * _atp(T, EX_P + 2, i, f)
            w[0, q] = _atp(T, S_P, i, f)
            w[1, q] = _atp(T, S_P + 1, i, f)
            w[2, q] = _atp(T, S_P + 2, i, f)
            w[3, q] = dx + bk * _atp(T, EY_P, i, f)
            w[4, q] = dy + bk * _atp(T, EY_P + 1, i, f)
            w[5, q] = dz + bk * _atp(T, EY_P + 2, i, f)
            w[11, q] = h[k]
            w[12, q] = hr[k]  # (h itself when not raised)
        for q in range(m):  # the geometry, no branch, in w alone: vectorized
            hk = w[11, q]
            hq = w[12, q]
            Sx, Sy, Sz = w[0, q], w[1, q], w[2, q]
            dx, dy, dz = w[3, q], w[4, q], w[5, q]
            # the ellipsoid (a + hq, b + hq) made the unit sphere
            ia = 1.0 / (a_m + hq)
            ib = 1.0 / (b_m + hq)
            px, py, pz = Sx * ia, Sy * ia, Sz * ib
            qx, qy, qz = dx * ia, dy * ia, dz * ib
            qa = qx * qx + qy * qy + qz * qz
            qb = px * qx + py * qy + pz * qz
            qc = px * px + py * py + pz * pz - 1.0
            disc = qb * qb - qa * qc
            t = qc / (math.sqrt(disc) - qb)  # the near root
            # onto the surface at geodetic height h (not raised; 0 at h = 0): one
            # Newton step -delta / (n.d) with its second-order term
            # (WGS84Earth._height_step_near)
            hs = hk * step_on
            wz = qz * t + pz
            g2 = ia * ia + wz * wz * (ib * ib - ia * ia)
            s2 = wz * wz * ib * ib / g2
            nd = (qb + t * qa) / math.sqrt(g2)
            P = a_m * math.sqrt(1.0 - e2 * s2)
            Q = a_m + (b_m - a_m) * s2
            den = (Q + P) * (P + hs * Q / P + hs + P)
            step = -((1.0 - s2) * s2 * (k2 * hs) / den) / nd
            d2 = dx * dx + dy * dy + dz * dz
            curv = (d2 - nd * nd) / (P + hs) / nd * step * step * 0.5
            t += step - curv
            X = Sx + dx * t
            Y = Sy + dy * t
            Z = Sz + dz * t
            U = math.sqrt(X * X + Y * Y)
            rr = (hk + a_m) / (hk + b_m)
            t0 = Z * rr * rr  # tan(phi0) U
            t0 *= t0
            N = a_m / math.sqrt(1.0 - e2 * (t0 / (U * U + t0)))
            num = Z * (N + hk)
            dn = U * (N * (1.0 - e2) + hk)
            w[5, q], ok1 = _series_angle(Y, X, lon0, c0, s0)
            w[10, q], ok2 = _series_angle(num, dn, lat0, c1, s1)
            w[0, q], w[1, q], w[2, q] = X, Y, Z
            w[6, q] = disc
            w[7, q] = t
            w[8, q] = abs(curv) * math.sqrt(d2)
            w[9, q] = ok1 * ok2
            w[3, q], w[4, q] = num, dn
        for q in range(m):  # statuses, NaN for the failures, atan2 off the series
            k = b0 + q
            code = st[k]
            if code == OK:
                if not w[6, q] >= 0.0:
                    code = MISSED
                elif not w[8, q] <= SECOND_ORDER_MAX_M:
                    code = FB  # grazing (or NaN): the iterative refinement
                elif not w[7, q] > 0.0:
                    code = BEHIND
                st[k] = code
            if code == FB:
                n_fb += 1
            elif code != OK:
                lon[k] = np.nan
                lat[k] = np.nan
            elif near and w[9, q] > 0.0:
                lon[k] = w[5, q]
                lat[k] = w[10, q]
            else:
                lon[k] = math.atan2(w[1, q], w[0, q]) * DEG
                lat[k] = math.atan2(w[3, q], w[4, q]) * DEG
    return n_fb


_IN2I = _t.Array(_t.int64, 2, "C", readonly=True)
_FIELD = _t.void(_IN1, _IN1, _IN1, _IN2I, _IN2, _IN1, _IN1, _IN1, _OUT, _OUT, _OUT)


@_njit(_FIELD)
def field_eval(r, c, h, mono, C, c0, prm, lin, out_a, out_b, out_h):
    """A correction field's offsets (:meth:`CorrectionField.evaluate_into`) in float64:
    ``out_a``, ``out_b`` (and ``out_h`` when ``C`` has its third row) ``= c0 + sum_m
    C[:, m] x^i y^j t^k`` over the plan's monomials ``mono[m] = (i, j, k)``, with ``x =
    (r - prm[0]) prm[1]``, ``y = (c - prm[2]) prm[3]``, ``t = (h - prm[4]) prm[5]``;
    ``lin = (b0, b1, flag)``: ``b0 + b1 c`` added to ``out_b`` when ``flag``.  Blocks of
    BLOCK points; the powers, then the sums, vectorized over the block."""
    nm = mono.shape[0]
    nt = C.shape[0]
    dx = dy = dt = 0
    for m in range(nm):
        dx = max(dx, mono[m, 0])
        dy = max(dy, mono[m, 1])
        dt = max(dt, mono[m, 2])
    PX = np.empty((dx + 1, BLOCK))
    PY = np.empty((dy + 1, BLOCK))
    PT = np.empty((dt + 1, BLOCK))
    acc = np.empty((3, BLOCK))
    n = r.size
    for b0 in range(0, n, BLOCK):
        m_ = min(BLOCK, n - b0)
        for q in range(m_):
            k = b0 + q
            PX[0, q] = 1.0
            PY[0, q] = 1.0
            PT[0, q] = 1.0
            x = (r[k] - prm[0]) * prm[1]
            y = (c[k] - prm[2]) * prm[3]
            t = (h[k] - prm[4]) * prm[5]
            for e in range(1, dx + 1):
                PX[e, q] = PX[e - 1, q] * x
            for e in range(1, dy + 1):
                PY[e, q] = PY[e - 1, q] * y
            for e in range(1, dt + 1):
                PT[e, q] = PT[e - 1, q] * t
        for s in range(3):
            for q in range(m_):
                acc[s, q] = 0.0
        for m in range(nm):
            i, j, kk = mono[m, 0], mono[m, 1], mono[m, 2]
            ca, cb = C[0, m], C[1, m]
            ch = C[2, m] if nt > 2 else 0.0
            for q in range(m_):
                v = PX[i, q] * PY[j, q] * PT[kk, q]
                acc[0, q] += ca * v
                acc[1, q] += cb * v
                acc[2, q] += ch * v
        for q in range(m_):
            k = b0 + q
            out_a[k] = acc[0, q] + c0[0]
            bq = acc[1, q] + c0[1]
            if lin[2] > 0.0:
                bq = (c[k] * lin[1] + acc[1, q]) + (c0[1] + lin[0])
            out_b[k] = bq
            if nt > 2:
                out_h[k] = acc[2, q] + c0[2]
