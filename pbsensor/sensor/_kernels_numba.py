"""The numba kernels of :mod:`pbsensor.sensor._compiled` (imported only when numba is
installed; see there).  Module-level functions, so that numba caches their machine
code on disk (``cache=True``): a new process loads it instead of compiling."""

import math
import threading

import numba
import numpy as np

from ..enums import Status
from ._compiled import LOC_LUT, LOC_NEAR, LOC_UNIFORM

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


#: LLVM may fuse a multiplication and an addition into one FMA (one rounding instead
#: of two: never less exact); no other fast-math licence (NaN, inf, reassociation and
#: signed zeros keep their IEEE meaning, which the statuses rely on)
FASTMATH = {"contract"}


def _numba_njit(signature=None, **options):
    """numba's ``njit`` with every kernel's options: no GIL, machine code cached on
    disk, numpy's float errors (inf/NaN, no exceptions), no bounds checks."""
    options.setdefault("fastmath", FASTMATH)
    return numba.njit(
        signature, nogil=True, cache=True, error_model="numpy", boundscheck=False, **options
    )


_compile_lock = threading.Lock()


class _Lazy:
    """A kernel of an explicit signature compiled (or loaded from numba's cache) on its
    first call, not when the module is imported: a process compiles only the kernels
    it uses (a product's localize takes ~15 s the first time, its projections 20-30 s;
    ~0.1 s from the cache), and a one-point call loads one kernel, not all of them."""

    def __init__(self, signature, fn):
        self._signature = signature
        self.py_func = fn
        self._compiled = None
        self.__name__ = fn.__name__
        self.__qualname__ = fn.__qualname__
        self.__doc__ = fn.__doc__

    def compiled(self):
        """The numba dispatcher, compiled or loaded on the first call."""
        f = self._compiled
        if f is None:
            with _compile_lock:
                if self._compiled is None:
                    self._compiled = _numba_njit(self._signature)(self.py_func)
                f = self._compiled
        return f

    def __call__(self, *args):
        return self.compiled()(*args)


def _njit(signature=None, **options):
    """A kernel (a signature: :class:`_Lazy`) or a helper (none: numba's dispatcher,
    compiled where a kernel calls it)."""
    if signature is not None:
        return lambda fn: _Lazy(signature, fn)
    return _numba_njit(None, **options)


jit = _njit()
#: for the helpers that take arrays and are too large for LLVM to inline: numba
#: inlines them in its own IR, so that a call does not count references to the arrays
#: (atomic operations, ~40 ns a call on this machine)
inline = _njit(inline="always")

# The kernels' signatures, compiled on their first call (or loaded from numba's
# cache): read-only inputs (a writeable array is accepted as read-only;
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
_PROJECT = _I(
    _IN1, _IN1, _IN1, _IN2, _F, _F, _I, _F, _F, _IN3, _IN1, _IN1, _F, _F, _F, _I, _OUT, _OUT, _ST
)


@jit
def _atan_series(t, p):
    """``t - t^3 / 3 + ... + p t^13``: atan's series with ``p`` for its terms from
    t^13 on (``1 / 13``: :func:`_atan_small`; more of them: :func:`_atan_wide`)."""
    t2 = t * t
    p = p * t2 - 1.0 / 11.0
    p = p * t2 + 1.0 / 9.0
    p = p * t2 - 1.0 / 7.0
    p = p * t2 + 1.0 / 5.0
    p = p * t2 - 1.0 / 3.0
    return t + t * t2 * p


@jit
def _atan_small(t):
    """atan(t) for |t| <= NEAR by its series (error < 3e-21)."""
    return _atan_series(t, 1.0 / 13.0)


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
def _sin_cos_series(d, s, c):
    """(sin d, cos d) by their series with ``s`` and ``c`` for their terms from d^9
    and d^8 on (``1 / 9!``, ``1 / 8!``: :func:`_sin_cos_small`; more of them:
    :func:`_sin_cos_wide`)."""
    d2 = d * d
    s = s * d2 - 1.0 / 5040.0
    s = s * d2 + 1.0 / 120.0
    s = s * d2 - 1.0 / 6.0
    c = c * d2 - 1.0 / 720.0
    c = c * d2 + 1.0 / 24.0
    c = c * d2 - 0.5
    return d + d * d2 * s, 1.0 + d2 * c


@jit
def _sin_cos_small(d):
    """(sin d, cos d) for |d| <= NEAR by their series (errors < 1e-19)."""
    return _sin_cos_series(d, 1.0 / 362880.0, 1.0 / 40320.0)


#: largest offset (rad) from the near reference for the wider series below: a
#: scene of up to 2 WIDE (28 degrees) of longitude without libm (the latitude keeps NEAR)
WIDE = 0.25


@jit
def _atan_wide(t):
    """atan(t) for |t| <= WIDE by its series to t^25 (error < 3e-18, below half an
    ulp of the result there)."""
    t2 = t * t
    p = 1.0 / 25.0
    p = p * t2 - 1.0 / 23.0
    p = p * t2 + 1.0 / 21.0
    p = p * t2 - 1.0 / 19.0
    p = p * t2 + 1.0 / 17.0
    p = p * t2 - 1.0 / 15.0
    return _atan_series(t, p * t2 + 1.0 / 13.0)


@jit
def _turn(y, x, c0, s0):
    """``(u, v)``: ``(x, y)`` turned by minus the reference angle (cosine ``c0``, sine
    ``s0``); ``v / u`` is the tangent of the angle from it."""
    return x * c0 + y * s0, y * c0 - x * s0


@jit
def _wide_from(u, v, tv, a0_deg):
    """The angle in degrees from ``a0_deg`` whose tangent is ``tv`` (``v / u``, the
    caller's division) by :func:`_atan_wide`, and 1.0 within WIDE (0.0 beyond: the
    caller takes atan2).  No branch."""
    ok = (u > 0.0) & (abs(v) <= WIDE * u)
    return a0_deg + _atan_wide(tv) * DEG, 1.0 if ok else 0.0


@jit
def _sin_cos_wide(d):
    """(sin d, cos d) for |d| <= WIDE by their series to d^13 and d^14 (errors
    < 1e-21)."""
    d2 = d * d
    s = 1.0 / 6227020800.0  # 1 / 13!, then 1 / 11! ...
    s = s * d2 - 1.0 / 39916800.0
    c = -1.0 / 87178291200.0  # -1 / 14!, then 1 / 12! ...
    c = c * d2 + 1.0 / 479001600.0
    c = c * d2 - 1.0 / 3628800.0
    return _sin_cos_series(d, s * d2 + 1.0 / 362880.0, c * d2 + 1.0 / 40320.0)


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
SECOND_ORDER_MAX_M2 = SECOND_ORDER_MAX_M**2  # (the kernels compare its square)


@jit
def _atp(T, c, i, f):
    """Column ``c`` of a cell-major selection of the product row table: per cell the
    C0 of its 12 columns (S, the boresight E0, e_across, e_along), then C1, C2."""
    o = T[i, 24 + c] * f
    o += T[i, 12 + c]
    o *= f
    return o + T[i, c]


_IN2I = _t.Array(_t.int64, 2, "C", readonly=True)
_FIELD = _t.void(_IN1, _IN1, _IN1, _IN2I, _IN2, _IN1, _IN1, _IN1, _IN1, _OUT, _OUT, _OUT)


#: points per block of field_eval (its power rows: 1024 a little faster than 256)
FIELD_BLOCK = 1024


@jit
def _field_setup(mono, C, block):
    """What :func:`_field_sums` takes for the plan ``mono``, ``C`` in blocks of
    ``block`` points: ``(jk, C32, dx, dy, dt, PX, PY, PT, PYT, acc)``, the monomials'
    rows of PYT, the coefficients in float32 (the plan's values are float32 already:
    exact), the largest powers and the float32 scratch rows (powers, products, sums)."""
    nm = mono.shape[0]
    dx = dy = dt = 0
    for m in range(nm):
        dx = max(dx, mono[m, 0])
        dy = max(dy, mono[m, 1])
        dt = max(dt, mono[m, 2])
    # the monomials as x^i times the product y^j t^k (its row of PYT, made once per
    # block), summed four at a time: one load and store of each sum per four terms
    jk = np.empty(nm, dtype=np.int64)
    for m in range(nm):
        jk[m] = mono[m, 1] * (dt + 1) + mono[m, 2]
    PX = np.empty((max(dx, 1) + 1, block), dtype=np.float32)  # (row 1: x, even if unused)
    PY = np.empty((max(dy, 1) + 1, block), dtype=np.float32)
    PT = np.empty((max(dt, 1) + 1, block), dtype=np.float32)
    PYT = np.empty(((dy + 1) * (dt + 1), block), dtype=np.float32)
    acc = np.empty((3, block), dtype=np.float32)
    return jk, C.astype(np.float32), dx, dy, dt, PX, PY, PT, PYT, acc


@jit
def _field_sums(r, c, h, b0, m_, mono, prm, box, setup):
    """The sums ``sum_m C[:, m] x^i y^j t^k`` of :func:`field_eval` (without ``c0``)
    for the points ``b0 .. b0 + m_`` into ``acc[:, :m_]`` (float32; ``setup``:
    :func:`_field_setup`'s, rows 0, 1 and 2 when ``C`` has three).  The points are
    clipped to ``box``."""
    jk, C32, dx, dy, dt, PX, PY, PT, PYT, acc = setup
    nm = mono.shape[0]
    ng = nm // 4
    with_h = C32.shape[0] > 2
    one32 = np.float32(1.0)
    zero32 = np.float32(0.0)
    px, py, pt = PX[1], PY[1], PT[1]  # (views: these loops vectorize)
    for q in range(m_):
        k = b0 + q
        px[q] = (min(max(r[k], box[0]), box[1]) - prm[0]) * prm[1]
        py[q] = (min(max(c[k], box[2]), box[3]) - prm[2]) * prm[3]
        pt[q] = (min(max(h[k], box[4]), box[5]) - prm[4]) * prm[5]
    for P_, d_ in ((PX, dx), (PY, dy), (PT, dt)):
        one = P_[0]
        for q in range(m_):
            one[q] = one32
        for e in range(2, d_ + 1):
            lo_, hi_, p1 = P_[e - 1], P_[e], P_[1]
            for q in range(m_):
                hi_[q] = lo_[q] * p1[q]
    for j in range(dy + 1):
        for kk in range(dt + 1):
            yt, yj, tk = PYT[j * (dt + 1) + kk], PY[j], PT[kk]
            for q in range(m_):
                yt[q] = yj[q] * tk[q]
    s0, s1, s2 = acc[0], acc[1], acc[2]  # (1-D contiguous views: the loops below
    for q in range(m_):  # then vectorize)
        s0[q] = zero32
        s1[q] = zero32
        s2[q] = zero32
    for g in range(ng):
        m0 = 4 * g
        x0, x1, x2, x3 = (
            PX[mono[m0, 0]],
            PX[mono[m0 + 1, 0]],
            PX[mono[m0 + 2, 0]],
            PX[mono[m0 + 3, 0]],
        )
        y0, y1, y2, y3 = PYT[jk[m0]], PYT[jk[m0 + 1]], PYT[jk[m0 + 2]], PYT[jk[m0 + 3]]
        a0, a1, a2, a3 = C32[0, m0], C32[0, m0 + 1], C32[0, m0 + 2], C32[0, m0 + 3]
        e0, e1, e2, e3 = C32[1, m0], C32[1, m0 + 1], C32[1, m0 + 2], C32[1, m0 + 3]
        if with_h:
            z0, z1, z2, z3 = C32[2, m0], C32[2, m0 + 1], C32[2, m0 + 2], C32[2, m0 + 3]
            for q in range(m_):
                v0 = x0[q] * y0[q]
                v1 = x1[q] * y1[q]
                v2 = x2[q] * y2[q]
                v3 = x3[q] * y3[q]
                s0[q] += (a0 * v0 + a1 * v1) + (a2 * v2 + a3 * v3)
                s1[q] += (e0 * v0 + e1 * v1) + (e2 * v2 + e3 * v3)
                s2[q] += (z0 * v0 + z1 * v1) + (z2 * v2 + z3 * v3)
        else:
            for q in range(m_):
                v0 = x0[q] * y0[q]
                v1 = x1[q] * y1[q]
                v2 = x2[q] * y2[q]
                v3 = x3[q] * y3[q]
                s0[q] += (a0 * v0 + a1 * v1) + (a2 * v2 + a3 * v3)
                s1[q] += (e0 * v0 + e1 * v1) + (e2 * v2 + e3 * v3)
    for m in range(4 * ng, nm):
        xi, yl = PX[mono[m, 0]], PYT[jk[m]]
        ca, cb = C32[0, m], C32[1, m]
        if with_h:
            ch = C32[2, m]
            for q in range(m_):
                v = xi[q] * yl[q]
                s0[q] += ca * v
                s1[q] += cb * v
                s2[q] += ch * v
        else:
            for q in range(m_):
                v = xi[q] * yl[q]
                s0[q] += ca * v
                s1[q] += cb * v


@_njit(_FIELD)
def field_eval(r, c, h, mono, C, c0, prm, box, lin, out_a, out_b, out_h):
    """A correction field's offsets (:meth:`CorrectionField.evaluate_into`):
    ``out_a``, ``out_b`` (and ``out_h`` when ``C`` has its third row) ``= c0 + sum_m
    C[:, m] x^i y^j t^k`` over the plan's monomials ``mono[m] = (i, j, k)``, with ``x =
    (r - prm[0]) prm[1]``, ``y = (c - prm[2]) prm[3]``, ``t = (h - prm[4]) prm[5]``;
    ``lin = (b0, b1, flag)``: ``b0 + b1 c`` added to ``out_b`` when ``flag``.  The
    monomials and their sum in float32, like evaluate_into's (the field's rounding bound,
    :meth:`CorrectionField._rounding_bound`, holds for any order of the sum; twice the
    SIMD width of float64: ~35% faster), ``c0`` and the linear term added in float64.
    Blocks of FIELD_BLOCK points; the powers, then the sums, four monomials at a time,
    every loop over the block's points on 1-D rows (views): vectorized
    (:func:`_field_sums`).  The points are clipped to ``box`` (row, column and height
    ranges, ``(r0, r1, c0, c1, h0, h1)``; the offsets there; the linear term at the
    column itself)."""
    setup = _field_setup(mono, C, FIELD_BLOCK)
    acc = setup[9]
    with_h = C.shape[0] > 2
    n = r.size
    for b0 in range(0, n, FIELD_BLOCK):
        m_ = min(FIELD_BLOCK, n - b0)
        _field_sums(r, c, h, b0, m_, mono, prm, box, setup)
        s0, s1, s2 = acc[0], acc[1], acc[2]
        for q in range(m_):
            out_a[b0 + q] = np.float64(s0[q]) + c0[0]
        if lin[2] > 0.0:
            for q in range(m_):
                k = b0 + q
                out_b[k] = (c[k] * lin[1] + np.float64(s1[q])) + (c0[1] + lin[0])
        else:
            for q in range(m_):
                out_b[b0 + q] = np.float64(s1[q]) + c0[1]
        if with_h:
            for q in range(m_):
                out_h[b0 + q] = np.float64(s2[q]) + c0[2]


# -- the cameras of pbsensor/sensor/line_of_sight.py (their compiled_camera()) -------
CAM_LINEAR, CAM_POLY, CAM_TAB = 0, 1, 2


@jit
def _poly_at(P, o, n, x):
    """``sum_k P[o + k] x^k``, k < n."""
    v = 0.0
    for k in range(n - 1, -1, -1):
        v = v * x + P[o + k]
    return v


@jit
def _tab_segment(P, Tc, x):
    """The segment of column ``x`` among the detectors (clipped to the end segments,
    which extend): ``floor((x - x0) / step)`` on evenly spaced ones, else a binary
    search (``TabulatedLookAngles._segments``)."""
    n = int(P[3])
    if P[0] > 0.0:
        t = math.floor((x - P[1]) * P[2])
        if not t >= 0.0:  # (NaN too)
            return 0
        return int(min(t, n - 2.0))
    lo, hi = 0, n - 1  # the last node <= x
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if Tc[0, mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@jit
def _tan_series(d):
    """``tan d`` by its series, for ``|d| <= NEAR`` (error < 1e-16 of it)."""
    d2 = d * d
    p = 62.0 / 2835.0
    p = p * d2 + 17.0 / 315.0
    p = p * d2 + 2.0 / 15.0
    p = p * d2 + 1.0 / 3.0
    return d + d * d2 * p


@jit
def _tan_from(t0, d):
    """``tan(psi0 + d)`` from ``t0 = tan(psi0)``: the tangent addition with ``tan d``
    by :func:`_tan_series` for ``|d| <= NEAR``, else libm."""
    td = _tan_series(d) if abs(d) <= NEAR else math.tan(d)
    return (t0 + td) / (1.0 - t0 * td)


@jit
def _atan_near(u):
    """``atan(u)``: the series of :func:`_atan_small` for ``|u| <= NEAR``, else libm."""
    return _atan_small(u) if abs(u) <= NEAR else math.atan(u)


@inline
def _cam_along(kind, P, Tc, col):
    """The camera's along ratio ``a`` at ``col``."""
    if kind == CAM_LINEAR:
        return P[0]
    if kind == CAM_POLY:
        return _poly_at(P, 3 + int(P[1]), int(P[2]), col - P[0])
    i = _tab_segment(P, Tc, col)
    return _tan_from(Tc[8, i], (col - Tc[0, i]) * Tc[3, i])


@jit
def _dpoly_at(P, o, n, x):
    """``d/dx sum_k P[o + k] x^k``, k < n."""
    v = 0.0
    for k in range(n - 1, 0, -1):
        v = v * x + k * P[o + k]
    return v


@inline
def _cam_along_d(kind, P, Tc, col):
    """The camera's along ratio ``a`` at ``col`` and ``da/dcol`` there (one segment
    lookup for tabulated look angles)."""
    if kind == CAM_TAB:
        i = _tab_segment(P, Tc, col)
        a = _tan_from(Tc[8, i], (col - Tc[0, i]) * Tc[3, i])
        return a, Tc[3, i] * (1.0 + a * a)
    a = _cam_along(kind, P, Tc, col)
    return a, _cam_dalong(kind, P, Tc, col, a)


@jit
def _cam_dalong(kind, P, Tc, col, a):
    """``da/dcol`` of the camera's along ratio at ``col``, where it is ``a``."""
    if kind == CAM_LINEAR:
        return 0.0
    if kind == CAM_POLY:
        return _dpoly_at(P, 3 + int(P[1]), int(P[2]), col - P[0])
    return Tc[3, _tab_segment(P, Tc, col)] * (1.0 + a * a)


@jit
def _cam_dacross(kind, P, Tc, col, b):
    """``db/dcol`` of the camera's across ratio at ``col``, where it is ``b``."""
    if kind == CAM_LINEAR:
        return P[2]
    if kind == CAM_POLY:
        return _dpoly_at(P, 3, int(P[1]), col - P[0])
    return Tc[4, _tab_segment(P, Tc, col)] * (1.0 + b * b)


@jit
def _tab_col_guess(P, b):
    """Tabulated look angles: the column of the across ratio ``b`` by the cubic fitted
    over the detectors (``compiled_camera``'s ``P[4:10]``), the inverse's first guess."""
    u = (b - P[4]) * P[5]
    return ((P[9] * u + P[8]) * u + P[7]) * u + P[6]


@inline
def _cam_col(kind, P, Tc, b):
    """The column whose across-ratio is ``b`` (``col_of_across``)."""
    if kind == CAM_LINEAR:
        return (b - P[1]) / P[2]
    if kind == CAM_POLY:
        na = int(P[1])
        x = (b - P[3]) / P[4]
        higher = False
        for k in range(2, na):
            higher = higher or P[3 + k] != 0.0
        if higher:  # Newton from the linear term
            for _ in range(8):
                v = P[3 + na - 1]
                dv = 0.0
                for k in range(na - 2, -1, -1):
                    dv = dv * x + v
                    v = v * x + P[3 + k]
                step = (v - b) / dv
                x -= step
                if not abs(step) > 1e-10:
                    break
        return x + P[0]
    n = int(P[3])
    if P[0] > 0.0:  # evenly spaced: a fixed point from the fitted cubic (of the
        # tangents: psi_across - psi_i = atan((b - tan psi_i) / (1 + b tan psi_i)))
        x = _tab_col_guess(P, b)
        i = _tab_segment(P, Tc, x)
        for _ in range(4):
            t = Tc[9, i]
            x = Tc[0, i] + _atan_near((b - t) / (1.0 + b * t)) * Tc[10, i]
            j = _tab_segment(P, Tc, x)
            if j == i:
                return x
            i = j
    psi = math.atan(b)
    lo, hi = 0, n - 1  # the inverse's segment: the last node <= psi (clipped)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if Tc[5, mid] <= psi:
            lo = mid
        else:
            hi = mid
    return Tc[6, lo] + (psi - Tc[5, lo]) * Tc[7, lo]


_CAMERA = _t.void(_I, _IN1, _IN2, _IN1, _OUT, _OUT)


@jit
def _cam_tab_block(P, Tc, col, b0, m, out_a, out_b, o, w):
    """Tabulated look angles' ratios of the columns ``col[b0 : b0 + m]`` into
    ``out_a[o : o + m]``, ``out_b[o : o + m]`` in three passes: the segments and their
    nodes, the tangent additions by the series (no branch, vectorized), libm for the
    rare steps beyond NEAR (``w``: 5 scratch rows of ``m`` or more)."""
    for q in range(m):
        x = col[b0 + q]
        i = _tab_segment(P, Tc, x)
        dx = x - Tc[0, i]
        w[0, q] = dx * Tc[3, i]
        w[1, q] = dx * Tc[4, i]
        w[2, q] = Tc[8, i]
        w[3, q] = Tc[9, i]
    for q in range(m):
        da, db = w[0, q], w[1, q]
        ta, tb = _tan_series(da), _tan_series(db)
        t0, t1 = w[2, q], w[3, q]
        out_a[o + q] = (t0 + ta) / (1.0 - t0 * ta)
        out_b[o + q] = (t1 + tb) / (1.0 - t1 * tb)
        w[4, q] = 1.0 if (abs(da) <= NEAR) & (abs(db) <= NEAR) else 0.0
    for q in range(m):
        if not w[4, q] > 0.0:  # (also NaN columns: the same NaN either way)
            out_a[o + q] = _tan_from(w[2, q], w[0, q])
            out_b[o + q] = _tan_from(w[3, q], w[1, q])


@jit
def _cam_poly_block(P, col, b0, m, out_a, out_b, o, x):
    """Polynomial look angles' ratios of the columns ``col[b0 : b0 + m]`` into
    ``out_a[o : o + m]``, ``out_b[o : o + m]``: Horner's steps of :func:`_poly_at`,
    each a loop over the block (vectorized; ``x``: a scratch row of ``m`` or more)."""
    na, nb = int(P[1]), int(P[2])
    x0 = P[0]
    for q in range(m):
        x[q] = col[b0 + q] - x0
    for out, p0, nc in ((out_b, 3, na), (out_a, 3 + na, nb)):
        top = P[p0 + nc - 1] if nc > 0 else 0.0
        for q in range(m):
            out[o + q] = top
        for k in range(nc - 2, -1, -1):
            pk = P[p0 + k]
            for q in range(m):
                out[o + q] = out[o + q] * x[q] + pk


@jit
def _cam_block(kind, P, Tc, col, b0, m, out_a, out_b, o, w):
    """The camera's ratios ``(a, b)`` (``ratios``) of the columns ``col[b0 : b0 +
    m]`` into ``out_a[o : o + m]``, ``out_b[o : o + m]``, by kind
    (:func:`_cam_tab_block`, :func:`_cam_poly_block`; ``w``: 5 scratch rows of ``m``
    or more)."""
    if kind == CAM_TAB:
        _cam_tab_block(P, Tc, col, b0, m, out_a, out_b, o, w)
    elif kind == CAM_POLY:
        _cam_poly_block(P, col, b0, m, out_a, out_b, o, w[0])
    else:
        pa, pb0, pb1 = P[0], P[1], P[2]
        for q in range(m):
            out_a[o + q] = pa
            out_b[o + q] = pb0 + pb1 * col[b0 + q]


@_njit(_CAMERA)
def camera_ratios(kind, P, Tc, col, out_a, out_b):
    """The camera's ratios ``(a, b)`` of the columns ``col``: localize_product's
    camera block (:func:`_cam_block`) over blocks of BLOCK points (for the tests,
    which check it against the cameras)."""
    w = np.empty((5, BLOCK))
    n = col.size
    for b0 in range(0, n, BLOCK):
        _cam_block(kind, P, Tc, col, b0, min(BLOCK, n - b0), out_a, out_b, b0, w)


# -- ProductModel.localize on WGS 84, compiled (pbsensor/sensor/product_model.py) ---
_LOCALIZE_PRODUCT = _I(
    _IN1,  # r
    _IN1,  # c
    _IN1,  # h
    _I,  # kind
    _IN1,  # P
    _IN2,  # Tc
    _F,  # a_off
    _t.boolean,  # with_field
    _IN2I,  # mono
    _IN2,  # C
    _IN1,  # c0f
    _IN1,  # prm
    _IN1,  # box
    _t.boolean,  # raised
    _IN2,  # T
    _I,  # locator
    _F,  # lo
    _F,  # inv_step
    _I,  # n_cells
    _IN1I,  # lut
    _F,  # ustep
    _IN1,  # edges
    _IN1,  # inv_size
    _t.boolean,  # use_a
    _F,  # v0
    _F,  # v1
    _F,  # a_m
    _F,  # b_m
    _F,  # e2
    _IN1,  # ref
    _OUT,  # lon
    _OUT,  # lat
    _ST,  # st
)
#: the largest |column| the kernel takes (the general code takes the others): the
#: ratios then stay far from overflow, whatever the camera
COL_MAX = 1e9


@_njit(_LOCALIZE_PRODUCT)
def localize_product(
    r,
    c,
    h,
    kind,
    P,
    Tc,
    a_off,
    with_field,
    mono,
    C,
    c0f,
    prm,
    box,
    raised,
    T,
    locator,
    lo,
    inv_step,
    n_cells,
    lut,
    ustep,
    edges,
    inv_size,
    use_a,
    v0,
    v1,
    a_m,
    b_m,
    e2,
    ref,
    lon,
    lat,
    st,
):
    """:meth:`ProductModel.localize` on WGS 84, all of it for the points it takes:
    rows, columns, heights -> lon_deg, lat_deg, status; returns the number of FALLBACK
    points (the general code's).  Blocks of BLOCK points, in passes over the block (no
    array of the chunk but the inputs and outputs: the block's values stay in L1):

    - the camera's ratios ``(a, b)`` of the columns (``kind``, ``P``, ``Tc``: its
      ``compiled_camera``; a detector array as CAM_LINEAR), ``a - a_off`` (the
      along-ratio folded into the table's boresight);
    - ``with_field``: the correction field's offsets added (its plan ``mono``, ``C``,
      ``c0f``, ``prm``, :func:`_field_sums`, float32 like ``field_eval``), and with
      ``raised`` its height offset: the ray then meets the ellipsoid raised by ``h +
      dh``, that quadric alone (``box``: the field's, ``(r0, r1, c0, c1, h0, h1)``;
      the points outside it are FALLBACK);
    - the cells (``locator``: LOC_UNIFORM, ``lo``, ``inv_step``; LOC_NEAR, every edge
      of ``edges`` less than a step from the grid of ``lo`` and 1 / ``inv_step``, the
      grid's cell or a neighbour; LOC_LUT, the ``lut`` of ``ustep`` bins; the cells'
      ``inv_size``), the gathers of ``T``: the row table's S, E0 (the boresight, or
      with the camera's constant ratios), e_across, e_along; the ray ``S + u d``, ``d
      = E0 + A e_along + B e_across`` (``A`` only if ``use_a``);
    - the geometry without a branch (vectorized): the raised ellipsoid, or ``h``'s and
      WGS84Earth.intersect's closed-form height step with its second-order term;
      longitude and latitude by surface_lonlat_deg's relation ``tan(lat) = Z (N + h) /
      (U (N (1 - e^2) + h))`` (exact to < 1e-14 rad up to 120 km), the angles by the
      series about ``ref`` (as for :func:`localize_sphere`; the longitude's within
      WIDE, :func:`_turn` and :func:`_wide_from`, the division shared with N's);
    - the statuses, NaN for the failures.

    FALLBACK: rows outside the table or the valid rows ``[v0, v1]``, a column or
    height not finite (or |column| > COL_MAX, |h| > 12.5 km without the raised
    ellipsoid), points outside the field's box, rays it does not trust (grazing)."""
    n_fb = 0
    near = ref[6] > 0.0
    c0, s0, c1, s1 = ref[2], ref[3], ref[4], ref[5]
    nlut = lut.size
    inv_ustep = 1.0 / ustep
    k2 = -2.0 * (a_m - b_m) ** 2
    inv_a = 1.0 / a_m
    lon0, lat0 = ref[0], ref[1]
    w = np.empty((17, BLOCK))
    wc = np.empty((5, BLOCK))
    cells = np.empty(BLOCK, dtype=np.int64)
    setup = _field_setup(mono, C, BLOCK)
    acc = setup[9]
    no_box = np.array([-np.inf, np.inf, -np.inf, np.inf, -np.inf, np.inf])
    wa, wb, wh = w[14], w[15], w[16]  # (1-D views: the loops on them vectorize)
    n = r.size
    for b0 in range(0, n, BLOCK):
        m = min(BLOCK, n - b0)
        # the camera's ratios (and the field's offsets) of the block
        _cam_block(kind, P, Tc, c, b0, m, wa, wb, 0, wc)
        if with_field:
            _field_sums(r, c, h, b0, m, mono, prm, no_box, setup)
            f0, f1, f2 = acc[0], acc[1], acc[2]
            for q in range(m):
                wa[q] = (wa[q] - a_off) + (np.float64(f0[q]) + c0f[0])
                wb[q] = wb[q] + (np.float64(f1[q]) + c0f[1])
            if raised:
                for q in range(m):
                    wh[q] = h[b0 + q] + (np.float64(f2[q]) + c0f[2])
        else:
            for q in range(m):
                wa[q] -= a_off
        if not raised:
            for q in range(m):
                wh[q] = h[b0 + q]
        for q in range(m):  # the cells (apart from the gathers: their loads are then
            k = b0 + q  # independent, the memory serves several at once)
            rk = r[k]
            ck = c[k]
            hk = h[k]
            code = OK
            i, f = 0, 0.0
            if locator == LOC_UNIFORM:
                i, f = _cell(rk, lo, inv_step, n_cells)
                if i < 0:
                    i = 0
                    code = FB
            else:  # near-uniform: the cell of the mean step; else the lut's cell at
                # the row's bin; or the next one or the one before (the product by 1 /
                # ustep may round across the bin's start); no branch
                if locator == LOC_NEAR:
                    u = (rk - lo) * inv_step
                    inside = (u >= 0.0) & (u < n_cells + 1.0)  # (False for NaN)
                    i = min(int(u) if inside else 0, n_cells - 1)
                else:
                    u = (rk - lo) * inv_ustep
                    inside = (u >= 0.0) & (u < nlut)  # (False for NaN)
                    i = lut[int(u) if inside else 0]
                i += 1 if rk >= edges[i + 1] else 0  # (edges: n_cells + 1 of them)
                i -= 1 if (rk < edges[i]) & (i > 0) else 0
                inside = inside & (i < n_cells)
                i = i if inside else 0
                f = (rk - edges[i]) * inv_size[i]
                code = OK if inside else FB
            good = (rk >= v0) & (rk <= v1) & (abs(ck) <= COL_MAX)
            if with_field:  # (False for NaN)
                good = good & (rk >= box[0]) & (rk <= box[1]) & (ck >= box[2])
                good = good & (ck <= box[3]) & (hk >= box[4]) & (hk <= box[5])
            if not raised:
                good = good & (abs(hk) <= ONE_STEP_H_M)
            st[k] = code if good else FB
            cells[q] = i
            w[13, q] = f
        for q in range(m):  # the ray S + t d, point by point
            k = b0 + q
            i = cells[q]
            f = w[13, q]
            bk = wb[q]
            dx = _atp(T, E0_P, i, f)
            dy = _atp(T, E0_P + 1, i, f)
            dz = _atp(T, E0_P + 2, i, f)
            if use_a:
                ak = wa[q]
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
            w[12, q] = wh[q]  # (h itself when not raised)
        for q in range(m):  # the geometry, no branch, in w alone: vectorized
            # (5 divisions and 2 square roots a point, shared where they can be: the
            # rest by series, each exact to far below what its term needs)
            hk = w[11, q]
            hq = w[12, q]
            Sx, Sy, Sz = w[0, q], w[1, q], w[2, q]
            dx, dy, dz = w[3, q], w[4, q], w[5, q]
            # the ellipsoid (a + hq, b + hq) made the unit sphere (one division for
            # both inverses)
            ah = a_m + hq
            bh = b_m + hq
            iab = 1.0 / (ah * bh)
            ia = bh * iab
            ib = ah * iab
            px, py, pz = Sx * ia, Sy * ia, Sz * ib
            qx, qy, qz = dx * ia, dy * ia, dz * ib
            qa = qx * qx + qy * qy + qz * qz
            qb = px * qx + py * qy + pz * qz
            qc = px * px + py * py + pz * pz - 1.0
            disc = qb * qb - qa * qc
            t = qc / (math.sqrt(disc) - qb)  # the near root
            # onto the surface at geodetic height h (not raised; 0 at h = 0): one
            # Newton step -delta / (n.d) with its second-order term
            # (WGS84Earth._height_step_near).  The step is < 0.2 m / (n.d) up to
            # 12.5 km: its factors need ~1e-9 (relative), their series give < 4e-12:
            # |g|^2 = ia^2 (1 + x), x = w_z^2 kap, kap = (ib / ia)^2 - 1 (< 0.0068), so
            # 1 / |g| = (a + hq) (1 + x)^-1/2 and sin^2 = w_z^2 (1 + kap) / (1 + x); Pr =
            # a sqrt(1 - e^2 sin^2); delta / (n.d) = ... Pr / (den n.d), den = (Q + Pr)
            # (2 Pr^2 + h (Pr + Q)) (one division); the second-order term (itself
            # < 1e-7 m) with 1 / (Pr + h) to 1e-7
            # (none on the raised ellipsoid: the loop is then unswitched without it)
            step = 0.0
            w8 = 0.0
            if not raised:
                hs = hk
                wz = qz * t + pz
                wz2 = wz * wz
                rab = ah * ib
                kap = rab * rab - 1.0
                x = wz2 * kap
                isg = ah * (1.0 + x * (-0.5 + x * (0.375 + x * (-0.3125 + x * 0.2734375))))
                s2 = (wz2 + x) * (1.0 + x * (-1.0 + x * (1.0 + x * (-1.0 + x))))
                nd = (qb + t * qa) * isg
                y = e2 * s2
                Pr = a_m * (1.0 - y * (0.5 + y * (0.125 + y * (0.0625 + y * 0.0390625))))
                Q = a_m + (b_m - a_m) * s2
                dn_p = (Q + Pr) * (2.0 * Pr * Pr + hs * (Pr + Q))
                E = 1.0 / (dn_p * nd)
                step = -((1.0 - s2) * s2 * (k2 * hs) * Pr) * E
                z = (Pr - a_m + hs) * inv_a
                d2 = dx * dx + dy * dy + dz * dz
                curv = (d2 - nd * nd) * (inv_a * (1.0 - z + z * z)) * (dn_p * E) * (step * step)
                curv *= 0.5
                step -= curv
                w8 = curv * curv * d2
            t += step
            X = Sx + dx * t
            Y = Sy + dy * t
            Z = Sz + dz * t
            U2 = X * X + Y * Y
            U = math.sqrt(U2)
            # tan(phi0) U = Z ((a + h) / (b + h))^2 (1 / (b + h) from ib: h - hq is the
            # field's height offset, ~1e-6 of b), sin^2(phi0) = t0 / (U^2 + t0) and N =
            # a (1 - e^2 sin^2)^-1/2 by its series (< 3e-17); the division shared with
            # the longitude's series (u > 0 where it holds; the others take atan2 and
            # their N again in the last pass)
            dl = (hk - hq) * ib
            rr = (a_m + hk) * (ib * (1.0 - dl * (1.0 - dl * (1.0 - dl))))
            t0 = Z * rr * rr
            t0 *= t0
            ul, vl = _turn(Y, X, c0, s0)
            wsum = U2 + t0
            Dv = 1.0 / (wsum * ul)
            y = e2 * (t0 * ul * Dv)
            N = a_m * (
                1.0
                + y
                * (
                    0.5
                    + y
                    * (0.375 + y * (0.3125 + y * (0.2734375 + y * (0.24609375 + y * 0.2255859375))))
                )
            )
            lon_q, ok1 = _wide_from(ul, vl, vl * wsum * Dv, lon0)
            # (an offset of up to WIDE may cross the antimeridian: back into [-180, 180])
            lon_q -= 360.0 if lon_q > 180.0 else 0.0
            lon_q += 360.0 if lon_q < -180.0 else 0.0
            w[5, q] = lon_q
            w[10, q], ok2 = _series_angle(Z * (N + hk), U * (N * (1.0 - e2) + hk), lat0, c1, s1)
            w[0, q], w[1, q], w[2, q] = X, Y, Z
            w[6, q] = disc
            w[7, q] = t
            w[8, q] = w8
            w[9, q] = ok1 * ok2
        for q in range(m):  # statuses, NaN for the failures, atan2 off the series
            k = b0 + q
            code = st[k]
            if code == OK:
                if not w[6, q] >= 0.0:
                    code = MISSED
                elif not w[8, q] <= SECOND_ORDER_MAX_M2:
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
            else:  # (surface_lonlat_deg's relation, N directly)
                X, Y, Z = w[0, q], w[1, q], w[2, q]
                hk = h[k]
                U2 = X * X + Y * Y
                rr = (hk + a_m) / (hk + b_m)
                t0 = Z * rr * rr
                t0 *= t0
                N = a_m * math.sqrt((U2 + t0) / (U2 + (1.0 - e2) * t0))
                lon[k] = math.atan2(Y, X) * DEG
                lat[k] = math.atan2(Z * (N + hk), math.sqrt(U2) * (N * (1.0 - e2) + hk)) * DEG
    return n_fb


# -- ProductModel.project on WGS 84 ------------------------------------------------
#: the columns of the project selection of the row table (ProductModel._packed_project):
#: S, e_along, e_across, e_z, q_along, q_across, q_z (q = e . S), T_a, T_b; per cell the
#: C0 of the 17 columns, then C1, C2
NP = 17
SQ, XQ, YQ, ZQ, QXQ, QYQ, QZQ, TAQ, TBQ = 0, 3, 6, 9, 12, 13, 14, 15, 16


@jit
def _atq(T, c, i, f):
    o = T[i, 2 * NP + c] * f
    o += T[i, NP + c]
    o *= f
    return o + T[i, c]


@jit
def _locate(row, locator, lo, inv_step, lut, ustep, edges, inv_size, c_lo, c_hi):
    """The cell of ``row`` clipped to the cells ``c_lo .. c_hi`` and the fraction
    there (outside [0, 1] beyond the clipped cell); -1 for a NaN row.  ``locator``:
    LOC_UNIFORM, LOC_NEAR (``inv_step``: the inverse mean step; the grid's cell or a
    neighbour) or LOC_LUT (the lut's cell, or the next)."""
    if not math.isfinite(row):
        return -1, 0.0
    if locator == LOC_UNIFORM:
        u = (row - lo) * inv_step
        fi = min(max(math.floor(u), c_lo), c_hi)
        return int(fi), u - fi
    if locator == LOC_NEAR:
        i = int(min(max(math.floor((row - lo) * inv_step), 0.0), edges.size - 2.0))
    else:  # (the product by 1 / ustep may round across a bin's start: the cell before)
        i = lut[int(min(max(math.floor((row - lo) * (1.0 / ustep)), 0.0), lut.size - 1.0))]
    if i + 1 < edges.size and row >= edges[i + 1]:
        i += 1
    elif i > 0 and row < edges[i]:
        i -= 1
    i = min(max(i, c_lo), c_hi)
    return i, (row - edges[i]) * inv_size[i]


@jit
def _row_at(uniform, lo, step, edges, inv_size, i, f):
    if uniform:
        return lo + (i + f) * step
    return edges[i] + f / inv_size[i]


_GROUND = _t.void(
    _IN1, _IN1, _IN1, _F, _F, _IN1, _IN1, _OUT, _OUT, _OUT, _OUT, _OUT, _OUT, _OUT, _OUT
)


@jit
def _guess_cubic(p, o, x, y):
    """The first guess's cubic with coefficients ``p[o:o + 10]`` (the monomials 1, x,
    y, x^2, x y, y^2, x^3, x^2 y, x y^2, y^3: ``product_model._GUESS_TERMS``)."""
    cx = p[o + 3] + p[o + 6] * x + p[o + 7] * y
    cy = p[o + 5] + p[o + 8] * x + p[o + 9] * y
    return p[o] + x * (p[o + 1] + x * cx + p[o + 4] * y) + y * (p[o + 2] + y * cy)


@_njit(_GROUND)
def project_ground(lon, lat, h, a_m, e2, ref, p0, X, Y, Z, U0, U1, U2, row0, col0):
    """lon_deg, lat_deg, h -> the ECEF point ``(X, Y, Z)``, the ellipsoid's normal
    ``(U0, U1, U2)`` and the first guesses of the row and the column
    (``_InitialProjection.row_col``, its parameters ``p0`` from
    ``compiled_params``).  The sines and cosines by the series about ``ref`` (the
    longitude's within WIDE, :func:`_sin_cos_wide`), the points off them by libm; no
    branch in the main pass: vectorized."""
    n = lon.size
    near = ref[6] > 0.0
    lon_c, lat_c, h1, inv_dh = p0[0], p0[1], p0[2], p0[3]
    ok_r, ok_c = p0[4] > 0.0, p0[5] > 0.0
    for k in range(n):
        dp = (lat[k] - ref[1]) * RAD
        dl = (lon[k] - ref[0]) * RAD
        sd, cd = _sin_cos_small(dp)
        sp = ref[5] * cd + ref[4] * sd
        cp = ref[4] * cd - ref[5] * sd
        sd, cd = _sin_cos_wide(dl)
        sl = ref[3] * cd + ref[2] * sd
        cl = ref[2] * cd - ref[3] * sd
        ok = near & (abs(dp) <= NEAR) & (abs(dl) <= WIDE)
        sp = sp if ok else math.sin(lat[k] * RAD)
        cp = cp if ok else math.cos(lat[k] * RAD)
        sl = sl if ok else math.sin(lon[k] * RAD)
        cl = cl if ok else math.cos(lon[k] * RAD)
        N = a_m / math.sqrt(1.0 - e2 * sp * sp)
        rc = (N + h[k]) * cp
        X[k] = rc * cl
        Y[k] = rc * sl
        Z[k] = (N * (1.0 - e2) + h[k]) * sp
        U0[k] = cp * cl
        U1[k] = cp * sl
        U2[k] = sp
        x = lon[k] - lon_c
        x -= np.rint(x * (1.0 / 360.0)) * 360.0
        y = lat[k] - lat_c
        w = (h[k] - h1) * inv_dh
        # the cubics at h1 and their changes to h2, linear in w
        r1 = _guess_cubic(p0, 8, x, y)
        r2 = _guess_cubic(p0, 18, x, y)
        c1 = _guess_cubic(p0, 28, x, y)
        c2 = _guess_cubic(p0, 38, x, y)
        row0[k] = r1 + r2 * w if ok_r else p0[6]
        col0[k] = c1 + c2 * w if ok_c else p0[7]


@inline
def _root(
    Hx0,
    Hx1,
    Hx2,
    Hz0,
    Hz1,
    Hz2,
    Gy0,
    Gy1,
    Gy2,
    A,
    eps,
    use_off,
    ta_g,
    TA0,
    TA1,
    TA2,
    TB0,
    TB1,
    TB2,
    dbk,
):
    """The cell's root for the target along ratio ``A`` (with the offsets: ``T_a``
    taken as ``ta_g``, then one Newton step for its change to the root): ``(f1, inside,
    f, b, gz, df/da, db/da)``, ``f1`` the quadratic's raw root (``inside`` 1.0 when it
    lies in the cell, to ``eps``), ``f`` the fraction, ``b`` the across ratio less the
    offsets, ``gz`` the boresight component; no branch (it vectorizes)."""
    H0 = Hx0 - A * Hz0
    H1 = Hx1 - A * Hz1
    H2 = Hx2 - A * Hz2
    disc = H1 * H1 - 4.0 * H0 * H2
    qq = -0.5 * (H1 + math.copysign(math.sqrt(max(disc, 0.0)), H1))
    f1 = H0 / qq if disc >= 0.0 else -H0 / H1
    ins = 1.0 if (f1 >= -eps) & (f1 <= 1.0 + eps) else 0.0
    fl = min(max(f1, 0.0), 1.0)
    gz = (Hz2 * fl + Hz1) * fl + Hz0
    gzp = 2.0 * Hz2 * fl + Hz1
    gy = (Gy2 * fl + Gy1) * fl + Gy0
    gyp = 2.0 * Gy2 * fl + Gy1
    Hp = 2.0 * H2 * fl + H1
    if use_off:
        ta = (TA2 * fl + TA1) * fl + TA0
        tap = 2.0 * TA2 * fl + TA1
        tb = (TB2 * fl + TB1) * fl + TB0
        tbp = 2.0 * TB2 * fl + TB1
        kf = gz / (Hp - tap * gz)  # fraction per unit of DA
        df = (ta - ta_g) * kf  # T_a's change from ta_g to the root
        gz2 = gz + gzp * df
        b = (gy + gyp * df) / gz2 - (dbk + tb + tbp * df)
        kb = ((gyp * gz - gy * gzp) / (gz * gz) - tbp) * kf
        return f1, ins, fl + df, b, gz2, kf, kb
    kf = gz / Hp
    return f1, ins, fl, gy / gz, gz, kf, (gyp * gz - gy * gzp) / (gz * gz) * kf


@inline
def _curved_step(
    a1, dal1, g1, Hx0, Hx1, Hx2, Hz0, Hz1, Hz2, Gy0, Gy1, Gy2, A, f, size, a_c, col, b,
    kr, kb, dac, tol,
):  # fmt: skip
    """The curved line's Newton step without a new root: the along ratio at the
    step's column ``g1`` is ``a1`` (``da/dcol`` there ``dal1``), ``dA = a1 - a_c``
    from ``a_c`` (at the column the root was solved for), and the root (fraction
    ``f``, row) and the across ratio ``b`` follow it to second order (``kr``, ``kb``
    and ``f''``, ``b''`` in ``A`` on the cell's quadratic), the column by ``db /
    b'(col)`` (``dac``).  Taken (``ok`` 1.0) when the fixed point's error after it (as
    the loop estimates it) plus four times the third-order terms (by the ratio of the
    terms) are within ``tol / 2`` and the root stays in the cell: ``(ok, the row's
    change, col, b, f)``.  Without the offsets only (``A`` the along ratio itself); no
    branch (it vectorizes)."""
    dA = a1 - a_c
    H1 = Hx1 - A * Hz1
    H2 = Hx2 - A * Hz2
    iHp = 1.0 / (H1 + 2.0 * H2 * f)
    gz = (Hz2 * f + Hz1) * f + Hz0
    igz = 1.0 / gz
    gzp = 2.0 * Hz2 * f + Hz1
    gy = (Gy2 * f + Gy1) * f + Gy0
    gyp = 2.0 * Gy2 * f + Gy1
    fa = gz * iHp  # df/dA, and d2f/dA2 from G(A, f) = 0
    faa = 2.0 * (gzp - H2 * fa) * fa * iHp
    bf = (gyp * gz - gy * gzp) * igz * igz  # b = gy / gz: db/df, d2b/df2
    bff = (2.0 * (Gy2 * gz - gy * Hz2) * igz - 2.0 * gzp * bf) * igz
    baa = bff * fa * fa + bf * faa
    # to second order in dA (the second-order terms reach ~1e-5 px on a line bent by
    # a few mrad); the third-order ones estimated by the ratio of the terms, four-fold
    idac = 1.0 / dac
    h2 = 0.5 * dA * dA
    df = fa * dA + faa * h2
    db = kb * dA + baa * h2
    f1 = f + df
    col1 = col + db * idac
    e3 = 4.0 * h2 * max(abs(faa) * size, abs(baa * idac)) * abs(dA)
    e3 *= max(abs(2.0 * (gzp - H2 * fa) * iHp), abs(baa / kb))  # |f''/f'|, |b''/b'|
    gp1 = dal1 * kb * idac
    err = max(abs(gp1), abs(kr * dal1)) * abs(col1 - g1) / abs(1.0 - gp1)
    fs = f1 * size  # (the root in the cell, to tol)
    ok = (err + e3 <= 0.5 * tol) & (fs >= -tol) & (fs <= size + tol)
    return 1.0 if ok else 0.0, df * size, col1, b + db, min(max(f1, 0.0), 1.0)


#: points per block of the project_wgs84 kernels (their 31 + 7 scratch rows stay in L1)
PBLOCK = 128
_OK_F = float(OK)
_FB_F = float(FB)

_IN2A = _t.Array(_t.float64, 2, "A", readonly=True)
_OUT2A = _t.Array(_t.float64, 2, "A")
_PROJECT_WGS84 = _I(
    _IN2A,  # G: X, Y, Z and the normal U0, U1, U2 (project_ground), (6, n)
    _IN1,  # row guesses
    _IN1,  # column guesses
    _IN1,  # DA
    _IN1,  # DB
    _t.boolean,  # use the offsets (DA, DB, T_a, T_b)
    _IN2,  # T (n_cells, 3 NP)
    _I,  # locator (LOC_UNIFORM, LOC_NEAR, LOC_LUT)
    _F,  # lo
    _F,  # step (uniform; the mean step when near-uniform)
    _IN1I,  # lut
    _F,  # ustep
    _IN1,  # edges
    _IN1,  # inv_size
    _I,  # c_lo
    _I,  # c_hi
    _I,  # camera kind
    _IN1,  # P
    _IN2,  # Tc
    _t.boolean,  # the along ratio varies with the column
    _F,  # s_move
    _F,  # tol_px
    _I,  # max_iter
    _OUT,  # rows
    _OUT,  # columns
    _ST,
    _OUT2A,  # use_off: rows per unit of DA, across ratio b, b per unit of DA, room (4, n)
)


@inline
def _project_body(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """The body of the project_wgs84 kernels (:func:`project_wgs84_linear`), ``kind``
    and ``curved`` constants."""
    n_fb = 0
    inv_step = 1.0 / step if locator != LOC_LUT else 1.0
    tol = 1e-3 * tol_px
    a_const = _cam_along(kind, P, Tc, 0.0)  # (a straight line's)
    w = np.empty((31, PBLOCK))
    idx = np.empty(PBLOCK, dtype=np.int64)
    cells = np.empty(PBLOCK, dtype=np.int64)
    gr = np.empty(PBLOCK)
    gc = np.empty(PBLOCK)
    ac = np.empty(PBLOCK)
    segs = np.empty(PBLOCK, dtype=np.int64)
    tw = np.empty((3, PBLOCK))
    cw = np.empty((3 if curved else 1, PBLOCK))  # the guess's along ratio: its node
    pre = curved and not use_off  # the curved line's first step: in passes of its own
    cs = np.empty((11 if pre else 1, PBLOCK))
    n = rg.size
    for b0 in range(0, n, PBLOCK):
        todo = min(PBLOCK, n - b0)
        for q in range(todo):
            idx[q] = b0 + q
            gr[q] = rg[b0 + q]
            gc[q] = cg[b0 + q]
        for _ in range(max_iter):
            if todo == 0:
                break
            for q in range(todo):  # the cells (apart: the next loop's loads are then
                k = idx[q]  # independent, the memory serves several at once)
                i, f = _locate(
                    gr[q], locator, lo, inv_step, lut, ustep, edges, inv_size, c_lo, c_hi
                )
                code = _OK_F
                if i < 0 or not (
                    math.isfinite(G[0, k] + G[1, k] + G[2, k]) and math.isfinite(gc[q])
                ):
                    i, f, code = c_lo, 0.0, _FB_F
                cells[q] = i
                w[20, q] = code
                w[21, q] = min(max(f, 0.0), 1.0)
            for q in range(todo):  # the cell's coefficients, point by point
                k = idx[q]
                i = cells[q]
                X, Y, Z = G[0, k], G[1, k], G[2, k]
                fc = w[21, q]
                for j in range(3):
                    o = j * NP
                    w[j, q] = (
                        T[i, o + XQ] * X
                        + T[i, o + XQ + 1] * Y
                        + T[i, o + XQ + 2] * Z
                        - T[i, o + QXQ]
                    )
                    w[3 + j, q] = (
                        T[i, o + ZQ] * X
                        + T[i, o + ZQ + 1] * Y
                        + T[i, o + ZQ + 2] * Z
                        - T[i, o + QZQ]
                    )
                    w[6 + j, q] = (
                        T[i, o + YQ] * X
                        + T[i, o + YQ + 1] * Y
                        + T[i, o + YQ + 2] * Z
                        - T[i, o + QYQ]
                    )
                a = a_const
                if curved:  # the along ratio at the guess: its node here, the
                    # tangent in the roots' pass (libm here where the series fails)
                    a = 0.0
                    if kind == CAM_TAB:
                        j = _tab_segment(P, Tc, gc[q])
                        d = (gc[q] - Tc[0, j]) * Tc[3, j]
                        t0 = Tc[8, j]
                        if not abs(d) <= NEAR:
                            t0, d = _cam_along(kind, P, Tc, gc[q]), 0.0
                        cw[0, q], cw[1, q], cw[2, q] = t0, d, Tc[3, j]
                    else:
                        a_g = _cam_along(kind, P, Tc, gc[q])
                        cw[0, q], cw[1, q] = a_g, 0.0
                        cw[2, q] = _cam_dalong(kind, P, Tc, gc[q], a_g)
                if use_off:
                    for j in range(3):
                        w[10 + j, q] = T[i, j * NP + TAQ]
                        w[13 + j, q] = T[i, j * NP + TBQ]
                    ta = (w[12, q] * fc + w[11, q]) * fc + w[10, q]
                    w[9, q] = ta
                    w[22, q] = DB[k]
                    a += DA[k] + ta
                w[19, q] = a
                w[16, q] = (
                    (X - T[i, SQ]) * G[3, k]
                    + (Y - T[i, SQ + 1]) * G[4, k]
                    + (Z - T[i, SQ + 2]) * G[5, k]
                )
                if locator == LOC_UNIFORM:
                    w[17, q] = step
                    w[18, q] = lo + i * step
                else:
                    w[17, q] = 1.0 / inv_size[i]
                    w[18, q] = edges[i]
            for q in range(todo):  # the roots: no branch, vectorized
                if curved:
                    td, t0 = _tan_series(cw[1, q]), cw[0, q]
                    a = (t0 + td) / (1.0 - t0 * td)
                    ac[q] = a
                    w[19, q] += a
                    if kind == CAM_TAB:  # a'(col) there
                        cw[2, q] *= 1.0 + a * a
                f1, ins, f2, b, gz, kf, kb = _root(
                    w[0, q], w[1, q], w[2, q], w[3, q], w[4, q], w[5, q], w[6, q], w[7, q],
                    w[8, q], w[19, q], tol / w[17, q], use_off, w[9, q], w[10, q], w[11, q],
                    w[12, q], w[13, q], w[14, q], w[15, q], w[22, q],
                )  # fmt: skip
                size = w[17, q]
                w[23, q] = f1
                w[24, q] = w[18, q] + f2 * size
                w[25, q] = b
                w[26, q] = gz
                w[27, q] = kf * size
                w[28, q] = kb
                w[29, q] = min(f2, 1.0 - f2) * size
                w[30, q] = ins
            tab_even = kind == CAM_TAB and P[0] > 0.0
            if tab_even:  # the columns of tabulated look angles: apart, in two passes
                for q in range(todo):  # the segment of the inverse's first guess
                    bq = w[25, q]  # (:func:`_cam_col`) and its nodes
                    j = _tab_segment(P, Tc, _tab_col_guess(P, bq))
                    segs[q] = j
                    tw[0, q] = Tc[0, j]
                    tw[1, q] = Tc[9, j]
                    tw[2, q] = Tc[10, j]
                for q in range(todo):  # the column there: no branch, vectorized
                    bq, t = w[25, q], tw[1, q]
                    d = (bq - t) / (1.0 + bq * t)
                    tw[0, q] += _atan_small(d) * tw[2, q]
                    tw[1, q] = 1.0 if abs(d) <= NEAR else 0.0
            if pre:
                for q in range(todo):  # the column, the step's column g1 and a's node
                    b = w[25, q]  # there (as the gathers' for the guess)
                    col = gc[q]
                    dac = 1.0
                    if w[20, q] == _OK_F and w[30, q] > 0.0:
                        if tab_even and tw[1, q] > 0.0 and _tab_segment(P, Tc, tw[0, q]) == segs[q]:
                            col = tw[0, q]  # (what _cam_col's first step gives)
                            dac = Tc[4, segs[q]] * (1.0 + b * b)  # (_cam_dacross there)
                        else:
                            col = _cam_col(kind, P, Tc, b)
                            dac = _cam_dacross(kind, P, Tc, col, b)
                    gcur = gc[q]
                    gp = cw[2, q] * w[28, q] / dac
                    g1 = gcur + (col - gcur) / (1.0 - gp)
                    cs[0, q], cs[1, q], cs[2, q] = col, dac, g1
                    if kind == CAM_TAB:
                        j = _tab_segment(P, Tc, g1)
                        d = (g1 - Tc[0, j]) * Tc[3, j]
                        t0 = Tc[8, j]
                        if not abs(d) <= NEAR:
                            t0, d = _cam_along(kind, P, Tc, g1), 0.0
                        cs[3, q], cs[4, q], cs[5, q] = t0, d, Tc[3, j]
                    else:
                        a1, dal1 = _cam_along_d(kind, P, Tc, g1)
                        cs[3, q], cs[4, q], cs[5, q] = a1, 0.0, dal1
                for q in range(todo):  # the step: no branch, vectorized
                    td, t0 = _tan_series(cs[4, q]), cs[3, q]
                    a1 = (t0 + td) / (1.0 - t0 * td)
                    dal1 = cs[5, q] * (1.0 + a1 * a1) if kind == CAM_TAB else cs[5, q]
                    size = w[17, q]
                    ok_l, dr1, col1, b1, f_1 = _curved_step(
                        a1, dal1, cs[2, q], w[0, q], w[1, q], w[2, q], w[3, q], w[4, q],
                        w[5, q], w[6, q], w[7, q], w[8, q], w[19, q],
                        (w[24, q] - w[18, q]) / size, size, ac[q], cs[0, q], w[25, q],
                        w[27, q], w[28, q], cs[1, q], tol,
                    )  # fmt: skip
                    cs[6, q], cs[7, q], cs[8, q], cs[9, q], cs[10, q] = ok_l, dr1, col1, b1, f_1
            nt = 0
            for q in range(todo):  # statuses; the points to go round again
                k = idx[q]
                i = cells[q]
                code = int(w[20, q])
                row = w[24, q]
                size = w[17, q]
                f1 = w[23, q]
                ins = w[30, q]
                b, gz, kb = w[25, q], w[26, q], w[28, q]
                kr, room_q = w[27, q], w[29, q]
                col = 0.0
                if code == OK and ins > 0.0:
                    dac = 0.0
                    if pre:  # (its passes')
                        col, dac = cs[0, q], cs[1, q]
                    elif tab_even and tw[1, q] > 0.0 and _tab_segment(P, Tc, tw[0, q]) == segs[q]:
                        col = tw[0, q]  # (what _cam_col's first step gives and returns)
                        dac = Tc[4, segs[q]] * (1.0 + b * b)  # (_cam_dacross there)
                    else:
                        col = _cam_col(kind, P, Tc, b)
                        if curved:
                            dac = _cam_dacross(kind, P, Tc, col, b)
                    if curved:
                        # a curved line: the along ratio at the column, a fixed point
                        # col = g(col) solved by Newton, g' = a'(col) db/da / b'(col), on
                        # the cell's quadratic (no new gathers while it stays there)
                        gcur = gc[q]
                        ta = w[9, q]
                        a_c = ac[q]  # (the gathers' along ratio at gcur)
                        done = False
                        first = pre
                        dal = cw[2, q]  # (the gathers' a'(gcur))
                        for it in range(max_iter):
                            if it > 0:
                                dal = _cam_dalong(kind, P, Tc, gcur, a_c)
                                dac = _cam_dacross(kind, P, Tc, col, b)
                            gp = dal * kb / dac
                            # the errors of the column and of the row, from the
                            # column's last move: g' / (1 - g') and dr/da a' / (1 - g')
                            # times it
                            move = abs(col - gcur) / abs(1.0 - gp)
                            if max(abs(gp), abs(kr * dal)) * move <= tol:
                                done = True
                                break
                            if first:  # the first step, second order in the along
                                first = False  # ratio (its passes')
                                if cs[6, q] > 0.0:
                                    row, col, b, gcur = (
                                        row + cs[7, q],
                                        cs[8, q],
                                        cs[9, q],
                                        cs[2, q],
                                    )
                                    f_1 = cs[10, q]
                                    room_q = min(f_1, 1.0 - f_1) * size
                                    done = True
                                    break
                            gcur += (col - gcur) / (1.0 - gp)
                            a_c = _cam_along(kind, P, Tc, gcur)
                            A = a_c
                            if use_off:
                                fc = min(max((row - w[18, q]) / size, 0.0), 1.0)
                                ta = (w[12, q] * fc + w[11, q]) * fc + w[10, q]
                                A += DA[k] + ta
                            f1, ins, f2, b, gz, kf, kb = _root(
                                w[0, q], w[1, q], w[2, q], w[3, q], w[4, q], w[5, q],
                                w[6, q], w[7, q], w[8, q], A, tol / size, use_off, ta,
                                w[10, q], w[11, q], w[12, q], w[13, q], w[14, q], w[15, q],
                                w[22, q],
                            )  # fmt: skip
                            row = w[18, q] + f2 * size
                            kr = kf * size
                            room_q = min(f2, 1.0 - f2) * size
                            if ins == 0.0:
                                break
                            col = _cam_col(kind, P, Tc, b)
                        if ins > 0.0 and not done:
                            code = FB
                        gc[q] = gcur  # (the column of a point going round again)
                if code == OK and ins == 0.0:  # the root lies in another cell
                    code = FB
                    if math.isfinite(f1):
                        r1 = _row_at(locator == LOC_UNIFORM, lo, step, edges, inv_size, i, f1)
                        j, _f = _locate(
                            r1, locator, lo, inv_step, lut, ustep, edges, inv_size, c_lo, c_hi
                        )
                        if j != i and j >= 0:
                            idx[nt], gr[nt], gc[nt] = k, r1, gc[q]
                            nt += 1
                            continue
                elif code == OK:
                    facing = w[16, q]
                    if not abs(facing) > s_move:  # S at the row itself
                        f = (row - w[18, q]) / size
                        facing = (
                            (G[0, k] - _atq(T, SQ, i, f)) * G[3, k]
                            + (G[1, k] - _atq(T, SQ + 1, i, f)) * G[4, k]
                            + (G[2, k] - _atq(T, SQ + 2, i, f)) * G[5, k]
                        )
                    # the ray must reach X from the camera's side: boresight component
                    # > 0, and enter the surface at X (not leave it on the far side)
                    if not gz > 0.0:
                        code = BEHIND
                    elif facing > 0.0:
                        code = OCCLUDED
                    row_out[k] = row
                    col_out[k] = col
                    if use_off:
                        K[0, k] = kr
                        K[1, k] = b
                        K[2, k] = kb
                        K[3, k] = room_q
                st[k] = code
                if code == FB:
                    n_fb += 1
            todo = nt
        for q in range(todo):
            st[idx[q]] = FB
            n_fb += 1
    return n_fb


@_njit(_PROJECT_WGS84)
def project_wgs84_linear(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """:meth:`ProductModel._project_fast` compiled: the ground points and their
    normals ``G`` (:func:`project_ground`), first guesses ``rg``, ``cg`` -> row,
    column, status; returns the number of FALLBACK points.

    In the cell of the guess, ``X`` lies in the view of the camera where ``e_along .
    (X - S) = a (e_z . (X - S))``: a quadratic in the fraction ``f`` whose root
    nearest ``-H0 / H1`` gives the row, the column from the across ratio ``b = e_across
    . (X - S) / e_z . (X - S)``.  The target ``a`` is the camera's (at the column guess
    for a curved line) plus, ``use_off``, the offsets ``DA + T_a(row)``, and ``b`` less
    ``DB + T_b(row)``; ``T_a`` taken at the guess, then one Newton step for its change
    to the root.  With the offsets, ``K`` receives the derivative of the row with
    ``DA``, ``b``, its derivative with ``DA`` and the room (rows) to the cell's edges,
    for :func:`project_update`.

    Blocks of PBLOCK points in three passes: the row table's coefficients (point by
    point), the roots without a branch (vectorized), then the statuses; the points
    whose root lies in another cell, or (curved) whose column moved, go round again
    from there, at most ``max_iter`` times, then FALLBACK (the general path).  The
    facing test (the ray enters the surface at X) takes S at the cell's start unless
    that is within ``s_move`` (m) of 0."""
    return _project_body(
        G,
        rg,
        cg,
        DA,
        DB,
        use_off,
        T,
        locator,
        lo,
        step,
        lut,
        ustep,
        edges,
        inv_size,
        c_lo,
        c_hi,
        CAM_LINEAR,
        P,
        Tc,
        False,
        s_move,
        tol_px,
        max_iter,
        row_out,
        col_out,
        st,
        K,
    )


@_njit(_PROJECT_WGS84)
def project_wgs84_poly(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """:func:`project_wgs84_linear` for polynomial look angles, a straight line."""
    return _project_body(
        G,
        rg,
        cg,
        DA,
        DB,
        use_off,
        T,
        locator,
        lo,
        step,
        lut,
        ustep,
        edges,
        inv_size,
        c_lo,
        c_hi,
        CAM_POLY,
        P,
        Tc,
        False,
        s_move,
        tol_px,
        max_iter,
        row_out,
        col_out,
        st,
        K,
    )


@_njit(_PROJECT_WGS84)
def project_wgs84_poly_curved(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """:func:`project_wgs84_linear` for polynomial look angles, a curved line."""
    return _project_body(
        G,
        rg,
        cg,
        DA,
        DB,
        use_off,
        T,
        locator,
        lo,
        step,
        lut,
        ustep,
        edges,
        inv_size,
        c_lo,
        c_hi,
        CAM_POLY,
        P,
        Tc,
        True,
        s_move,
        tol_px,
        max_iter,
        row_out,
        col_out,
        st,
        K,
    )


@_njit(_PROJECT_WGS84)
def project_wgs84_tab(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """:func:`project_wgs84_linear` for tabulated look angles, a straight line."""
    return _project_body(
        G,
        rg,
        cg,
        DA,
        DB,
        use_off,
        T,
        locator,
        lo,
        step,
        lut,
        ustep,
        edges,
        inv_size,
        c_lo,
        c_hi,
        CAM_TAB,
        P,
        Tc,
        False,
        s_move,
        tol_px,
        max_iter,
        row_out,
        col_out,
        st,
        K,
    )


@_njit(_PROJECT_WGS84)
def project_wgs84_tab_curved(
    G,
    rg,
    cg,
    DA,
    DB,
    use_off,
    T,
    locator,
    lo,
    step,
    lut,
    ustep,
    edges,
    inv_size,
    c_lo,
    c_hi,
    kind,
    P,
    Tc,
    curved,
    s_move,
    tol_px,
    max_iter,
    row_out,
    col_out,
    st,
    K,
):
    """:func:`project_wgs84_linear` for tabulated look angles, a curved line."""
    return _project_body(
        G,
        rg,
        cg,
        DA,
        DB,
        use_off,
        T,
        locator,
        lo,
        step,
        lut,
        ustep,
        edges,
        inv_size,
        c_lo,
        c_hi,
        CAM_TAB,
        P,
        Tc,
        True,
        s_move,
        tol_px,
        max_iter,
        row_out,
        col_out,
        st,
        K,
    )


_UPDATE = _I(
    _OUT,
    _OUT,
    _ST,
    _IN2A,
    _IN1,
    _IN1,
    _IN1,
    _IN1,
    _I,
    _IN1,
    _IN2,
    _IN1,
    _IN1,
    _F,
    _F,
    _t.boolean,
)


@inline
def project_update(row, col, st, K, dA1, dB1, dA2, dB2, kind, P, Tc, box, h, slope, tol_px, curved):
    """The second pass of the corrected projection: the offsets ``(dA2, dB2)`` taken
    where :func:`project_wgs84_linear` put the point with ``(dA1, dB1)`` move it by their
    change times its derivatives there (the change is ~1e-9 rad: the linearisation's
    error is ~1e-15 px); FALLBACK where it would leave the cell, where ``slope`` (px
    per px: the offsets' change as the point moves) times the move is ``>= 0.1
    tol_px`` (a third pass would still move it), or outside the field's ``box``.
    Returns the number of FALLBACK points."""
    n_fb = 0
    lim = 0.1 * tol_px
    for k in range(row.size):
        if st[k] != OK:
            n_fb += st[k] == FB
            continue
        dA = dA2[k] - dA1[k]
        dB = dB2[k] - dB1[k]
        dr = K[0, k] * dA
        c = _cam_col(kind, P, Tc, K[1, k] - dB + K[2, k] * dA)
        if curved:  # the along ratio changes with the column: as much again in DA
            a1 = _cam_along(kind, P, Tc, col[k])
            for _ in range(3):
                dAe = dA + (_cam_along(kind, P, Tc, c) - a1)
                dr = K[0, k] * dAe
                c = _cam_col(kind, P, Tc, K[1, k] - dB + K[2, k] * dAe)
        r = row[k] + dr
        hk = h[k]
        if not (
            abs(dr) <= K[3, k]
            and slope * (abs(dr) + abs(c - col[k])) < lim
            and r >= box[0]
            and r <= box[1]
            and c >= box[2]
            and c <= box[3]
            and hk >= box[4]
            and hk <= box[5]
        ):
            st[k] = FB
            n_fb += 1
            continue
        row[k] = r
        col[k] = c
    return n_fb


@_njit(_UPDATE)
def project_update_linear(
    row, col, st, K, dA1, dB1, dA2, dB2, kind, P, Tc, box, h, slope, tol_px, curved
):
    """:func:`project_update` for the detector arrays (``kind`` a constant, as for
    :func:`project_wgs84_linear`)."""
    return project_update(
        row, col, st, K, dA1, dB1, dA2, dB2, CAM_LINEAR, P, Tc, box, h, slope,
        tol_px, curved,
    )  # fmt: skip


@_njit(_UPDATE)
def project_update_poly(
    row, col, st, K, dA1, dB1, dA2, dB2, kind, P, Tc, box, h, slope, tol_px, curved
):
    """:func:`project_update` for the polynomial look angles."""
    return project_update(
        row, col, st, K, dA1, dB1, dA2, dB2, CAM_POLY, P, Tc, box, h, slope,
        tol_px, curved,
    )  # fmt: skip


@_njit(_UPDATE)
def project_update_tab(
    row, col, st, K, dA1, dB1, dA2, dB2, kind, P, Tc, box, h, slope, tol_px, curved
):
    """:func:`project_update` for the tabulated look angles."""
    return project_update(
        row, col, st, K, dA1, dB1, dA2, dB2, CAM_TAB, P, Tc, box, h, slope,
        tol_px, curved,
    )  # fmt: skip


#: the kernels of each camera kind (and line: curved or not; a constant in each, so the
#: compiler drops the code the others need) for ProductModel._project_compiled
PROJECT_WGS84 = {
    (CAM_LINEAR, False): project_wgs84_linear,
    (CAM_POLY, False): project_wgs84_poly,
    (CAM_POLY, True): project_wgs84_poly_curved,
    (CAM_TAB, False): project_wgs84_tab,
    (CAM_TAB, True): project_wgs84_tab_curved,
}
PROJECT_UPDATE = (project_update_linear, project_update_poly, project_update_tab)
