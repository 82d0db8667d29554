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

Gains on the motor side of a gearbox (ratio N: θ = N q, Γ = N Γ_m, e_θ = N e, s_θ = N s, the
model's torque Γ_m = Γ/N and inertia M_m = M/N²) are the same law with joint-side gains N**p times
theirs, ``MOTOR_TO_JOINT`` = p per gain::

    PIDFF:     Γ = N Γ_m = N(Γ_ff/N + Kp_m N e + Kd_m N ė + Ki_m N ∫e): Kp, Kd, Ki x N²
    FF-ST-SMC: N(K1_m N s + K2_m √N |s|^½ sign s + w_m), with w = N w_m, ẇ = N K3_m sign s:
               K1 x N², K2 x N^1.5, K3 x N (Λ in 1/s on both sides)
    CT-ST-SMC (eq. 19, acceleration level): N M_m(N r̈ + K1_m N s + K2_m √N |s|^½ sign s + w_m)
               = M(r̈ + K1_m s + K2_m N^-½ |s|^½ sign s + w_m/N), with w = w_m/N:
               K1 x 1, K2 / √N, K3 / N

The feedforward depends only on the desired trajectory: :meth:`Controller.reset` takes it from
the context for the whole run (the paper's efficiency argument); the online cost per call is then a few
vector operations (see ``tools/bench_controllers.py``). The integrators (∫e, w) are discrete,
forward Euler at the controller period.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..checks import Shown, as_real_array
from ..exceptions import ParameterError
from ..models.kinematics import MEASURED_FK_TOL
from ..models.simplified import SimplifiedModel
from .base import Controller
from .gains import PIDGains, STSMCGains


class PIDFF(Controller):
    """PID + feedforward (see module docstring)."""

    name = "pidff"
    gains_type = PIDGains
    MOTOR_TO_JOINT: ClassVar[dict[str, float]] = {"Kp": 2.0, "Kd": 2.0, "Ki": 2.0}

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
        if self.anti_windup == "off" and _floats_ok(self, q, qd):
            return self._torque_floats(k, q, qd)
        # Any other call (anti-windup on; lists, ints, float32): the one code of the law below
        # on q and q̇ as float64 vectors, then the conditional integration on its output.
        q, qd = _joint_vectors(self, q, qd)
        before = self.integral.copy()
        out = self._torque_floats(k, q, qd)
        # This period's increment e dt as it landed in the integral: the sign of e dt, or 0
        # where it was lost to rounding (undoing it then changes nothing).
        inc = self.integral - before
        wound = self._windup(out, self.g["Ki"] * inc)
        if np.any(wound):  # conditional integration: this period's increment is undone
            self.integral[wound] = before[wound]
            out = self._torque_floats(k, q, qd, dt=0.0)  # the law on the held integral
        return out

    def _torque_floats(self, k, q, qd, dt=None):
        """The law (module docstring) on Python floats, float64 vectors q and q̇ of the robot's
        size (a few joints: numpy costs ~1 us an operation), ∫e advanced by e ``dt`` (the
        period; 0: the integral held, as :meth:`torque`'s anti-windup recomputes)."""
        g, dt = self.g, self.dt if dt is None else dt
        integral = self.integral.tolist()
        out = []
        for i, (qr, x, qdr, xd, f, kp, kd, ki) in enumerate(zip(
                self.ref.q[k].tolist(), q.tolist(), self.ref.qd[k].tolist(), qd.tolist(),
                self.ff[k].tolist(), g["Kp"].tolist(), g["Kd"].tolist(), g["Ki"].tolist(),
                strict=True)):
            e = qr - x
            integral[i] += e * dt
            out.append(f + kp * e + kd * (qdr - xd) + ki * integral[i])
        self.integral[:] = integral
        return np.array(out)


def _floats_ok(ctl, q, qd) -> bool:
    """Whether a law may take its Python-float path at once: float64 joint vectors of the
    robot's size (anything else goes through :func:`_joint_vectors` first)."""
    n = len(ctl.integral)
    return type(q) is np.ndarray and type(qd) is np.ndarray and q.dtype == qd.dtype == _F64 \
        and q.shape == qd.shape == (n,)


def _joint_vectors(ctl, q, qd) -> tuple[np.ndarray, np.ndarray]:
    """q and q̇ as float64 vectors of the robot's size (ints and float32 convert exactly), else
    a ParameterError naming the argument (no broadcasting of a scalar or a wrong length)."""
    n = len(ctl.integral)
    out = []
    for name, x in (("q", q), ("qd", qd)):
        arr = as_real_array(x)
        if arr is None or arr.shape != (n,):
            shown = x if arr is None else Shown(f"<shape {arr.shape}>")
            raise ParameterError(f"{type(ctl).__name__}.torque: {name}", shown,
                                 f"needs {n} real numbers (the joints' [rad] or [rad/s])")
        out.append(arr)
    return out[0], out[1]


_F64 = np.dtype(np.float64)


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
        if self.anti_windup == "off":  # nothing winds up (_windup's all-False mask, ~4 us)
            return
        wound = self._windup(out, self._inc)
        if np.any(wound):
            self.w[wound] -= self._inc[wound]


class FFSTSMC(_SuperTwisting):
    """The proposed feedforward super-twisting SMC, eq. 20."""

    name = "ff-st-smc"
    has_feedforward = True
    MOTOR_TO_JOINT: ClassVar[dict[str, float]] = {"Lambda": 0.0, "K1": 2.0, "K2": 1.5, "K3": 1.0}

    def torque(self, k, q, qd):
        u, _ = self._st(k, q, qd)
        out = self.ff[k] + u
        self._clamp(out)
        return out


class CTSTSMC(_SuperTwisting):
    """Computed-torque super-twisting SMC, eq. 19 (model on measured states, online)."""

    name = "ct-st-smc"
    MOTOR_TO_JOINT: ClassVar[dict[str, float]] = {"Lambda": 0.0, "K1": 0.0, "K2": -0.5, "K3": -1.0}

    def torque(self, k, q, qd):
        u, ed = self._st(k, q, qd)
        rdd = self.ref.qdd[k] + self.g["Lambda"] * ed
        m = self.model
        M, C, G = m.M_C_G(q, qd, m.kin.fk(q, tol=MEASURED_FK_TOL))
        out = M @ (rdd + u) + C @ qd + G
        self._clamp(out)
        return out
