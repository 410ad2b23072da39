"""``pbsensor simulate``: the IPOL §4 Monte Carlo (Algorithm 4) of the refinement.

Every option is checked (:func:`pbsensor.refine.simulate.validate_simulation`) before anything
runs; a bad value is a click usage error naming the option (exit status 2), nothing is
run or written.  The progress bar is drawn on stderr only when stderr is a terminal.
"""

from __future__ import annotations

import json
import math
import sys

import click

from ..io.atomic import check_writable
from ..refine.options import LAYOUTS, METHODS, NOISES
from ..refine.simulate import plot_simulation, validate_simulation
from ..refine.simulate import simulate as run
from .options import bound_option, rejection_option
from .safety import files


def _floats(n):
    """A click callback: ``"5,1,192"`` -> ``[5.0, 1.0, 192.0]`` (``n`` finite numbers)."""

    def convert(ctx, param, text):
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            raise click.BadParameter(
                f"expected {n} comma-separated numbers, got {text!r}"
            ) from None
        if len(vals) != n:
            raise click.BadParameter(f"expected {n} comma-separated numbers, got {text!r}")
        if not all(math.isfinite(v) for v in vals):
            raise click.BadParameter(f"expected finite numbers, got {text!r}")
        return vals

    return convert


def _points(ctx, param, text):
    """A click callback: ``"r,c;r,c"`` -> ``[(r, c), (r, c)]`` (``None`` stays ``None``)."""
    if text is None:
        return None
    pts = []
    for k, item in enumerate(p for p in text.split(";") if p.strip()):
        try:
            r, c = (float(v) for v in item.split(","))
        except ValueError:
            raise click.BadParameter(f"point {k + 1} {item!r} is not 'row,col'") from None
        if not (math.isfinite(r) and math.isfinite(c)):
            raise click.BadParameter(f"point {k + 1} {item!r} is not finite")
        pts.append((r, c))
    if not pts:
        raise click.BadParameter("no point given (expected 'r,c;r,c;...')")
    return pts


@click.command("simulate")
@click.option(
    "--preset",
    default="pleiades",
    show_default=True,
    metavar="NAME",
    help="Sensor and orbit preset: pleiades, worldview2 or cbers2b_hrc.",
)
@click.option(
    "--view-deg",
    default="5,1,192",
    show_default=True,
    callback=_floats(3),
    metavar="R,P,H",
    help="Guidance: initial roll and pitch, and ground heading (degrees).",
)
@click.option(
    "--points",
    default=None,
    callback=_points,
    metavar="'r,c;r,c;...'",
    help="True GCP image points: row,col pairs (pixels) separated by ';'.",
)
@click.option(
    "--n-gcp",
    type=int,
    default=None,
    metavar="N",
    help="Number of GCPs placed by --layout (instead of --points).",
)
@click.option(
    "--layout",
    type=click.Choice(LAYOUTS),
    default="regular",
    show_default=True,
    help="GCP layout for --n-gcp: the benchmark diagonal, uniform random per "
    "trial, or rows within 2 % of the image height.",
)
@click.option(
    "--sigma-image-px",
    type=float,
    default=0.5,
    show_default=True,
    help="Noise on the GCP row and col (pixels; Gaussian sigma or sphere radius).",
)
@click.option(
    "--sigma-world-m",
    type=float,
    default=0.2,
    show_default=True,
    help="Noise on each ground coordinate of the GCPs (metres).",
)
@click.option(
    "--degree",
    "-d",
    type=int,
    default=3,
    show_default=True,
    help="Degree of the roll/pitch perturbation polynomial (and of the fit).",
)
@click.option(
    "--fit-degree", type=int, default=None, help="Degree of the fitted correction, if not --degree."
)
@click.option(
    "--eta-urad",
    type=float,
    default=50.0,
    show_default=True,
    help="Perturbation amplitude and refinement eta (µrad).",
)
@click.option(
    "--yaw-eta-urad",
    type=float,
    default=0.0,
    show_default=True,
    help="Amplitude of a yaw perturbation of the same kind (µrad; 0: none).",
)
@click.option(
    "--trials",
    type=int,
    default=100,
    show_default=True,
    help="Number of seeded Monte Carlo trials.",
)
@click.option(
    "--seed",
    type=int,
    default=0,
    show_default=True,
    help="Seed of the random generator (non-negative integer).",
)
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default="pointwise",
    show_default=True,
    help="Algorithm 3, or energy (21) minimised from its solution.",
)
@click.option(
    "--refine-yaw", is_flag=True, help="Also refine the yaw (energy 21 over roll, pitch and yaw)."
)
@click.option(
    "--noise",
    type=click.Choice(NOISES),
    default="gaussian",
    show_default=True,
    help="Gaussian noise, or uniform on the circle/sphere of radius sigma.",
)
@rejection_option
@bound_option
@click.option(
    "--duration-s", type=float, default=2.5, show_default=True, help="Scene duration (seconds)."
)
@click.option(
    "--node-lon-deg",
    type=float,
    default=30.0,
    show_default=True,
    help="lambda_0 of the orbit: longitude of the ascending node (degrees).",
)
@click.option(
    "--initial-position-deg",
    type=float,
    default=180.0,
    show_default=True,
    help="alpha_0 of the orbit: initial position on the orbit (degrees).",
)
@click.option(
    "--json",
    "as_json",
    is_flag=True,
    help="Print one JSON object (median, p90 and values of every metric).",
)
@click.option(
    "--plot",
    "plot_path",
    default=None,
    metavar="FILE",
    help="Write Figure 9 for the first trial (PNG).",
)
@files(outputs={"--plot": "plot_path"})
def simulate(
    preset,
    view_deg,
    points,
    n_gcp,
    layout,
    sigma_image_px,
    sigma_world_m,
    degree,
    fit_degree,
    eta_urad,
    yaw_eta_urad,
    trials,
    seed,
    method,
    refine_yaw,
    noise,
    rejection,
    bound,
    duration_s,
    node_lon_deg,
    initial_position_deg,
    as_json,
    plot_path,
):
    """Monte Carlo of the roll/pitch refinement (IPOL Algorithm 4, Tables 2-4).

    Prints the median and 90th percentile, before and after the refinement, of the
    roll and pitch errors (RMS over the scene, µrad) and of the localization error
    (eq. 42, m).

    \b
    Examples:
      pbsensor simulate --n-gcp 4 --degree 3 --trials 500 --seed 1
      pbsensor simulate --points "1000,2000;30000,25000" --degree 1 --json
      pbsensor simulate --n-gcp 10 --sigma-image-px 2 --sigma-world-m 2 --plot fig9.png
    """

    if points is None and n_gcp is None:
        raise click.UsageError("give --points or --n-gcp")
    if points is not None and n_gcp is not None:
        raise click.UsageError("give --points or --n-gcp, not both")
    view = view_deg
    kwargs = dict(
        points=points,
        n_gcp=n_gcp,
        layout=layout,
        sigma_image_px=sigma_image_px,
        sigma_world_m=sigma_world_m,
        degree=degree,
        fit_degree=fit_degree,
        eta_urad=eta_urad,
        yaw_eta_urad=yaw_eta_urad,
        trials=trials,
        seed=seed,
        method=method,
        refine_yaw=refine_yaw,
        noise=noise,
        rejection=rejection,
        bound=bound,
        duration_s=duration_s,
        node_lon_deg=node_lon_deg,
        initial_position_deg=initial_position_deg,
    )
    try:  # every input, before the progress bar starts
        validate_simulation(preset, view, **kwargs)
    except ValueError as exc:
        raise _as_option(click.get_current_context(), str(exc)) from None
    if plot_path:
        check_writable(plot_path)
    stream = sys.stderr if _isatty(sys.stderr) else None
    result = _run_with_bar(run, preset, view, kwargs, stream)
    if plot_path:
        plot_simulation(result, plot_path)
    if as_json:
        click.echo(json.dumps(result.to_json_dict()))
    else:
        click.echo(result.table())


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


def _as_option(ctx, message: str) -> click.UsageError:
    """``"points: ..."`` (the library's argument name first) -> the usage error of the
    option of that name (``Invalid value for '--points': ...``)."""
    name, sep, rest = message.partition(":")
    params = {p.name: p for p in ctx.command.params}
    if sep and name in params:
        return click.BadParameter(rest.strip(), ctx=ctx, param=params[name])
    return click.UsageError(message, ctx=ctx)


def _run_with_bar(run, preset, view, kwargs, stream, steps: int = 1000):
    """Run the simulation; with a ``stream`` (a terminal), draw a progress bar on it,
    updated at every progress tick of :func:`pbsensor.refine.simulate.simulate` (at least 25
    per run)."""
    if stream is None:
        return run(preset, view, **kwargs)
    with click.progressbar(length=steps, label="trials", file=stream) as bar:
        state = {"done": 0}

        def progress(fraction):
            n = int(steps * fraction)
            if n > state["done"]:
                bar.update(n - state["done"])
                state["done"] = n
            return True

        return run(preset, view, progress=progress, **kwargs)
