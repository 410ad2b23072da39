"""Where the project's shared data lives: ``../shared`` beside the repository (as CI lays
it out), else ``$PBSENSOR_SHARED``, else ``/work/shared``."""

import importlib.util
import os
from pathlib import Path

_REPO = Path(__file__).resolve().parent.parent


def _find():
    for cand in (os.environ.get("PBSENSOR_SHARED"), _REPO.parent / "shared", "/work/shared"):
        if cand and (Path(cand) / "data" / "vendor_rpc").is_dir():
            return Path(cand)
    raise RuntimeError("shared/ data not found beside the repository; set PBSENSOR_SHARED")


SHARED = _find()
VENDOR_DIR = str(SHARED / "data" / "vendor_rpc")


def write_dem(path, Z, gt, crs="EPSG:4326", nodata=None):
    """Write heights ``Z`` (rows north to south) as a one-band float32 GeoTIFF with the
    GDAL geotransform ``gt``; with ``nodata``, non-finite cells are written as it and
    the band declares it.  Returns the path as a string."""
    import numpy as np
    import rasterio
    from rasterio.transform import Affine

    ny, nx = Z.shape
    extra = {} if nodata is None else {"nodata": nodata}
    values = Z if nodata is None else np.where(np.isfinite(Z), Z, nodata)
    with rasterio.open(
        path,
        "w",
        driver="GTiff",
        width=nx,
        height=ny,
        count=1,
        dtype="float32",
        crs=crs,
        transform=Affine.from_gdal(*gt),
        **extra,
    ) as ds:
        ds.write(values.astype("float32"), 1)
    return str(path)


#: modules of the package that exist only with an optional dependency (the test walks
#: over every module skip them where it is missing)
OPTIONAL_MODULES = {"pbsensor.sensor._kernels_numba": "numba"}


def importable(name):
    """Whether the module ``name`` of the package can be imported here."""
    need = OPTIONAL_MODULES.get(name)
    return need is None or importlib.util.find_spec(need) is not None
