"""Checks of the arguments of the public Python API: real numbers, of the right shape, finite and
of a sane size, refused otherwise with a :class:`~pkm_pin.exceptions.ParameterError` that names
the argument, its value and what is allowed.

Booleans, strings, None, complex numbers and objects are not real numbers here (``True`` is not
1 kg, and a complex torque is not its real part). Python and numpy ints and floats of any width
are. A float64 ndarray takes a fast path (a type test): the checks cost nothing measurable at the
entry points a closed loop calls every period.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .exceptions import ParameterError


class Shown(str):
    """A value's repr, already made (e.g. truncated): shown as it is, not quoted a second time
    by :class:`~pkm_pin.exceptions.ParameterError`'s own ``{value!r}``."""

    def __repr__(self) -> str:
        return str(self)


def _shown(value: Any) -> Any:
    """A value as a message shows it: arrays as lists, long ones cut (the cut repr shown as it
    is, not quoted again)."""
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.size <= 12 else Shown(f"<array of shape {value.shape}>")
    text = repr(value)
    return value if len(text) <= 200 else Shown(text[:200] + "...")


#: The float64 dtype (a singleton: an identity test is the cheapest type check).
F64 = np.dtype(np.float64)


def is_float64_array(value: Any) -> bool:
    """Whether ``value`` is a float64 ndarray (the fast path of every check, ~0.1 us)."""
    return type(value) is np.ndarray and (value.dtype is F64 or value.dtype == F64)


def is_real_number(value: Any) -> bool:
    """Whether ``value`` is one real number (int or float, Python or numpy; not bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def as_real_array(value: Any) -> np.ndarray | None:
    """``value`` as a float64 array, or None if it is not (nested lists of) real numbers."""
    if type(value) is np.ndarray and value.dtype is F64:
        return value
    if value is None or isinstance(value, str | bytes):
        return None
    if is_real_number(value):
        try:
            return np.array(float(value))
        except OverflowError:
            return None
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        return None
    if arr.dtype.kind in "iuf":
        return arr.astype(float)
    if arr.dtype.kind == "O" and arr.size and all(is_real_number(x) for x in arr.flat):
        try:
            return np.array([float(x) for x in arr.flat]).reshape(arr.shape)
        except OverflowError:  # an integer beyond the float range
            return None
    return None  # bool, complex, str, objects


def real_number(value: Any, name: str, *, unit: str = "", low: float | None = None,
                high: float | None = None, low_open: bool = False,
                source: str | None = None) -> float:
    """``value`` as a finite float within [low, high] (``low_open``: above ``low``).

    Raises:
        ParameterError: not one real number, not finite, or out of the range (names ``name``).
    """
    if low is None and high is None:
        span = ""
    elif high is None:
        span = f" {'>' if low_open else '>='} {low:g}"
    elif low is None:
        span = f" of magnitude at most {high:g}"
    else:
        span = f" in {'(' if low_open else '['}{low:g}, {high:g}]"
    allowed = f"must be a finite real number{span}" + (f" [{unit}]" if unit else "")
    if not is_real_number(value):
        raise ParameterError(name, _shown(value), allowed, source)
    try:
        x = float(value)
    except OverflowError:
        raise ParameterError(name, _shown(value), allowed, source) from None
    bad = not math.isfinite(x)
    if low is not None:
        bad = bad or x < low or (low_open and x == low)
        if high is not None:
            bad = bad or x > high
    elif high is not None:
        bad = bad or abs(x) > high
    if bad:
        raise ParameterError(name, _shown(value), allowed, source)
    return x


def real_array(value: Any, name: str, shape: tuple[int, ...], *, what: str = "numbers",
               limit: float | None = None, finite: bool = True,
               source: str | None = None) -> np.ndarray:
    """``value`` as a float64 array of ``shape`` (a vector given as any nesting of its n
    numbers is accepted), of finite entries (``finite``) of magnitude at most ``limit``.

    Args:
        what: what the entries are, with their unit, for the message ("joint angles [rad]").

    Raises:
        ParameterError: not real numbers, wrong shape, non-finite or too large (names ``name``).
    """
    count = " x ".join(str(s) for s in shape)
    allowed = (f"needs {count} {'finite ' if finite else ''}real {what}"
               + ("" if limit is None else f" of magnitude at most {limit:g}"))
    arr = as_real_array(value)
    if arr is None:
        raise ParameterError(name, _shown(value), allowed, source)
    if arr.shape != shape:
        if arr.size != math.prod(shape) or len(shape) != 1:
            raise ParameterError(name, _shown(value), allowed, source)
        arr = arr.reshape(shape)
    if finite and not np.all(np.isfinite(arr)):
        raise ParameterError(name, _shown(value), allowed, source)
    if limit is not None and arr.size and not np.max(np.abs(arr)) <= limit:
        raise ParameterError(name, _shown(value), allowed, source)
    return arr
