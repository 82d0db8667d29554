"""Exception hierarchy of pkm_pin.

Every message names the input that is wrong, its value and what is allowed, so that a user can fix
the input without reading the code (style of ``pink.exceptions``).
"""

from __future__ import annotations

import numpy as np


class PkmError(Exception):
    """Base class of every error raised by pkm_pin."""


class ParameterError(PkmError, ValueError):
    """A robot parameter (file or argument) is missing, malformed or out of range."""

    def __init__(self, key: str, value: object, allowed: str, source: str | None = None):
        self.key = key
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f" in {source}" if source else ""
        super().__init__(f"parameter '{key}'{where} = {value!r}: {allowed}")


class ClosureFileError(PkmError, ValueError):
    """The loop-closure side file is malformed or names a frame the URDF does not have."""


class KinematicsError(PkmError, ValueError):
    """Base of the kinematic failures (unreachable pose, singular configuration)."""


class UnreachableError(KinematicsError):
    """A Cartesian position is outside the reach of a leg.

    Attributes:
        leg: index of the first leg that cannot reach.
        excess: by how much it is out of reach [m] (always > 0).
    """

    def __init__(self, leg: int, excess: float, X: np.ndarray, detail: str):
        self.leg = leg
        self.excess = float(excess)
        self.X = np.asarray(X, dtype=float).copy()
        super().__init__(
            f"X = {np.array2string(self.X, precision=6)} m is unreachable: leg {leg} is out of "
            f"reach by {self.excess * 1e3:.3f} mm ({detail})"
        )


class SingularityError(KinematicsError):
    """A configuration is (numerically) singular: the requested quantity is not defined there."""

    def __init__(self, what: str, measure: float, bound: float, where: str):
        self.what = what
        self.measure = float(measure)
        self.bound = float(bound)
        super().__init__(
            f"{what} is singular at {where}: conditioning measure {measure:.3e} "
            f"beyond the bound {bound:.3e}"
        )


class DivergenceError(PkmError, RuntimeError):
    """The plant left its validity domain (non-finite state or closure residual above its bound).

    Attributes:
        t: simulation time at which it was detected [s].
        q: tree configuration at that time.
        v: tree velocity at that time.
        residual: loop-closure position residual [m] (nan if not computable).
    """

    def __init__(self, t: float, q: np.ndarray, v: np.ndarray, residual: float, reason: str):
        self.t = float(t)
        self.q = np.array(q, dtype=float)
        self.v = np.array(v, dtype=float)
        self.residual = float(residual)
        super().__init__(
            f"simulation diverged at t = {t:.6f} s: {reason} (closure residual {residual:.3e} m); "
            f"q = {np.array2string(self.q, precision=5, max_line_width=200)}, "
            f"v = {np.array2string(self.v, precision=5, max_line_width=200)}"
        )
