"""Input validation that names the offending parameter and its allowed range.

Every public entry point of the library funnels user input through these
helpers, so that bad input always yields an :class:`InvalidValue` (a
:class:`ValueError`) whose message reads ``"<name> = <value> is invalid:
allowed <range>"`` and whose :attr:`InvalidValue.field` names the input, so
that callers never parse the message to learn which input it was.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np


class InvalidValue(ValueError):
    """A value outside what is allowed; ``field`` names it (e.g. ``'u_inf'``)."""

    def __init__(self, field: str, message: str):
        """``message`` is the whole one-line text, naming ``field``, value and range."""
        super().__init__(message)
        self.field = field


def _fmt(value) -> str:
    try:
        return f'{float(value):.6g}'
    except (TypeError, ValueError):
        return repr(value)


def check_finite(name: str, value) -> float:
    """Return ``value`` as float; raise ValueError if not a finite real number."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValue(
            name, f'{name} = {value!r} is invalid: allowed a finite real number') from None
    if not math.isfinite(v):
        raise InvalidValue(name, f'{name} = {_fmt(v)} is invalid: allowed a finite real number')
    return v


def check_range(name: str, value, low: Optional[float] = None, high: Optional[float] = None,
                low_open: bool = False, high_open: bool = False, unit: str = '') -> float:
    """Return ``value`` as float if it lies in the interval, else raise ValueError.

    ``low_open``/``high_open`` make the corresponding bound exclusive.
    """
    v = check_finite(name, value)
    bad = ((low is not None and (v < low or (low_open and v == low)))
           or (high is not None and (v > high or (high_open and v == high))))
    if bad:
        raise InvalidValue(name, f'{name} = {_fmt(v)}{unit} is invalid: allowed '
                           f'{interval(low, high, low_open, high_open)}{unit}')
    return v


def check_positive(name: str, value, unit: str = '') -> float:
    """Return ``value`` if it is finite and strictly positive."""
    return check_range(name, value, 0.0, None, low_open=True, unit=unit)


def check_nonzero(name: str, value) -> float:
    """Return ``value`` if it is finite and not zero."""
    v = check_finite(name, value)
    if v == 0.0:
        raise InvalidValue(name, f'{name} = 0 is invalid: allowed a finite nonzero number')
    return v


def check_array(name: str, values, ndim: int = 1, min_len: int = 1) -> np.ndarray:
    """Return ``values`` as a float array of ``ndim`` dims, all finite."""
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise InvalidValue(name, f'{name} is invalid: allowed a numeric array') from None
    if arr.ndim != ndim:
        raise InvalidValue(name, f'{name} has shape {arr.shape}: allowed a {ndim}-D array')
    if arr.shape[0] < min_len:
        raise InvalidValue(name, f'{name} has {arr.shape[0]} samples: allowed at least {min_len}')
    if not np.all(np.isfinite(arr)):
        i = int(np.flatnonzero(~np.isfinite(arr.ravel()))[0])
        raise InvalidValue(
            name, f'{name}[{i}] = {arr.ravel()[i]} is invalid: allowed finite numbers')
    return arr


def interval(low, high, low_open=False, high_open=False) -> str:
    """Render an interval such as ``(0, inf)`` or ``[-90, 90]``."""
    lo = '-inf' if low is None else _fmt(low)
    hi = 'inf' if high is None else _fmt(high)
    lb = '(' if (low is None or low_open) else '['
    hb = ')' if (high is None or high_open) else ']'
    return f'{lb}{lo}, {hi}{hb}'
