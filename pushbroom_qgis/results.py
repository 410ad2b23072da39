"""Reading a pbsensor ``Refinement`` for the UI: summary text, warnings, per-GCP rows."""

from __future__ import annotations

import math


def _f(x):
    x = float(x)
    return None if not math.isfinite(x) else x


def summary_text(refinement) -> str:
    rep = refinement.report
    return (f"Attitude refined ({rep.method}, degree {rep.degree}, {rep.n_used} of {len(rep)} "
            f"GCPs used): image RMSE {rep.rmse_image_before_px:.3f} px → "
            f"{rep.rmse_image_after_px:.3f} px, ground RMSE {rep.rmse_ground_before_m:.2f} m → "
            f"{rep.rmse_ground_after_m:.2f} m.")


def warnings_of(refinement) -> list:
    return [str(w) for w in getattr(refinement.report, "warnings", ())]


def per_gcp(refinement, gcps=None) -> dict:
    """id -> dict(res_before_px, res_after_px, status, rejected) of every GCP."""
    rep = refinement.report
    out = {}
    for k in range(len(rep)):
        st = str(rep.status[k])
        out[str(rep.id[k])] = {"res_before_px": _f(rep.image_residual_before_px[k]),
                               "res_after_px": _f(rep.image_residual_after_px[k]),
                               "status": st, "rejected": st.startswith("rejected")}
    return out
