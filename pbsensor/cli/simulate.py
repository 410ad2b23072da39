"""``pbsensor simulate``: the IPOL §4 Monte Carlo (Algorithm 4) of the refinement."""

from __future__ import annotations

import json
import sys

import click

from ..errors import PbsensorError


class SimulateOptionError(PbsensorError):
    """A bad ``simulate`` option value."""


def _floats(text, n, name):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise SimulateOptionError(f"{name}: expected {n} comma-separated numbers, "
                                  f"got {text!r}") from None
    if len(vals) != n:
        raise SimulateOptionError(f"{name}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def _points(text):
    pts = []
    for k, item in enumerate(p for p in text.split(";") if p.strip()):
        try:
            r, c = (float(v) for v in item.split(","))
        except ValueError:
            raise SimulateOptionError(f"--points: point {k + 1} {item!r} is not 'row,col'") \
                from None
        pts.append((r, c))
    if not pts:
        raise SimulateOptionError("--points: no point given (expected 'r,c;r,c;...')")
    return pts


@click.command("simulate")
@click.option("--preset", default="pleiades", show_default=True, help="Sensor preset.")
@click.option("--view-deg", default="5,1,192", show_default=True, metavar="R,P,H",
              help="Guidance: initial roll, pitch and ground heading (degrees).")
@click.option("--points", default=None, metavar="'r,c;r,c;...'", help="True image points.")
@click.option("--n-gcp", type=int, default=None, help="Number of GCPs (with --layout).")
@click.option("--layout", type=click.Choice(["regular", "random", "clustered"]),
              default="regular", show_default=True)
@click.option("--sigma-image-px", type=float, default=0.5, show_default=True)
@click.option("--sigma-world-m", type=float, default=0.2, show_default=True)
@click.option("--degree", "-d", type=int, default=3, show_default=True,
              help="Degree of the roll/pitch perturbation (and of the fit).")
@click.option("--fit-degree", type=int, default=None, help="Degree of the fit if different.")
@click.option("--eta-urad", type=float, default=50.0, show_default=True)
@click.option("--yaw-eta-urad", type=float, default=0.0, show_default=True,
              help="Also perturb the yaw (amplitude, µrad).")
@click.option("--trials", type=int, default=100, show_default=True)
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--method", type=click.Choice(["pointwise", "global"]), default="pointwise",
              show_default=True)
@click.option("--refine-yaw", is_flag=True)
@click.option("--noise", type=click.Choice(["gaussian", "sphere"]), default="gaussian",
              show_default=True)
@click.option("--rejection", type=click.Choice(["noise", "paper"]), default="noise",
              show_default=True)
@click.option("--bound", type=click.Choice(["nodes", "uniform"]), default="nodes",
              show_default=True)
@click.option("--duration-s", type=float, default=2.5, show_default=True)
@click.option("--node-lon-deg", type=float, default=30.0, show_default=True,
              help="lambda_0 of the orbit.")
@click.option("--initial-position-deg", type=float, default=180.0, show_default=True,
              help="alpha_0 of the orbit.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--plot", "plot_path", default=None, metavar="FILE",
              help="Figure 9 for the first trial (PNG).")
def simulate(preset, view_deg, points, n_gcp, layout, sigma_image_px, sigma_world_m, degree,
             fit_degree, eta_urad, yaw_eta_urad, trials, seed, method, refine_yaw, noise,
             rejection, bound, duration_s, node_lon_deg, initial_position_deg, as_json,
             plot_path):
    """Monte Carlo of the roll/pitch refinement (IPOL Algorithm 4, Tables 2-4).

    \b
    Examples:
      pbsensor simulate --n-gcp 4 --degree 3 --trials 500 --seed 1
      pbsensor simulate --points "1000,2000;30000,25000" --degree 1 --json
      pbsensor simulate --n-gcp 10 --sigma-image-px 2 --sigma-world-m 2 --plot fig9.png
    """
    from ..instrument import preset as get_preset
    from ..simulate import plot_simulation
    from ..simulate import simulate as run

    try:
        get_preset(preset)
    except KeyError as exc:
        raise SimulateOptionError(str(exc).strip("'\"")) from None
    view = _floats(view_deg, 3, "--view-deg")
    pts = _points(points) if points else None
    if pts is None and n_gcp is None:
        raise SimulateOptionError("give --points or --n-gcp")
    if pts is not None and n_gcp is not None:
        raise SimulateOptionError("give --points or --n-gcp, not both")
    checks = [("--trials", trials >= 1), ("--degree", degree >= 0),
              ("--eta-urad", eta_urad > 0), ("--sigma-image-px", sigma_image_px >= 0),
              ("--sigma-world-m", sigma_world_m >= 0), ("--duration-s", duration_s > 0),
              ("--n-gcp", n_gcp is None or n_gcp >= 1), ("--yaw-eta-urad", yaw_eta_urad >= 0),
              ("--fit-degree", fit_degree is None or fit_degree >= 0)]
    for name, ok in checks:
        if not ok:
            raise SimulateOptionError(f"{name}: out of range")
    if not (-45 < view[0] < 45 and -45 < view[1] < 45):
        raise SimulateOptionError("--view-deg: roll and pitch must be in (-45, 45) degrees")
    kwargs = dict(points=pts, n_gcp=n_gcp, layout=layout, sigma_image_px=sigma_image_px,
                  sigma_world_m=sigma_world_m, degree=degree, fit_degree=fit_degree,
                  eta_urad=eta_urad, yaw_eta_urad=yaw_eta_urad, trials=trials, seed=seed,
                  method=method, refine_yaw=refine_yaw, noise=noise, rejection=rejection,
                  bound=bound, duration_s=duration_s, node_lon_deg=node_lon_deg,
                  initial_position_deg=initial_position_deg)
    try:
        if as_json:
            result = run(preset, view, **kwargs)
        else:
            result = _run_with_bar(run, preset, view, kwargs)
    except ValueError as exc:
        raise SimulateOptionError(str(exc)) from None
    if plot_path:
        plot_simulation(result, plot_path)
    if as_json:
        click.echo(json.dumps(result.to_json_dict()))
    else:
        click.echo(result.table())


def _run_with_bar(run, preset, view, kwargs):
    if True:
        with click.progressbar(length=1000, label="trials", file=sys.stderr) as bar:
            state = {"done": 0}

            def progress(f):
                n = int(1000 * f)
                bar.update(n - state["done"])
                state["done"] = n
                return True

            return run(preset, view, progress=progress, **kwargs)
