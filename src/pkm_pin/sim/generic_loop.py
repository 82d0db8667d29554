"""The closed loop of any closed-loop robot on a joint-space reference.

The same discrete loop as :func:`~pkm_pin.sim.closed_loop.simulate` (the controller at its
period, the torque saturated and held while the plant integrates), for a
:class:`~pkm_pin.robot.ClosedLoopRobot` read from any file format: the controller's context
holds the robot's exact model in actuated coordinates
(:class:`~pkm_pin.models.generic.ExactModel`) and its feedforward along the reference. The
angles and velocities fed back are the plant's own (no sensor model: the generic robots' files
carry no encoders).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.base import (
    ControlContext,
    JointReference,
    controller_name,
    controller_torque,
    reset_controller,
)
from ..exceptions import DivergenceError, ParameterError


@dataclass
class TrackingRun:
    """A recorded run: times [s], desired and actual actuated angles [rad], torques [N m],
    closure residual [m] per sample; ``error`` is None or why the run stopped early."""

    t: np.ndarray
    q_d: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    residual: np.ndarray
    controller: str
    error: str | None = None

    @property
    def rmse_rad(self) -> float:
        """RMS over the samples of the joint error's norm [rad]."""
        e = self.q_d - self.q
        return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))

    @property
    def max_error_rad(self) -> float:
        """Largest absolute joint error [rad]."""
        return float(np.max(np.abs(self.q_d - self.q)))


def track(robot, controller, t: np.ndarray, q_d: np.ndarray, qd_d: np.ndarray,
          qdd_d: np.ndarray, torque_limit: float = np.inf) -> TrackingRun:
    """Run ``controller`` (the controller protocol) on ``robot``'s plant along a joint-space
    reference sampled at a constant period: t (N,), q_d, q̇_d, q̈_d (N, n).

    The plant starts at (q_d[0], q̇_d[0]), its loops closed. A diverging plant ends
    the run early (``error`` says when and why); nothing raises.

    Raises:
        ParameterError: a reference of the wrong shape or period, or a torque of the wrong shape.
    """
    t = np.asarray(t, dtype=float)
    q_d, qd_d, qdd_d = (np.asarray(a, dtype=float) for a in (q_d, qd_d, qdd_d))
    n = robot.n
    if t.ndim != 1 or len(t) < 2 or any(a.shape != (len(t), n) for a in (q_d, qd_d, qdd_d)):
        raise ParameterError("reference", (t.shape, q_d.shape),
                             f"needs t (N >= 2) and q_d, qd_d, qdd_d of shape (N, {n})")
    dt = float(t[1] - t[0])
    if not (dt > 0 and np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0)):
        raise ParameterError("reference.t", "not evenly spaced", "needs a constant period > 0")
    exact = robot.exact
    ref = JointReference(q_d, qd_d, qdd_d, t=t)
    ctx = ControlContext(robot, exact, ref, dt, torque_limit=float(torque_limit),
                         feedforward=lambda: exact.inverse_dynamics_many(q_d, qd_d, qdd_d))
    name = controller_name(controller)
    reset_controller(controller, ctx)
    plant = robot.plant
    qt = robot.kin.assemble(q_d[0])
    plant.reset(qt, robot.mechanism.complete_velocity(qt, qd_d[0]))
    N = len(t)
    rec_q = np.full((N, n), np.nan)
    rec_tau = np.full((N, n), np.nan)
    rec_res = np.full(N, np.nan)
    error = None
    lim = float(torque_limit)
    for k in range(N):
        q, qd = plant.q_act, plant.qd_act
        rec_q[k], rec_res[k] = q, robot.mechanism.residual_norm(plant.q)
        # (n,) real numbers, or one line naming the controller (controller_torque)
        tau = controller_torque(controller, k, q, qd, t[k])
        # np.minimum(np.maximum(tau, -lim), lim) where an element is beyond the limit; else
        # the same values (used at once: recorded, then stepped with).
        tl = tau.tolist()
        if max(tl) > lim or min(tl) < -lim:
            tau = np.minimum(np.maximum(tau, -lim), lim)
        rec_tau[k] = tau
        if k == N - 1:
            break
        try:
            plant.step(tau, dt)
        except DivergenceError as exc:
            error = str(exc).splitlines()[0]
            break
    return TrackingRun(t, q_d, rec_q, rec_tau, rec_res, name, error)
