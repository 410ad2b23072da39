"""pbsensor: physical sensor model for orbiting pushbroom cameras.

Core (numpy, scipy, pyproj only): the camera model of de Franchis et al. (IPOL 2015) —
localization ``L`` (row, col, h -> lon, lat) and projection ``P`` (the inverse) —, scenes,
and a GDAL-style :class:`Transformer`.

>>> import pbsensor
>>> scene = pbsensor.load_scene("demo")
>>> lon, lat = scene.model.localize(0.0, 0.0, 0.0)
"""

from ._version import __version__
from .attitude import PolynomialAttitude
from .earth import SphericalEarth, Status
from .errors import GcpError, InputError, PbsensorError, ProjectionError, RpcError, SceneError
from .footprint import footprint
from .gcps import GcpSet, read_gcps
from .guidance import guidance
from .instrument import PRESETS, Instrument
from .lookangles import OrbitAttitude
from .model import PushbroomModel
from .orbit import CircularOrbit
from .platforms import PolynomialPlatform, StateVectorEphemeris, UCLKeplerPlatform
from .refine import Refinement, refine_attitude
from .rpc import RPC, FitReport, fit_rpc
from .scene import Scene, load_scene, save_scene
from .transformer import Transformer
from .wgs84 import WGS84Earth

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
    "Transformer",
    # scenes
    "Scene",
    "load_scene",
    "save_scene",
    # products
    "RPC",
    "FitReport",
    "fit_rpc",
    "footprint",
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
]
