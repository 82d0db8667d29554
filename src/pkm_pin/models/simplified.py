"""The paper's simplified "virtual work" dynamic model of Delta-like PKMs (eqs. 42–51).

Assumptions (paper §IV-C): no friction (Assumption 1); each forearm's mass is split into two point
masses, a fraction ``split`` at the elbow (added to the rear arm) and ``1 - split`` on the plate
(Assumption 2; the paper uses ½, some literature ⅔ at the elbow); the plate only translates; rods
have no rotational inertia.

    m_tp  = m_p + payload + n (1 - split) m_f                      (42)
    I_arm = I_act + I_r + split m_f L²       (about the motor axis) (48)
    M(q)  = I_arm 1 + Jᵀ M_tp J,  C(q, q̇) = Jᵀ M_tp J̇,  G(q) = ∂V/∂q (51)

with V the potential energy of the point masses and the arms in the gravity field g (any
direction: -z for the Delta, +y for the SPIDER4).
"""

from __future__ import annotations

import numpy as np

from ..checks import as_real_array, is_float64_array, real_array, real_number
from ..description.params import RobotParams
from ..description.quantities import MAGNITUDE
from ..exceptions import ParameterError
from .kinematics import DeltaKinematics

_WHAT = {"q": ("joint angles [rad]", MAGNITUDE["angle"]),
         "qd": ("joint velocities [rad/s]", MAGNITUDE["angular_speed"]),
         "qdd": ("joint accelerations [rad/s²]", MAGNITUDE["angular_acceleration"])}


def _joint(x, name: str, n: int, fast: bool = False) -> np.ndarray:
    """A joint vector argument (n,) of real, finite numbers of a sane size; with ``fast``, a
    float64 array of shape (n,) is taken as is (the once-per-period calls of a controller: a
    non-finite value gives a non-finite torque, which the closed loop refuses)."""
    if fast and is_float64_array(x) and x.shape == (n,):
        return x
    what, limit = _WHAT[name]
    return real_array(x, name, (n,), what=what, limit=limit)


def _joints(x, name: str, n: int) -> np.ndarray:
    """A batch argument (N, n) of real numbers (rows of a joint vector)."""
    arr = as_real_array(x)
    if arr is None or arr.size % n:
        raise ParameterError(name, x if not isinstance(x, np.ndarray) else
                             f"<array of shape {x.shape}, dtype {x.dtype}>",
                             f"needs rows of {n} real {_WHAT[name][0]}")
    return arr.reshape(-1, n)


class SimplifiedModel:
    """M(q), C(q, q̇), G(q) and the inverse dynamics of eq. 51.

    Args:
        params: robot parameters.
        kinematics: the robot's analytic kinematics (for J and J̇).
        split: fraction of each forearm's mass lumped at the elbow, in [0, 1].
        payload: payload mass the model assumes at the plate centre [kg].
    """

    def __init__(self, params: RobotParams, kinematics: DeltaKinematics, split: float = 0.5,
                 payload: float = 0.0):
        split, payload = real_number(split, "split"), real_number(payload, "payload", unit="kg")
        if not 0.0 <= split <= 1.0:
            raise ParameterError("split", split, "must be in [0, 1] (fraction at the elbow)")
        if not payload >= 0.0:
            raise ParameterError("payload", payload, "must be >= 0 [kg]")
        if not payload <= MAGNITUDE["mass"]:
            raise ParameterError("payload", payload, f"must be at most {MAGNITUDE['mass']:g} [kg]")
        self.params = params
        self.kin = kinematics
        self.split = float(split)
        self.payload = float(payload)
        p = params
        self.m_tp = p.plate_mass + payload + p.n_legs * (1.0 - split) * p.forearm_mass  #: [kg]
        self.I_arm = p.actuator_inertia + p.arm_inertia_axis + split * p.forearm_mass \
            * p.arm_length**2  #: [kg m²]
        self.g = np.asarray(p.gravity, dtype=float)

    def M(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """Mass matrix (n x n) [kg m²]; X = fk(q) [m] if already known."""
        return self._M(self.kin.jacobian(q, X))

    def _M(self, J: np.ndarray) -> np.ndarray:
        return self.I_arm * np.eye(self.kin.n) + self.m_tp * J.T @ J

    def C(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """Coriolis/centrifugal matrix (n x n) with C q̇ the velocity torques [N m s/rad]; X =
        fk(q) [m] if already known."""
        return self.M_C_G(q, qd, X)[1]

    def M_C_G(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(q), C(q, q̇) and G(q) from one factorisation of the kinematics (for controllers
        that evaluate the model online on measured states)."""
        if not is_float64_array(q):  # a float64 array is checked in the jacobian
            q = self.kin._check_q(q)
        J, Jd = self.kin.jacobian_and_jdot(q, _joint(qd, "qd", self.kin.n, fast=True), X)
        return self._M(J), self.m_tp * J.T @ Jd, self._gravity(q, J)

    def potential(self, q: np.ndarray) -> float:
        """Potential energy V(q) [J] of the plate, arm and elbow masses (zero at the base)."""
        p, k = self.params, self.kin
        q = np.asarray(q, dtype=float)
        X = k.fk(q)
        E = k.elbows(q)
        com = p.base_radius * k.u + p.arm_com * (np.cos(q)[:, None] * k.u
                                                 - np.sin(q)[:, None] * k.ez)
        masses = p.arm_mass * com.sum(axis=0) + self.split * p.forearm_mass * E.sum(axis=0)
        return float(-self.g @ (self.m_tp * X + masses))

    def G(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """Gravity torques ∂V/∂q [N m] (the torque that holds the robot still); X = fk(q) if
        already known."""
        q = self.kin._check_q(q)
        return self._gravity(q, self.kin.jacobian(q, X))

    def _gravity(self, q: np.ndarray, J: np.ndarray) -> np.ndarray:
        """G(q) = ∂V/∂q from J at q: the arms' and elbows' terms (dcom = arm_com ((-sin q) u -
        (cos q) e_z), dE = -(L sin q) u - (L cos q) e_z, weighted by their masses) on Python
        floats (online, once a period in CT-ST-SMC), minus m_tp Jᵀ g."""
        p, k = self.params, self.kin
        if type(q) is not np.ndarray or q.shape != (k.n,):
            q = k._check_q(q)
        ac, L, mL = p.arm_com, k.L, -k.L
        ma, ms = p.arm_mass, self.split * p.forearm_mass
        e1, e2, e3 = k._ez_f
        rows = []
        for (_, c, sn), (u1, u2, u3) in zip(k._elbows_f(q.tolist()), k._u_f, strict=True):
            a, b, a1, b1 = -sn, c, mL * sn, L * c
            rows.append((ma * (ac * (a * u1 - b * e1)) + ms * (a1 * u1 - b1 * e1),
                         ma * (ac * (a * u2 - b * e2)) + ms * (a1 * u2 - b1 * e2),
                         ma * (ac * (a * u3 - b * e3)) + ms * (a1 * u3 - b1 * e3)))
        arm = -np.array(rows) @ self.g
        return arm - self.m_tp * J.T @ self.g

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         X: np.ndarray | None = None) -> np.ndarray:
        """Γ = M(q) q̈ + C(q, q̇) q̇ + G(q) [N m]; X = fk(q) [m] if already known."""
        n = self.kin.n
        q, qd, qdd = self.kin._check_q(q), _joint(qd, "qd", n), _joint(qdd, "qdd", n)
        X = self.kin.fk(q) if X is None else self.kin._check_X(X)
        J, Jd = self.kin.jacobian_and_jdot(q, qd, X)
        Xdd = J @ qdd + Jd @ qd
        return self.I_arm * qdd + self.m_tp * J.T @ Xdd + self._gravity(q, J)

    def inverse_dynamics_many(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                              X: np.ndarray | None = None) -> np.ndarray:
        """:meth:`inverse_dynamics` of N samples at once (rows of q, q̇, q̈; X = fk(q) when not
        given): Γ (N, n) [N m]."""
        k = self.kin
        q, qd, qdd = _joints(q, "q", k.n), _joints(qd, "qd", k.n), _joints(qdd, "qdd", k.n)
        X = k.fk_many(q) if X is None else np.asarray(X, dtype=float).reshape(-1, 3)
        J, Jd = k.jacobian_and_jdot_many(q, qd, X)
        Xdd = np.einsum("kij,kj->ki", J, qdd) + np.einsum("kij,kj->ki", Jd, qd)
        p = self.params
        dE, _ = k.elbow_derivatives_many(q)
        s, c = np.sin(q)[..., None], np.cos(q)[..., None]
        dcom = p.arm_com * (-s * k.u[None] - c * k.ez)
        arm = -(p.arm_mass * dcom + self.split * p.forearm_mass * dE) @ self.g
        grav = arm - self.m_tp * np.einsum("kij,i->kj", J, self.g)
        return self.I_arm * qdd + self.m_tp * np.einsum("kij,ki->kj", J, Xdd) + grav
