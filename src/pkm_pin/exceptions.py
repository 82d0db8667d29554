"""Every exception pkm_pin raises, in one module (style of ``pink.exceptions``).

Each message names the input that is wrong, its value and what is allowed, so that a user can fix
the input without reading the code. Errors that reject a name list the nearest known names.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

import numpy as np


def nearest(name: object, known: Iterable[str], n: int = 3) -> list[str]:
    """The known names closest to ``name`` (difflib ratio >= 0.5), best first."""
    return difflib.get_close_matches(str(name), list(known), n=n, cutoff=0.5)


def did_you_mean(name: object, known: Iterable[str]) -> str:
    """``"; did you mean 'a' or 'b'?"`` for the nearest known names, or ``""``."""
    close = nearest(name, known)
    if not close:
        return ""
    return "; did you mean " + " or ".join(repr(c) for c in close) + "?"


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


class UnknownNameError(PkmError, KeyError):
    """A name (robot, controller, integrator, estimator, frame, joint) is not known.

    Attributes:
        kind: what was looked up ("robot", "controller", ...).
        name: the name given.
        known: every valid name.
    """

    def __init__(self, kind: str, name: object, known: Iterable[str], fix: str = "",
                 source: str | None = None, show: int = 12):
        self.kind, self.name, self.known = kind, name, sorted(known)
        where = f" in {source}" if source else ""
        listed = ", ".join(repr(k) for k in self.known[:show])
        if len(self.known) > show:
            listed += f", ... ({len(self.known)} in all)"
        msg = (f"unknown {kind} {name!r}{where}{did_you_mean(name, self.known)}; "
               f"known: {listed or 'none'}")
        if fix:
            msg += f"; {fix}"
        self.message = msg
        super().__init__(msg)

    def __str__(self) -> str:  # KeyError would quote the message
        return self.message


class UnknownArgumentError(UnknownNameError, TypeError):
    """An unknown keyword argument of a public function: names it, the nearest and every allowed
    one (a TypeError too, as Python's own)."""

    def __init__(self, function: str, name: str, known: Iterable[str]):
        known = list(known)
        super().__init__(f"keyword argument of {function}", name, known, show=len(known))


class OutputPathError(PkmError, ValueError):
    """An output path that would replace an input of the same command, or another of its
    outputs, or that cannot be written (names both paths)."""


class ControllerError(PkmError, RuntimeError):
    """A controller's ``reset`` or ``torque`` raised: one line naming the controller (its
    ``module:Class`` when it is the user's), the call, the time and the exception."""

    def __init__(self, who: str, call: str, exc: BaseException):
        self.who, self.call, self.exc = who, call, exc
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        super().__init__(f"controller {who}: {call} raised {why}")


class ClosureFileError(PkmError, ValueError):
    """The loop-closure side file is malformed or names a frame the URDF does not have."""


class RobotFileError(PkmError, ValueError):
    """A robot file (URDF, setup) is malformed or disagrees with the naming contract."""


class KinematicsError(PkmError, ValueError):
    """Base of the kinematic failures (unreachable pose, singular configuration)."""


class UnreachableError(KinematicsError):
    """A Cartesian position is outside the reach of a leg.

    Attributes:
        leg: index of the first leg that cannot reach.
        excess: by how much it is out of reach [m] (always > 0).
    """

    def __init__(self, leg: int, excess: float, X: np.ndarray, detail: str, hint: str = ""):
        self.leg = leg
        self.excess = float(excess)
        self.X = np.asarray(X, dtype=float).copy()
        self.detail, self.hint = detail, hint
        super().__init__(
            f"X = {np.array2string(self.X, precision=6)} m is unreachable: leg {leg} is out of "
            f"reach by {self.excess * 1e3:.3f} mm ({detail})" + (f"; {hint}" if hint else "")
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


class TrajectoryError(PkmError, ValueError):
    """A trajectory cannot be planned as requested."""


class TrajectoryInfeasible(PkmError, ValueError):  # noqa: N818 (a verdict, not an "Error")
    """A sampled trajectory violates a robot limit.

    Attributes:
        t: first sample time of the violation [s].
        quantity: what is violated ("reach", "singularity", "joint speed", "torque").
        value: the offending value.
        limit: the limit.
    """

    def __init__(self, t: float, quantity: str, value: float, limit: float, detail: str = ""):
        self.t, self.quantity, self.value, self.limit = float(t), quantity, float(value), limit
        extra = f" ({detail})" if detail else ""
        super().__init__(f"trajectory infeasible at t = {t:.4f} s: {quantity} {value:.6g} "
                         f"beyond the limit {limit:.6g}{extra}")


class GCodeError(PkmError, ValueError):
    """A G-code program is wrong: names the file, the line, the column and the text."""

    def __init__(self, file: str, line: int, column: int, text: str, message: str):
        self.file, self.line, self.column, self.text = file, line, column, text
        super().__init__(f"{file}:{line}:{column}: {message}: '{text}'")


class NoMotionError(GCodeError):
    """A G-code program runs but moves nothing (it only prints, computes or sets modes):
    nothing to plan, so no trajectory. Keeps what it did: ``events`` (dicts with ``kind``,
    ``line``, ``time_s`` and the details: its PRINT/DEBUG messages, M-codes, dwells) and
    ``warnings``, which ``pkm-pin gcode`` reports."""

    def __init__(self, file: str, line: int, column: int, text: str, message: str,
                 events: list | None = None, warnings: list | None = None):
        super().__init__(file, line, column, text, message)
        self.events, self.warnings = list(events or []), list(warnings or [])


class RunFileError(PkmError, ValueError):
    """A run file is missing, corrupt, or of an unsupported format version."""


class SchedulerUnreachableError(PkmError, ConnectionError):
    """The Dask scheduler of a study does not answer (names the address)."""

    def __init__(self, address: str, reason: str, timeout_s: float = 10.0):
        self.address = address
        super().__init__(f"Dask scheduler {address} unreachable within {timeout_s:g} s: "
                         f"{reason}")
