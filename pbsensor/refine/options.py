"""The options of the refinement and of its simulator, each checked once.

:class:`RefineOptions` holds the options of :func:`pbsensor.refine_attitude` and
:class:`SimulationOptions` those of :func:`pbsensor.refine.simulate.simulate`.  Each is a
small frozen dataclass whose ``__post_init__`` is the one place where the ranges, the
allowed choices and the rules between options are checked; the public functions build
one from their keyword arguments and hand it to their stages, which trust it.

Both raise :class:`~pbsensor.errors.OptionError` for a bad option — a
:class:`~pbsensor.errors.PbsensorError` that is also the ``ValueError`` the public
functions always raised (the command line catches it and names its own option):
:class:`SimulationOptions` starts the message with the argument's name
(``"trials: must be >= 1, got 0"``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional, Tuple, Union

import numpy as np

from .._limits import MAX_DEGREE, MAX_DURATION_S, RESOURCES, resource_limit
from .._validate import is_integer, set_frozen
from ..errors import OptionError
from ..sensor.instrument import Instrument
from ..sensor.instrument import preset as _preset

__all__ = [
    "RefineOptions",
    "SimulationOptions",
    "METHODS",
    "REJECTIONS",
    "BOUNDS",
    "SOLVERS",
    "LOSSES",
    "LAYOUTS",
    "NOISES",
]

METHODS = ("pointwise", "global")
REJECTIONS = ("noise", "paper")
BOUNDS = ("nodes", "uniform")
SOLVERS = ("auto", "osqp", "active-set")
#: robust losses of scipy.optimize.least_squares (a callable loss is accepted too)
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
LAYOUTS = ("regular", "random", "clustered")
NOISES = ("gaussian", "sphere")


# -- refine_attitude ---------------------------------------------------------------------


@dataclass(frozen=True)
class RefineOptions:
    """Options of :func:`pbsensor.refine_attitude` (the parameters of the same names),
    checked once.

    ``degree``, ``n_constraints`` and ``yaw_degree`` are stored as ``int``; the other
    values as given.

    Raises
    ------
    OptionError
        An unknown ``method``, ``rejection``, ``bound``, ``solver`` or ``loss``;
        ``eta_urad`` not a positive number; ``degree`` or ``yaw_degree`` not a
        non-negative integer; ``n_constraints`` not an integer ≥ 50; a GCP sigma not a
        finite number ≥ 0; ``k_sigma`` not a finite number ≥ 0; ``k_post`` neither
        ``None`` nor a positive number.

    Examples
    --------
    >>> opts = RefineOptions(degree=2.0, method="global")
    >>> opts.degree, opts.method, opts.bound
    (2, 'global', 'nodes')
    >>> try:
    ...     RefineOptions(n_constraints=10)
    ... except ValueError as exc:
    ...     print(exc)
    n_constraints (m of eq. 38) must be at least 50
    """

    eta_urad: float = 50.0
    degree: int = 3
    method: str = "pointwise"
    refine_yaw: bool = False
    yaw_degree: Optional[int] = None
    rejection: str = "noise"
    bound: str = "nodes"
    gcp_sigma_px: float = 1.0
    gcp_sigma_m: float = 1.0
    k_sigma: float = 3.0
    k_post: Optional[float] = 4.0
    n_constraints: int = 100
    loss: Union[str, Callable] = "linear"
    solver: str = "auto"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise OptionError(
                f"unknown method {self.method!r}; expected one of {', '.join(METHODS)}"
            )
        if self.rejection not in REJECTIONS:
            raise OptionError(f"unknown rejection rule {self.rejection!r}")
        if self.bound not in BOUNDS:
            raise OptionError(f"unknown bound {self.bound!r}")
        if not (np.isfinite(self.eta_urad) and self.eta_urad > 0):
            raise OptionError("eta_urad must be a positive number")
        if int(self.degree) != self.degree or self.degree < 0:
            raise OptionError("degree must be a non-negative integer")
        if self.degree > MAX_DEGREE:
            raise OptionError(
                f"degree: at most {MAX_DEGREE} (a higher degree is ill-conditioned), "
                f"got {self.degree!r}"
            )
        if self.n_constraints < 50:
            raise OptionError("n_constraints (m of eq. 38) must be at least 50")
        if not is_integer(self.n_constraints):
            raise OptionError(f"n_constraints must be an integer, got {self.n_constraints!r}")
        if self.solver not in SOLVERS:
            raise OptionError(
                f"unknown QP solver {self.solver!r}; expected one of {', '.join(SOLVERS)}"
            )
        if not (callable(self.loss) or self.loss in LOSSES):
            raise OptionError(f"unknown loss {self.loss!r}; expected one of {', '.join(LOSSES)}")
        if self.yaw_degree is not None and not (
            is_integer(self.yaw_degree) and self.yaw_degree >= 0
        ):
            raise OptionError(
                f"yaw_degree must be None or a non-negative integer, got {self.yaw_degree!r}"
            )
        for name in ("gcp_sigma_px", "gcp_sigma_m", "k_sigma"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float, np.number)) and np.isfinite(v) and v >= 0):
                raise OptionError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.k_post is not None and not (
            isinstance(self.k_post, (int, float, np.number)) and self.k_post > 0
        ):
            raise OptionError(f"k_post must be None or a positive number, got {self.k_post!r}")
        set_frozen(self, "degree", int(self.degree))
        set_frozen(self, "n_constraints", int(self.n_constraints))
        if self.yaw_degree is not None:
            set_frozen(self, "yaw_degree", int(self.yaw_degree))


# -- simulate ------------------------------------------------------------------------------


def _finite(name: str, value: Any, *, low=None, low_open=False, integer=False) -> float:
    """Check one scalar option; OptionError naming it (``name: ...``)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise OptionError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(v):
        raise OptionError(f"{name}: expected a finite number, got {value!r}")
    if integer and v != int(v):
        raise OptionError(f"{name}: expected an integer, got {value!r}")
    if low is not None and (v <= low if low_open else v < low):
        raise OptionError(f"{name}: must be {'>' if low_open else '>='} {low:g}, got {value!r}")
    return v


def _at_most(name: str, value: Any, limit: float, env: Optional[str] = None) -> None:
    """A resource or physical limit of :mod:`pbsensor._limits` (``name: ...``)."""
    if float(value) > limit:
        how = f" (set {env} to go past it)" if env else ""
        raise OptionError(f"{name}: at most {limit:g}, got {value!r}{how}")


def n_rows_for(instrument: Instrument, duration_s: float) -> int:
    """Rows of a scene of ``duration_s`` seconds (at least one).

    Examples
    --------
    >>> ins = _preset("pleiades")["instrument"]
    >>> n_rows_for(ins, 2.5)
    35714
    """
    return max(1, int(round(float(duration_s) / instrument.dwell_time_s)))


def auto_chunk(trials: int) -> int:
    """Trials per vectorized chunk: at least 25 progress ticks per run, at most 250
    trials per chunk (bounded memory; a chunk costs ~1 ms of overhead).

    Examples
    --------
    >>> auto_chunk(10), auto_chunk(1000), auto_chunk(100000)
    (1, 40, 250)
    """
    return int(min(250, max(1, int(trials) // 25)))


@dataclass(frozen=True)
class SimulationOptions:
    """Options of :func:`pbsensor.refine.simulate.simulate` (the parameters of the same
    names, ``progress`` aside), checked once.

    The integer options (``n_gcp``, ``degree``, ``fit_degree``, ``trials``, ``seed``,
    ``n_eval``, ``n_constraints``, ``chunk``) are stored as ``int``, ``view_deg`` as a
    tuple of three floats and ``points`` as a tuple of ``(row, col)`` float pairs; the
    other values as given (they appear so in the result's ``config``).

    Raises
    ------
    OptionError
        Whose message starts with the name of the bad argument, e.g. ``"points: point 2
        (90000, 1) is outside the image ..."``; the choices are checked first, then the
        preset, the view, the numbers, and last the GCPs (``points`` or ``n_gcp``, not
        both, and every point inside the image).

    Examples
    --------
    >>> opts = SimulationOptions(n_gcp=4.0, trials=20)
    >>> opts.n_gcp, opts.fit_deg, opts.n_rows, opts.chunk_size
    (4, 3, 35714, 1)
    >>> try:
    ...     SimulationOptions(n_gcp=4, trials=0)
    ... except ValueError as exc:
    ...     print(exc)
    trials: must be >= 1, got 0
    """

    preset: str = "pleiades"
    view_deg: Tuple[float, float, float] = (5.0, 1.0, 192.0)
    points: Optional[Tuple[Tuple[float, float], ...]] = None
    n_gcp: Optional[int] = None
    layout: str = "regular"
    sigma_image_px: float = 0.5
    sigma_world_m: float = 0.2
    degree: int = 3
    fit_degree: Optional[int] = None
    eta_urad: float = 50.0
    yaw_eta_urad: float = 0.0
    trials: int = 100
    seed: int = 0
    method: str = "pointwise"
    refine_yaw: bool = False
    noise: str = "gaussian"
    rejection: str = "noise"
    bound: str = "nodes"
    duration_s: float = 2.5
    node_lon_deg: float = 30.0
    initial_position_deg: float = 180.0
    n_eval: int = 201
    n_constraints: int = 100
    chunk: Optional[int] = None
    solver: str = "auto"

    def __post_init__(self) -> None:
        self._check_choices()
        try:
            pe = _preset(self.preset)
        except KeyError as exc:
            raise OptionError(f"preset: {str(exc).strip(chr(34) + chr(39))}") from None
        self._check_view()
        self._check_numbers()
        self._check_gcps(pe["instrument"])
        for name in ("degree", "trials", "seed", "n_eval", "n_constraints"):
            set_frozen(self, name, int(getattr(self, name)))
        for name in ("n_gcp", "fit_degree", "chunk"):
            if getattr(self, name) is not None:
                set_frozen(self, name, int(getattr(self, name)))

    def _check_choices(self) -> None:
        for name, allowed in (
            ("layout", LAYOUTS),
            ("noise", NOISES),
            ("method", METHODS),
            ("rejection", REJECTIONS),
            ("bound", BOUNDS),
            ("solver", SOLVERS),
        ):
            value = getattr(self, name)
            if value not in allowed:
                raise OptionError(
                    f"{name}: unknown value {value!r}; expected one of {', '.join(allowed)}"
                )

    def _check_view(self) -> None:
        view_deg = self.view_deg
        view = list(view_deg) if not isinstance(view_deg, str) else [view_deg]
        if len(view) != 3:
            raise OptionError(
                f"view_deg: expected 3 numbers (roll, pitch, heading), got {view_deg!r}"
            )
        for label, v in zip(("roll", "pitch", "heading"), view):
            _finite(f"view_deg: {label}", v)
        if not all(-45.0 < float(v) < 45.0 for v in view[:2]):
            raise OptionError(
                f"view_deg: roll and pitch must be in (-45, 45) degrees, got "
                f"{float(view[0]):g}, {float(view[1]):g}"
            )
        set_frozen(self, "view_deg", tuple(float(v) for v in view))

    def _check_numbers(self) -> None:
        _finite("trials", self.trials, low=1, integer=True)
        _at_most("trials", self.trials, resource_limit("trials"), RESOURCES["trials"][1])
        _at_most("degree", self.degree, MAX_DEGREE)
        if self.fit_degree is not None:
            _at_most("fit_degree", self.fit_degree, MAX_DEGREE)
        _at_most("duration_s", self.duration_s, MAX_DURATION_S)
        _finite("seed", self.seed, low=0, integer=True)
        _finite("degree", self.degree, low=0, integer=True)
        if self.fit_degree is not None:
            _finite("fit_degree", self.fit_degree, low=0, integer=True)
        _finite("eta_urad", self.eta_urad, low=0, low_open=True)
        _finite("yaw_eta_urad", self.yaw_eta_urad, low=0)
        _finite("sigma_image_px", self.sigma_image_px, low=0)
        _finite("sigma_world_m", self.sigma_world_m, low=0)
        _finite("duration_s", self.duration_s, low=0, low_open=True)
        _finite("node_lon_deg", self.node_lon_deg)
        _finite("initial_position_deg", self.initial_position_deg)
        _finite("n_eval", self.n_eval, low=2, integer=True)
        _finite("n_constraints", self.n_constraints, low=50, integer=True)
        if self.chunk is not None:
            _finite("chunk", self.chunk, low=1, integer=True)

    def _check_gcps(self, instrument: Instrument) -> None:
        if self.points is None:
            if self.n_gcp is None:
                raise OptionError("n_gcp: give points or n_gcp")
            _finite("n_gcp", self.n_gcp, low=1, integer=True)
            limit = resource_limit("GCPs per trial")
            _at_most("n_gcp", self.n_gcp, limit, RESOURCES["GCPs per trial"][1])
            return
        if self.n_gcp is not None:
            raise OptionError("points: give points or n_gcp, not both")
        try:
            pts = np.asarray(self.points, dtype=float)
        except (TypeError, ValueError):
            raise OptionError("points: expected (row, col) pairs of numbers") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1:
            raise OptionError(f"points: expected (row, col) pairs, got shape {pts.shape}")
        n_rows = n_rows_for(instrument, self.duration_s)
        n_cols = instrument.n_cols
        inside = (
            np.isfinite(pts).all(axis=1)
            & (pts[:, 0] >= 0)
            & (pts[:, 0] <= n_rows - 1)
            & (pts[:, 1] >= 0)
            & (pts[:, 1] <= n_cols - 1)
        )
        if not inside.all():
            k = int(np.flatnonzero(~inside)[0])
            raise OptionError(
                f"points: point {k + 1} ({pts[k, 0]:g}, {pts[k, 1]:g}) is outside "
                f"the image (rows 0 .. {n_rows - 1}, cols 0 .. {n_cols - 1})"
            )
        set_frozen(self, "points", tuple((float(r), float(c)) for r, c in pts))

    # -- derived values (the stages read these) --------------------------------------

    @property
    def fit_deg(self) -> int:
        """Degree of the fit: ``fit_degree``, else ``degree``."""
        return self.degree if self.fit_degree is None else self.fit_degree

    @property
    def chunk_size(self) -> int:
        """Trials per vectorized chunk: ``chunk``, else :func:`auto_chunk`."""
        return auto_chunk(self.trials) if self.chunk is None else self.chunk

    @property
    def instrument(self) -> Instrument:
        """The preset's instrument."""
        return _preset(self.preset)["instrument"]

    @property
    def n_rows(self) -> int:
        """Rows of the simulated scene (``duration_s`` over the dwell time)."""
        return n_rows_for(self.instrument, self.duration_s)
