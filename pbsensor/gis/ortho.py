"""Orthorectification by GDAL's warper.

The image is warped by ``gdal.Warp`` (GDAL's own engine, multi-threaded) through
GDAL's RPC transformer with ``RPC_DEM``: the RPC is the vendor's (an :class:`RPC`) or
our fit of the exact model (:func:`pbsensor.gis.rpc_fit.fit_rpc`, ~1e-4 px, over the
DEM's height range).  The image is attached to the RPC through an in-memory VRT, never
modified; the output is written to a temporary file and renamed.
"""

from __future__ import annotations

import math
import os
import uuid
from dataclasses import dataclass
from typing import Callable, Optional

from ..errors import InputError, MissingDependencyError, PbsensorError
from ..io.atomic import atomic_path, check_writable
from ..sensor.rpc import RPC
from ._common import _model_of, image_size, reference_height
from .angles import view_angles
from .rpc_fit import fit_rpc

__all__ = ["RESAMPLINGS", "OrthoReport", "orthorectify", "utm_crs"]

#: resampling names accepted (GDAL's)
RESAMPLINGS = ("near", "bilinear", "cubic", "cubicspline", "lanczos", "average")


@dataclass(frozen=True)
class OrthoReport:
    """What :func:`orthorectify` wrote."""

    path: str
    crs: str
    res: float
    width: int
    height: int
    rpc_source: str  # "vendor RPC" or "RPC fit of the exact model (max error ... px)"
    dem: Optional[str]

    def __str__(self) -> str:
        return (
            f"ortho: {self.path}, {self.width} x {self.height} px, {self.res:g} "
            f"{'deg' if self.crs == 'EPSG:4326' else 'm'} pixels in {self.crs}; "
            f"{self.rpc_source}; "
            + (f"terrain from {self.dem}" if self.dem else "no DEM (constant height)")
        )


def utm_crs(lon_deg: float, lat_deg: float) -> str:
    """The WGS 84 / UTM zone of a point (EPSG:326zz north, 327zz south).

    >>> utm_crs(2.35, 48.85), utm_crs(-149.5, -0.3)
    ('EPSG:32631', 'EPSG:32706')
    """
    zone = int(math.floor((lon_deg + 180.0) / 6.0)) % 60 + 1
    return f"EPSG:{32600 + zone if lat_deg >= 0 else 32700 + zone}"


def orthorectify(
    image,
    source,
    output,
    *,
    dem=None,
    res: Optional[float] = None,
    crs: Optional[str] = None,
    resampling: str = "bilinear",
    nodata: Optional[float] = None,
    cog: bool = False,
    threads: Optional[int] = None,
    progress: Optional[Callable] = None,
) -> OrthoReport:
    """Orthorectify ``image`` (a raster of the scene's size) onto ``output``.

    Parameters
    ----------
    image : path
        The raw image (any GDAL raster), ``n_rows`` x ``n_cols`` of the model.
    source : Scene, PushbroomModel or RPC
        The image's model: an RPC is used as it is; a physical model is fitted by an
        RPC first (over the DEM's heights).
    output : path
        The GeoTIFF (or COG) to write.
    dem : path, optional
        DEM raster (heights above the ellipsoid, or with a vertical CRS GDAL converts);
        without it the image is put at the model's reference height.
    res : float, optional
        Output pixel size in the CRS's units (default: the ground sampling distance
        at the scene centre, in metres or degrees).
    crs : str, optional
        Output CRS (default: the UTM zone of the scene centre).
    resampling : str
        One of :data:`RESAMPLINGS`.
    nodata : float, optional
        Output nodata value (default 0).
    cog : bool
        Write a Cloud Optimized GeoTIFF.
    threads : int, optional
        Warper threads (default: all CPUs).
    progress : callable, optional
        GDAL progress callback ``f(complete, message, data)``.

    Raises
    ------
    InputError
        Unreadable image, image of another size, unknown CRS or resampling, DEM off
        the scene; nothing is written then.
    """
    try:
        # osgeo: GDAL's warper is the engine here (GDAL's Python bindings)
        from osgeo import gdal, osr
    except ImportError:
        raise MissingDependencyError(
            "orthorectification runs GDAL's warper and needs GDAL's Python bindings "
            "(osgeo): pip install gdal==$(gdal-config --version), or apt install python3-gdal"
        ) from None

    gdal.UseExceptions()
    if resampling not in RESAMPLINGS:
        raise InputError(
            f"unknown resampling {resampling!r} (expected one of {', '.join(RESAMPLINGS)})",
            field="resampling",
        )
    check_writable(output)
    try:
        src = gdal.Open(str(image))
    except RuntimeError as exc:
        raise InputError(f"cannot open raster: {str(exc).splitlines()[0]}", path=image) from None
    size = (src.RasterYSize, src.RasterXSize)
    n_rows, n_cols = image_size(source)
    if size != (n_rows, n_cols):
        raise InputError(
            f"raster is {size[0]} rows x {size[1]} cols but the model is {n_rows} x {n_cols}",
            path=image,
        )
    model = _model_of(source)
    h0 = reference_height(source)
    if isinstance(model, RPC):
        rpc = model
        how = "vendor RPC"
    else:
        if dem is not None:  # the layers span the DEM's heights over the scene
            rpc, rep = fit_rpc(source, dem=dem, n_rows=n_rows, n_cols=n_cols)
        else:
            hr = (h0 - 500.0, h0 + 500.0)
            rpc, rep = fit_rpc(source, height_range=hr, n_rows=n_rows, n_cols=n_cols)
        how = f"RPC fit of the exact model (max error {rep.g2i_max_px:.1e} px)"
    # the scene centre: default CRS and resolution
    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    lon_c, lat_c = model.localize(rc, cc, h0)
    if not (math.isfinite(lon_c) and math.isfinite(lat_c)):
        raise PbsensorError("ortho: the scene centre cannot be localized")
    if crs is None:
        crs = utm_crs(lon_c, lat_c)
    osr.UseExceptions()
    srs = osr.SpatialReference()
    try:
        srs.SetFromUserInput(str(crs))
        wkt = srs.ExportToWkt()
    except RuntimeError:
        wkt = ""
    if not wkt:
        raise InputError(f"unknown CRS {crs!r}", field="crs")
    if res is None:
        _, _, gsd_r, gsd_c = view_angles(model, rc, cc, h0)
        gsd = math.sqrt(gsd_r * gsd_c)
        res = round(gsd / 111320.0, 9) if srs.IsGeographic() else round(gsd, 3)
    if not (res > 0 and math.isfinite(res)):
        raise InputError(f"resolution must be a positive number, got {res!r}", field="res")
    if dem is not None and not os.path.exists(str(dem)):
        raise InputError("DEM not found", path=dem)

    # the image with the RPC, in memory (the input file is never touched)
    vrt = f"/vsimem/pbsensor_ortho_{uuid.uuid4().hex}.vrt"
    try:
        gdal.Translate(vrt, src, format="VRT")
        ds = gdal.Open(vrt, gdal.GA_Update)
        ds.SetMetadata(rpc.to_gdal(), "RPC")
        ds.FlushCache()
        ds = None
        to = ["METHOD=RPC", "RPC_PIXEL_ERROR_THRESHOLD=1e-4", "RPC_MAX_ITERATIONS=40"]
        if dem is not None:
            to += [f"RPC_DEM={os.path.abspath(str(dem))}", "RPC_DEMINTERPOLATION=bilinear"]
        else:
            to += [f"RPC_HEIGHT={h0!r}"]
        n_thr = "ALL_CPUS" if threads is None else str(int(threads))
        fmt = "COG" if cog else "GTiff"
        co = ["COMPRESS=DEFLATE", "BIGTIFF=IF_SAFER"]
        co += [f"NUM_THREADS={n_thr}"] if cog else ["TILED=YES"]
        with atomic_path(output) as tmp:
            opts = gdal.WarpOptions(
                format=fmt,
                dstSRS=wkt,
                xRes=res,
                yRes=res,
                targetAlignedPixels=True,
                resampleAlg=resampling,
                dstNodata=0 if nodata is None else nodata,
                multithread=True,
                warpOptions=[f"NUM_THREADS={n_thr}"],
                transformerOptions=to,
                creationOptions=co,
                callback=progress,
            )
            try:
                out = gdal.Warp(str(tmp), vrt, options=opts)
            except RuntimeError as exc:
                raise PbsensorError(
                    f"ortho: GDAL's warper failed: {str(exc).splitlines()[0]}"
                ) from None
            if out is None:
                raise PbsensorError("ortho: GDAL's warper failed")
            width, height = out.RasterXSize, out.RasterYSize
            out = None
    finally:
        gdal.Unlink(vrt)
    return OrthoReport(
        str(output), str(crs), float(res), width, height, how, None if dem is None else str(dem)
    )
