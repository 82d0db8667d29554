"""Physical values in robot files: ``{value = ..., unit = ..., source = ...}`` tables, converted
to SI at the edge and checked (the one parser behind every robot file)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterError

#: Accepted units per physical dimension, with their factor to SI.
UNITS: dict[str, dict[str, float]] = {
    "length": {"m": 1.0, "mm": 1e-3},
    "mass": {"kg": 1.0, "g": 1e-3},
    "inertia": {"kg m^2": 1.0, "kg mm^2": 1e-6},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "acceleration": {"m/s^2": 1.0},
    "torque": {"N m": 1.0},
    "count": {"1": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "frequency": {"Hz": 1.0},
    "angular_speed": {"rad/s": 1.0},
    "angular_acceleration": {"rad/s^2": 1.0},
    "pressure": {"Pa": 1.0, "GPa": 1e9},
    "density": {"kg/m^3": 1.0},
    "viscous": {"N m s/rad": 1.0},
    "speed": {"m/s": 1.0, "mm/s": 1e-3},
    "jerk": {"m/s^3": 1.0},
}


#: Largest magnitude accepted per dimension, in SI: a robot, not a bridge. Beyond it the
#: arithmetic of the models overflows or loses all precision.
MAGNITUDE = {"length": 100.0, "mass": 1e5, "inertia": 1e5, "angle": 1e3, "acceleration": 1e4,
             "torque": 1e7, "count": 1e7, "time": 1e4, "frequency": 1e7, "angular_speed": 1e4,
             "angular_acceleration": 1e7, "pressure": 1e13, "density": 1e5,
             "viscous": 1e7, "speed": 1e3, "jerk": 1e9}


def number(x: Any, what: str, source: str | None) -> float:
    """``x`` as a finite float, else :class:`ParameterError` naming ``what``."""
    if isinstance(x, bool) or not isinstance(x, int | float):
        raise ParameterError(what, x, "must be a finite number", source)
    try:
        f = float(x)
    except OverflowError:  # an integer beyond the float range
        raise ParameterError(what, f"{str(x)[:12]}... ({len(str(x))} digits)",
                             "must be a finite number", source) from None
    if not math.isfinite(f):
        raise ParameterError(what, x, "must be a finite number", source)
    return f


def quantity(entry: Any, key: str, dim: str, length: int | None, check: str,
             source: str | None) -> Any:
    """Convert one ``{value, unit, source}`` table to SI.

    Args:
        entry: the table as parsed.
        key: its full name ("section.key"), for messages.
        dim: physical dimension (a key of :data:`UNITS`).
        length: None for a scalar, else the list length.
        check: "positive", "nonnegative", "any", "count>=3", "count>=1", "increasing".
        source: the file, for messages.

    Returns:
        float, int (counts) or an array (lists), SI.
    """
    if not isinstance(entry, dict) or "value" not in entry or "unit" not in entry:
        raise ParameterError(key, entry, "must be a table {value = ..., unit = ..., source = ...}",
                             source)
    if "source" not in entry or not str(entry["source"]).strip():
        raise ParameterError(key, entry, "needs a 'source' (paper reference or 'assumed: why')",
                             source)
    unit = entry["unit"]
    if unit not in UNITS[dim]:
        raise ParameterError(f"{key}.unit", unit, f"allowed units: {sorted(UNITS[dim])}", source)
    value = entry["value"]
    factor = UNITS[dim][unit]
    limit = MAGNITUDE[dim]

    def bounded(x: float, shown: Any) -> float:
        if abs(x * factor) > limit:
            raise ParameterError(key, shown, f"must be at most {limit:g} in SI units of {dim} "
                                 "in magnitude", source)
        return x

    if length is None:
        x = bounded(number(value, key, source), value)
        if check == "positive" and not x > 0:
            raise ParameterError(key, x, "must be > 0", source)
        if check == "nonnegative" and not x >= 0:
            raise ParameterError(key, x, "must be >= 0", source)
        if check.startswith("count>="):
            low = int(check[len("count>="):])
            if not float(x).is_integer() or x < low:
                raise ParameterError(key, value, f"must be an integer >= {low}", source)
            return int(x)
        return x * factor
    if not isinstance(value, list) or len(value) != length:
        raise ParameterError(key, value, f"must be a list of {length} numbers", source)
    arr = np.array([bounded(number(x, f"{key}[{i}]", source), value)
                    for i, x in enumerate(value)])
    if check == "positive" and not np.all(arr > 0):
        raise ParameterError(key, value, "every entry must be > 0", source)
    if check == "nonnegative" and not np.all(arr >= 0):
        raise ParameterError(key, value, "every entry must be >= 0", source)
    if check == "increasing" and not np.all(np.diff(arr) > 0):
        raise ParameterError(key, value, "must be increasing (a [low, high] range)", source)
    return arr * factor


def points(entry: Any, key: str, source: str | None, min_count: int = 1) -> np.ndarray:
    """A ``{value = [[x, y, z], ...], unit, source}`` list of points, (k, 3) SI [m]."""
    if not isinstance(entry, dict) or not isinstance(entry.get("value"), list):
        raise ParameterError(key, entry, "must be a table {value = [[x, y, z], ...], unit = ..., "
                             "source = ...}", source)
    rows = entry["value"]
    if len(rows) < min_count:
        raise ParameterError(key, rows, f"needs at least {min_count} points", source)
    out = [quantity({**entry, "value": row}, f"{key}[{i}]", "length", 3, "any", source)
           for i, row in enumerate(rows)]
    return np.array(out)


def read_toml(path: str | Path) -> dict:
    """The parsed TOML document of a robot file.

    Raises:
        ParameterError: unreadable, not UTF-8 or not TOML (names the file, and the byte).
    """
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ParameterError("file", str(path), f"cannot be read: {exc.strerror}") from exc
    except UnicodeDecodeError as exc:
        raise ParameterError("file", str(path), f"is not UTF-8 text ({exc.reason} at byte "
                             f"{exc.start})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("file", str(path), f"is not valid TOML: {exc}") from exc
    except RecursionError:  # tomllib recurses once per nesting level of an array or table
        raise ParameterError("file", str(path), "nests arrays or tables too deeply to be a robot "
                             "file") from None
