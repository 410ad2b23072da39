"""A scene: a physical model plus what a user needs to know of its image.

Name, start time, duration, guidance provenance, instrument preset (the IPOL model),
or the product provenance (sensor, product file, epoch) of a model read from a vendor
product (:class:`~pbsensor.sensor.product_model.ProductModel`).

Both kinds of model expose the same generic API the rest of the package uses:
``n_rows``, ``n_cols``, ``time_s(row)``, ``ray(row, col)``, ``localize`` and
``project``.  Only the IPOL model has an :class:`Instrument` (``scene.instrument`` is
``None`` for a product).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Optional, cast

import numpy as np

from .instrument import Instrument

__all__ = ["Scene", "model_time_s", "model_n_cols", "is_ipol_model"]


def is_ipol_model(model: Any) -> bool:
    """True for the IPOL model (a :class:`PushbroomModel`, with an instrument)."""
    return getattr(model, "instrument", None) is not None


def model_n_cols(model: Any) -> int:
    """Number of image columns of any physical model."""
    n = getattr(model, "n_cols", None)
    if n is None:
        n = model.instrument.n_cols
    return int(n)


def model_time_s(model: Any, row: Any) -> np.ndarray:
    """Seconds on the model's time axis of image rows (``row * dwell_time_s`` for the
    IPOL model, the product's line timing otherwise)."""
    f = getattr(model, "time_s", None)
    if f is not None:
        return f(row)
    return np.asarray(row, dtype=float) * model.instrument.dwell_time_s


@dataclass(frozen=True)
class Scene:
    """A model plus what a user needs to know of the image it describes.

    Attributes
    ----------
    model : PushbroomModel or ProductModel
    name : str
    start_time : str or None
        UTC time of the scene's time origin (ISO 8601), if known: row 0 for the IPOL
        model, the product's epoch (``t = 0`` of its time axis) for a product.
    duration_s : float
        Acquisition duration (``n_rows`` times the line period unless given).
    guidance : dict or None
        The guidance inputs the attitude was derived from (None for explicit attitudes).
    instrument_preset : str or None
        Name of the preset the instrument equals, if any.
    sensor : str or None
        The sensor a product comes from (e.g. ``"WV02"``, ``"SPOT 6"``).
    product_path : str or None
        The product metadata file the model was read from.
    """

    model: Any
    name: str = ""
    start_time: Optional[str] = None
    duration_s: Optional[float] = None
    guidance: Optional[dict] = None
    instrument_preset: Optional[str] = None
    sensor: Optional[str] = None
    product_path: Optional[str] = None

    def __post_init__(self):
        if self.model.n_rows is None:
            raise ValueError("Scene.model must have n_rows")
        if self.duration_s is None:
            object.__setattr__(self, "duration_s", self._default_duration())

    def _default_duration(self) -> float:
        if is_ipol_model(self.model):
            return self.model.n_rows * self.model.instrument.dwell_time_s
        t = model_time_s(self.model, np.array([-0.5, self.model.n_rows - 0.5]))
        return float(abs(t[1] - t[0]))

    @property
    def n_rows(self) -> int:
        return cast(int, self.model.n_rows)  # checked by __post_init__

    @property
    def n_cols(self) -> int:
        return model_n_cols(self.model)

    @property
    def instrument(self) -> Optional[Instrument]:
        """The IPOL instrument (None for a product model)."""
        return getattr(self.model, "instrument", None)

    @property
    def is_product(self) -> bool:
        """True when the model was read from a vendor product (no IPOL instrument)."""
        return not is_ipol_model(self.model)

    @property
    def epoch_utc(self) -> Optional[str]:
        """UTC time (ISO 8601) of ``t = 0`` on the model's time axis, if known."""
        e = getattr(self.model, "epoch_utc", None)
        return e if e else self.start_time

    def with_model(self, model: Any, **changes: Any) -> "Scene":
        """A new scene with another model; the guidance provenance is dropped when the
        attitude changes (the new attitude is saved as explicit coefficients)."""
        same = getattr(model, "attitude", None) == getattr(self.model, "attitude", None)
        g = self.guidance if same else None
        return dataclasses.replace(self, model=model, guidance=g, **changes)

    def time_of_row(self, row):
        """Seconds on the model's time axis (from row 0 for the IPOL model, from the
        product's epoch for a product; may decrease with the row for a reverse scan)."""
        return model_time_s(self.model, row)
