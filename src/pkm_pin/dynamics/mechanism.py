"""A closed-loop mechanism: a Pinocchio tree (from URDF) plus loop-closure constraints.

The :class:`Mechanism` owns the ``pin.Model``/``pin.Data`` pair, the closure declarations read from
the side file, and the tree-level closed-loop kinematics: closure residual, closure Jacobian,
projection onto the constraint manifold, completion of actuated velocities/accelerations to the
whole tree, and closed-loop inverse dynamics (the tree's RNEA projected onto the null space of the
closure Jacobian; Pinocchio has no inverse dynamics for loop closures).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..description.sidefile import CLOSURE_ROWS, ClosureSpec
from ..exceptions import ClosureFileError, KinematicsError, did_you_mean

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def frame_names(model: pin.Model) -> list[str]:
    """Names of every frame of a model."""
    return [f.name for f in model.frames]


class Mechanism:
    """Pinocchio tree + loop closures.

    Args:
        model: the tree model (its ``armature`` and inertias already set).
        closures: loop closures (frame names of ``model``).
        actuated: names of the actuated joints (1-DOF joints of ``model``).
        end_effector: optional name of the end-effector frame.
        source: where the closures came from, for error messages.

    Raises:
        ClosureFileError: a closure or actuated joint names a frame/joint the model lacks.
    """

    def __init__(self, model: pin.Model, closures: tuple[ClosureSpec, ...] | list[ClosureSpec],
                 actuated: tuple[str, ...] | list[str], end_effector: str | None = None,
                 source: str = "<closures>"):
        self.model = model
        self.data = model.createData()
        self.closures = tuple(closures)
        self.source = source
        self.frame_pairs: list[tuple[int, int]] = []
        for c in self.closures:
            ids = []
            for fname in (c.frame1, c.frame2):
                if not model.existFrame(fname):
                    raise ClosureFileError(
                        f"closure file {source}: closure '{c.name}' names frame '{fname}', which "
                        f"the model does not have{did_you_mean(fname, frame_names(model))}")
                ids.append(model.getFrameId(fname))
            self.frame_pairs.append((ids[0], ids[1]))
        self.actuated_names = tuple(actuated)
        self.idx_v_act = []
        self.idx_q_act = []
        for name in self.actuated_names:
            if not model.existJointName(name):
                raise ClosureFileError(
                    f"closure file {source}: actuated joint '{name}' is not a joint of the model"
                    f"{did_you_mean(name, list(model.names)[1:])}")
            jid = model.getJointId(name)
            if model.joints[jid].nv != 1:
                raise ClosureFileError(f"closure file {source}: actuated joint '{name}' has "
                                       f"{model.joints[jid].nv} DOF; only 1-DOF joints can be "
                                       "actuated")
            self.idx_v_act.append(model.joints[jid].idx_v)
            self.idx_q_act.append(model.joints[jid].idx_q)
        self.idx_v_act = np.array(self.idx_v_act, dtype=int)
        self.idx_q_act = np.array(self.idx_q_act, dtype=int)
        self.end_effector = end_effector
        if end_effector is not None and not model.existFrame(end_effector):
            raise ClosureFileError(
                f"closure file {source}: end_effector '{end_effector}' is not a frame of the model"
                f"{did_you_mean(end_effector, frame_names(model))}")
        self.ee_frame = model.getFrameId(end_effector) if end_effector else None
        self.n_act = len(self.idx_v_act)
        #: Rows of each closure (3 for a point closure, 6 for a 6d one), and their total.
        self.closure_rows = tuple(CLOSURE_ROWS[c.type] for c in self.closures)
        self.n_rows = int(sum(self.closure_rows))
        self._has_6d = any(r == 6 for r in self.closure_rows)
        S = np.zeros((model.nv, self.n_act))
        S[self.idx_v_act, np.arange(self.n_act)] = 1.0
        self.S = S  #: actuation selection (nv x n_act): tree torque = S τ

    # -- constraint models for Pinocchio's constrained dynamics --------------------------------
    def rigid_constraint_models(self) -> list[pin.RigidConstraintModel]:
        """One ``RigidConstraintModel`` per closure (LOCAL frame of frame1): CONTACT_3D for a
        point closure, CONTACT_6D for a 6d one."""
        out = []
        for c, (f1, f2) in zip(self.closures, self.frame_pairs, strict=True):
            F1, F2 = self.model.frames[f1], self.model.frames[f2]
            kind = pin.ContactType.CONTACT_6D if c.type == "6d" else pin.ContactType.CONTACT_3D
            cm = pin.RigidConstraintModel(kind, self.model,
                                          F1.parentJoint, F1.placement, F2.parentJoint,
                                          F2.placement, pin.ReferenceFrame.LOCAL)
            cm.name = c.name
            out.append(cm)
        return out

    # -- closed-loop kinematics ------------------------------------------------------------------
    def _fk(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def closure_residual(self, q: np.ndarray) -> np.ndarray:
        """Stacked closure errors in the world frame, shape (n_rows,): p1 - p2 [m] for every
        closure, followed for a 6d closure by log3(R1 R2ᵀ) [rad] (the world-frame rotation that
        takes frame2's orientation to frame1's)."""
        self._fk(q)
        of = self.data.oMf
        if not self._has_6d:
            return np.concatenate([of[a].translation - of[b].translation
                                   for a, b in self.frame_pairs]) if self.frame_pairs \
                else np.zeros(0)
        out = []
        for (a, b), rows in zip(self.frame_pairs, self.closure_rows, strict=True):
            out.append(of[a].translation - of[b].translation)
            if rows == 6:
                out.append(pin.log3(of[a].rotation @ of[b].rotation.T))
        return np.concatenate(out)

    def _angle_errors(self, r: np.ndarray) -> np.ndarray:
        """Per-closure orientation error norms [rad] of a stacked residual (0 for a point
        closure)."""
        out, i = [], 0
        for rows in self.closure_rows:
            out.append(np.linalg.norm(r[i + 3:i + rows]) if rows == 6 else 0.0)
            i += rows
        return np.array(out)

    def residual_norm(self, q: np.ndarray) -> float:
        """Largest closure position error [m] (max over closures of |p1 - p2|); see
        :meth:`angle_residual_norm` for the orientation error of 6d closures."""
        if not self.frame_pairs:
            return 0.0
        # Once per plant step, so written for the fewest Python-level calls: the joint
        # placements, then only the closure frames' (not all the model's frames), and the
        # distances on Python floats (math.dist: ~1 ulp from the norm of the difference; the
        # residual is round-off-sized, a figure compared in absolute terms). SPIDER4: 35 -> 15 us.
        # A plain loop, not max() over a generator: ~0.1 us a closure less, the same maximum.
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q)
        frame = pin.updateFramePlacement
        dist = math.dist
        out = None
        for a, b in self.frame_pairs:  # max()'s rule: the first, then any larger
            x = dist(frame(m, d, a).translation.tolist(), frame(m, d, b).translation.tolist())
            if out is None or x > out:
                out = x
        return out

    def angle_residual_norm(self, q: np.ndarray) -> float:
        """Largest orientation error of the 6d closures [rad] (0 without one)."""
        r = self.closure_residual(q)
        return float(np.max(self._angle_errors(r))) if r.size else 0.0

    def closure_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d(p1 - p2)/dv in the world frame, shape (n_rows, nv): the translation rows of each
        closure, then for a 6d one the rows of ω1 - ω2 (world frame; the derivative of the
        orientation residual where it vanishes)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        rows = []
        for (a, b), n in zip(self.frame_pairs, self.closure_rows, strict=True):
            Ja = pin.getFrameJacobian(self.model, self.data, a, LWA)[:n]
            Jb = pin.getFrameJacobian(self.model, self.data, b, LWA)[:n]
            rows.append(Ja - Jb)
        return np.vstack(rows) if rows else np.zeros((0, self.model.nv))

    def closure_bias(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Classical acceleration of p1 - p2 at zero joint acceleration [m/s²], and for a 6d
        closure that of ω1 - ω2 [rad/s²], shape (n_rows,)."""
        pin.forwardKinematics(self.model, self.data, q, v, np.zeros(self.model.nv))
        out = []
        for (a, b), n in zip(self.frame_pairs, self.closure_rows, strict=True):
            aa = pin.getFrameClassicalAcceleration(self.model, self.data, a, LWA)
            ab = pin.getFrameClassicalAcceleration(self.model, self.data, b, LWA)
            out.append(aa.linear - ab.linear)
            if n == 6:
                out.append(aa.angular - ab.angular)
        return np.concatenate(out) if out else np.zeros(0)

    def mobility_basis(self, q: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
        """Orthonormal basis W (nv x m) of the null space of the closure Jacobian at q."""
        return self.null_space(self.closure_jacobian(q), rcond)  # no closure: the identity

    def project_position(self, q: np.ndarray, tol: float = 1e-13, max_iter: int = 20,
                         fixed: np.ndarray | None = None) -> np.ndarray:
        """Closest (minimum-norm Gauss-Newton) configuration that closes every loop.

        Args:
            q: tree configuration.
            tol: target residual [m].
            max_iter: Newton iterations at most.
            fixed: indices of v that must not move (e.g. the actuated joints), or None.

        Raises:
            KinematicsError: no convergence (names the residual reached).
        """
        q = np.array(q, dtype=float)
        free = np.ones(self.model.nv, dtype=bool)
        if fixed is not None:
            free[np.asarray(fixed, dtype=int)] = False
        for _ in range(max_iter):
            r = self.closure_residual(q)
            if r.size == 0 or np.max(np.abs(r)) < tol:
                return q
            Jc = self.closure_jacobian(q)
            dv = np.zeros(self.model.nv)
            dv[free] = -np.linalg.lstsq(Jc[:, free], r, rcond=1e-12)[0]
            q = pin.integrate(self.model, q, dv)
        res = self.residual_norm(q)
        if res > 10 * tol:
            raise KinematicsError(f"loop closure does not converge: residual {res:.3e} m after "
                                  f"{max_iter} iterations")
        return q

    def _passive(self) -> np.ndarray:
        return np.setdiff1d(np.arange(self.model.nv), self.idx_v_act)

    def complete_velocity(self, q: np.ndarray, qd_act: np.ndarray,
                          Jc: np.ndarray | None = None,
                          still: np.ndarray | None = None) -> np.ndarray:
        """Tree velocity v with v[actuated] = qd_act and J_c v = 0 (least squares on the rest;
        the passive joints ``still``, indices of v, held at rest)."""
        Jc = self.closure_jacobian(q) if Jc is None else Jc
        v = np.zeros(self.model.nv)
        v[self.idx_v_act] = qd_act
        pas = self._passive()
        if still is not None:
            pas = np.setdiff1d(pas, still)
        v[pas] = -np.linalg.lstsq(Jc[:, pas], Jc[:, self.idx_v_act] @ qd_act, rcond=1e-12)[0]
        return v

    def complete_acceleration(self, q: np.ndarray, v: np.ndarray, qdd_act: np.ndarray,
                              Jc: np.ndarray | None = None) -> np.ndarray:
        """Tree acceleration a with a[actuated] = qdd_act and J_c a + J̇_c v = 0."""
        Jc = self.closure_jacobian(q) if Jc is None else Jc
        gamma = self.closure_bias(q, v)
        a = np.zeros(self.model.nv)
        a[self.idx_v_act] = qdd_act
        pas = self._passive()
        a[pas] = -np.linalg.lstsq(Jc[:, pas], Jc[:, self.idx_v_act] @ qdd_act + gamma,
                                  rcond=1e-12)[0]
        return a

    def inverse_dynamics_tree(self, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                              f_ext_joint: np.ndarray | None = None,
                              W: np.ndarray | None = None) -> np.ndarray:
        """Actuator torques [N m] that produce the closed-loop motion (q, v, a) of the tree.

        τ solves Wᵀ S τ = Wᵀ RNEA(q, v, a) with W the null space of the closure Jacobian: the
        part of the tree's RNEA torque that the closures cannot absorb. With more actuators than
        DOF (actuation redundancy) the minimum-norm solution is returned.

        Args:
            q, v, a: tree configuration, velocity, acceleration (closed-loop consistent).
            f_ext_joint: extra joint-space torque the actuators must also balance (friction), nv.
            W: the null-space basis at q if already known.
        """
        tau_tree = pin.rnea(self.model, self.data, q, v, a)
        if f_ext_joint is not None:
            tau_tree = tau_tree + f_ext_joint
        W = self.mobility_basis(q) if W is None else W
        return np.linalg.lstsq(W.T @ self.S, W.T @ tau_tree, rcond=1e-12)[0]

    def inverse_dynamics(self, q: np.ndarray, qd_act: np.ndarray, qdd_act: np.ndarray,
                         f_ext_joint: np.ndarray | None = None) -> np.ndarray:
        """Actuator torques [N m] for an actuated motion at the closed tree configuration q."""
        Jc = self.closure_jacobian(q)
        v = self.complete_velocity(q, qd_act, Jc)
        a = self.complete_acceleration(q, v, qdd_act, Jc)
        return self.inverse_dynamics_tree(q, v, a, f_ext_joint, self.null_space(Jc))

    @staticmethod
    def null_space(Jc: np.ndarray, rcond: float = 1e-10) -> np.ndarray:
        """Orthonormal basis of the null space of Jc (columns)."""
        if Jc.shape[0] == 0:
            return np.eye(Jc.shape[1])
        _, sv, Vt = np.linalg.svd(Jc)
        rank = int(np.sum(sv > rcond * sv[0]))
        return Vt[rank:].T

    # -- energy -----------------------------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The tree's joint-space mass matrix at q (with armature), symmetric (nv x nv)."""
        M = pin.crba(self.model, self.data, q)  # fills the upper triangle only
        return np.triu(M) + np.triu(M, 1).T

    def energy(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """Kinetic (with armature) and potential energy [J] of the tree."""
        M = self.mass_matrix(q)
        kin = 0.5 * float(v @ M @ v)
        pot = float(pin.computePotentialEnergy(self.model, self.data, q))
        return kin, pot

