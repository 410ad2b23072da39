"""pbsensor: physical sensor model for orbiting pushbroom cameras.

Core (numpy, scipy, pyproj only): the camera model of de Franchis et al. (IPOL 2015) —
localization ``L`` (row, col, h -> lon, lat) and projection ``P`` (the inverse) —, the
physical models of real products (WorldView, SPOT 6/7, Pléiades, Pléiades Neo, SPOT 1–5:
:func:`read_product`), scenes, and a GDAL-style :class:`Transformer`.

>>> import pbsensor
>>> scene = pbsensor.load_scene("demo")
>>> lon, lat = scene.model.localize(0.0, 0.0, 0.0)

``load_scene`` takes a scene JSON, ``"demo"`` or a product metadata file
(``pbsensor.load_scene("DIM_SPOT6_P_....XML")``).
"""

from ._version import __version__
from .attitude.guidance import guidance
from .attitude.orbit_attitude import OrbitAttitude
from .attitude.polynomial import PolynomialAttitude
from .enums import Status
from .errors import (
    GcpError,
    InputError,
    PbsensorError,
    ProductError,
    ProjectionError,
    RpcError,
    SceneError,
)
from .geodesy.sphere import SphericalEarth
from .geodesy.wgs84 import WGS84Earth
from .gis.footprint import footprint
from .gis.rpc_fit import FitReport, fit_rpc
from .gis.triangulate import triangulate
from .io.gcps import GcpSet, read_gcps
from .io.scene import load_scene, save_scene
from .platforms import PolynomialPlatform, StateVectorEphemeris, UCLKeplerPlatform
from .platforms.circular import CircularOrbit
from .readers import detect_product, read_product
from .refine import Refinement, refine_attitude
from .sensor.instrument import PRESETS, Instrument
from .sensor.model import PushbroomModel
from .sensor.product_model import ProductModel
from .sensor.rpc import RPC
from .sensor.scene import Scene
from .sensor.transformer import Transformer

__all__ = [
    "__version__",
    # model components
    "SphericalEarth",
    "WGS84Earth",
    "Status",
    "Instrument",
    "PRESETS",
    "CircularOrbit",
    "StateVectorEphemeris",
    "UCLKeplerPlatform",
    "PolynomialPlatform",
    "PolynomialAttitude",
    "OrbitAttitude",
    "guidance",
    "PushbroomModel",
    "ProductModel",
    "Transformer",
    # scenes
    "Scene",
    "load_scene",
    "save_scene",
    # real products
    "read_product",
    "detect_product",
    # products
    "RPC",
    "FitReport",
    "fit_rpc",
    "footprint",
    "triangulate",
    # refinement
    "GcpSet",
    "read_gcps",
    "refine_attitude",
    "Refinement",
    # errors
    "PbsensorError",
    "InputError",
    "SceneError",
    "GcpError",
    "RpcError",
    "ProjectionError",
    "ProductError",
]
