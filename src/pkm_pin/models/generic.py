"""Kinematics and an exact dynamic model in actuated coordinates, for any closed-loop tree.

Nothing here is specific to a robot family: every quantity comes from the Pinocchio tree and its
closures (:class:`~pkm_pin.dynamics.mechanism.Mechanism`).

* :class:`ClosedLoopKinematics`: the tree assembled from the actuated coordinates
  (Levenberg-Marquardt with the passive joints free), FK and the Jacobian of a chosen frame
  through the assembled tree, numerical IK.
* :class:`ExactModel`: M_a(q), C_a(q, q̇), G_a(q) and the inverse dynamics in actuated
  coordinates, with the methods the controllers use from
  :class:`~pkm_pin.models.simplified.SimplifiedModel`.

The velocity map. With W an orthonormal basis of the closure Jacobian's null space (the tree
velocities that keep the loops closed) and S the actuation selection, a closed-loop velocity is
v = W y and its actuated part q̇ = Sᵀ W y. So v = T q̇ with T = W (Sᵀ W)⁺. With as many actuators
as the mobility, (Sᵀ W) is square and T exact; with actuation redundancy (more actuators than
the mobility) q̇ must be consistent (in the range of Sᵀ W), and the torque
τ = Tᵀ RNEA(q, v, a) = (Wᵀ S)⁺ Wᵀ RNEA is the minimum-norm one, the plant's inverse dynamics.
In actuated coordinates, τ = M_a q̈ + C_a q̇ + G_a with

    M_a = Tᵀ M T,   C_a = Tᵀ (M Ṫ + C T),   G_a = Tᵀ g,

C the tree's Coriolis matrix (Pinocchio's, Ṁ - 2C skew) and Ṫ = dT/dt along the motion:
Ṁ_a - 2 C_a is then skew-symmetric as well. Ṫ = -(I - T Sᵀ) J_c⁺ J̇_c T (J̇_c from Pinocchio's
Jacobian time variation): the derivative of J_c T = 0 and Sᵀ T = I where the actuators are as many
as the mobility. With actuation redundancy a closed-loop acceleration is a = T q̈ + (I - T Sᵀ) a_p,
a_p any solution of J_c a_p = -J̇_c v, and the same Ṫ gives Ṫ q̇ = (I - T Sᵀ) a_p: C_a q̇ is exact
for consistent q̇ (the skew symmetry is then not claimed).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..checks import real_array
from ..dynamics.mechanism import Mechanism
from ..exceptions import KinematicsError, ParameterError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _vector(x, n: int, name: str, unit: str) -> np.ndarray:
    """``x`` as n finite real numbers, or a ParameterError naming ``name`` (the project's one
    argument check, :func:`pkm_pin.checks.real_array`)."""
    return real_array(x, name, (n,), what=f"numbers [{unit}]")


class ClosedLoopKinematics:
    """Assembly, FK, Jacobian and IK of a closed-loop tree in its actuated coordinates.

    Args:
        mechanism: the tree and its closures.
        frame: the end-effector frame (default: the mechanism's ``end_effector``).
        q_start: tree configuration the first assembly starts from (default: neutral). Later
            assemblies start from the last one (the branch is followed by continuity).

    Raises:
        ParameterError: a frame the tree lacks.
    """

    def __init__(self, mechanism: Mechanism, frame: str | None = None,
                 q_start: np.ndarray | None = None):
        self.mech = mechanism
        self.model = mechanism.model
        self.data = self.model.createData()
        self.n = mechanism.n_act
        name = frame if frame is not None else mechanism.end_effector
        if name is not None and not self.model.existFrame(name):
            from ..exceptions import did_you_mean

            raise ParameterError("frame", name, "not a frame of the tree"
                                 f"{did_you_mean(name, [f.name for f in self.model.frames])}")
        self.frame = name
        self.frame_id = self.model.getFrameId(name) if name is not None else None
        self._q_last = pin.neutral(self.model) if q_start is None else \
            np.array(q_start, dtype=float)

    # -- assembly -----------------------------------------------------------------------------
    def assemble(self, q_act: np.ndarray, q_start: np.ndarray | None = None,
                 tol: float = 1e-12, max_iter: int = 200) -> np.ndarray:
        """The closed tree configuration with the actuated joints at ``q_act`` [rad].

        Levenberg-Marquardt on the closure residual (positions [m] and, for 6d closures,
        orientations [rad]) with the actuated joints held and every passive joint free, from
        ``q_start`` (default: the last assembly, so that the branch is followed by continuity).
        Near a solution it is Gauss-Newton's minimum-norm step; far from it the damping keeps
        each step a descent.

        Raises:
            ParameterError: not n finite angles.
            KinematicsError: the loops do not close at these angles (the residual reached).
        """
        qa = _vector(q_act, self.n, "q_act", "rad")
        mech = self.mech
        q = np.array(self._q_last if q_start is None else q_start, dtype=float)
        q[mech.idx_q_act] = qa
        free = np.ones(self.model.nv, dtype=bool)
        free[mech.idx_v_act] = False
        r = mech.closure_residual(q)
        cost, lam = float(r @ r), 1e-6
        for _ in range(max_iter):
            if r.size == 0 or np.max(np.abs(r)) < tol:
                self._q_last = q
                return q
            J = mech.closure_jacobian(q)[:, free]
            dv = np.zeros(self.model.nv)
            dv[free] = -J.T @ np.linalg.solve(J @ J.T + lam * np.eye(r.size), r)
            qn = pin.integrate(self.model, q, dv)
            rn = mech.closure_residual(qn)
            cn = float(rn @ rn)
            if np.isfinite(cn) and cn < cost:
                q, r, cost, lam = qn, rn, cn, max(lam / 3.0, 1e-14)
            else:
                lam *= 10.0
                if lam > 1e8:
                    break
        raise KinematicsError(
            f"the loops do not close at q_act = {np.round(qa, 9).tolist()} rad: the residual "
            f"stops at {mech.residual_norm(q):.3e} m and {mech.angle_residual_norm(q):.3e} rad "
            "(unreachable from the starting configuration, or another assembly branch)")

    # -- velocity map -----------------------------------------------------------------------------
    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        """T (nv x n) with v = T q̇ for closed-loop (consistent) actuated velocities."""
        W = self.mech.mobility_basis(q)
        return W @ np.linalg.pinv(self.mech.S.T @ W, rcond=1e-10)

    # -- FK / Jacobian ------------------------------------------------------------------------
    def _require_frame(self) -> int:
        if self.frame_id is None:
            raise ParameterError("frame", None, "this robot names no end-effector frame: give "
                                 "frame= (a frame of the tree)")
        return self.frame_id

    def pose(self, q_act: np.ndarray) -> pin.SE3:
        """Placement of the end-effector frame in the world at the assembled configuration."""
        fid = self._require_frame()
        q = self.assemble(q_act)
        pin.framesForwardKinematics(self.model, self.data, q)
        return pin.SE3(self.data.oMf[fid])

    def fk(self, q_act: np.ndarray) -> np.ndarray:
        """Position of the end-effector frame's origin [m]."""
        return self.pose(q_act).translation.copy()

    def jacobian(self, q_act: np.ndarray, rows: int = 3) -> np.ndarray:
        """d(frame)/dq̇ through the closed loop (rows x n): 3 translation rows (world frame), or
        6 with the angular velocity."""
        if rows not in (3, 6):
            raise ParameterError("rows", rows, "allowed: 3 (translation) or 6 (twist)")
        fid = self._require_frame()
        q = self.assemble(q_act)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        Jf = pin.getFrameJacobian(self.model, self.data, fid, LWA)[:rows]
        return Jf @ self.velocity_map(q)

    def ik(self, X: np.ndarray, q_act_start: np.ndarray | None = None, tol: float = 1e-10,
           max_iter: int = 100) -> np.ndarray:
        """Actuated angles [rad] that put the end-effector frame's origin at X [m].

        Damped Gauss-Newton on the closed-loop Jacobian (least squares where the robot has
        fewer than 3 translational freedoms). Raises with the distance reached otherwise.

        Raises:
            UnreachableError: no convergence to ``tol`` (the target, and the distance left).
        """
        X = _vector(X, 3, "X", "m")
        qa = self.mech_q_act(self._q_last) if q_act_start is None else \
            _vector(q_act_start, self.n, "q_act_start", "rad")
        lam = 1e-9
        err = np.inf
        for _ in range(max_iter):
            try:
                e = X - self.fk(qa)
            except KinematicsError:
                break
            err = float(np.linalg.norm(e))
            if err < tol:
                return qa
            J = self.jacobian(qa)
            step = J.T @ np.linalg.solve(J @ J.T + lam * np.eye(3), e)
            # A step at most 0.2 rad: Gauss-Newton stays on the assembly branch it started on.
            scale = min(1.0, 0.2 / max(float(np.max(np.abs(step))), 1e-300))
            qa = qa + scale * step
        raise KinematicsError(f"ik: the frame '{self.frame}' does not reach X = {X.tolist()} m: "
                               f"{err:.3e} m away after {max_iter} iterations (outside the "
                               "workspace, or across a singularity; X is in metres)")

    def mech_q_act(self, q: np.ndarray) -> np.ndarray:
        """The actuated angles of a tree configuration."""
        return np.asarray(q, dtype=float)[self.mech.idx_q_act].copy()


class ExactModel:
    """The tree's exact dynamics in actuated coordinates: M_a, C_a, G_a, inverse dynamics.

    It offers the methods the controllers call on a
    :class:`~pkm_pin.models.simplified.SimplifiedModel` (``M``, ``C``, ``G``, ``M_C_G``,
    ``inverse_dynamics``, ``inverse_dynamics_many``, ``kin.n``); the ``X`` arguments those take
    are accepted and ignored (the tree is assembled from q).

    Args:
        kinematics: the assembly of the same mechanism.
    """

    def __init__(self, kinematics: ClosedLoopKinematics):
        self.kin = kinematics
        self.mech = kinematics.mech
        self.model = self.mech.model
        self.data = self.model.createData()

    def _tree(self, q: np.ndarray, qd: np.ndarray | None = None):
        qt = self.kin.assemble(q)
        T = self.kin.velocity_map(qt)
        return qt, T

    def M(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """M_a(q) = Tᵀ M T (n x n) [kg m²]."""
        qt, T = self._tree(q)
        return T.T @ self.mech.mass_matrix(qt) @ T

    def G(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """G_a(q) = Tᵀ g(q): the torques that hold the robot still [N m]."""
        qt, T = self._tree(q)
        return T.T @ pin.computeGeneralizedGravity(self.model, self.data, qt)

    def _Tdot(self, qt: np.ndarray, v: np.ndarray, T: np.ndarray) -> np.ndarray:
        """Ṫ = -(I - T Sᵀ) J_c⁺ J̇_c T at the tree state (qt, v)."""
        m, d = self.model, self.data
        pin.computeJointJacobiansTimeVariation(m, d, qt, v)
        pin.updateFramePlacements(m, d)
        Jd = np.vstack([(pin.getFrameJacobianTimeVariation(m, d, a, LWA)
                         - pin.getFrameJacobianTimeVariation(m, d, b, LWA))[:n]
                        for (a, b), n in zip(self.mech.frame_pairs, self.mech.closure_rows,
                                             strict=True)])
        Jc = self.mech.closure_jacobian(qt)
        P = np.eye(m.nv) - T @ self.mech.S.T
        return -P @ np.linalg.lstsq(Jc, Jd @ T, rcond=1e-12)[0]

    def M_C_G(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M_a, C_a = Tᵀ (M Ṫ + C T) and G_a at (q [rad], q̇ [rad/s])."""
        q = _vector(q, self.kin.n, "q", "rad")
        qd = _vector(qd, self.kin.n, "qd", "rad/s")
        qt, T = self._tree(q)
        v = T @ qd
        Mt = self.mech.mass_matrix(qt)
        Ct = pin.computeCoriolisMatrix(self.model, self.data, qt, v)
        g = pin.computeGeneralizedGravity(self.model, self.data, qt)
        Td = self._Tdot(qt, v, T)
        return T.T @ Mt @ T, T.T @ (Mt @ Td + Ct @ T), T.T @ g

    def C(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """C_a(q, q̇) (n x n), C_a q̇ the velocity torques [N m]."""
        return self.M_C_G(q, qd)[1]

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                         X: np.ndarray | None = None) -> np.ndarray:
        """Actuator torques [N m] of the exact tree (minimum-norm with actuation redundancy),
        without friction (as the controllers' models)."""
        q = _vector(q, self.kin.n, "q", "rad")
        qd = _vector(qd, self.kin.n, "qd", "rad/s")
        qdd = _vector(qdd, self.kin.n, "qdd", "rad/s²")
        qt = self.kin.assemble(q)
        return self.mech.inverse_dynamics(qt, qd, qdd)

    def inverse_dynamics_many(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                              X: np.ndarray | None = None) -> np.ndarray:
        """:meth:`inverse_dynamics` along a sampled motion, arrays (N, n) -> (N, n)."""
        q, qd, qdd = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, qd, qdd))
        return np.array([self.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd,
                                                                            strict=True)])

    def potential(self, q: np.ndarray) -> float:
        """Potential energy of the assembled tree [J]."""
        qt = self.kin.assemble(q)
        return float(pin.computePotentialEnergy(self.model, self.data, qt))
