"""The paper's joint-space tracking laws (gains from the robot's setup file, never defaults).

Conventions (paper eq. 15): e = q_d - q, s = ė + Λ e. All gains are per joint (diagonal
matrices), validated and immutable.

* :class:`PIDFF` — PID + the simplified model's feedforward on the desired trajectory:
  Γ = M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) + Kp e + Kd ė + Ki ∫e.
* :class:`CTSTSMC` — computed-torque super-twisting SMC, eq. 19, on measured states:
  Γ = M(q)(r̈ + K1 s + K2 |s|^½ sign(s) + w) + C(q, q̇)q̇ + G(q), ẇ = K3 sign(s), r̈ = q̈_d + Λė
  (K1 = 0 is eq. 19 exactly; the paper's SPIDER4 Table III lists a K1 for it).
* :class:`FFSTSMC` — the proposed feedforward super-twisting SMC, eq. 20:
  Γ = M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) + K1 s + K2 |s|^½ sign(s) + w, ẇ = K3 sign(s).

The feedforward depends only on the desired trajectory: :meth:`Controller.reset` takes it from
the context for the whole run (the paper's efficiency argument); the online cost per call is then a few
vector operations (see ``tools/bench_controllers.py``). The integrators (∫e, w) are discrete,
forward Euler at the controller period.
"""

from __future__ import annotations

import numpy as np

from ..models.kinematics import MEASURED_FK_TOL
from ..models.simplified import SimplifiedModel
from .base import Controller
from .gains import PIDGains, STSMCGains


class PIDFF(Controller):
    """PID + feedforward (see module docstring)."""

    name = "pidff"
    gains_type = PIDGains

    def __init__(self, model: SimplifiedModel | None, gains: PIDGains, feedforward: bool = True,
                 anti_windup: str = "off"):
        super().__init__(model, gains, anti_windup)
        self.use_ff = self.has_feedforward = feedforward
        if not feedforward:
            self.name = "pid"

    def reset(self, ctx, *args, **kwargs):
        super().reset(ctx, *args, **kwargs)
        if not self.use_ff:
            self.ff = np.zeros_like(self.ref.q)
        self.integral = np.zeros(self.model.kin.n)

    def torque(self, k, q, qd):
        e = self.ref.q[k] - q
        ed = self.ref.qd[k] - qd
        inc = e * self.dt
        self.integral += inc
        g = self.g
        out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * self.integral
        wound = self._windup(out, g["Ki"] * inc)
        if np.any(wound):  # conditional integration: this period's increment is undone
            self.integral[wound] -= inc[wound]
            out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * self.integral
        return out


class _SuperTwisting(Controller):
    gains_type = STSMCGains

    def reset(self, ctx, *args, **kwargs):
        super().reset(ctx, *args, **kwargs)
        self.w = np.zeros(self.model.kin.n)

    def _st(self, k, q, qd):
        e = self.ref.q[k] - q
        ed = self.ref.qd[k] - qd
        s = ed + self.g["Lambda"] * e
        sg = np.sign(s)
        u = self.g["K1"] * s + self.g["K2"] * np.sqrt(np.abs(s)) * sg + self.w
        self._inc = self.dt * self.g["K3"] * sg
        self.w = self.w + self._inc
        return u, ed

    def _clamp(self, out: np.ndarray) -> None:
        """Anti-windup: undo this period's increment of w where the output winds up."""
        wound = self._windup(out, self._inc)
        if np.any(wound):
            self.w[wound] -= self._inc[wound]


class FFSTSMC(_SuperTwisting):
    """The proposed feedforward super-twisting SMC, eq. 20."""

    name = "ff-st-smc"
    has_feedforward = True

    def torque(self, k, q, qd):
        u, _ = self._st(k, q, qd)
        out = self.ff[k] + u
        self._clamp(out)
        return out


class CTSTSMC(_SuperTwisting):
    """Computed-torque super-twisting SMC, eq. 19 (model on measured states, online)."""

    name = "ct-st-smc"

    def torque(self, k, q, qd):
        u, ed = self._st(k, q, qd)
        rdd = self.ref.qdd[k] + self.g["Lambda"] * ed
        m = self.model
        M, C, G = m.M_C_G(q, qd, m.kin.fk(q, tol=MEASURED_FK_TOL))
        out = M @ (rdd + u) + C @ qd + G
        self._clamp(out)
        return out
