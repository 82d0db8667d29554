"""Joint-space tracking controllers of the paper, behind one interface.

Conventions (paper eq. 15): e = q_d - q, s = ė + Λ e. All gains are per joint (diagonal
matrices), validated and immutable.

* :class:`PIDFF` — PID + the simplified model's feedforward on the desired trajectory:
  Γ = M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) + Kp e + Kd ė + Ki ∫e.
* :class:`CTSTSMC` — computed-torque super-twisting SMC, eq. 19, on measured states:
  Γ = M(q)(r̈ + K1 s + K2 |s|^½ sign(s) + w) + C(q, q̇)q̇ + G(q), ẇ = K3 sign(s), r̈ = q̈_d + Λė
  (K1 = 0 is eq. 19 exactly; the paper's SPIDER4 Table III lists a K1 for it).
* :class:`FFSTSMC` — the proposed feedforward super-twisting SMC, eq. 20:
  Γ = M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) + K1 s + K2 |s|^½ sign(s) + w, ẇ = K3 sign(s).

The feedforward depends only on the desired trajectory: :meth:`Controller.reset` precomputes it
for the whole run (the paper's efficiency argument); the online cost per call is then a few
vector operations (see ``tools/bench_controllers.py``). The integrators (∫e, w) are discrete,
forward Euler at the controller period.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from .exceptions import ParameterError
from .kinematics import MEASURED_FK_TOL
from .simplified import SimplifiedModel


def _gain(name: str, value, n: int | None = None, allow_zero: bool = False) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.ndim != 1 or (n is not None and arr.size not in (1, n)):
        raise ParameterError(name, np.asarray(value).tolist(),
                             f"must be a scalar or a vector of {n} per-joint gains")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise ParameterError(name, arr.tolist(),
                             "gains must be finite and " + (">= 0" if allow_zero else "> 0"))
    return arr


@dataclass(frozen=True)
class Gains:
    """Base of the gain sets: every field is a per-joint vector (or a scalar for all joints)."""

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _gain(f"{type(self).__name__}.{f.name}",
                                                   getattr(self, f.name),
                                                   allow_zero=f.name in self._zero_ok))

    _zero_ok: ClassVar[tuple[str, ...]] = ()

    def for_joints(self, n: int) -> dict[str, np.ndarray]:
        """The gains broadcast to n joints (checks the vector sizes)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v.size not in (1, n):
                raise ParameterError(f"{type(self).__name__}.{f.name}", v.tolist(),
                                     f"needs 1 or {n} values for a {n}-actuator robot")
            out[f.name] = np.broadcast_to(v, (n,)).copy()
        return out

    def to_dict(self) -> dict[str, list[float]]:
        return {f.name: getattr(self, f.name).tolist() for f in fields(self)}


@dataclass(frozen=True)
class PIDGains(Gains):
    """Kp [N m/rad], Kd [N m s/rad], Ki [N m/(rad s)]."""

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray
    _zero_ok: ClassVar[tuple[str, ...]] = ("Kd", "Ki")


@dataclass(frozen=True)
class STSMCGains(Gains):
    """Λ [1/s], K1, K2, K3 (torque units for FF-ST-SMC, acceleration units for CT-ST-SMC)."""

    Lambda: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    _zero_ok: ClassVar[tuple[str, ...]] = ("K1",)


#: Table VI of the paper (Delta).
DELTA_PIDFF_GAINS = PIDGains(Kp=720.0, Kd=2.0, Ki=3600.0)
DELTA_FFSTSMC_GAINS = STSMCGains(Lambda=360.0, K1=0.25, K2=1.5, K3=2.0)
#: Not given for the Delta by the paper (assumed): Λ of FF-ST-SMC, and its torque gains divided
#: by the Delta's typical joint inertia M ~ 6e-3 kg m² (eq. 19 acts in acceleration units).
DELTA_CTSTSMC_GAINS = STSMCGains(Lambda=360.0, K1=0.25 / 6e-3, K2=1.5 / 6e-3, K3=2.0 / 6e-3)
#: Table III of the paper (SPIDER4); K3 is missing from the table as extracted: assumed 1.
SPIDER4_PIDFF_GAINS = PIDGains(Kp=3500.0, Kd=40.0, Ki=1500.0)
SPIDER4_FFSTSMC_GAINS = STSMCGains(Lambda=90.0, K1=7.5, K2=5.0, K3=1.0)
SPIDER4_CTSTSMC_GAINS = STSMCGains(Lambda=80.0, K1=3.0, K2=2.0, K3=1.0)


@dataclass(frozen=True)
class JointReference:
    """Desired joint trajectory sampled at the control period: q_d, q̇_d, q̈_d, (N, n)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class Controller(ABC):
    """Common interface: ``reset(reference, dt)`` then ``torque(k, q, qd)`` at each period.

    Args:
        model: the simplified model the controller uses (it knows no payload, no rod inertia,
            no friction).
        gains: the gain set.
    """

    name: str = "controller"

    def __init__(self, model: SimplifiedModel, gains: Gains):
        self.model = model
        self.gains = gains
        self.g = gains.for_joints(model.kin.n)
        self.ref: JointReference | None = None
        self.dt = 0.0

    def reset(self, ref: JointReference, dt: float) -> None:
        """Start a run on ``ref`` sampled every ``dt`` [s]: clears the integral states and
        precomputes what depends only on the reference."""
        if not dt > 0:
            raise ParameterError("dt", dt, "must be > 0 [s]")
        self.ref, self.dt = ref, float(dt)
        self._reset_states()

    def _feedforward(self, ref: JointReference) -> np.ndarray:
        """M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) for every sample, (N, n) [N m]."""
        return np.array([self.model.inverse_dynamics(q, qd, qdd)
                         for q, qd, qdd in zip(ref.q, ref.qd, ref.qdd, strict=True)])

    @abstractmethod
    def _reset_states(self) -> None: ...

    @abstractmethod
    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque [N m] at sample k from the measured q [rad] and q̇ [rad/s]."""


class PIDFF(Controller):
    """PID + feedforward (see module docstring)."""

    name = "pidff"

    def __init__(self, model: SimplifiedModel, gains: PIDGains = DELTA_PIDFF_GAINS,
                 feedforward: bool = True):
        super().__init__(model, gains)
        self.use_ff = feedforward
        if not feedforward:
            self.name = "pid"

    def _reset_states(self):
        self.ff = self._feedforward(self.ref) if self.use_ff else np.zeros_like(self.ref.q)
        self.integral = np.zeros(self.model.kin.n)

    def torque(self, k, q, qd):
        e = self.ref.q[k] - q
        ed = self.ref.qd[k] - qd
        self.integral += e * self.dt
        g = self.g
        return self.ff[k] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * self.integral


class _SuperTwisting(Controller):
    def _reset_states(self):
        self.w = np.zeros(self.model.kin.n)

    def _st(self, k, q, qd):
        e = self.ref.q[k] - q
        ed = self.ref.qd[k] - qd
        s = ed + self.g["Lambda"] * e
        sg = np.sign(s)
        u = self.g["K1"] * s + self.g["K2"] * np.sqrt(np.abs(s)) * sg + self.w
        self.w = self.w + self.dt * self.g["K3"] * sg
        return u, ed


class FFSTSMC(_SuperTwisting):
    """The proposed feedforward super-twisting SMC, eq. 20."""

    name = "ff-st-smc"

    def __init__(self, model: SimplifiedModel, gains: STSMCGains = DELTA_FFSTSMC_GAINS):
        super().__init__(model, gains)

    def _reset_states(self):
        super()._reset_states()
        self.ff = self._feedforward(self.ref)

    def torque(self, k, q, qd):
        u, _ = self._st(k, q, qd)
        return self.ff[k] + u


class CTSTSMC(_SuperTwisting):
    """Computed-torque super-twisting SMC, eq. 19 (model on measured states, online)."""

    name = "ct-st-smc"

    def __init__(self, model: SimplifiedModel, gains: STSMCGains = DELTA_CTSTSMC_GAINS):
        super().__init__(model, gains)

    def torque(self, k, q, qd):
        u, ed = self._st(k, q, qd)
        rdd = self.ref.qdd[k] + self.g["Lambda"] * ed
        m = self.model
        X = m.kin.fk(q, tol=MEASURED_FK_TOL)
        M = m.I_arm * np.eye(m.kin.n) + m.m_tp * (J := m.kin.jacobian(q, X)).T @ J
        return M @ (rdd + u) + m.m_tp * J.T @ (m.kin.jdot(q, qd, X) @ qd) + m.G(q, X)


def redundancy_projection(Jinv: np.ndarray) -> np.ndarray:
    """Eq. 52: R = (J_mᵀ)⁺ J_mᵀ (n x n), with J_m = J⁻¹ (n x m, q̇ = J_m Ẋ).

    Γ* = R Γ keeps the part of Γ that moves the platform and removes the antagonistic
    (internal) part, which lies in the null space of J_mᵀ and only prestresses a redundantly
    actuated PKM. For a non-redundant robot (n = m) R is the identity.
    """
    JT = np.asarray(Jinv, dtype=float).T
    return np.linalg.pinv(JT) @ JT


CONTROLLERS = {"pidff": PIDFF, "ct-st-smc": CTSTSMC, "ff-st-smc": FFSTSMC}


def make_controller(name: str, model: SimplifiedModel, gains: Gains | None = None) -> Controller:
    """A controller by name ("pidff", "ct-st-smc", "ff-st-smc") with its default Delta gains.

    Raises:
        ParameterError: unknown name (lists the valid ones).
    """
    if name not in CONTROLLERS:
        raise ParameterError("controller", name, f"allowed: {sorted(CONTROLLERS)}")
    cls = CONTROLLERS[name]
    return cls(model) if gains is None else cls(model, gains)


@dataclass(frozen=True)
class STConditions:
    """Super-twisting gain conditions of the paper (eq. 11 and det Q̃ > 0) for one joint.

    With the ST law written as u = k1 |s|^½ sign(s) + w, ẇ = k2 sign(s) (in eq. 20: k1 = K2,
    k2 = K3) and a perturbation bounded by ε|s|.
    """

    k1: float
    k2: float
    eps: float
    k1_bound: float
    k2_bound: float
    det_Q: float

    @property
    def ok(self) -> bool:
        return self.k1 > self.k1_bound and self.k2 > self.k2_bound and self.det_Q > 0

    def failures(self) -> list[str]:
        out = []
        if not self.k1 > self.k1_bound:
            out.append(f"k1 = {self.k1:g} must exceed 2 eps = {self.k1_bound:g}")
        if not self.k2 > self.k2_bound:
            out.append(f"k2 = {self.k2:g} must exceed k1 (5 eps k1 + 4 eps^2)/(2 (k1 - 2 eps))"
                       f" = {self.k2_bound:g}")
        if not self.det_Q > 0:
            out.append(f"det Q~ = {self.det_Q:g} must be > 0")
        return out


def check_super_twisting(k1: float, k2: float, eps: float) -> STConditions:
    """Evaluate eq. 11 (k1 > 2ε, k2 > k1(5εk1 + 4ε²)/(2(k1 − 2ε))) and det Q̃ > 0 (eq. 10),
    where Q̃ = k1/2 [[2k2 + k1² − (4k2/k1 + k1)ε, −k1 + 2ε], [−k1 + 2ε, 1]]."""
    if not (k1 > 0 and k2 > 0 and eps >= 0):
        raise ParameterError("super-twisting gains", (k1, k2, eps),
                             "need k1 > 0, k2 > 0, eps >= 0")
    k2_bound = np.inf if k1 <= 2 * eps else k1 * (5 * eps * k1 + 4 * eps**2) / (2 * (k1 - 2 * eps))
    a = 2 * k2 + k1**2 - (4 * k2 / k1 + k1) * eps
    b = -k1 + 2 * eps
    det = (k1 / 2) ** 2 * (a * 1.0 - b * b)
    return STConditions(float(k1), float(k2), float(eps), 2 * eps, float(k2_bound), float(det))
