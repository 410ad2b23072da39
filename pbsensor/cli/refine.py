"""``pbsensor refine``: attitude refinement of a scene from ground control points.

The roll and pitch (and optionally yaw) correction polynomials of the IPOL paper:
Algorithm 3 (``--method pointwise``) or the energy (21) minimisation
(``--method global``), through :func:`pbsensor.refine.refine_attitude`.  The sibling
commands are ``pbsensor refine-rpc`` (vendor RPC bias correction,
:mod:`pbsensor.cli.refine_rpc`) and ``pbsensor bundle`` (bundle adjustment,
:mod:`pbsensor.cli.bundle`).

Until 0.3 the old spellings still work, with one deprecation line on stderr:
``pbsensor refine --rpc ...`` runs ``pbsensor refine-rpc ...`` and
``pbsensor refine --method bundle ...`` runs ``pbsensor bundle ...`` with the same
arguments (``--method bundle`` dropped), parsed and validated by that command alone.
"""

from __future__ import annotations

import io

import click
import numpy as np

from ..errors import PbsensorError
from ..io.atomic import check_writable, write_atomic
from ..io.gcps import read_gcps
from ..io.scene import load_scene, save_scene
from ..refine import refine_attitude
from ..refine.options import LOSSES, METHODS
from ..refine.report import RefinementReport
from .bundle import bundle
from .options import FiniteFloat, bound_option, gcp_options, rejection_option
from .refine_rpc import refine_rpc
from .safety import check_degree, files, strict_numbers
from .words import in_cli_words

#: the release that drops the old spellings
_REMOVED_IN = "0.3"

#: key of the translated old spelling in ``ctx.meta`` (between parse_args and invoke)
_LEGACY = "pbsensor.refine.legacy"

#: options of the old one-command ``refine`` that only its other modes had
_OLD_VALUE_OPTIONS = {"--rpc", "--model", "--check", "--sigmas"}


def translate_legacy(command: click.Command, args):
    """The new command and arguments for an old spelling of ``refine``, or ``None``.

    ``refine --rpc ...`` -> ``refine-rpc ...`` (same arguments);
    ``refine --method bundle ...`` -> ``bundle ...`` (``--method bundle`` removed).
    Values of options are skipped, so a file named ``--rpc`` is not mistaken for the
    flag; nothing after ``--`` is looked at.

    Examples
    --------
    >>> cmd, new, old = translate_legacy(refine, ["--method", "bundle", "--scene", "s.json"])
    >>> cmd.name, new, old
    ('bundle', ['--scene', 's.json'], '--method bundle')
    >>> translate_legacy(refine, ["--scene", "demo", "-o", "--rpc"]) is None
    True
    """
    args = list(args)
    takes_value = set(_OLD_VALUE_OPTIONS)
    for p in command.params:
        if isinstance(p, click.Option) and not p.is_flag:
            takes_value.update(p.opts + p.secondary_opts)
    rpc, method = False, None  # method: (value, first token, number of tokens)
    i = 0
    while i < len(args):
        tok = args[i]
        if tok == "--":
            break
        name, eq, value = tok.partition("=") if tok.startswith("--") else (tok, "", "")
        if name == "--rpc":
            rpc = True
        elif name == "--method":
            if eq:
                method = (value, i, 1)
            elif i + 1 < len(args):
                method = (args[i + 1], i, 2)
        i += 2 if name in takes_value and not eq else 1
    if rpc:
        return refine_rpc, args, "--rpc"
    if method is not None and method[0] == "bundle":
        _, k, n = method
        return bundle, args[:k] + args[k + n :], "--method bundle"
    return None


class _RefineCommand(click.Command):
    """``refine``, which also runs the old spellings of its former modes (for one
    release): the arguments go, untouched but for ``--method bundle``, to the new
    command, which parses and validates them as its own."""

    def parse_args(self, ctx, args):
        legacy = None if ctx.resilient_parsing else translate_legacy(self, args)
        if legacy is None:
            return super().parse_args(ctx, args)
        ctx.meta[_LEGACY] = legacy
        return []

    def invoke(self, ctx):
        legacy = ctx.meta.pop(_LEGACY, None)
        if legacy is None:
            return super().invoke(ctx)
        command, args, old = legacy
        strict_numbers(command)  # the strict number options of the new command
        click.echo(
            f"Warning: pbsensor refine {old} is deprecated and will be removed in "
            f"{_REMOVED_IN}; use pbsensor {command.name}",
            err=True,
        )
        with command.make_context(command.name, args, parent=ctx.parent) as sub:
            return command.invoke(sub)


_POSITIVE = FiniteFloat(min=0, min_open=True)


@click.command(
    "refine",
    cls=_RefineCommand,
    short_help="Refine the attitude of a scene (roll, pitch, yaw) from GCPs.",
)
@click.option(
    "--scene",
    "scene_path",
    required=True,
    metavar="demo|FILE",
    help="Scene JSON, product metadata file (WorldView .XML, DIMAP DIM_*.XML, SPOT "
    "METADATA.DIM) or 'demo' (the built-in Pleiades scene).",
)
@gcp_options
@click.option(
    "--method",
    type=click.Choice(METHODS),
    default="pointwise",
    show_default=True,
    help="IPOL Algorithm 3 (pointwise samples + bounded polynomial fit), or the "
    "energy (21) minimised from its answer (needs scipy).",
)
@click.option(
    "--refine-yaw",
    is_flag=True,
    help="Then also refine the yaw: energy (21) over roll, pitch and yaw (needs scipy).",
)
@click.option(
    "--eta-urad",
    type=_POSITIVE,
    default=50.0,
    show_default=True,
    help="Nominal roll/pitch accuracy eta (µrad): the bound of the correction.",
)
@click.option(
    "--degree",
    type=click.IntRange(min=0),
    default=3,
    show_default=True,
    help="Degree of the roll/pitch correction polynomials.",
)
@rejection_option
@bound_option
@click.option(
    "--gcp-sigma-px",
    type=_POSITIVE,
    default=1.0,
    show_default=True,
    help="A-priori accuracy of the GCP image coordinates (px).",
)
@click.option(
    "--gcp-sigma-m",
    type=_POSITIVE,
    default=1.0,
    show_default=True,
    help="A-priori accuracy of the GCP ground coordinates (m).",
)
@click.option(
    "--loss",
    default="linear",
    show_default=True,
    type=click.Choice(LOSSES),
    help="Loss of the global fit (robust losses down-weight outliers).",
)
@click.option(
    "-o",
    "--output",
    required=True,
    metavar="FILE.json",
    help="Write the refined scene here (JSON).",
)
@click.option(
    "--report",
    "report_path",
    default=None,
    metavar="FILE.csv",
    help="Per-GCP report (CSV), with FILE.summary.json beside it (RMSE, "
    "coefficients, covariances, warnings).",
)
@click.option(
    "--plot",
    "plot_path",
    default=None,
    metavar="FILE.png",
    help="Residual plot (PNG; needs matplotlib).",
)
@files(
    inputs={"--scene": "scene_path", "--gcp": "gcp_path"},
    outputs={
        "-o": "output",
        "--report": "report_path",
        "--report (its summary)": lambda kw: (
            kw["report_path"] and RefinementReport.summary_path(kw["report_path"])
        ),
        "--plot": "plot_path",
    },
)
def refine(
    scene_path,
    gcp_path,
    gcp_crs,
    method,
    refine_yaw,
    eta_urad,
    degree,
    rejection,
    bound,
    gcp_sigma_px,
    gcp_sigma_m,
    loss,
    output,
    report_path,
    plot_path,
):
    """Refine the attitude of a scene from ground control points.

    Fits roll and pitch correction polynomials (IPOL Algorithm 3, or the energy (21)
    with --method global; the yaw too with --refine-yaw), prints the per-GCP
    residuals before and after, the RMSE and every coefficient with its 1-sigma, and
    writes the refined scene.  Every input and output is checked before anything is
    written.

    
    Examples:
      pbsensor refine --scene demo --gcp gcps.csv -o refined.json --report r.csv
      pbsensor refine --scene s.json --gcp gcps.gpkg --method global --refine-yaw -o r.json
      pbsensor refine --scene s.json --gcp gcps.csv --gcp-crs EPSG:32631 -o r.json
      pbsensor refine --scene demo --gcp gcps.csv -o r.json --plot residuals.png
      pbsensor refine --scene wv_image.XML --gcp gcps.csv -o refined.json

    
    A vendor RPC: pbsensor refine-rpc.  A bundle adjustment: pbsensor bundle.
    (Their old spellings, pbsensor refine --rpc ... and pbsensor refine --method
    bundle ..., still run them until 0.3, with a deprecation warning.)
    """
    check_writable(output, report_path, plot_path)  # before anything is computed or written
    scene = load_scene(scene_path)
    gcps = read_gcps(gcp_path, crs=gcp_crs)
    result = refine_attitude(
        scene,
        gcps,
        eta_urad=eta_urad,
        degree=degree,
        method=method,
        refine_yaw=refine_yaw,
        rejection=rejection,
        bound=bound,
        gcp_sigma_px=gcp_sigma_px,
        gcp_sigma_m=gcp_sigma_m,
        loss=loss,
    )
    rep = result.report
    check_degree(rep, gcp_path)  # an explicit --degree the GCPs cannot fit: refused
    png = _residual_plot(rep, scene.time_of_row, scene.n_rows) if plot_path else None
    save_scene(result.scene, output)
    if report_path:
        rep.to_csv(report_path)
    if png is not None:
        write_atomic(plot_path, png)
    click.echo(in_cli_words(rep.summary_table()))
    click.echo(rep.gcp_table())


def _residual_plot(rep, time_of_row, n_rows) -> bytes:
    """Image residuals before/after per GCP (bar chart), and the pointwise samples with
    the fitted roll and pitch corrections over the scene."""

    try:
        # matplotlib: optional extra [plot], only plots need it
        from matplotlib.figure import Figure
    except ImportError:
        raise PbsensorError("--plot needs matplotlib (pip install 'pbsensor[plot]')") from None
    fig = Figure(figsize=(10, 4), dpi=90)
    a1, a2 = fig.subplots(1, 2)
    k = np.arange(len(rep))
    a1.bar(k - 0.2, rep.image_residual_before_px, 0.4, color="tab:red", label="before")
    a1.bar(k + 0.2, rep.image_residual_after_px, 0.4, color="tab:blue", label="after")
    a1.set_xticks(k)
    a1.set_xticklabels(rep.id, rotation=90, fontsize=7)
    a1.set_ylabel("image residual (px)")
    a1.legend()
    u = rep.used
    a2.plot(rep.row[u], rep.roll_sample_urad[u], "o", label="roll samples")
    a2.plot(rep.row[u], rep.pitch_sample_urad[u], "s", label="pitch samples")
    if (~u).any():
        a2.plot(rep.row[~u], rep.roll_sample_urad[~u], "x", color="k", label="not used")
    rows = np.linspace(0, n_rows - 1, 200)
    t = time_of_row(rows)
    for coef, color, name in (
        (rep.roll_correction, "tab:blue", "roll"),
        (rep.pitch_correction, "tab:orange", "pitch"),
    ):
        if len(coef):
            a2.plot(
                rows,
                1e6 * np.polynomial.polynomial.polyval(t, coef),
                "-",
                color=color,
                label=f"fitted {name} correction",
            )
    a2.set_xlabel("row")
    a2.set_ylabel("pointwise - measured (µrad)")
    a2.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()
