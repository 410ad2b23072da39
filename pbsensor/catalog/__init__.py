"""Catalogs at scale: STAC Items of many products, scheduled by Dask, and out-of-core
grids (``localize`` over Dask arrays, to Zarr or COG).

The per-product function (:func:`product_item`) is plain Python; Dask, pystac and zarr
are optional (``pip install 'pbsensor[catalog]'``) and imported only when used, so
``import pbsensor`` does not need them.
"""

from .build import SCHEDULERS, CatalogResult, build_catalog, item_ids
from .grids import geolocation_arrays, localize_dask, write_cog, write_zarr
from .product import STAC_VERSION, item_id_for, open_product, product_item

__all__ = [
    "SCHEDULERS",
    "STAC_VERSION",
    "CatalogResult",
    "build_catalog",
    "item_ids",
    "item_id_for",
    "open_product",
    "product_item",
    "localize_dask",
    "geolocation_arrays",
    "write_zarr",
    "write_cog",
]
