"""The options of the GIS products, each checked once.

:class:`RpcFitOptions` holds the options of :func:`pbsensor.fit_rpc` and
:class:`FootprintOptions` those of :func:`pbsensor.gis.footprint.footprint_feature`.
Each is a small frozen dataclass whose ``__post_init__`` is the one place where the
ranges and the rules between options are checked; the public functions build one from
their keyword arguments and hand it to their stages.

The exceptions are those the functions have always raised: :class:`RpcError` (field
``height_range``) for the height range of an RPC fit and
:class:`~pbsensor.errors.OptionError` (a ``ValueError``) for its grid;
:class:`InputError` naming the field for a footprint option.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence, Tuple, Union

from .._limits import MAX_RPC_ITERATIONS, check_resource
from .._validate import is_integer, set_frozen
from ..errors import InputError, OptionError, RpcError

__all__ = ["RpcFitOptions", "FootprintOptions", "parse_height_range"]

#: a DEM: a raster file, or a vectorized sampler ``f(lon, lat) -> (h, inside)``
Dem = Union[str, "os.PathLike[str]", Callable, None]


def parse_height_range(height_range: Sequence[float]) -> Tuple[float, float]:
    """``(low, high)`` as floats, increasing and finite; :class:`RpcError` otherwise.

    Examples
    --------
    >>> parse_height_range([-100, 2000])
    (-100.0, 2000.0)
    >>> try:
    ...     parse_height_range((100, -100))
    ... except RpcError as exc:
    ...     print(exc)
    field 'height_range': height range must be increasing finite numbers, got 100, -100
    """
    try:
        h_lo, h_hi = (float(v) for v in height_range)
    except (TypeError, ValueError):
        raise RpcError(
            f"height range must be two numbers, got {height_range!r}", field="height_range"
        ) from None
    if not (math.isfinite(h_lo) and math.isfinite(h_hi) and h_hi > h_lo):
        raise RpcError(
            f"height range must be increasing finite numbers, got {h_lo:g}, {h_hi:g}",
            field="height_range",
        )
    return h_lo, h_hi


# -- fit_rpc ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RpcFitOptions:
    """Options of :func:`pbsensor.fit_rpc` (the parameters of the same names), checked
    once.

    ``height_range`` is stored as two floats (``None``: −500 … 9000 m, or from the
    DEM), ``grid_size`` as two ints and ``n_layers``, ``n_iter``, ``n_rows``,
    ``n_cols`` as ints.

    Raises
    ------
    RpcError
        Both ``height_range`` and ``dem``, or a height range that is not two increasing
        finite numbers (field ``height_range``).
    OptionError
        ``n_layers`` not an integer ≥ 5, ``grid_size`` below 5 x 5, ``regularization`` not a finite
        number ≥ 0, ``n_iter`` not an integer ≥ 0, ``height_off`` not finite, or an image
        size that is not a positive integer.

    Examples
    --------
    >>> RpcFitOptions(height_range=(0, 100), grid_size=(11.0, 9)).grid_size
    (11, 9)
    >>> try:
    ...     RpcFitOptions(n_layers=3)
    ... except ValueError as exc:
    ...     print(exc)
    n_layers must be >= 5
    """

    height_range: Optional[Tuple[float, float]] = None
    dem: Dem = None
    grid_size: Tuple[int, int] = (21, 21)
    n_layers: int = 7
    height_off: Optional[float] = None
    regularization: float = 1e-14
    n_iter: int = 6
    n_rows: Optional[int] = None
    n_cols: Optional[int] = None
    sensor: Optional[str] = None

    def __post_init__(self) -> None:
        if self.dem is not None and self.height_range is not None:
            raise RpcError("give a height range or a DEM, not both", field="height_range")
        if self.height_range is not None:
            set_frozen(self, "height_range", parse_height_range(self.height_range))
        if self.n_layers < 5:
            raise OptionError("n_layers must be >= 5")
        if not is_integer(self.n_layers):
            raise OptionError(f"n_layers must be an integer, got {self.n_layers!r}")
        gr, gc = (int(v) for v in self.grid_size)
        if gr < 5 or gc < 5:
            raise OptionError("grid_size must be at least 5 x 5")
        set_frozen(self, "grid_size", (gr, gc))
        set_frozen(self, "n_layers", int(self.n_layers))
        # the fit's design matrix and guard grid grow with the nodes: bounded first
        check_resource("RPC fit points", gr * gc * int(self.n_layers), field="grid_size")
        if not (_finite_number(self.regularization) and self.regularization >= 0):
            raise OptionError(
                f"regularization must be a finite number >= 0, got {self.regularization!r}"
            )
        if not (is_integer(self.n_iter) and self.n_iter >= 0):
            raise OptionError(f"n_iter must be an integer >= 0, got {self.n_iter!r}")
        if self.n_iter > MAX_RPC_ITERATIONS:
            raise OptionError(
                f"n_iter must be at most {MAX_RPC_ITERATIONS} (the fit converges in 3 to 5 "
                f"reweightings), got {self.n_iter!r}"
            )
        set_frozen(self, "n_iter", int(self.n_iter))
        if self.height_off is not None and not _finite_number(self.height_off):
            raise OptionError(f"height_off must be a finite number, got {self.height_off!r}")
        for name in ("n_rows", "n_cols"):
            v = getattr(self, name)
            if v is not None:
                if not (is_integer(v) and v >= 1):
                    raise OptionError(f"{name} must be a positive integer, got {v!r}")
                set_frozen(self, name, int(v))


def _finite_number(value: Any) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False


# -- footprint -----------------------------------------------------------------------------


@dataclass(frozen=True)
class FootprintOptions:
    """Options of :func:`pbsensor.gis.footprint.footprint_feature` (the parameters of the
    same names), checked once.

    ``h`` is stored as a float (or ``None``: the source's reference height), ``size``
    as two ints (or ``None``: the source's size) and ``max_vertices`` as an int.

    Raises
    ------
    InputError
        Naming the field: ``size`` not two positive integers, ``height`` not a finite
        number, ``tol_px`` not positive, ``max_vertices`` not a positive integer.

    Examples
    --------
    >>> FootprintOptions(h=100, size=(35714.0, 30000)).size
    (35714, 30000)
    >>> try:
    ...     FootprintOptions(tol_px=0)
    ... except InputError as exc:
    ...     print(exc)
    field 'tol_px': tolerance must be positive, got 0
    """

    h: Optional[float] = None
    dem: Dem = None
    tol_px: float = 0.05
    max_vertices: int = 1 << 16
    size: Optional[Tuple[int, int]] = None

    def __post_init__(self) -> None:
        if self.size is not None:
            set_frozen(self, "size", check_size(self.size))
        if self.h is not None:
            set_frozen(self, "h", finite_height(self.h, self.h))
        if not self.tol_px > 0:
            raise InputError(f"tolerance must be positive, got {self.tol_px!r}", field="tol_px")
        if not (is_integer(self.max_vertices) and self.max_vertices >= 1):
            raise InputError(
                f"max_vertices must be a positive integer, got {self.max_vertices!r}",
                field="max_vertices",
            )
        set_frozen(self, "max_vertices", int(self.max_vertices))


def check_size(size: Any) -> Tuple[int, int]:
    """``(rows, cols)`` as two positive ints; :class:`InputError` (field ``size``)
    otherwise.

    Examples
    --------
    >>> check_size([10, 20.0])
    (10, 20)
    """
    try:
        n_rows, n_cols = (int(v) for v in size)
        ok = all(int(v) == float(v) for v in size) and n_rows >= 1 and n_cols >= 1
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(
            f"image size must be two positive integers (rows, cols), got {size!r}", field="size"
        )
    return n_rows, n_cols


def finite_height(value: Any, given: Any) -> float:
    """``value`` as a finite float; :class:`InputError` (field ``height``, naming
    ``given``, the value the caller gave) otherwise.

    Examples
    --------
    >>> finite_height(12, 12)
    12.0
    """
    try:
        h = float(value)
    except (TypeError, ValueError):
        h = math.nan
    if not math.isfinite(h):
        raise InputError(f"height must be a finite number, got {given!r}", field="height")
    return h
