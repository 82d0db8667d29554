"""Minimal C³-smooth point-to-point Cartesian motions (used by the model cross-check and tests; the
robot's cycle is ``[model_error] cycle`` of its setup file).

Each move follows a straight line with the 7th-degree rest-to-rest polynomial
s(τ) = 35τ⁴ - 84τ⁵ + 70τ⁶ - 20τ⁷ (zero velocity, acceleration and jerk at both ends), timed so
that the peak Cartesian acceleration equals the requested one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

G0 = 9.81  #: standard gravity used to express accelerations in G [m/s²]
S_ACC_PEAK = 420.0 * 0.04 * np.sqrt(5.0) / 5.0  #: max of s''(τ) = 7.5132..., at τ = 1/2 - √5/10
S_VEL_PEAK = 140.0 / 64.0  #: max of s'(τ) = 2.1875, at τ = 1/2


def _s(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t2 = tau * tau
    s = t2 * t2 * (35.0 - 84.0 * tau + 70.0 * t2 - 20.0 * t2 * tau)
    sd = 140.0 * t2 * tau * (1.0 - tau) ** 3
    sdd = 420.0 * t2 * (1.0 - tau) ** 2 * (1.0 - 2.0 * tau)
    return s, sd, sdd


@dataclass(frozen=True)
class PointToPointCycle:
    """A closed cycle through ``points`` (back to the first), rest-to-rest straight moves.

    Attributes:
        points: (k, 3) waypoints [m].
        accel: peak Cartesian acceleration of every move [m/s²].
        dwell: pause at each waypoint [s].
    """

    points: np.ndarray
    accel: float
    dwell: float = 0.0

    def __post_init__(self):
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ParameterError("points", pts.tolist(), "needs at least 2 waypoints of 3 coords")
        if not self.accel > 0:
            raise ParameterError("accel", self.accel, "must be > 0 [m/s²]")
        if not self.dwell >= 0:
            raise ParameterError("dwell", self.dwell, "must be >= 0 [s]")
        object.__setattr__(self, "points", pts)
        ends = np.roll(pts, -1, axis=0)
        lengths = np.linalg.norm(ends - pts, axis=1)
        if np.any(lengths == 0):
            raise ParameterError("points", pts.tolist(), "consecutive waypoints must differ")
        durations = np.sqrt(S_ACC_PEAK * lengths / self.accel)
        object.__setattr__(self, "_starts", pts)
        object.__setattr__(self, "_ends", ends)
        object.__setattr__(self, "_durations", durations)
        object.__setattr__(self, "_t0", np.concatenate([[0.0], np.cumsum(durations
                                                                          + self.dwell)[:-1]]))

    @property
    def period(self) -> float:
        """Duration of one cycle [s]."""
        return float(np.sum(self._durations) + self.dwell * len(self._durations))

    @property
    def peak_speed(self) -> float:
        """Largest Cartesian speed over the cycle [m/s]."""
        lengths = np.linalg.norm(self._ends - self._starts, axis=1)
        return float(np.max(S_VEL_PEAK * lengths / self._durations))

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X [m], Ẋ [m/s], Ẍ [m/s²] at time t [s] (periodic)."""
        tc = float(t) % self.period
        k = int(np.searchsorted(self._t0, tc, side="right") - 1)
        T = self._durations[k]
        tau = min((tc - self._t0[k]) / T, 1.0)
        s, sd, sdd = _s(np.asarray(tau))
        d = self._ends[k] - self._starts[k]
        return self._starts[k] + d * s, d * sd / T, d * sdd / T**2

