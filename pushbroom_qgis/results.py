"""Reading a pbsensor ``Refinement`` (or a bundle adjustment) for the UI: summary text,
warnings, per-GCP rows, the RMSE figures of the report."""

from __future__ import annotations

import math

import numpy as np


def _f(x):
    x = float(x)
    return None if not math.isfinite(x) else x


def is_bundle(refinement) -> bool:
    return getattr(refinement, "method", None) == "bundle"


def bundle_verdict(result) -> str:
    """σ̂0², the χ² test and the image RMSE of a ``pbsensor.refine.bundle.BundleResult``."""
    a = result.adjustment
    verdict = "accepted" if a.chi2_accepted else "REJECTED"
    return (
        f"σ̂0² = {a.sigma0_sq:.4g}, χ² = {a.chi2:.4g} "
        f"{'≤' if a.chi2_accepted else '>'} {a.chi2_critical:.4g} "
        f"(95 %, {a.dof} dof): H0 {verdict}; image RMSE x {result.rmse_x_px:.3f} px, "
        f"y {result.rmse_y_px:.3f} px"
    )


def summary_text(refinement) -> str:
    if is_bundle(refinement):
        r = refinement.result
        plat = type(r.model.orbit).__name__
        return (
            f"Bundle adjustment ({plat}, {r.vx_mm.size} GCPs, {len(r.names)} unknowns, "
            f"{r.adjustment.iterations} iterations): {bundle_verdict(r)}."
        )
    rep = refinement.report
    return (
        f"Attitude refined ({rep.method}, degree {rep.degree}, {rep.n_used} of {len(rep)} "
        f"GCPs used): image RMSE {rep.rmse_image_before_px:.3f} px → "
        f"{rep.rmse_image_after_px:.3f} px, ground RMSE {rep.rmse_ground_before_m:.2f} m → "
        f"{rep.rmse_ground_after_m:.2f} m."
    )


def warnings_of(refinement) -> list:
    if is_bundle(refinement):
        out = [refinement.note] if refinement.note else []
        a = refinement.result.adjustment
        if a.too_small:
            out.append(
                f"σ̂0² = {a.sigma0_sq:.4g} is far below its a-priori value (χ² "
                f"{a.chi2:.4g} < {a.chi2_lower_critical:.4g}): the GCPs do not "
                "determine the free parameters; add GCPs."
            )
        return out
    return [str(w) for w in getattr(refinement.report, "warnings", ())]


def rmse_figures(refinement) -> dict:
    """The report's own RMSE figures: ``dict(before_px, after_px, n_used, n_rejected,
    text)`` (bundle: the adjustment's image RMSE, no "before")."""
    if is_bundle(refinement):
        r = refinement.result
        return {
            "before_px": None,
            "after_px": float(np.hypot(r.rmse_x_px, r.rmse_y_px)),
            "n_used": int(r.vx_mm.size),
            "n_rejected": 0,
            "text": f"Bundle adjustment of {r.vx_mm.size} GCPs: {bundle_verdict(r)}.",
        }
    rep = refinement.report
    n_rej = sum(1 for s in rep.status if str(s).startswith("rejected"))
    text = (
        f"RMSE of the {rep.n_used} GCPs used (pbsensor report): image "
        f"{rep.rmse_image_before_px:.3f} px → {rep.rmse_image_after_px:.4f} px, ground "
        f"{rep.rmse_ground_before_m:.2f} m → {rep.rmse_ground_after_m:.3f} m"
        + (f"; {n_rej} rejected." if n_rej else ".")
    )
    return {
        "before_px": float(rep.rmse_image_before_px),
        "after_px": float(rep.rmse_image_after_px),
        "n_used": int(rep.n_used),
        "n_rejected": n_rej,
        "text": text,
    }


def per_gcp(refinement, gcps=None) -> dict:
    """id -> dict(res_before_px, res_after_px, status, rejected) of every GCP."""
    out = {}
    if is_bundle(refinement):
        for k, gid in enumerate(refinement.ids):
            used = gid in refinement.enabled_ids
            out[gid] = {
                "res_before_px": _f(refinement.res_before_px[k]),
                "res_after_px": _f(refinement.res_after_px[k]),
                "status": "used" if used else "disabled",
                "rejected": False,
            }
        return out
    rep = refinement.report
    for k in range(len(rep)):
        st = str(rep.status[k])
        out[str(rep.id[k])] = {
            "res_before_px": _f(rep.image_residual_before_px[k]),
            "res_after_px": _f(rep.image_residual_after_px[k]),
            "status": st,
            "rejected": st.startswith("rejected"),
        }
    return out


def bound_hint(scene, gcps) -> str:
    """A hint for "GCPs rejected: above the bound" when the GCPs are far from where the
    scene sees them (a wrong CRS, swapped lon/lat, another scene): their median image
    distance under the current model in pixels and kilometres, or "" when they are near
    (then the bound, eta, is the thing to check)."""
    import numpy as np

    from ._vendor.pbsensor.gis.angles import view_angles
    from .gcp_points import live_residuals

    if scene is None or gcps is None or not len(gcps):
        return ""
    recs = [
        {"row": r, "col": c, "lon_deg": lo, "lat_deg": la, "h": h}
        for r, c, lo, la, h in zip(gcps.row, gcps.col, gcps.lon_deg, gcps.lat_deg, gcps.h)
    ]
    _dx, _dy, res = live_residuals(scene.model, recs)
    med = float(np.nanmedian(res)) if np.isfinite(res).any() else float("inf")
    _inc, _az, g_r, g_c = view_angles(
        scene.model, 0.5 * (scene.n_rows - 1), 0.5 * (scene.n_cols - 1), 0.0
    )
    gsd = 0.5 * (g_r + g_c)
    if np.isfinite(med) and med * gsd < 2000.0:
        return " The GCPs are near the scene: raise η (the attitude accuracy) if it is too small."
    where = (
        f"{med:.0f} px (≈ {med * gsd / 1000.0:.0f} km)"
        if np.isfinite(med)
        else "outside what the scene sees"
    )
    return (
        f" The GCPs are {where} from where the scene sees them (median): check their CRS "
        "(and lon/lat order), their image coordinates, or that the scene is the right one."
    )
