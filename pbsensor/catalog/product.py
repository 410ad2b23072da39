"""One product -> one STAC Item: the per-product work of a catalog, in plain Python.

:func:`product_item` opens a product (anything :func:`pbsensor.load_scene` accepts, or
an RPC file / raster with RPC metadata), computes its footprint (the Item's geometry),
optionally fits an RPC (written next to the Item as an asset), a geolocation summary
and the view angles at the image centre, and returns the STAC Item as a dict (STAC
1.0.0, with the ``view`` extension, and ``sat`` for physical models whose orbit is
known).  Nothing here knows about Dask: :mod:`pbsensor.catalog.build` only schedules
this function.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import re
import warnings
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ..errors import InputError, MissingDependencyError, PbsensorError, ProjectionError
from ..gis._common import image_size, reference_height
from ..gis.angles import view_angles
from ..gis.footprint import footprint_feature
from ..gis.geoloc import geolocation_grid
from ..gis.rpc_fit import fit_rpc
from ..io.rpc_files import read_rpc, write_rpc
from ..io.scene import load_scene, save_scene
from ..sensor.rpc import RPC
from ..sensor.scene import Scene

__all__ = ["STAC_VERSION", "open_product", "item_id_for", "product_item", "pystac_module"]

#: The STAC version the Items and the Catalog are written in.
STAC_VERSION = "1.0.0"
#: Grid nodes per image side of the geolocation summary's tie-point grid.
GRID_NODES = 16

_MEDIA = {
    ".json": "application/json",
    ".xml": "application/xml",
    ".txt": "text/plain",
    ".rpb": "text/plain",
    ".tif": "image/tiff; application=geotiff",
    ".tiff": "image/tiff; application=geotiff",
}


def pystac_module():
    """``pystac``, set to write :data:`STAC_VERSION`; MissingDependencyError if absent."""
    try:
        import pystac  # optional: the catalog extra
    except ImportError:
        raise MissingDependencyError(
            "STAC catalogs need pystac: pip install 'pbsensor[catalog]'"
        ) from None
    pystac.set_stac_version(STAC_VERSION)
    return pystac


def open_product(path: Union[str, os.PathLike[str]]) -> Union[Scene, RPC]:
    """The scene (:func:`load_scene`: scene JSON, ``"demo"``, product metadata) or the
    RPC (:func:`read_rpc`: RPC file or raster) of ``path``."""
    text = os.fspath(path)
    if text == "demo" or text.lower().endswith(".json"):
        return load_scene(text)
    try:
        return load_scene(text)
    except InputError as scene_exc:
        try:
            return read_rpc(text)
        except InputError:
            raise scene_exc from None


def item_id_for(path: Union[str, os.PathLike[str]]) -> str:
    """A file-name-safe Item id from the input's name (``demo`` for the demo scene)."""
    text = os.fspath(path)
    stem = "demo" if text == "demo" else Path(text).name
    for suffix in (".json", ".xml", ".txt", ".rpb", ".tif", ".tiff"):
        if stem.lower().endswith(suffix) and len(stem) > len(suffix):
            stem = stem[: -len(suffix)]
            break
    return re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._") or "product"


def _iso(t: _dt.datetime) -> str:
    return t.astimezone(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _times(path: str, source) -> dict:
    """STAC datetime fields: the scene's acquisition interval when it has a start time,
    else the input file's modification time (``pbsensor:datetime_source`` says which)."""
    start = getattr(source, "start_time", None)
    if start is not None:
        t0 = _dt.datetime.fromisoformat(start.replace("Z", "+00:00"))
        t1 = t0 + _dt.timedelta(seconds=float(source.duration_s))
        return {
            "datetime": _iso(t0),
            "start_datetime": _iso(t0),
            "end_datetime": _iso(t1),
            "pbsensor:datetime_source": "acquisition",
        }
    if os.path.exists(path):
        t = _dt.datetime.fromtimestamp(os.stat(path).st_mtime, _dt.timezone.utc)
        return {"datetime": _iso(t), "pbsensor:datetime_source": "file_mtime"}
    t = _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)
    return {"datetime": _iso(t), "pbsensor:datetime_source": "unknown"}


def _round(x: float, nd: int = 6) -> Optional[float]:
    x = float(x)
    return round(x, nd) if math.isfinite(x) else None


def _geolocation_summary(source, n_rows: int, n_cols: int, h: float) -> dict:
    model = source.model if isinstance(source, Scene) else source
    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    lon, lat = model.localize(rc, cc, h)
    step = max(1, int(math.ceil(max(n_rows, n_cols) / GRID_NODES)))
    try:
        grid = geolocation_grid(source, step=step, h=h, check=True)
    except ProjectionError:
        if not hasattr(model, "replace") or not hasattr(model, "n_rows"):
            raise
        # the grid's last row overshoots the image by up to a step, past the end of a
        # product's ephemeris/attitude: summarise the rows a whole number of steps covers
        n_in = (n_rows - 1) // step * step + 1
        grid = geolocation_grid(model.replace(n_rows=n_in), step=step, h=h, check=True)
    return {
        "height_m": _round(h, 3),
        "center_lon_deg": _round(lon, 9),
        "center_lat_deg": _round(lat, 9),
        "grid_step_px": step,
        "grid_max_error_m": _round(grid.max_error_m, 6),
        "grid_max_error_px": _round(grid.max_error_px, 6),
    }


def _view(source, n_rows: int, n_cols: int, h: float) -> tuple[dict, Optional[float]]:
    """STAC view fields at the image centre, and the mean GSD (m)."""
    model = source.model if isinstance(source, Scene) else source
    rc, cc = 0.5 * (n_rows - 1), 0.5 * (n_cols - 1)
    inc, az, gsd_r, gsd_c = view_angles(model, rc, cc, h)
    # pbsensor's azimuth points from the ground to the satellite; STAC's view:azimuth is
    # measured at the sub-satellite point, towards the scene centre: the opposite way
    out = {"view:incidence_angle": _round(inc), "view:azimuth": _round((az + 180.0) % 360.0)}
    if isinstance(source, Scene):
        S, u = model.ray(rc, cc)
        down = -np.asarray(model.earth.up(S.reshape(3, 1))).ravel()
        cos_off = float(np.clip(np.dot(u, down) / np.linalg.norm(down), -1.0, 1.0))
        out["view:off_nadir"] = _round(math.degrees(math.acos(cos_off)))
    return out, 0.5 * (gsd_r + gsd_c)


def _orbit_state(scene: Scene) -> Optional[str]:
    """``ascending``/``descending`` from the Earth-fixed velocity at the scene centre."""
    m = scene.model
    platform = getattr(m, "orbit", None) or getattr(m, "platform", None)  # IPOL / product
    if platform is None:
        return None
    tc = float(scene.time_of_row(0.5 * (scene.n_rows - 1)))
    S, _ = platform.state(np.array([tc - 0.5, tc + 0.5]), m.earth)
    vz = float(np.asarray(S)[1, 2] - np.asarray(S)[0, 2])
    if not math.isfinite(vz) or vz == 0.0:
        return None
    return "ascending" if vz > 0 else "descending"


def product_item(
    path: Union[str, os.PathLike[str]],
    *,
    item_id: Optional[str] = None,
    out_dir: Union[str, os.PathLike[str], None] = None,
    dem=None,
    rpc: bool = True,
) -> dict:
    """The STAC Item (a dict) of one product.

    Parameters
    ----------
    path : path or "demo"
        A scene JSON / product metadata file (:func:`pbsensor.load_scene`), or an RPC
        file / raster with RPC metadata (:func:`pbsensor.io.rpc_files.read_rpc`).
    item_id : str, optional
        Default: :func:`item_id_for` of ``path``.
    out_dir : path, optional
        The catalog's root: the fitted RPC (and the demo scene's JSON) are written to
        ``out_dir/<item_id>/``.  Without it, no RPC is written.
    dem : path or callable, optional
        Footprint vertices iterated to this DEM's heights (see :func:`footprint_feature`).
    rpc : bool
        Fit a terrain-independent RPC to a physical model (an RPC input is its own
        RPC asset).

    Raises
    ------
    PbsensorError
        Anything that makes the product unusable (unreadable input, a footprint that
        cannot be computed ...), as one line naming the input.

    Examples
    --------
    >>> item = product_item("demo", rpc=False)
    >>> item["properties"]["pbsensor:rows"], item["properties"]["sat:orbit_state"]
    (35714, 'descending')
    """
    text = os.fspath(path)
    iid = item_id or item_id_for(text)
    source = open_product(text)
    is_scene = isinstance(source, Scene)
    n_rows, n_cols = image_size(source)
    h = reference_height(source)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        feat = footprint_feature(source, dem=dem)
    props: dict[str, Any] = {}
    props.update(_times(text, source))
    view, gsd = _view(source, n_rows, n_cols, h)
    props.update(view)
    if gsd is not None and math.isfinite(gsd):
        props["gsd"] = _round(gsd, 4)
    extensions = ["https://stac-extensions.github.io/view/v1.0.0/schema.json"]
    if is_scene:
        state = _orbit_state(source)
        if state is not None:
            props["sat:orbit_state"] = state
            extensions.append("https://stac-extensions.github.io/sat/v1.0.0/schema.json")
        if source.instrument_preset:
            props["instruments"] = [source.instrument_preset]
        elif getattr(source, "sensor", None):  # a vendor product: its sensor's name
            props["instruments"] = [str(source.sensor)]
    props["pbsensor:model"] = "pushbroom" if is_scene else "rpc"
    props["pbsensor:rows"] = n_rows
    props["pbsensor:cols"] = n_cols
    props["pbsensor:footprint_vertices"] = int(feat["properties"].get("vertices", 0))
    if caught:
        props["pbsensor:warnings"] = sorted({str(w.message).splitlines()[0] for w in caught})
    props["pbsensor:geolocation"] = _geolocation_summary(source, n_rows, n_cols, h)

    assets: dict[str, dict] = {}
    item_dir = None if out_dir is None else Path(out_dir) / iid
    if text == "demo":
        if item_dir is not None:
            item_dir.mkdir(parents=True, exist_ok=True)
            save_scene(source, item_dir / f"{iid}.scene.json")  # type: ignore[arg-type]
            assets["metadata"] = _asset(f"./{iid}.scene.json", "application/json", "Scene")
    else:
        media = _MEDIA.get(Path(text).suffix.lower(), "application/octet-stream")
        key = "metadata" if is_scene else "rpc"
        title = "Product metadata" if is_scene else "RPC (input)"
        assets[key] = _asset(str(Path(text).resolve()), media, title)
    if is_scene and rpc:
        fitted, report = fit_rpc(source)
        props["pbsensor:rpc_fit_max_error_px"] = _round(
            max(report.g2i_max_px, report.i2g_max_px), 9
        )
        if item_dir is not None:
            item_dir.mkdir(parents=True, exist_ok=True)
            write_rpc(fitted, item_dir / f"{iid}_RPC.TXT")
            assets["rpc"] = _asset(f"./{iid}_RPC.TXT", "text/plain", "RPC00B fitted by pbsensor")

    return {
        "type": "Feature",
        "stac_version": STAC_VERSION,
        "stac_extensions": extensions,
        "id": iid,
        "geometry": feat["geometry"],
        "bbox": feat["bbox"],
        "properties": props,
        "links": [],
        "assets": assets,
    }


def _asset(href: str, media: str, title: str) -> dict:
    return {"href": href, "type": media, "title": title, "roles": ["metadata"]}


def failure_line(path: Union[str, os.PathLike[str]], exc: BaseException) -> str:
    """One line for a product that failed: the input and the error's first line."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if not isinstance(exc, PbsensorError):
        msg = f"{type(exc).__name__}: {msg}"
    where = os.fspath(path)
    return msg if msg.startswith(where) else f"{where}: {msg}"
