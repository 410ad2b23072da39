"""Refine a vendor RPC with ground control points (Grodecki & Dial 2003).

The vendor RPC's ground->image function ``f`` is corrected in image space::

    row_true = row_f + a0 [+ a1 * row_f + a2 * col_f]
    col_true = col_f + b0 [+ b1 * row_f + b2 * col_f]

(``shift``: a0, b0 only; ``affine``: all six), estimated by least squares from GCPs.
The corrected model is then refitted as a new RPC00B on a terrain-independent grid
(image grid × height layers over HEIGHT_OFF ± HEIGHT_SCALE), so the correction lives
inside the coefficients and any RPC reader (GDAL, QGIS) uses it.

Outliers: the rule of the attitude refinement (:mod:`pbsensor.refine.core`, the
``noise`` rule's post-fit test).  While the fit is redundant enough to tell an outlier
from the others (at least two more GCPs than parameters), the GCP with the largest
externally studentised residual is rejected when it exceeds ``k_post`` (4) sigmas,
sigma being the larger of the stated GCP accuracy ``gcp_sigma_px`` and the spread of
the *other* GCPs' residuals (so that an error shared by all does not reject them); at
most 20 % of the GCPs (at least one).  A GCP still beyond ``k_post`` once that budget is
spent, or an RMS after the correction more than 10 times what the stated accuracy
explains (too many outliers for the rule, which then sees a large spread of all GCPs),
means that no consistent set remains: an error.  The report lists every rejected GCP
with its reason, and warns when the RMS after the correction is more than 3 times what
the stated accuracy explains.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ..errors import GcpError
from ..geodesy.lon import wrap_lon_deg
from ..geodesy.wgs84 import WGS84Earth
from ..gis.rpc_fit import FitReport, check_rpc, fit_rpc
from ..sensor.rpc import RPC

__all__ = ["MODELS", "CorrectedRPC", "RefineReport", "refine_rpc", "MARGIN", "K_POST"]

#: rejection threshold (sigmas) of the externally studentised residual, as in core
K_POST = 4.0
#: most GCPs the rejection may remove (fraction; at least one)
REJECT_BUDGET = 0.2
#: the RMS after correction warns beyond this many times sigma * sqrt(2) (row and col)
RMS_WARN_FACTOR = 3.0
#: ... and is an error (no consistent set of GCPs) beyond this many times
RMS_ERROR_FACTOR = 10.0

MODELS = ("shift", "affine")


@dataclass(frozen=True)
class CorrectedRPC:
    """A vendor RPC followed by an image-space affine correction (row/col, px).

    ``A = [[a1, a2], [b1, b2]]`` and ``t = (a0, b0)``:
    ``(row, col)_true = (row, col)_rpc + t + A (row, col)_rpc``.
    """

    rpc: RPC
    t: Tuple[float, float]
    A: Tuple[Tuple[float, float], Tuple[float, float]]

    @property
    def n_rows(self):
        return self.rpc.extent_rows

    @property
    def n_cols(self):
        return self.rpc.extent_cols

    @property
    def height_off(self):
        return self.rpc.height_off

    @property
    def sensor(self):
        return self.rpc.sensor

    def project(self, lon_deg, lat_deg, h=0.0, *, return_status=False, errcheck=False):
        r, c, st = self.rpc.project(lon_deg, lat_deg, h, return_status=True, errcheck=errcheck)
        A = self.A
        rt = r + self.t[0] + A[0][0] * r + A[0][1] * c
        ct = c + self.t[1] + A[1][0] * r + A[1][1] * c
        return (rt, ct, st) if return_status else (rt, ct)

    def localize(self, row, col, h=0.0, *, return_status=False, errcheck=False):
        A = self.A
        m00, m01, m10, m11 = 1 + A[0][0], A[0][1], A[1][0], 1 + A[1][1]
        det = m00 * m11 - m01 * m10
        y0 = np.asarray(row, float) - self.t[0]
        y1 = np.asarray(col, float) - self.t[1]
        r = (m11 * y0 - m01 * y1) / det
        c = (-m10 * y0 + m00 * y1) / det
        return self.rpc.localize(r, c, h, return_status=return_status, errcheck=errcheck)


@dataclass(frozen=True)
class RefineReport:
    """GCP residuals before/after the correction, its parameters and the refit error."""

    model: str
    ids: Tuple[str, ...]
    before_px: np.ndarray  # (n, 2) row, col residuals: measured - RPC
    after_px: np.ndarray  # (n, 2) measured - corrected
    after_refit_px: np.ndarray  # (n, 2) measured - refitted RPC
    params: dict
    refit: FitReport
    used: np.ndarray = None  # (n,) bool: kept by the outlier rule
    rejected: Tuple[Tuple[str, str], ...] = ()  # (id, reason)
    warnings: Tuple[str, ...] = ()
    gcp_sigma_px: float = 1.0

    def _used(self):
        return np.ones(len(self.ids), bool) if self.used is None else np.asarray(self.used)

    @staticmethod
    def _rms(e):
        return float(np.sqrt(np.mean(np.sum(e**2, axis=1)))) if e.size else float("nan")

    def to_dict(self) -> dict:
        return {
            "model": self.model,
            "params": self.params,
            "gcps": [
                {
                    "id": i,
                    "before_row_px": float(b[0]),
                    "before_col_px": float(b[1]),
                    "after_row_px": float(a[0]),
                    "after_col_px": float(a[1]),
                    "refit_row_px": float(f[0]),
                    "refit_col_px": float(f[1]),
                    "used": bool(u),
                }
                for i, b, a, f, u in zip(
                    self.ids, self.before_px, self.after_px, self.after_refit_px, self._used()
                )
            ],
            "rms_before_px": self._rms(self.before_px[self._used()]),
            "rms_after_px": self._rms(self.after_px[self._used()]),
            "rms_after_refit_px": self._rms(self.after_refit_px[self._used()]),
            "refit": self.refit.to_dict(),
            "gcp_sigma_px": self.gcp_sigma_px,
            "rejected": [{"id": i, "reason": r} for i, r in self.rejected],
            "warnings": list(self.warnings),
        }

    def __str__(self) -> str:
        used = self._used()
        lines = [
            f"RPC bias correction ({self.model}, Grodecki & Dial 2003) from "
            f"{int(used.sum())} GCPs"
            + (f" ({len(self.rejected)} rejected)" if self.rejected else ""),
            "  " + ", ".join(f"{k} = {v:.6g}" for k, v in self.params.items()),
            f"  {'id':>10} {'before row':>11} {'before col':>11} {'after row':>10} "
            f"{'after col':>10}",
        ]
        why = dict(self.rejected)
        for i, b, a in zip(self.ids, self.before_px, self.after_refit_px):
            note = f"  rejected: {why[i]}" if i in why else ""
            lines.append(
                f"  {str(i):>10} {b[0]:11.4f} {b[1]:11.4f} {a[0]:10.4f} {a[1]:10.4f}{note}"
            )
        lines.append(
            f"  RMS (px, GCPs used): before {self._rms(self.before_px[used]):.4f}, after "
            f"{self._rms(self.after_px[used]):.4f}, new RPC "
            f"{self._rms(self.after_refit_px[used]):.4f}"
        )
        lines.append(
            f"  new RPC vs corrected model: max {self.refit.g2i_max_px:.2e} px "
            f"(ground->image), {self.refit.i2g_max_px:.2e} px (image->ground)"
        )
        return "\n".join(lines)


def refine_rpc(
    rpc: RPC,
    row,
    col,
    lon_deg,
    lat_deg,
    h,
    model: str = "shift",
    *,
    ids=None,
    path=None,
    gcp_sigma_px: float = 1.0,
    k_post: float = K_POST,
) -> Tuple[RPC, RefineReport]:
    """Estimate an image-space bias correction of ``rpc`` from GCPs and refit it.

    Parameters
    ----------
    rpc : RPC
        The vendor RPC.
    row, col, lon_deg, lat_deg, h : array_like
        GCPs: measured image point (pixel centres are integers) and ground point.
    model : {"shift", "affine"}
        Grodecki & Dial's shift (2 parameters, ≥ 1 GCP) or affine (6, ≥ 3 GCPs not on
        one line).
    ids : sequence, optional
        GCP labels for the report.
    gcp_sigma_px : float
        Stated accuracy (1 sigma, px, per axis) of the GCPs' image coordinates: the
        floor of the outlier test and the yardstick of the RMS warning.
    k_post : float
        Rejection threshold of the externally studentised residual (module docstring).

    Returns
    -------
    new_rpc : RPC
        Refitted RPC whose coefficients include the correction.
    report : RefineReport

    Raises
    ------
    GcpError
        Naming the GCP file, record and field, for a GCP outside the RPC's domain
        (image coordinates more than 10 % of the image size outside it; lon/lat more
        than 10 % of the domain's span outside MIN/MAX_LONG/LAT, or LONG/LAT_OFF ±
        SCALE; a height far outside HEIGHT_OFF ± HEIGHT_SCALE), for a correction
        larger than half the image, and when no consistent set of GCPs remains.

    Examples
    --------
    >>> import numpy as np, pbsensor
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> r = np.array([100.0, 20000.0, 30000.0]); c = np.array([300.0, 15000.0, 2000.0])
    >>> lon, lat = rpc.localize(r, c, 0.0)
    >>> new, rep = refine_rpc(rpc, r + 2.0, c - 1.0, lon, lat, 0.0)
    >>> [round(v, 6) for v in rep.params.values()]
    [2.0, -1.0]
    """
    if model not in MODELS:
        raise GcpError(
            f"unknown correction model {model!r}; expected shift or affine",
            path=path,
            field="model",
        )
    arrs = np.broadcast_arrays(*(np.asarray(a, float) for a in (row, col, lon_deg, lat_deg, h)))
    row, col, lon, lat, hh = (a.ravel() for a in arrs)
    n = row.size
    ids = tuple(str(i) for i in (ids if ids is not None else range(1, n + 1)))
    need = 1 if model == "shift" else 3
    if n < need:
        raise GcpError(
            f"the {model} correction needs at least {need} GCP{'s' if need > 1 else ''}, got {n}",
            path=path,
        )
    _check_in_domain(rpc, row, col, lon, lat, hh, ids, path)
    with np.errstate(all="ignore"):
        rp, cp, st = rpc.project(lon, lat, hh, return_status=True)
    if np.any(st):
        k = int(np.flatnonzero(st)[0])
        raise GcpError(
            "the RPC cannot project this ground point",
            path=path,
            record=f"id {ids[k]}",
            field="lon/lat/h",
        )
    n_rows, n_cols = rpc.extent_rows, rpc.extent_cols
    far = (
        (rp < -0.5 - MARGIN * n_rows)
        | (rp > n_rows - 0.5 + MARGIN * n_rows)
        | (cp < -0.5 - MARGIN * n_cols)
        | (cp > n_cols - 0.5 + MARGIN * n_cols)
    )
    if far.any():
        k = int(np.flatnonzero(far)[0])
        raise GcpError(
            f"the RPC projects this ground point to row {rp[k]:.1f}, col "
            f"{cp[k]:.1f}, far outside the image ({n_rows} x {n_cols})",
            path=path,
            record=f"id {ids[k]}",
            field="lon/lat/h",
        )
    if not (np.isfinite(gcp_sigma_px) and gcp_sigma_px > 0):
        raise GcpError(f"GCP accuracy must be a positive number of pixels, got {gcp_sigma_px!r}")
    dr, dc = row - rp, col - cp
    before = np.stack([dr, dc], axis=1)
    rn = (rp - rpc.line_off) / rpc.line_scale
    cn = (cp - rpc.samp_off) / rpc.samp_scale
    D = np.ones((n, 1)) if model == "shift" else np.stack([np.ones(n), rn, cn], axis=1)
    if model == "affine" and np.linalg.matrix_rank(D, tol=1e-9) < 3:
        raise GcpError("the affine correction needs GCPs that are not all on one line", path=path)
    used, rejected = _robust_fit(D, dr, dc, ids, gcp_sigma_px, k_post, path)
    xr, *_ = np.linalg.lstsq(D[used], dr[used], rcond=None)
    xc, *_ = np.linalg.lstsq(D[used], dc[used], rcond=None)
    if model == "shift":
        a0, b0 = float(xr[0]), float(xc[0])
        t, A = (a0, b0), ((0.0, 0.0), (0.0, 0.0))
        params = {"row_shift_px": a0, "col_shift_px": b0}
    else:
        # normalised design for conditioning, converted back to pixel units
        a1, a2 = xr[1] / rpc.line_scale, xr[2] / rpc.samp_scale
        b1, b2 = xc[1] / rpc.line_scale, xc[2] / rpc.samp_scale
        a0 = xr[0] - a1 * rpc.line_off - a2 * rpc.samp_off
        b0 = xc[0] - b1 * rpc.line_off - b2 * rpc.samp_off
        t, A = (float(a0), float(b0)), ((float(a1), float(a2)), (float(b1), float(b2)))
        params = {
            "a0_px": t[0],
            "a1": A[0][0],
            "a2": A[0][1],
            "b0_px": t[1],
            "b1": A[1][0],
            "b2": A[1][1],
        }
    _check_correction(rpc, t, A, path)
    corrected = CorrectedRPC(rpc, t, A)
    r2, c2 = corrected.project(lon, lat, hh)
    after = np.stack([row - r2, col - c2], axis=1)
    h_lo = rpc.height_off - abs(rpc.height_scale)
    h_hi = rpc.height_off + abs(rpc.height_scale)
    new, _ = fit_rpc(
        corrected,
        height_range=(h_lo, h_hi),
        height_off=rpc.height_off,
        n_rows=rpc.extent_rows,
        n_cols=rpc.extent_cols,
        sensor=rpc.sensor,
    )
    refit = check_rpc(
        new, corrected, n_rows=rpc.extent_rows, n_cols=rpc.extent_cols, height_range=(h_lo, h_hi)
    )
    r3, c3 = new.project(lon, lat, hh)
    after_refit = np.stack([row - r3, col - c3], axis=1)
    warnings = []
    rms = RefineReport._rms(after[used])
    expected = gcp_sigma_px * np.sqrt(2.0)
    if rms > RMS_ERROR_FACTOR * expected:
        raise GcpError(
            f"no consistent set of GCPs: the RMS after correction of the {int(used.sum())} "
            f"kept is {rms:.3g} px, {rms / expected:.3g} times what a GCP accuracy of "
            f"{gcp_sigma_px:g} px explains; check the GCP file (or the stated accuracy)",
            path=path,
        )
    if rms > RMS_WARN_FACTOR * expected:
        warnings.append(
            f"the RMS after correction, {rms:.3g} px, is {rms / expected:.3g} times what a "
            f"GCP accuracy of {gcp_sigma_px:g} px explains: check the GCPs (or their "
            "stated accuracy)"
        )
    # the vendor's ERR_BIAS described the bias just removed: the new one is what the
    # kept GCPs say is left (unknown, -1, without redundant GCPs)
    new = new.replace(
        err_bias=_residual_bias_m(rpc, after_refit[used], 1 if model == "shift" else 3),
        err_rand=rpc.err_rand,
        n_rows=rpc.n_rows,
        n_cols=rpc.n_cols,
    )
    rep = RefineReport(
        model,
        ids,
        before,
        after,
        after_refit,
        params,
        refit,
        used=used,
        rejected=tuple(rejected),
        warnings=tuple(warnings),
        gcp_sigma_px=float(gcp_sigma_px),
    )
    return new, rep


def _robust_fit(D, dr, dc, ids, sigma, k_post, path):
    """The outlier rule of the module docstring: ``(used, [(id, reason), ...])``.

    Externally studentised residuals of the least-squares fit of ``dr`` and ``dc`` on
    the design ``D`` (the worse of the two axes), floored by the stated accuracy."""
    n, p = D.shape
    used = np.ones(n, bool)
    rejected = []
    budget = max(1, int(REJECT_BUDGET * n))
    while True:
        nu = int(used.sum())
        if nu < p + 2:  # one outlier among p + 1 GCPs cannot be told from the others
            return used, rejected
        Du = D[used]
        Q = np.linalg.qr(Du)[0]
        lev = np.minimum((Q * Q).sum(axis=1), 1.0 - 1e-9)
        dof = nu - p
        z = np.zeros(nu)
        worst_px = np.zeros(nu)
        for b in (dr[used], dc[used]):
            x, *_ = np.linalg.lstsq(Du, b, rcond=None)
            e = b - Du @ x
            rss = float(e @ e)
            s_i = np.sqrt(np.maximum(rss - e * e / (1.0 - lev), 0.0) / max(dof - 1.0, 1.0))
            zi = np.abs(e) / (np.maximum(sigma, s_i) * np.sqrt(1.0 - lev))
            worst_px = np.where(zi > z, np.abs(e), worst_px)
            z = np.maximum(z, zi)
        k = int(np.argmax(z))
        if not z[k] > k_post:
            return used, rejected
        idx = np.flatnonzero(used)[k]
        if len(rejected) >= budget:
            raise GcpError(
                f"no consistent set of GCPs: after rejecting {len(rejected)} (the most "
                f"allowed, 20 %), this GCP is still {z[k]:.3g} sigmas off "
                f"({worst_px[k]:.3g} px); check the GCP file",
                path=path,
                record=f"id {ids[idx]}",
            )
        used[idx] = False
        rejected.append(
            (
                ids[idx],
                f"residual {worst_px[k]:.3g} px is {z[k]:.3g} sigmas off the others' fit "
                f"(limit {k_post:g})",
            )
        )


#: how far (fraction of the image size, or of the RPC's ground scales) a GCP may lie
#: outside the image / the RPC's domain before it is refused
MARGIN = 0.1


def _check_in_domain(rpc, row, col, lon, lat, h, ids, path):
    """Refuse GCPs the RPC cannot describe: image coordinates more than 10 % of the
    image size outside it, ground coordinates outside the RPC's validity domain
    (MIN/MAX_LONG/LAT when known, else LONG/LAT_OFF ± SCALE) by more than 10 % of its
    span, heights far outside HEIGHT_OFF ± HEIGHT_SCALE.  An RPC is a cubic fitted to
    its domain: far outside it, its values (and a correction fitted to them) are
    garbage."""
    n_rows, n_cols = rpc.extent_rows, rpc.extent_cols
    for name, a, n in (("row", row, n_rows), ("col", col, n_cols)):
        bad = np.flatnonzero(~((a >= -0.5 - MARGIN * n) & (a <= n - 0.5 + MARGIN * n)))
        if bad.size:
            k = int(bad[0])
            raise GcpError(
                f"{name} {a[k]:g} is far outside the image (0 .. {n - 1})",
                path=path,
                record=f"id {ids[k]}",
                field=name,
            )
    bad = np.flatnonzero(~((lon >= -180.0) & (lon <= 360.0)))
    if bad.size:
        k = int(bad[0])
        raise GcpError(
            f"lon {lon[k]:g} is not a longitude (-180 .. 360 degrees)",
            path=path,
            record=f"id {ids[k]}",
            field="lon",
        )
    dlon = wrap_lon_deg(lon - rpc.long_off)
    if rpc.min_long is not None and rpc.max_long is not None:
        lo = float(wrap_lon_deg(rpc.min_long - rpc.long_off))
        hi = float(wrap_lon_deg(rpc.max_long - rpc.long_off))
    else:
        lo, hi = -abs(rpc.long_scale), abs(rpc.long_scale)
    if rpc.min_lat is not None and rpc.max_lat is not None:
        lat_lo, lat_hi = rpc.min_lat, rpc.max_lat
    else:
        lat_lo = rpc.lat_off - abs(rpc.lat_scale)
        lat_hi = rpc.lat_off + abs(rpc.lat_scale)
    m_lon, m_lat = MARGIN * (hi - lo), MARGIN * (lat_hi - lat_lo)
    checks = (
        ("lon", lon, dlon, lo - m_lon, hi + m_lon, rpc.long_off),
        ("lat", lat, lat, lat_lo - m_lat, lat_hi + m_lat, 0.0),
    )
    for name, raw, v, a, b, off in checks:
        bad = np.flatnonzero(~((v >= a) & (v <= b)))
        if bad.size:
            k = int(bad[0])
            raise GcpError(
                f"{name} {raw[k]:g} is outside the RPC's domain ({name} "
                f"{a + off:.6f} .. {b + off:.6f}, 10 % margin included)",
                path=path,
                record=f"id {ids[k]}",
                field=name,
            )
    dh = max(3.0 * abs(rpc.height_scale), 2000.0)
    bad = np.flatnonzero(~(np.abs(h - rpc.height_off) <= dh))
    if bad.size:
        k = int(bad[0])
        raise GcpError(
            f"h {h[k]:g} m is far outside the RPC's height range "
            f"(HEIGHT_OFF {rpc.height_off:g} ± HEIGHT_SCALE "
            f"{rpc.height_scale:g} m)",
            path=path,
            record=f"id {ids[k]}",
            field="h",
        )


def _check_correction(rpc, t, A, path):
    """Refuse an image correction that moves a corner of the image by more than half
    the image's size (vendor RPC biases are pixels to tens of pixels: GCPs asking for
    more do not belong to this RPC), or that is not invertible."""
    n_rows, n_cols = rpc.extent_rows, rpc.extent_cols
    r = np.array([-0.5, -0.5, n_rows - 0.5, n_rows - 0.5])
    c = np.array([-0.5, n_cols - 0.5, -0.5, n_cols - 0.5])
    dr = t[0] + A[0][0] * r + A[0][1] * c
    dc = t[1] + A[1][0] * r + A[1][1] * c
    det = (1 + A[0][0]) * (1 + A[1][1]) - A[0][1] * A[1][0]
    if not (np.all(np.isfinite(dr)) and np.all(np.isfinite(dc))) or not det > 0.5:
        raise GcpError(
            "the fitted correction is degenerate (it folds or collapses the image); check the GCPs",
            path=path,
        )
    big_r, big_c = float(np.abs(dr).max()), float(np.abs(dc).max())
    if big_r > 0.5 * n_rows or big_c > 0.5 * n_cols:
        raise GcpError(
            f"the fitted correction moves the image by up to {big_r:.0f} rows "
            f"and {big_c:.0f} cols, more than half the image ({n_rows} x "
            f"{n_cols}): "
            "these GCPs do not belong to this RPC (wrong image, CRS or lon/lat "
            "order?)",
            path=path,
        )


def _residual_bias_m(rpc, residuals_px, n_params_per_axis):
    """ERR_BIAS (m) after the correction: the GCPs' horizontal RMS residual, corrected
    for the parameters fitted (sqrt(n / (n - k)) per axis), in metres through the
    ground sampling distance at the RPC's centre; -1 (unknown) with n <= k GCPs."""
    n = residuals_px.shape[0]
    k = n_params_per_axis
    if n <= k:
        return -1.0
    rms_px = float(np.sqrt(np.sum(residuals_px**2) / (n - k)))
    r0, c0, h0 = rpc.line_off, rpc.samp_off, rpc.height_off
    lon, lat = rpc.localize(np.array([r0, r0 + 1.0, r0]), np.array([c0, c0, c0 + 1.0]), h0)
    earth = WGS84Earth()
    gsd = float(
        np.sqrt(
            earth.distance_m(lon[0], lat[0], lon[1], lat[1], h0)
            * earth.distance_m(lon[0], lat[0], lon[2], lat[2], h0)
        )
    )
    return round(rms_px * gsd, 2) if np.isfinite(rms_px * gsd) else -1.0
