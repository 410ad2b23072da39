"""Validated numeric line edits: a unit, a valid range and an inline message.

A :class:`NumberField` shows a value in display units (``display = value * scale``) and
remembers the exact value it was given: reading back an untouched field returns that
value bit for bit, so a scene survives the dialog unchanged.
"""

from __future__ import annotations

import math
import re

OK_STYLE = "color: palette(mid);"
ERROR_STYLE = "color: #c0392b; font-weight: bold;"


def _fmt(v: float, scale: float, integer: bool) -> str:
    if integer:
        return str(int(v))
    d = v * scale
    return repr(float(d)) if scale == 1 else f"{d:.12g}"


def parse_number(text: str) -> float:
    """A number typed by a user: spaces ignored, one decimal comma accepted ("2,5" as
    in many locales); "1,000.5" or "1.000,5" (grouping) are refused, not guessed."""
    t = text.replace(" ", "").replace("\u00a0", "")
    if "," in t:
        if "." in t or t.count(",") > 1:
            raise ValueError(text)
        t = t.replace(",", ".")
    return float(t)


def _range_text(lo, hi, lo_open, hi_open, integer):
    def f(x):
        if x is None:
            return "∞"
        return str(int(x)) if integer else f"{x:g}"

    if lo is not None and hi is not None:
        return f"{'(' if lo_open else '['}{f(lo)}, {f(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f"{'>' if lo_open else '≥'} {f(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '≤'} {f(hi)}"
    return "any finite number"


class NumberField:
    """One numeric parameter bound to a QLineEdit and a message QLabel.

    Parameters
    ----------
    edit, msg : QLineEdit, QLabel
    name : str
        What the message calls the parameter.
    lo, hi : float or None
        Valid range in display units.
    lo_open, hi_open : bool
        Whether the bounds are excluded.
    scale : float
        Display units per stored unit (e.g. 1e6 for a pixel size stored in m, shown in µm).
    integer : bool
    optional : bool
        An empty field is valid and reads as None.
    """

    def __init__(
        self,
        edit,
        msg,
        name,
        lo=None,
        hi=None,
        *,
        lo_open=False,
        hi_open=False,
        scale=1.0,
        integer=False,
        optional=False,
        on_change=None,
    ):
        self.edit, self.msg, self.name = edit, msg, name
        self.lo, self.hi, self.lo_open, self.hi_open = lo, hi, lo_open, hi_open
        self.scale, self.integer, self.optional = scale, integer, optional
        self._value = None
        self._text = None
        self.extra_check = None  # callable(value) -> error message or None
        self.range_text = _range_text(lo, hi, lo_open, hi_open, integer)
        edit.setPlaceholderText(self.range_text)
        edit.textChanged.connect(self.validate)
        if on_change is not None:
            edit.textChanged.connect(on_change)

    # -- values --------------------------------------------------------------
    def set_value(self, value):
        """Show ``value`` (stored units); None clears the field."""
        if value is None:
            self._value, self._text = None, ""
        else:
            self._value = int(value) if self.integer else float(value)
            self._text = _fmt(self._value, self.scale, self.integer)
        self.edit.setText(self._text)
        self.validate()

    def text(self) -> str:
        return self.edit.text().strip()

    def error(self):
        """The validation message, or None if the field is valid."""
        t = self.text()
        if not t:
            return None if self.optional else f"{self.name}: required, {self.range_text}"
        try:
            d = parse_number(t)
        except ValueError:
            return f"{self.name}: '{t}' is not a number"
        if not math.isfinite(d):
            return f"{self.name}: must be finite"
        if self.integer and d != int(d):
            return f"{self.name}: must be an integer"
        bad = (self.lo is not None and (d < self.lo or (self.lo_open and d == self.lo))) or (
            self.hi is not None and (d > self.hi or (self.hi_open and d == self.hi))
        )
        if bad:
            return f"{self.name}: {t} is out of range {self.range_text}"
        if self.extra_check is not None:
            return self.extra_check(self._from_display(d))
        return None

    def _from_display(self, d):
        if self.integer:
            return int(d)
        if self._text is not None and self.text() == self._text:
            return self._value
        return d / self.scale if self.scale != 1 else d

    def value(self):
        """The value in stored units (raises ValueError when invalid)."""
        err = self.error()
        if err:
            raise ValueError(err)
        t = self.text()
        if not t:
            return None
        return self._from_display(parse_number(t))

    def validate(self, *_):
        err = self.error() if self.edit.isEnabled() else None
        if err:
            self.msg.setText(err.split(": ", 1)[-1])
            self.msg.setStyleSheet(ERROR_STYLE)
        else:
            self.msg.setText(self.range_text)
            self.msg.setStyleSheet(OK_STYLE)
        return err is None


class CoefficientsField:
    """Comma-separated polynomial coefficients (increasing powers) in a QLineEdit."""

    def __init__(self, edit, msg, name, on_change=None):
        self.edit, self.msg, self.name = edit, msg, name
        self.optional = False
        self.range_text = "c0, c1, c2, … (finite numbers)"
        edit.setPlaceholderText(self.range_text)
        edit.textChanged.connect(self.validate)
        if on_change is not None:
            edit.textChanged.connect(on_change)

    def set_value(self, coeffs):
        self.edit.setText(", ".join(repr(float(c)) for c in coeffs))
        self.validate()

    def error(self):
        parts = [p for p in re.split(r"[,;\s]+", self.edit.text().strip()) if p]
        if not parts:
            return f"{self.name}: at least one coefficient is required"
        for p in parts:
            try:
                v = float(p)
            except ValueError:
                return f"{self.name}: '{p}' is not a number"
            if not math.isfinite(v):
                return f"{self.name}: coefficients must be finite"
        return None

    def value(self):
        err = self.error()
        if err:
            raise ValueError(err)
        return [float(p) for p in re.split(r"[,;\s]+", self.edit.text().strip()) if p]

    def validate(self, *_):
        err = self.error() if self.edit.isEnabled() else None
        self.msg.setText(err.split(": ", 1)[-1] if err else "powers of t (s)")
        self.msg.setStyleSheet(ERROR_STYLE if err else OK_STYLE)
        return err is None
