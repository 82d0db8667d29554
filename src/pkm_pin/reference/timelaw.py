"""Rest-to-rest jerk-limited time law ("double S", Biagiotti & Melchiorri, Trajectory Planning
for Automatic Machines and Robots, §3.4) along a path of length L.

Jerk is piecewise constant (±j_max or 0), acceleration piecewise linear and continuous, velocity
and position C¹/C². When the path is too short to reach v_max (or a_max), the law uses the largest
velocity (acceleration) that fits, and says so in ``v_peak``/``a_peak``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError


@dataclass(frozen=True)
class DoubleS:
    """Time law s(t) from 0 to ``length`` [m], at rest at both ends.

    Attributes:
        length: path length [m].
        v_max, a_max, j_max: limits [m/s, m/s², m/s³].
        T_j: duration of each jerk phase [s].
        T_a: duration of the acceleration (and of the deceleration) phase [s].
        T_v: duration of the cruise [s].
        v_peak, a_peak: the velocity and acceleration actually reached.
    """

    length: float
    v_max: float
    a_max: float
    j_max: float
    T_j: float = 0.0
    T_a: float = 0.0
    T_v: float = 0.0
    v_peak: float = 0.0
    a_peak: float = 0.0

    @classmethod
    def plan(cls, length: float, v_max: float, a_max: float, j_max: float) -> DoubleS:
        """Plan the minimum-time law under the three limits."""
        for name, val in (("length", length), ("v_max", v_max), ("a_max", a_max),
                          ("j_max", j_max)):
            if not (np.isfinite(val) and val > 0):
                raise ParameterError(name, val, "must be a finite number > 0")
        L, v, a, j = float(length), float(v_max), float(a_max), float(j_max)
        if v * j >= a * a:
            T_j = a / j
            T_a = T_j + v / a
        else:
            T_j = np.sqrt(v / j)
            T_a = 2.0 * T_j
        T_v = L / v - T_a
        if T_v < 0.0:  # v_max is not reached: no cruise
            T_v = 0.0
            T_j = a / j
            T_a = 0.5 * T_j + np.sqrt(0.25 * T_j**2 + L / a)
            if T_a < 2.0 * T_j:  # a_max is not reached either
                T_j = (L / (2.0 * j)) ** (1.0 / 3.0)
                T_a = 2.0 * T_j
        a_peak = j * T_j
        v_peak = a_peak * (T_a - T_j)
        return cls(L, v, a, j, float(T_j), float(T_a), float(T_v), float(v_peak), float(a_peak))

    @property
    def duration(self) -> float:
        """Total time [s]."""
        return 2.0 * self.T_a + self.T_v

    def _accel_phase(self, t: np.ndarray):
        """(s, ṡ, s̈, s⃛) on 0 <= t <= T_a."""
        j, Tj, Ta = self.j_max, self.T_j, self.T_a
        al, vl = self.a_peak, self.v_peak
        s = np.empty_like(t)
        v = np.empty_like(t)
        a = np.empty_like(t)
        jk = np.empty_like(t)
        m1 = t < Tj
        m3 = t >= Ta - Tj
        m2 = ~m1 & ~m3
        t1 = t[m1]
        s[m1], v[m1], a[m1], jk[m1] = j * t1**3 / 6.0, j * t1**2 / 2.0, j * t1, j
        t2 = t[m2]
        s[m2] = al * (3.0 * t2**2 - 3.0 * Tj * t2 + Tj**2) / 6.0
        v[m2], a[m2], jk[m2] = al * (t2 - 0.5 * Tj), al, 0.0
        r = Ta - t[m3]
        s[m3] = vl * Ta / 2.0 - vl * r + j * r**3 / 6.0
        v[m3], a[m3], jk[m3] = vl - j * r**2 / 2.0, j * r, -j
        return s, v, a, jk

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s [m], ṡ [m/s], s̈ [m/s²], s⃛ [m/s³]) at times t [s] (clipped to [0, duration])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        s, v, a, jk = (np.zeros_like(t) for _ in range(4))
        acc = t <= self.T_a
        dec = t >= self.T_a + self.T_v
        cru = ~acc & ~dec
        s[acc], v[acc], a[acc], jk[acc] = self._accel_phase(t[acc])
        s_a = self.v_peak * self.T_a / 2.0
        s[cru] = s_a + self.v_peak * (t[cru] - self.T_a)
        v[cru] = self.v_peak
        sd, vd, ad, jd = self._accel_phase(self.duration - t[dec])
        s[dec], v[dec], a[dec], jk[dec] = self.length - sd, vd, -ad, jd
        return s, v, a, jk
