"""The sensor: instrument, pushbroom model, RPC model, scene, GDAL-style transformer.

* :class:`Instrument` and :data:`PRESETS` (``instrument``);
* :class:`PushbroomModel` — localization L (row, col, h -> lon, lat) and projection P
  (its inverse), vectorized (``model``);
* :class:`RPC` — the rational polynomial camera (RPC00B) with its GDAL metadata dict
  (``rpc``; its fit to a physical model is in :mod:`pbsensor.gis.rpc_fit`);
* :class:`Scene` — a model plus the image's name, times and provenance (``scene``;
  scene files are read and written by :mod:`pbsensor.io.scene`);
* :class:`Transformer` (``transformer``);
* :class:`ProductModel` — the physical model of a real product (``product_model``),
  built from a per-column line of sight (``line_of_sight``), a row -> time map
  (``line_timing``) and optional ray corrections (``corrections``);
* the typed protocols every component follows (``protocols``).

Layer: imports :mod:`pbsensor.attitude`, :mod:`pbsensor.platforms`,
:mod:`pbsensor.geodesy` and the base modules only.
"""

from .corrections import RayCorrections
from .instrument import PRESETS, Instrument
from .line_of_sight import DetectorArrayCamera, PolynomialLookAngles, TabulatedLookAngles
from .line_timing import AffineLineTiming, PiecewiseLineTiming
from .model import PushbroomModel
from .product_model import ProductModel
from .rpc import RPC
from .scene import Scene
from .transformer import Transformer

__all__ = [
    "Instrument",
    "PRESETS",
    "PushbroomModel",
    "ProductModel",
    "RPC",
    "Scene",
    "Transformer",
    "RayCorrections",
    "DetectorArrayCamera",
    "PolynomialLookAngles",
    "TabulatedLookAngles",
    "AffineLineTiming",
    "PiecewiseLineTiming",
]
