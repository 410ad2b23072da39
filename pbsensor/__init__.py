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
from .errors import (GcpError, InputError, PbsensorError, ProjectionError, RpcError,
                     SceneError)
from .guidance import guidance
from .instrument import PRESETS, Instrument
from .model import PushbroomModel
from .orbit import CircularOrbit
from .scene import Scene, load_scene, save_scene
from .transformer import Transformer
from .refine import refine_attitude  # noqa: E402  (issue 3)
from .gcps import read_gcps  # noqa: E402  (issue 3)
from .rpc import RPC, FitReport, fit_rpc
from .footprint import footprint

__all__ = [
    "__version__",
    "SphericalEarth",
    "Status",
    "Instrument",
    "PRESETS",
    "CircularOrbit",
    "PolynomialAttitude",
    "guidance",
    "PushbroomModel",
    "Transformer",
    "RPC",
    "FitReport",
    "fit_rpc",
    "footprint",
    "Scene",
    "load_scene",
    "save_scene",
    "PbsensorError",
    "InputError",
    "SceneError",
    "GcpError",
    "RpcError",
    "ProjectionError",
]
