"""The refinement report: per-GCP samples and residuals, RMSE, conditioning, covariance.

A plain dataclass of numpy arrays and numbers, so that the CLI, a notebook and the QGIS
plugin can read it without knowing how it was computed.  ``to_csv`` writes the per-GCP
table (atomically); ``summary_table`` and ``gcp_table`` render text.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from typing import Optional, Tuple

import numpy as np

__all__ = ["RefinementReport"]

CSV_COLUMNS = ("id", "row", "col", "status", "used", "roll_rad", "pitch_rad",
               "roll_sample_urad", "pitch_sample_urad", "reject_threshold_urad",
               "image_residual_before_px", "image_residual_after_px",
               "ground_residual_before_m", "ground_residual_after_m")


def _rms(a):
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")


@dataclass(frozen=True)
class RefinementReport:
    """What a refinement did and how far to trust it.

    Per-GCP arrays (length ``n``, the input GCPs in file order)
    -------------------------------------------------------------
    id, row, col
    status : ndarray of str
        ``"used"``, ``"disabled"``, ``"unusable: ..."`` or ``"rejected: ..."`` (why).
    used : ndarray of bool
    roll_rad, pitch_rad : ndarray
        Pointwise roll/pitch of Algorithm 2 (NaN when unusable).
    roll_sample_urad, pitch_sample_urad : ndarray
        Pointwise minus measured attitude at the GCP time (µrad): the samples fitted.
    reject_threshold_urad : ndarray
        The rejection threshold each sample was tested against.
    image_residual_before_px, image_residual_after_px : ndarray
        ``|P(X_i) - x_i|`` with the input and the refined attitude (px).
    ground_residual_before_m, ground_residual_after_m : ndarray
        Distance between ``L(x_i, h_i)`` and the GCP's ground point (m).

    Summary
    -------
    method, eta_urad, bound_urad, degree_requested, degree, n_used
    rmse_image_before_px, rmse_image_after_px, rmse_ground_before_m, rmse_ground_after_m
        Over the used GCPs.
    condition_number : float
        Of the Vandermonde matrix of the used GCP times (normalised time, fitted degree).
    condition_ratio : float
        ``condition_number`` divided by that of the same number of regularly spaced rows.
    ill_conditioned : bool
    roll_correction, pitch_correction, yaw_correction : tuple of float
        Added polynomial coefficients (rad, increasing powers of t in seconds).
    cov_roll, cov_pitch, cov_yaw : ndarray
        Covariance of those coefficients (rad^2 / s^(j+k)).
    covariance_source : str
        ``"residuals"`` (sigma estimated from the fit residuals) or ``"a priori"``
        (no redundancy: the stated GCP accuracy is propagated).
    sigma_roll_urad, sigma_pitch_urad : float
        1-sigma of the fitted correction, RMS over [0, T] (µrad).
    warnings : tuple of str
    """

    id: np.ndarray
    row: np.ndarray
    col: np.ndarray
    status: np.ndarray
    used: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    roll_sample_urad: np.ndarray
    pitch_sample_urad: np.ndarray
    reject_threshold_urad: np.ndarray
    image_residual_before_px: np.ndarray
    image_residual_after_px: np.ndarray
    ground_residual_before_m: np.ndarray
    ground_residual_after_m: np.ndarray
    method: str = "pointwise"
    eta_urad: float = 50.0
    bound_urad: float = 50.0
    degree_requested: int = 3
    degree: int = 3
    n_used: int = 0
    condition_number: float = float("nan")
    condition_ratio: float = float("nan")
    ill_conditioned: bool = False
    roll_correction: Tuple[float, ...] = ()
    pitch_correction: Tuple[float, ...] = ()
    yaw_correction: Tuple[float, ...] = ()
    cov_roll: Optional[np.ndarray] = None
    cov_pitch: Optional[np.ndarray] = None
    cov_yaw: Optional[np.ndarray] = None
    covariance_source: str = "residuals"
    sigma_roll_urad: float = float("nan")
    sigma_pitch_urad: float = float("nan")
    solver: str = ""
    n_active: int = 0
    energy_before_m2: float = float("nan")
    energy_after_m2: float = float("nan")
    warnings: Tuple[str, ...] = field(default_factory=tuple)

    # -- RMSE over the used GCPs --------------------------------------------
    @property
    def rmse_image_before_px(self) -> float:
        return _rms(self.image_residual_before_px[self.used])

    @property
    def rmse_image_after_px(self) -> float:
        return _rms(self.image_residual_after_px[self.used])

    @property
    def rmse_ground_before_m(self) -> float:
        return _rms(self.ground_residual_before_m[self.used])

    @property
    def rmse_ground_after_m(self) -> float:
        return _rms(self.ground_residual_after_m[self.used])

    def __len__(self) -> int:
        return int(self.id.size)

    # -- output --------------------------------------------------------------
    def to_rows(self):
        """Per-GCP records as a list of dicts (CSV column order)."""
        out = []
        for k in range(len(self)):
            rec = {}
            for c in CSV_COLUMNS:
                v = getattr(self, c)[k]
                if isinstance(v, (np.bool_, bool)):
                    v = int(v)
                elif isinstance(v, (np.floating, float)):
                    v = float(v)
                else:
                    v = str(v)
                rec[c] = v
            out.append(rec)
        return out

    def csv_text(self) -> str:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        for rec in self.to_rows():
            w.writerow(["" if isinstance(v, float) and not np.isfinite(v) else
                        (f"{v:.10g}" if isinstance(v, float) else v) for v in rec.values()])
        return buf.getvalue()

    def to_csv(self, path) -> None:
        """Write the per-GCP table as CSV (atomically: temporary file + rename)."""
        from ..fileio import write_atomic

        write_atomic(path, self.csv_text())

    def summary_table(self) -> str:
        """Before/after RMSE table and the warnings, as text.

        Examples
        --------
        >>> import pbsensor, numpy as np
        >>> from pbsensor.gcps import GcpSet
        >>> s = pbsensor.load_scene("demo")
        >>> r = np.array([3000.0, 12000.0, 21000.0, 32000.0])
        >>> c = np.array([2000, 9000, 20000, 27000.])
        >>> lon, lat = s.model.localize(r, c, 100.0)
        >>> g = GcpSet.from_arrays(list("abcd"), r, c, lon, lat, np.full(4, 100.0))
        >>> rep = pbsensor.refine_attitude(s, g).report
        >>> print(rep.summary_table().splitlines()[0])
        pointwise refinement: degree 3, 4 of 4 GCPs used, eta 50 µrad
        """
        lines = [f"{self.method} refinement: degree {self.degree}"
                 + ("" if self.degree == self.degree_requested
                    else f" (requested {self.degree_requested})")
                 + f", {self.n_used} of {len(self)} GCPs used, eta {self.eta_urad:g} µrad"]
        lines.append(f"{'':22s}{'before':>12s}{'after':>12s}")
        lines.append(f"{'image RMSE (px)':22s}{self.rmse_image_before_px:12.4f}"
                     f"{self.rmse_image_after_px:12.4f}")
        lines.append(f"{'ground RMSE (m)':22s}{self.rmse_ground_before_m:12.4f}"
                     f"{self.rmse_ground_after_m:12.4f}")
        lines.append(f"condition number {self.condition_number:.3g} "
                     f"({self.condition_ratio:.3g} x a regular layout); "
                     f"1-sigma roll {self.sigma_roll_urad:.3g} µrad, "
                     f"pitch {self.sigma_pitch_urad:.3g} µrad ({self.covariance_source})")
        for w in self.warnings:
            lines.append(f"warning: {w}")
        return "\n".join(lines)

    def gcp_table(self) -> str:
        """One line per GCP: samples, residuals before/after, status."""
        head = (f"{'id':>10s} {'roll µrad':>10s} {'pitch µrad':>10s} {'img px':>9s} "
                f"{'-> px':>9s} {'gnd m':>9s} {'-> m':>9s}  status")
        lines = [head]
        for k in range(len(self)):
            lines.append(
                f"{self.id[k]:>10s} {self.roll_sample_urad[k]:10.3f} "
                f"{self.pitch_sample_urad[k]:10.3f} {self.image_residual_before_px[k]:9.3f} "
                f"{self.image_residual_after_px[k]:9.3f} {self.ground_residual_before_m[k]:9.3f} "
                f"{self.ground_residual_after_m[k]:9.3f}  {self.status[k]}")
        return "\n".join(lines)
