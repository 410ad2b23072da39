"""``pbsensor bundle``: bundle adjustment of a scene from GCP files (file to file).

The Orbit-Attitude bundle adjustment of Rodrigues & Machado (2019, §3)
(:func:`pbsensor.refine.bundle.bundle_adjust`), with their Tables 8–10 as the report.
"""

from __future__ import annotations

import json
from typing import Sequence

import click

from ..errors import BundleError
from ..io.atomic import check_writable, write_atomic
from ..io.gcps import read_gcps
from ..io.scene import load_scene, save_scene
from ..io.sigmas import _raise_sigma, parse_sigmas, validate_sigma
from ..platforms import UCLKeplerPlatform
from ..refine.bundle import (
    _check_gcps_in_scene,
    _gcp_arrays,
    bundle_adjust,
    bundle_input,
    format_tables,
)
from ..refine.checkpoints import check_point_stats
from .options import gcp_options
from .safety import files


def bundle_workflow(
    scene,
    gcp,
    check=None,
    output=None,
    report=None,
    gcp_crs=None,
    sigmas=None,
    fixed: Sequence[str] = (),
) -> str:
    """What ``pbsensor bundle`` runs: adjust a scene from a GCP file; returns the report.

    Every input is read and checked before the adjustment, and every output after it
    (written atomically), so a bad input leaves nothing written.

    Parameters
    ----------
    scene : str or Scene
        Scene file (or "demo").  A ``state_vectors`` platform is replaced by the Modified
        UCL Kepler platform of the last state vector at or before row 0 (Rodrigues &
        Machado 2019, §3.1).
    gcp : str
        GCP file (any format :func:`pbsensor.io.gcps.read_gcps` reads).
    check : str, optional
        Check-point file (same formats) for Tables 9–10.
    output : str, optional
        Where to write the adjusted scene (atomically).
    report : str, optional
        Where to write the JSON report (atomically).
    gcp_crs : str, optional
        CRS of the GCP/check-point coordinates (default WGS 84 lon/lat).
    sigmas : dict or str, optional
        A-priori standard deviations (see :func:`pbsensor.io.sigmas.validate_sigma`), or
        their text form (``"position_m=3000,image_px=3"``, see
        :func:`pbsensor.io.sigmas.parse_sigmas`).
    fixed : sequence of str
        Parameters to keep fixed.

    Returns
    -------
    str
        The Rodrigues & Machado-style text report.

    Raises
    ------
    PbsensorError
        Bad scene, GCPs, sigmas, or an impossible adjustment (the CLI exits with 2).

    Examples
    --------
    >>> from pathlib import Path
    >>> import pbsensor
    >>> ex = Path(pbsensor.__file__).parent.parent / "examples" / "cbers2b_hrc"
    >>> text = bundle_workflow(ex / "scene_kepler.json", ex / "gcp35.csv",
    ...                        check=ex / "check43.csv", sigmas="image_px=3")
    >>> "Table 8" in text and "Table 10" in text
    True
    """
    sc = load_scene(scene)
    model, note = bundle_input(sc.model)
    note = f"({note})\n" if note else ""
    if isinstance(sigmas, str):
        sigmas = parse_sigmas(sigmas)
    elif sigmas is not None:
        sigmas = validate_sigma(sigmas, _raise_sigma)
    g = read_gcps(gcp, crs=gcp_crs)
    cp = None
    if check is not None:  # read and validate everything before adjusting anything
        cp = read_gcps(check, crs=gcp_crs)
        _check_gcps_in_scene(model, *_gcp_arrays(cp), cp.path)
    r, c, lo, la, hh, ids = _gcp_arrays(g)
    try:
        res = bundle_adjust(
            model, r, c, lo, la, hh, ids=ids, sigmas=sigmas, fixed=fixed, path=g.path
        )
    except BundleError as exc:  # about the scene's platform: name the scene file
        if exc.path is not None or not (exc.field or "").startswith("orbit"):
            raise
        raise BundleError(exc.message, path=scene, field=exc.field) from None
    label = "Modified UCL Kepler" if isinstance(model.orbit, UCLKeplerPlatform) else "Polynomial"
    checks = None
    if cp is not None:
        r, c, lo, la, hh, ids = _gcp_arrays(cp)
        checks = {label: check_point_stats(res.model, r, c, lo, la, hh, ids=ids, path=cp.path)}
    text = note + format_tables(
        {label: res}, checks, title=f"Bundle adjustment of {sc.name or scene}"
    )
    if report is not None:
        doc = {"scene": str(scene), "platform": label, "adjustment": res.to_dict()}
        if checks:
            doc["check_points"] = checks[label].to_dict()
        write_atomic(report, json.dumps(doc, indent=2) + "\n")
    if output is not None:
        save_scene(sc.with_model(res.model), output)
    return text


def _sigmas(ctx, param, value):
    if value is None:
        return None
    try:
        return parse_sigmas(value)
    except BundleError as exc:
        raise click.BadParameter(exc.message) from None


@click.command("bundle", short_help="Bundle adjustment of a scene's orbit and attitude from GCPs.")
@click.option(
    "--scene",
    "scene_path",
    required=True,
    metavar="FILE",
    help="Scene JSON file (ucl_kepler, polynomial or state_vectors platform).",
)
@gcp_options
@click.option(
    "--check",
    "check_path",
    default=None,
    metavar="FILE",
    help="Check points (same formats as --gcp) for Tables 9 and 10.",
)
@click.option(
    "--sigmas",
    default=None,
    callback=_sigmas,
    metavar="KEY=VALUE,...",
    help="A-priori standard deviations, e.g. image_px=3,attitude_deg=4,d1_deg_s=free "
    "(keys: position_m, velocity_m_s, acceleration_m_s2, attitude_deg, "
    "attitude_rate_deg_s, attitude_acceleration_deg_s2, image_px, or one parameter "
    "such as X0_m; 'free' for no constraint).  They override the scene's sigma "
    "fields, which override the defaults: 3000 m, 1000 m/s, 4 deg, image 1 px.",
)
@click.option(
    "-o",
    "--output",
    default=None,
    metavar="FILE.json",
    help="Write the adjusted scene here (the tables are printed either way).",
)
@click.option(
    "--report",
    "report_path",
    default=None,
    metavar="FILE.json",
    help="Write the adjustment (parameters, covariance, statistics) as JSON.",
)
@files(
    inputs={"--scene": "scene_path", "--gcp": "gcp_path", "--check": "check_path"},
    outputs={"-o": "output", "--report": "report_path"},
)
def bundle(scene_path, gcp_path, gcp_crs, check_path, sigmas, output, report_path):
    """Bundle adjustment of a scene (Rodrigues & Machado 2019, §3).

    Adjusts the platform and attitude parameters of the Orbit-Attitude model (X0 ...
    PSI0, d1, d2, or the polynomial platform's) to the GCPs by weighted least squares
    with a-priori constraints, and prints the adjusted parameters with their standard
    deviations, the chi-square test of sigma0^2 at 95 % (Table 8), the image residual
    RMSE, and with --check the check-point RMSE in the Local Geodetic System (Table 9)
    and the Z test for trends (Table 10).  A state-vector platform is replaced by the
    Modified UCL Kepler platform of the sample at or before row 0.  Every input is
    checked before the adjustment; nothing is written when one is bad.

    \b
    Examples:
      pbsensor bundle --scene scene_kepler.json --gcp gcp70.csv --check check43.csv
      pbsensor bundle --scene s.json --gcp g.csv --sigmas image_px=3 -o adjusted.json
      pbsensor bundle --scene s.json --gcp g.gpkg --gcp-crs EPSG:32723 --report r.json
    """
    check_writable(output, report_path)  # before anything is computed or written
    click.echo(
        bundle_workflow(
            scene_path,
            gcp_path,
            check=check_path,
            output=output,
            report=report_path,
            gcp_crs=gcp_crs,
            sigmas=sigmas,
        )
    )
