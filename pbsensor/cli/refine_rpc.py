"""``pbsensor refine-rpc``: bias correction of a vendor RPC from GCPs (file to file).

The command reads an RPC (a raster with RPC metadata, ``_RPC.TXT``, ``.RPB`` or a
vendor file) and a GCP file, fits the image-space bias of Grodecki & Dial (2003)
(:func:`pbsensor.refine.rpc_bias.refine_rpc`), and writes a new RPC whose coefficients
include the correction: into the raster given as ``--rpc``, or to ``-o`` (a sidecar).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional, Tuple

import click
import numpy as np

from ..errors import RpcError
from ..io.atomic import check_writable, write_atomic
from ..io.gcps import read_gcps
from ..io.rpc_files import check_rpc_target, read_rpc, write_rpc, write_rpc_into_raster
from ..refine import rpc_bias
from .options import FiniteFloat, gcp_options
from .safety import files
from .sources import size_option, sized_rpc


def refine_rpc_workflow(
    *,
    rpc: str,
    gcp: str,
    model: str = "shift",
    output: Optional[str] = None,
    report: Optional[str] = None,
    gcp_crs: Optional[str] = None,
    gcp_sigma_px: float = 1.0,
    size: Optional[Tuple[int, int]] = None,
) -> str:
    """What ``pbsensor refine-rpc --rpc FILE --gcp GCPS`` runs; returns the text report.

    Every input and output is checked before anything is written; outputs are written
    atomically.

    Parameters
    ----------
    rpc : str
        The RPC source: a raster with RPC metadata (or sidecar), ``_RPC.TXT``, ``.RPB``
        or a vendor file.
    gcp : str
        GCP file (see :func:`pbsensor.io.gcps.read_gcps`).
    model : {"shift", "affine"}
    output : str, optional
        Where to write the new RPC: ``*.RPB`` (RPB) or any other name (``_RPC.TXT``
        format).  ``None`` writes it into the raster given as ``rpc`` (its RPC metadata
        domain), which must then be a raster.
    report : str, optional
        Write the report as JSON to this path.
    gcp_crs : str, optional
        CRS of the GCP coordinates when the file does not say.
    gcp_sigma_px : float
        Stated accuracy of the GCPs' image coordinates (px): the floor of the outlier
        rule and the yardstick of the RMS warning
        (:func:`pbsensor.refine.rpc_bias.refine_rpc`).
    size : (int, int), optional
        The image size (rows, cols) of an RPC that does not carry it (a bare
        ``_RPC.TXT``/``.RPB``); otherwise guessed, with a warning on stderr.

    Returns
    -------
    str
        The report: GCP residuals before and after, the correction and where the new
        RPC went.

    Raises
    ------
    PbsensorError
        A bad RPC, GCP file or output, or GCPs the RPC cannot describe.

    Examples
    --------
    >>> import os, tempfile, numpy as np, pbsensor
    >>> from pbsensor.io.rpc_files import write_rpc
    >>> d = tempfile.mkdtemp()
    >>> rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    >>> write_rpc(rpc, os.path.join(d, "in_RPC.TXT"))
    >>> lon, lat = rpc.localize([500.0, 30000.0], [800.0, 20000.0], 0.0)
    >>> with open(os.path.join(d, "g.csv"), "w") as f:
    ...     _ = f.write("id,row,col,lon,lat,h\\n")
    ...     _ = f.write(f"a,501.5,799,{float(lon[0])!r},{float(lat[0])!r},0\\n")
    ...     _ = f.write(f"b,30001.5,19999,{float(lon[1])!r},{float(lat[1])!r},0\\n")
    >>> text = refine_rpc_workflow(rpc=os.path.join(d, "in_RPC.TXT"),
    ...                            gcp=os.path.join(d, "g.csv"),
    ...                            output=os.path.join(d, "out_RPC.TXT"))
    >>> "row_shift_px = 1.5" in text
    True
    """

    src, size_note = sized_rpc(read_rpc(rpc), size, rpc)
    gcps = read_gcps(gcp, crs=gcp_crs)
    enabled = getattr(gcps, "enabled", None)
    if enabled is not None:
        gcps = gcps.subset(np.asarray(enabled, bool))
    if output is None:
        if not _is_raster(rpc):
            raise RpcError(
                "no output given: use -o FILE, or give a raster as --rpc to "
                "write the refined RPC into it",
                path=rpc,
            )
        check_rpc_target(rpc, n_rows=src.n_rows, n_cols=src.n_cols)
    else:
        out = Path(output)
        if not out.parent.exists():
            raise RpcError("output folder does not exist", path=out)
        if out.suffix.lower() in (".tif", ".tiff"):
            raise RpcError(
                "-o writes an RPC sidecar (_RPC.TXT or .RPB); to update a "
                "GeoTIFF, give it as --rpc without -o",
                path=out,
            )
    if report is not None and not Path(report).parent.exists():
        raise RpcError("report folder does not exist", path=report)
    new, rep = rpc_bias.refine_rpc(
        src,
        gcps.row,
        gcps.col,
        gcps.lon_deg,
        gcps.lat_deg,
        gcps.h,
        model,
        ids=list(gcps.id),
        path=gcp,
        gcp_sigma_px=gcp_sigma_px,
    )
    for i, why in rep.rejected:
        click.echo(f"Warning: GCP {i} rejected: {why}", err=True)
    for w in rep.warnings:
        click.echo(f"Warning: {w}", err=True)
    text = str(rep)
    if size_note is not None:
        text += f"\n  note: {size_note}"
    if output is None:
        write_rpc_into_raster(new, rpc)
        text += f"\n  new RPC written into {rpc}"
    else:
        write_rpc(new, output)
        text += f"\n  new RPC written to {output}"
    if report is not None:
        write_atomic(report, json.dumps(rep.to_dict(), indent=2) + "\n")
    return text


def _is_raster(path) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError:
        return False
    return head in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+")


def _sidecar_output(ctx, param, value):
    if value is not None and Path(value).suffix.lower() in (".tif", ".tiff"):
        raise click.BadParameter(
            "writes an RPC sidecar (_RPC.TXT or .RPB); to update a GeoTIFF, give it as "
            "--rpc without -o"
        )
    return value


@click.command("refine-rpc", short_help="Bias-correct a vendor RPC from GCPs; write a new RPC.")
@click.option(
    "--rpc",
    "rpc_path",
    required=True,
    metavar="FILE",
    help="The RPC: a raster with RPC metadata (GeoTIFF tag or sidecar), _RPC.TXT, .RPB "
    "or a vendor file (DIMAP, DigitalGlobe XML, IKONOS text).",
)
@gcp_options
@click.option(
    "--model",
    type=click.Choice(rpc_bias.MODELS),
    default="shift",
    show_default=True,
    help="Bias model in image space: a shift (>= 1 GCP) or an affine map (>= 3 GCPs).",
)
@click.option(
    "--gcp-sigma-px",
    "gcp_sigma_px",
    type=FiniteFloat(min=0, min_open=True),
    default=1.0,
    show_default=True,
    help="Stated accuracy of the GCPs' image coordinates (px): outliers are judged "
    "against it, and an RMS after correction far above it is a warning.",
)
@click.option(
    "-o",
    "--output",
    default=None,
    metavar="FILE",
    callback=_sidecar_output,
    help="Write the new RPC here: *.RPB, or _RPC.TXT format for any other name.  "
    "Without -o, the new RPC goes into the raster given as --rpc.",
)
@size_option
@click.option(
    "--report",
    "report_path",
    default=None,
    metavar="FILE.json",
    help="Write the report (residuals before/after, the correction) as JSON.",
)
@files(
    inputs={"--rpc": "rpc_path", "--gcp": "gcp_path"},
    outputs={"-o": "output", "--report": "report_path"},
    in_place={"--rpc (updated in place)": lambda kw: None if kw["output"] else kw["rpc_path"]},
)
def refine_rpc(rpc_path, gcp_path, gcp_crs, model, gcp_sigma_px, output, size, report_path):
    """Correct the bias of a vendor RPC from ground control points.

    Fits the image-space bias of Grodecki & Dial (2003) -- a shift, or an affine map
    of (row, col) -- to the GCPs, prints their residuals before and after, and writes
    a new RPC whose coefficients include the correction (refitted on the corrected
    grid), which GDAL and QGIS use like the original.  Every input and output is
    checked before anything is written.

    \b
    Examples:
      pbsensor refine-rpc --rpc image.tif --gcp gcps.csv
      pbsensor refine-rpc --rpc image.tif --gcp gcps.gpkg --model affine -o image_RPC.TXT
      pbsensor refine-rpc --rpc IMG_RPC.TXT --gcp gcps.csv --gcp-crs EPSG:32631 \\
          -o new.RPB --report report.json
    """
    check_writable(output, report_path)  # before anything is computed or written
    click.echo(
        refine_rpc_workflow(
            rpc=rpc_path,
            gcp=gcp_path,
            model=model,
            output=output,
            report=report_path,
            gcp_crs=gcp_crs,
            gcp_sigma_px=gcp_sigma_px,
            size=size,
        )
    )
