"""The high-fidelity plant: a Pinocchio tree with loop closures, integrated in time.

State: the whole tree configuration q (nq) and velocity v (nv); the plate, every rod and every arm
are bodies of the tree, and the loops are closed by constraints
(:class:`~pkm_pin.dynamics.mechanism.Mechanism`).

Forward dynamics: ``pin.constraintDynamics`` (proximal KKT solver, mu > 0 so that redundant
closure rows, e.g. with 4 legs, stay well posed) with Baumgarte stabilisation.

Time integration (drift control): an integrator of :data:`~pkm_pin.dynamics.integrators.INTEGRATORS`
(classic RK4 by default) on (q, v) with the torque held constant over the
step (zero-order hold), in equal substeps no longer than ``max_step``. At the end of each step
the raw closure residual (the integrator's drift) is measured; it must stay below
``residual_bound`` [m] or :class:`~pkm_pin.exceptions.DivergenceError` is raised with the time
and state. When the drift exceeds ``projection_threshold`` the state is projected back onto the
constraint manifold (Gauss-Newton on positions, least-squares on velocities), so errors never
accumulate.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg

from ..checks import as_real_array, is_real_number, real_array, real_number
from ..description.quantities import MAGNITUDE
from ..exceptions import DivergenceError, KinematicsError, ParameterError
from .integrators import INTEGRATORS, SpringLinearisation
from .mechanism import Mechanism


def _key(a: np.ndarray) -> bytes:
    """The exact value of a float array, as a dictionary key (bitwise: the memo below is only
    used for the very same numbers)."""
    if type(a) is np.ndarray and a.dtype is _F64:  # the plant's own arrays: ~0.2 us
        return a.tobytes()
    return np.ascontiguousarray(a, dtype=float).tobytes()


_F64 = np.dtype(np.float64)
#: ndarray.sum of a 1-d float array without its Python wrapper (the same pairwise sum)
_sum = np.add.reduce


@dataclass(frozen=True)
class StepReport:
    """What one call of :meth:`Plant.step` measured.

    Attributes:
        t: time at the end of the step [s].
        residual: closure position residual after the step [m].
        drift: raw residual of the integrator at the end of the step, before any projection [m].
        projected: whether a projection was applied.
    """

    t: float
    residual: float
    drift: float
    projected: bool


@dataclass(frozen=True)
class Friction:
    """Friction at the actuated joints: τ_f = -(viscous q̇ + coulomb tanh(q̇ / smoothing)).

    Attributes:
        viscous: viscous coefficient per actuator [N m s/rad].
        coulomb: Coulomb torque per actuator [N m].
        smoothing: velocity scale of the tanh regularisation of the Coulomb term [rad/s]; a
            smaller value is closer to a true dry friction but makes the ODE stiff near q̇ = 0
            (the RK4 step must stay below ~ I_arm * smoothing / coulomb).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    smoothing: float = 0.05

    def __post_init__(self):
        for name in ("viscous", "coulomb"):
            arr = as_real_array(getattr(self, name))
            if arr is None:
                raise ParameterError(f"friction.{name}", getattr(self, name),
                                     "must be real numbers, finite and >= 0")
            if np.any(arr < 0) or not np.all(np.isfinite(arr)):
                raise ParameterError(f"friction.{name}", arr.tolist(), "must be finite and >= 0")
            object.__setattr__(self, name, arr)
        if not (is_real_number(self.smoothing) and self.smoothing > 0):
            raise ParameterError("friction.smoothing", self.smoothing, "must be > 0 [rad/s]")

    def torque(self, qd_act: np.ndarray) -> np.ndarray:
        """Friction torque on the actuated joints [N m] (opposes the motion)."""
        return -(self.viscous * qd_act + self.coulomb * np.tanh(qd_act / self.smoothing))


@dataclass(frozen=True)
class Springs:
    """Linear springs and dampers on passive joints (a compliant structure): at each joint,
    τ = -(stiffness (q - rest) + damping q̇).

    Attributes:
        idx_q, idx_v: the joints' indices in q and v.
        stiffness: [N m/rad] per joint; damping: [N m s/rad] per joint.
    """

    idx_q: np.ndarray
    idx_v: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    def __post_init__(self):
        for name in ("stiffness", "damping"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != np.shape(self.idx_v) or np.any(arr < 0) or \
                    not np.all(np.isfinite(arr)):
                raise ParameterError(f"springs.{name}", arr.tolist(),
                                     "must be finite, >= 0, one per joint")
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "idx_q", np.asarray(self.idx_q, dtype=int))
        object.__setattr__(self, "idx_v", np.asarray(self.idx_v, dtype=int))

    def torque(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The springs' and dampers' torques on their joints [N m]."""
        return -(self.stiffness * q[self.idx_q] + self.damping * v[self.idx_v])

    def energy(self, q: np.ndarray) -> float:
        """Elastic energy ½ Σ k q² [J]."""
        return float(0.5 * np.sum(self.stiffness * q[self.idx_q] ** 2))


class Plant:
    """Constrained rigid-body plant of a closed-loop mechanism.

    Args:
        mechanism: tree + closures (owns ``pin.Model``/``pin.Data``).
        assemble: maps actuated joint angles [rad] to a closed tree configuration; used by
            :meth:`inverse_dynamics` and :meth:`reset_actuated`. Default: Gauss-Newton from the
            current configuration with the actuated joints held.
        friction: optional friction at the actuated joints.
        springs: optional springs and dampers on passive joints (a compliant arm, see
            :class:`Springs`); such a plant has no inverse dynamics (it has more freedoms than
            actuators).
        residual_bound: largest accepted closure drift per step [m].
        max_step: largest integrator step [s]; :meth:`step` splits its dt into equal substeps. 1 ms
            (the Delta's control period) changes a 30 G cycle by ~3e-8 rad against 0.5 ms.
        baumgarte: (Kp [1/s²], Kd [1/s]) of the constraint stabilisation.
        projection_threshold: drift above which the state is projected back [m].
        prox_mu: proximal regularisation of the KKT solver (> 0 for redundant closures).
        prox_iter: proximal iterations at most (they stop at 1e-14 accuracy, ~3.5 on average).
        integrator: name in :data:`~pkm_pin.dynamics.integrators.INTEGRATORS` ("rk4").
        max_substeps: most substeps one :meth:`step` may take (bounded work per call; the default
            is 100 s at the default ``max_step``).

    Raises:
        ParameterError: a setting out of range, or friction of the wrong length.
        UnknownNameError: unknown integrator.
    """

    def __init__(self, mechanism: Mechanism, *,
                 assemble: Callable[[np.ndarray], np.ndarray] | None = None,
                 friction: Friction | None = None, springs: Springs | None = None,
                 residual_bound: float = 1e-6, max_step: float = 1e-3,
                 baumgarte: tuple[float, float] = (400.0, 40.0),
                 projection_threshold: float = 1e-8,
                 prox_mu: float = 1e-8, prox_iter: int = 10, integrator: str = "rk4",
                 max_substeps: int = 100_000):
        if not (isinstance(residual_bound, int | float | np.number) and residual_bound > 0):
            raise ParameterError("residual_bound", residual_bound, "must be > 0 [m]")
        if not (isinstance(max_step, int | float | np.number) and np.isfinite(max_step)
                and max_step > 0):
            raise ParameterError("max_step", max_step, "must be a finite number > 0 [s]")
        if not (isinstance(prox_mu, int | float | np.number) and prox_mu > 0):
            raise ParameterError("prox_mu", prox_mu,
                                 "must be > 0 (mu = 0 gives NaN with redundant closure rows)")
        projection_threshold = real_number(projection_threshold, "projection_threshold",
                                           unit="m", low=0.0)
        baumgarte = tuple(real_array(baumgarte, "baumgarte", (2,),
                                     what="gains (Kp [1/s²], Kd [1/s])"))
        if isinstance(prox_iter, bool) or not isinstance(prox_iter, int | np.integer) or \
                prox_iter < 1:
            raise ParameterError("prox_iter", prox_iter, "must be an integer >= 1")
        if isinstance(max_substeps, bool) or not isinstance(max_substeps, int) or max_substeps < 1:
            raise ParameterError("max_substeps", max_substeps, "must be an integer >= 1")
        self.max_substeps = max_substeps
        self._step = INTEGRATORS.get(integrator)
        self.integrator = integrator
        n_act = mechanism.n_act
        if friction is not None:
            for name in ("viscous", "coulomb"):
                val = getattr(friction, name)
                if val.size not in (1, n_act):
                    raise ParameterError(f"friction.{name}", val.tolist(),
                                         f"needs 1 value or one per actuated joint ({n_act})")
        self.mech = mechanism
        self.model = mechanism.model
        self.data = mechanism.data
        self._assemble = assemble
        self.friction = friction
        self.springs = springs
        self.residual_bound = float(residual_bound)
        self.max_step = float(max_step)
        self.projection_threshold = float(projection_threshold)
        self.cmodels = pin.StdVec_RigidConstraintModel()
        for cm in mechanism.rigid_constraint_models():
            cm.m_baumgarte_parameters.Kp = float(baumgarte[0])
            cm.m_baumgarte_parameters.Kd = float(baumgarte[1])
            self.cmodels.append(cm)
        self.cdatas = pin.StdVec_RigidConstraintData()
        for cm in self.cmodels:
            self.cdatas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, self.cmodels, self.cdatas)
        self.prox = pin.ProximalSettings(1e-14, float(prox_mu), int(prox_iter))
        # The integrator's stages use self._prox_stage: the same settings, except with redundant
        # closure rows (see _rank_check), where the iterations are capped.
        self._prox_stage = self.prox
        self._rows_checked = False
        #: the last two closure_forces solves (a closed loop makes two at the same state: the
        #: applied torque's and its motion part's), reused by the next step's first stage.
        self._memo: list[tuple] = []
        self.t = 0.0
        self.q = pin.neutral(self.model)
        self.v = np.zeros(self.model.nv)
        self.last_report: StepReport | None = None
        self._S = mechanism.S
        # Revolute/prismatic-only trees (all of ours) integrate as q + dq: exact and cheaper.
        self._euclidean = self.model.nq == self.model.nv and all(
            j.shortname() in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelPX",
                              "JointModelPY", "JointModelPZ", "JointModelRevoluteUnaligned",
                              "JointModelPrismaticUnaligned")
            for j in list(self.model.joints)[1:])
        self._iv = mechanism.idx_v_act
        self._iv_list = self._iv.tolist()  # the same few ints, for item writes
        self._iq = mechanism.idx_q_act
        self._nv = self.model.nv
        if getattr(self._step, "needs_linearisation", False):  # etd4: one per plant
            if not self._euclidean:
                raise ParameterError("integrator", integrator, "needs a tree of revolute and "
                                     "prismatic joints (it integrates q + dq); use rk4")
            self._step = self._step(self.linearisation if springs is None else
                                    self.spring_linearisation, self._in_friction_band)

    #: Proximal iterations of the integrator's stages when the closure rows are redundant. The
    #: residual along the left null vector n of the closure Jacobian can never be removed (it is
    #: round-off of the bias terms, n·γ), so the solver always runs to ``prox_iter``; each
    #: iteration beyond the first only adds n·γ/mu along n to the multipliers, which Jᵀ maps to
    #: zero. On the SPIDER4 (24 rows of rank 23) three iterations give the accelerations of 30
    #: to <= 6e-16 relative along a plant run (two: 1e-12), at 0.8x the cost of ten.
    REDUNDANT_STAGE_ITER = 3

    def _rank_check(self, q: np.ndarray) -> None:
        """Once, at the first closed state: cap the stages' iterations if the closure rows are
        redundant (rank of the closure Jacobian below its rows)."""
        self._rows_checked = True
        if self.mech.n_rows == 0:
            return
        sv = np.linalg.svd(self.mech.closure_jacobian(q), compute_uv=False)
        rank = int(np.sum(sv > 1e-10 * sv[0]))
        if rank < self.mech.n_rows and self.prox.max_iter > self.REDUNDANT_STAGE_ITER:
            self._prox_stage = pin.ProximalSettings(self.prox.absolute_accuracy, self.prox.mu,
                                                    self.REDUNDANT_STAGE_ITER)

    # -- state ------------------------------------------------------------------------------------
    def reset(self, q: np.ndarray, v: np.ndarray | None = None, t: float = 0.0,
              check: bool = True) -> None:
        """Set the tree state. With ``check``, the closure residual must be within the bound."""
        nq, nv = self.model.nq, self.model.nv
        qa = as_real_array(q)
        va = np.zeros(nv) if v is None else as_real_array(v)
        for name, arr, given in (("q", qa, q), ("v", va, v)):
            if arr is None:
                raise ParameterError(name, given, "needs real numbers (the tree's coordinates "
                                     "[rad, m] and velocities [rad/s, m/s])")
        if qa.shape != (nq,) or va.shape != (nv,):
            raise ParameterError("state", (qa.shape, va.shape),
                                 f"needs q of size {nq} and v of size {nv}")
        q = np.array(real_array(qa, "q", (nq,), what="tree coordinates [rad, m]",
                                limit=MAGNITUDE["angle"]))
        v = np.array(real_array(va, "v", (nv,), what="tree velocities [rad/s, m/s]",
                                limit=MAGNITUDE["angular_speed"]))
        t = real_number(t, "t", unit="s", high=1e9)
        self.q, self.v, self.t = q, v, float(t)
        self._memo = []
        if hasattr(self._step, "reset"):  # a stateful integrator starts afresh (determinism)
            self._step.reset()
        if not self._rows_checked and self.mech.residual_norm(q) <= self.residual_bound:
            self._rank_check(q)
        if check:
            res = self.mech.residual_norm(q)
            if not res <= self.residual_bound:
                raise DivergenceError(t, q, v, res, "initial state does not close the loops")

    def reset_actuated(self, q_act: np.ndarray, qd_act: np.ndarray | None = None,
                       t: float = 0.0) -> None:
        """Reset from actuated joint angles [rad] and velocities [rad/s] (tree completed)."""
        n = len(self._iv)
        q_act = real_array(q_act, "q_act", (n,), what="joint angles [rad]",
                           limit=MAGNITUDE["angle"])
        qd = np.zeros(n) if qd_act is None else real_array(
            qd_act, "qd_act", (n,), what="joint velocities [rad/s]",
            limit=MAGNITUDE["angular_speed"])
        if self.springs is None:
            q = self.assemble(q_act)
            self.reset(q, self.mech.complete_velocity(q, qd), t)
            return
        # A compliant structure starts in its static equilibrium, its hinges at rest.
        q = self.static_equilibrium(q_act)
        self.reset(q, self.mech.complete_velocity(q, qd, still=self.springs.idx_v), t)

    def flex_basis(self, q: np.ndarray) -> np.ndarray:
        """Orthonormal basis of the tree velocities that keep the loops closed with the actuated
        joints still: the compliant structure's own freedoms (nv x n_springs)."""
        Jc = self.mech.closure_jacobian(q)
        E = np.zeros((len(self._iv), self.model.nv))
        E[np.arange(len(self._iv)), self._iv] = 1.0
        return self.mech.null_space(np.vstack([Jc, E]))

    def _static_force(self, q: np.ndarray) -> np.ndarray:
        """Generalised static force at rest: springs minus what holds the tree against gravity."""
        f = -pin.computeGeneralizedGravity(self.model, self.data, q)
        f[self.springs.idx_v] += self.springs.torque(q, np.zeros(self.model.nv))
        return f

    def static_equilibrium(self, q_act: np.ndarray, tol: float = 1e-10,
                           max_iter: int = 50) -> np.ndarray:
        """The closed tree configuration at rest under gravity with the actuated joints at
        q_act [rad] and the springs deflected (Newton along :meth:`flex_basis` with the springs'
        stiffness, the loops re-closed after each step).

        Raises:
            ParameterError: no springs, or max_iter not an integer >= 1; KinematicsError: no
                convergence.
        """
        if self.springs is None:
            raise ParameterError("springs", None, "a static equilibrium needs springs")
        if isinstance(max_iter, bool) or not isinstance(max_iter, numbers.Integral) or \
                max_iter < 1:
            raise ParameterError("max_iter", max_iter, "must be an integer >= 1")
        q = self.assemble(q_act)
        K = np.zeros((self.model.nv, self.model.nv))
        K[self.springs.idx_v, self.springs.idx_v] = self.springs.stiffness
        for step in range(max_iter + 1):  # the residual is checked after the last step too
            W = self.flex_basis(q)
            r = W.T @ self._static_force(q)
            if np.max(np.abs(r)) < tol:
                return q
            if step == max_iter:
                break
            dy = np.linalg.solve(W.T @ K @ W, r)
            q = self.mech.project_position(self._integrate(q, W @ dy), tol=1e-13, fixed=self._iv)
        raise KinematicsError(f"static equilibrium of the compliant structure does not converge "
                              f"in {max_iter} Newton steps (force residual "
                              f"{np.max(np.abs(r)):.3e} N m)")

    def stiffness_modes(self, q: np.ndarray, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
        """Natural frequencies [Hz] and mode shapes of the compliant structure linearised at the
        rest configuration q (actuated joints locked): the generalised eigenproblem of
        Wᵀ M W and the stiffness -d(Wᵀ f)/dy by central differences (springs and gravity)."""
        W = self.flex_basis(q)
        M = self.mech.mass_matrix(q)
        n = W.shape[1]
        Kr = np.zeros((n, n))
        for j in range(n):
            fp = W.T @ self._static_force(self.mech.project_position(
                self._integrate(q, eps * W[:, j]), tol=1e-14, fixed=self._iv))
            fm = W.T @ self._static_force(self.mech.project_position(
                self._integrate(q, -eps * W[:, j]), tol=1e-14, fixed=self._iv))
            Kr[:, j] = -(fp - fm) / (2 * eps)
        Kr = 0.5 * (Kr + Kr.T)
        w2, modes = scipy.linalg.eigh(Kr, W.T @ M @ W)
        return np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi), W @ modes

    def assemble(self, q_act: np.ndarray) -> np.ndarray:
        """Closed tree configuration for actuated angles q_act [rad] (residual <= 1e-12 m)."""
        q_act = real_array(q_act, "q_act", (len(self._iv),), what="joint angles [rad]",
                           limit=MAGNITUDE["angle"])
        if self._assemble is not None:
            q = self._assemble(q_act)
        else:
            q = self.q.copy()
            q[self._iq] = q_act
        return self.mech.project_position(q, tol=1e-13, fixed=self._iv)

    @property
    def q_act(self) -> np.ndarray:
        """Actuated joint angles [rad]."""
        return self.q[self._iq].copy()

    @property
    def qd_act(self) -> np.ndarray:
        """Actuated joint velocities [rad/s]."""
        return self.v[self._iv].copy()

    # -- dynamics ---------------------------------------------------------------------------------
    def _friction_floats(self) -> tuple[list[float], list[float], float]:
        """The friction's viscous and Coulomb coefficients per actuated joint and its smoothing,
        as Python floats, made once per Friction object (they are immutable)."""
        fr = self.friction
        cached = self.__dict__.get("_friction_cache")
        if cached is None or cached[0] is not fr:
            n = len(self._iv)
            visc, coul = fr.viscous.tolist(), fr.coulomb.tolist()
            visc = visc * n if len(visc) == 1 else visc
            coul = coul * n if len(coul) == 1 else coul
            cached = self._friction_cache = (fr, visc, coul, fr.smoothing)
        return cached[1:]

    def joint_torque(self, v: np.ndarray, tau_act: np.ndarray,
                     q: np.ndarray | None = None) -> np.ndarray:
        """Tree torque vector: actuator torques plus actuated-joint friction plus the springs
        (which need ``q``) [N m]."""
        # S τ written as a scatter (S is a selection: the same numbers, no 26 x 4 product).
        tau = np.zeros(self._nv)
        if self.friction is None:
            tau[self._iv] = tau_act
        else:
            # Friction.torque on Python floats (a few actuators: numpy costs ~1 us an
            # operation), read and written item by item (no fancy indexing)
            visc, coul, s = self._friction_floats()
            th = math.tanh
            vl = np.asarray(v).tolist()
            for i, t, b, c in zip(self._iv_list, np.asarray(tau_act, dtype=float).tolist(),
                                  visc, coul, strict=True):
                x = vl[i]
                tau[i] = t - (b * x + c * th(x / s))
        if self.springs is not None:
            tau[self.springs.idx_v] += self.springs.torque(q, v)
        return tau

    def _actuator_torques(self, tau_act: object, name: str = "tau_act") -> np.ndarray:
        """τ_act [N m] as a float64 array of one torque per actuator (a float64 array as it is;
        not bool, complex, str), or a one-line ParameterError naming it (not numpy's or zip's
        error): the one check of :meth:`step`, :meth:`acceleration` and the closure forces."""
        n_act = len(self._iv)
        tau = as_real_array(tau_act)
        if tau is None:
            raise ParameterError(name, tau_act, f"needs {n_act} torques [N m], real numbers")
        if tau.shape != (n_act,):
            raise ParameterError(name, tau.tolist(), f"needs {n_act} torques [N m]")
        return tau

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray) -> np.ndarray:
        """Constrained forward dynamics: tree acceleration [rad/s², m/s²] under τ_act [N m]."""
        tau_act = self._actuator_torques(tau_act)
        return pin.constraintDynamics(self.model, self.data, q, v,
                                      self.joint_torque(v, tau_act, q),
                                      self.cmodels, self.cdatas, self.prox)

    def _stage_acceleration(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray
                            ) -> np.ndarray:
        """:meth:`acceleration` as the integrator's stages solve it (``_prox_stage``)."""
        return pin.constraintDynamics(self.model, self.data, q, v,
                                      self.joint_torque(v, tau_act, q),
                                      self.cmodels, self.cdatas, self._prox_stage)

    def _stage_function(self, tau_act: np.ndarray) -> Callable:
        """:meth:`_stage_acceleration` for one step's held torque τ_act, with what does not
        change over the step's stages made once: the torque's scatter into the tree and the
        friction coefficients on Python floats. Each stage then costs its friction on the
        actuated velocities, one write and the ``constraintDynamics`` call (the same numbers as
        :meth:`joint_torque`, in the same operations: bit-identical)."""
        cd, m, d = pin.constraintDynamics, self.model, self.data
        cms, cds, prox = self.cmodels, self.cdatas, self._prox_stage
        if self.springs is not None:  # the compliant plant: the general torque (q-dependent)
            jt = self.joint_torque

            def acc(q, v, tau):
                return cd(m, d, q, v, jt(v, tau, q), cms, cds, prox)
            return acc
        iv = self._iv
        buf = np.zeros(self._nv)  # constraintDynamics copies its arguments: reused per stage
        fr = self.friction
        if fr is None:
            buf[iv] = tau_act

            def acc(q, v, tau):
                return cd(m, d, q, v, buf, cms, cds, prox)
            return acc
        visc, coul, s = self._friction_floats()
        th = math.tanh
        # The actuated indices are a few ints: the velocities read as Python floats once
        # (v.tolist()) and the torques written item by item, without fancy indexing.
        held = list(zip(self._iv_list, np.asarray(tau_act, dtype=float).tolist(), visc, coul,
                        strict=True))

        def acc(q, v, tau):
            vl = v.tolist()
            for i, t, b, c in held:
                x = vl[i]
                buf[i] = t - (b * x + c * th(x / s))
            return cd(m, d, q, v, buf, cms, cds, prox)
        return acc

    def linearisation(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray) -> np.ndarray:
        """The Jacobian (2 nv x 2 nv) of the state derivative (v, a(q, v, τ_act)) at (q, v):
        ``pin.computeConstraintDynamicsDerivatives`` for the held tree torque, plus the springs'
        and the friction's dependence on (q, v) through ∂a/∂τ (what ``etd4`` integrates
        exactly)."""
        m, d, nv = self.model, self.data, self._nv
        pin.constraintDynamics(m, d, q, v, self.joint_torque(v, tau_act, q), self.cmodels,
                               self.cdatas, self.prox)
        pin.computeConstraintDynamicsDerivatives(m, d, self.cmodels, self.cdatas, self.prox)
        a_q, a_v, a_tau = np.array(d.ddq_dq), np.array(d.ddq_dv), d.ddq_dtau
        sp, fr = self.springs, self.friction
        if sp is not None:  # τ_s = -(k q + c v) on the hinges
            a_q[:, sp.idx_q] -= a_tau[:, sp.idx_v] * sp.stiffness
            a_v[:, sp.idx_v] -= a_tau[:, sp.idx_v] * sp.damping
        if fr is not None:  # τ_f = -(b v + c tanh(v / s)) on the actuated joints
            # abs(x) capped at 350 (cosh² 1e303, the slope 4e-304 c/s: zero beside the
            # viscous term): cosh overflows past 710 (35 rad/s at the setups' 0.05 rad/s)
            x = np.minimum(np.abs(v[self._iv] / fr.smoothing), 350.0)
            a_v[:, self._iv] -= a_tau[:, self._iv] * (fr.viscous + fr.coulomb / fr.smoothing
                                                      / np.cosh(x) ** 2)
        return np.block([[np.zeros((nv, nv)), np.eye(nv)], [a_q, a_v]])

    def spring_linearisation(self, q: np.ndarray, v: np.ndarray,
                             tau_act: np.ndarray) -> SpringLinearisation:
        """The hinge springs' and dampers' part of :meth:`linearisation` at (q, v): their
        torques' response through ∂a/∂τ, read from the inverse of the KKT factorisation
        ``constraintDynamics`` leaves (its joint block; equal to
        ``computeConstraintDynamicsDerivatives``' ∂a/∂τ to ~1e-10 relative, at one call and
        one inverse). What etd4 integrates exactly on a compliant plant: it ages more slowly
        than the full Jacobian (docs/speed.md, session 7)."""
        m, d, sp = self.model, self.data, self.springs
        pin.constraintDynamics(m, d, q, v, self.joint_torque(v, tau_act, q), self.cmodels,
                               self.cdatas, self.prox)
        a_tau = d.constraint_chol.inverse()[-self._nv:, -self._nv:]
        return SpringLinearisation(a_tau[:, sp.idx_v], sp.idx_v, sp.stiffness, sp.damping)

    #: the Coulomb term's tanh band, in smoothing widths: tanh(5) = 0.99991
    FRICTION_BAND = 5.0

    def _in_friction_band(self, *vs: np.ndarray) -> bool:
        """Whether the velocities vs (tree, along a step) put an actuated joint inside its
        Coulomb friction's tanh band (``abs(v) < 5 smoothing``) or change its sign."""
        fr = self.friction
        if fr is None or not np.any(fr.coulomb > 0):
            return False
        va = np.array([x[self._iv] for x in vs])
        return bool((np.abs(va) < self.FRICTION_BAND * fr.smoothing).any()
                    or (np.sign(va) != np.sign(va[0])).any())

    def closure_forces(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray) -> np.ndarray:
        """The loop-closure forces (the constraint multipliers) at (q, v) under τ_act, (k, 3) [N]:
        for each closure, the force on its frame1 side, in frame1's axes.

        Solved as the integrator's stages solve (``_prox_stage``): with redundant closure rows
        (the SPIDER4) 3 proximal iterations instead of 10, the same forces but for their
        hyperstatic component along the left null vector n of the closure Jacobian, which is
        iterations x (n·γ)/mu of round-off n·γ either way (docs/speed.md)."""
        self._solve_closure(q, v, tau_act)
        return np.array(self.data.lambda_c, dtype=float).reshape(-1, 3)

    def closure_force_component(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray,
                                axis: int, dtau_act: np.ndarray | None = None):
        """Component ``axis`` (0, 1, 2) of each closure force of :meth:`closure_forces`, in
        frame1's axes, shape (k,) [N]: the same numbers, without the (k, 3) array (point
        closures only: the multipliers are 3 a closure).

        With ``dtau_act`` [N m], also the change of these components when the actuator torques
        change by dtau_act at the same state, as a pair (components, change). The solve is
        affine in the torque (friction and springs depend on the state only), so the change is
        the same proximal iterations on the torque change alone, through the factorisation the
        solve just made (a back-substitution an iteration instead of a second solve): the
        difference of the two solves but for round-off, which along the hyperstatic direction
        of redundant rows is amplified by iterations/mu in both (docs/speed.md).
        """
        if not 0 <= axis < 3 or len(self.data.lambda_c) != 3 * len(self.cmodels):
            raise ParameterError("axis", axis, "needs 0, 1 or 2 and point (3d) closures only")
        self._solve_closure(q, v, tau_act)
        comp = self.data.lambda_c[axis::3].copy()  # lambda_c is a view of the solver's
        if dtau_act is None:
            return comp
        chol = self.data.constraint_chol
        nc, mu = chol.constraintDim(), self._prox_stage.mu
        dtau_act = self._actuator_torques(dtau_act, "dtau_act")
        rhs = np.zeros(nc + self._nv)
        rhs[nc:][self._iv] = dtau_act
        x = chol.solve(rhs)
        for _ in range(self._prox_stage.iter - 1):  # the iterations the solve made
            rhs[:nc] = x[:nc] * -mu  # the solver's head: the previous λ (= -x) times mu
            x = chol.solve(rhs)
        return comp, -x[axis:nc:3]  # λ = -x

    def _solve_closure(self, q: np.ndarray, v: np.ndarray, tau_act: np.ndarray) -> None:
        """The closure forces' solve (in self.data.lambda_c), kept for the next step's first
        stage, which solves the same problem when (q, v) is the plant's state and τ the torque
        it is stepped with (a closed loop records its rod forces there, then steps)."""
        tau_act = self._actuator_torques(tau_act)
        a = self._stage_acceleration(q, v, tau_act)
        self._memo = [*self._memo[-1:], (_key(q), _key(v), _key(tau_act), a)]

    def internal_force_basis(self, q_act: np.ndarray) -> np.ndarray:
        """Orthonormal basis (n x r) of the actuator torques that move nothing (r = n - DOF):
        the null space of WᵀS, W the closure null space of the tree at the pose q_act [rad]. It
        equals the null space of Aᵀ, A = ∂q/∂X, and is empty (n x 0) without actuation
        redundancy. Such a torque only loads the structure (internal force, "prestress")."""
        qt = self.assemble(q_act)
        W = self.mech.mobility_basis(qt)
        return self.mech.null_space(W.T @ self._S)

    def _integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        if self._euclidean:
            return q + dq
        return pin.integrate(self.model, q, dq)

    def step(self, tau_act: np.ndarray, dt: float) -> StepReport:
        """Advance by dt [s] with the actuator torques τ_act [N m] held constant (ZOH).

        The state is checked finite after every substep: at the first non-finite one the error
        carries the last finite state and its time.

        Raises:
            ParameterError: torques that are not n finite numbers; dt not a finite number > 0, or
                needing more than ``max_substeps`` substeps.
            DivergenceError: non-finite state or closure drift above ``residual_bound``.
        """
        tau = self._actuator_torques(tau_act)
        if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating) or \
                not (math.isfinite(dt) and dt > 0):
            raise ParameterError("dt", dt, "must be a finite number > 0 [s]")
        n_sub = max(1, math.ceil(dt / self.max_step - 1e-9))
        if n_sub > self.max_substeps:
            raise ParameterError("dt", dt, f"needs {n_sub:.3g} substeps of at most {self.max_step} s "
                                 f"but the cap is max_substeps = {self.max_substeps}: step in "
                                 "shorter calls")
        h = dt / n_sub
        q, v = self.q, self.v
        acc = stage = self._stage_function(tau)
        memos = self._memo
        self._memo = []
        if memos:
            # the plant's state and as_real_array's torque are float64 arrays, whose tobytes
            # is _key's value without its call; anything else (a state assigned by hand) goes
            # through _key, so bytes of another dtype are never compared with float64 ones
            if type(q) is np.ndarray and q.dtype is _F64 and type(v) is np.ndarray and \
                    v.dtype is _F64:
                key = (q.tobytes(), v.tobytes(), tau.tobytes())
            else:
                key = (_key(q), _key(v), _key(tau))
            memo = next((m for m in memos if m[:3] == key), None)
            if memo is not None:
                a0, q0, v0 = memo[3], q, v

                def acc_first(qq, vv, tt):  # the first stage at the state: the solve just made
                    if qq is q0 and vv is v0:
                        return a0
                    return stage(qq, vv, tt)
                acc = acc_first
        integ = np.add if self._euclidean else self._integrate
        for k in range(n_sub):
            # q + dq is np.add: handed to the integrator as it is (one Python call less each).
            qn, vn = self._step(acc, integ, q, v, tau, h)
            acc = stage
            # One sum each is finite exactly when every element is, unless finite elements
            # overflow it: then the element test decides. q and v views of one array (rk4's
            # and ralston3's stacked y): one sum of that array (a finite sum there is every
            # element of both finite; anything else goes to the element test).
            base = qn.base
            total = _sum(base) if base is not None and base is vn.base else _sum(qn) + _sum(vn)
            if not math.isfinite(total) and not (
                    np.isfinite(qn).all() and np.isfinite(vn).all()):
                t_ok = self.t + k * h
                raise DivergenceError(t_ok, q, v, self.mech.residual_norm(q),
                                      f"non-finite state in the substep after it (tau = "
                                      f"{tau.tolist()} N m); q, v below are the last finite ones")
            q, v = qn, vn
        t_end = self.t + dt
        res = drift = self.mech.residual_norm(q)
        if not res <= self.residual_bound:
            raise DivergenceError(t_end, q, v, res,
                                     f"closure drift above its bound {self.residual_bound} m")
        projected = res > self.projection_threshold
        if projected:
            q = self.mech.project_position(q, tol=1e-13)
            Jc = self.mech.closure_jacobian(q)
            v = v - np.linalg.lstsq(Jc, Jc @ v, rcond=1e-12)[0]
            res = self.mech.residual_norm(q)
        self.q, self.v, self.t = q, v, t_end
        self.last_report = StepReport(t_end, res, drift, projected)
        return self.last_report

    # -- inverse dynamics -----------------------------------------------------------------------
    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         internal: np.ndarray | None = None) -> np.ndarray:
        """Actuator torques [N m] for the actuated motion (q [rad], q̇ [rad/s], q̈ [rad/s²]).

        The tree is assembled at q, its velocity and acceleration completed through the closure
        constraints, and the tree's RNEA projected onto the closure null space. Friction is
        included (the actuators must overcome it). With actuation redundancy the result is the
        minimum-norm torque: it has no internal-force component.

        Args:
            internal: a chosen prestress: coordinates (r,) in :meth:`internal_force_basis`
                [N m], added to the minimum-norm torque (it changes the closure forces, not the
                motion).
        """
        if self.springs is not None:
            raise ParameterError("plant", "compliant", "a compliant plant has no inverse "
                                 "dynamics (more freedoms than actuators): use the rigid robot")
        n = len(self._iv)
        q = real_array(q, "q", (n,), what="joint angles [rad]", limit=MAGNITUDE["angle"])
        qd = real_array(qd, "qd", (n,), what="joint velocities [rad/s]",
                        limit=MAGNITUDE["angular_speed"])
        qdd = real_array(qdd, "qdd", (n,), what="joint accelerations [rad/s²]",
                         limit=MAGNITUDE["angular_acceleration"])
        qt = self.assemble(q)
        extra = None
        if self.friction is not None:
            extra = np.zeros(self.model.nv)
            extra[self._iv] = -self.friction.torque(qd)
        tau = self.mech.inverse_dynamics(qt, qd, qdd, extra)
        if internal is not None:
            N = self.internal_force_basis(q)
            lam = np.asarray(internal, dtype=float).reshape(-1)
            if lam.shape != (N.shape[1],):
                raise ParameterError("internal", lam.tolist(), f"needs {N.shape[1]} prestress "
                                     "coordinates (the degree of actuation redundancy)")
            tau = tau + N @ lam
        return tau

    def energy(self) -> float:
        """Total mechanical energy of the current state [J]."""
        k, p = self.mech.energy(self.q, self.v)
        return k + p + (0.0 if self.springs is None else self.springs.energy(self.q))
