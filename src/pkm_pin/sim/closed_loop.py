"""Discrete-time closed loop: controller at its period, zero-order hold on the torque, the plant
integrated inside each period, the sensor model in the feedback path, torque saturation."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict

import numpy as np
import pinocchio as pin
import scipy

from .._version import __version__
from ..control.base import (
    ControlContext,
    JointReference,
    controller_name,
    controller_torque,
    gains_dict,
    reset_controller,
)
from ..control.sensors import SensorModel, Sensors
from ..exceptions import DivergenceError, ParameterError
from ..models.kinematics import MEASURED_FK_TOL, left_null_space
from ..models.simplified import SimplifiedModel
from ..reference.trajectory import Trajectory
from ..robot import Robot
from .reading import Reading
from .runs import ARRAYS, Run, RunMeta

#: progress(done, total): called after each control period.
Progress = Callable[[int, int], None]

VERSIONS = {"pkm-pin": __version__, "pin": pin.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__}


def _params_dict(robot: Robot) -> dict:
    out = {k: (v.tolist() if isinstance(v, np.ndarray) else v)
           for k, v in robot.params.__dict__.items()
           if k not in ("sources", "file", "compliance")}
    if robot.params.compliance is not None:  # rigid arms: no key (files as before)
        out["compliance"] = asdict(robot.params.compliance)
    return out


def simulate(robot: Robot, controller, traj: Trajectory,
             sensors: SensorModel | None = None, torque_limit: float | None = None,
             progress: Progress | None = None, scenario: dict | None = None,
             project_redundancy: bool | None = None, reading: Reading | None = None,
             feedforward: np.ndarray | Callable[[], np.ndarray] | None = None,
             model: SimplifiedModel | None = None) -> Run:
    """Run ``controller`` on ``robot``'s plant along ``traj`` (sampled at the control period).

    ``controller`` is any object of the controller protocol (:mod:`pkm_pin.control.base`):
    ``reset(ctx)`` once, with a :class:`~pkm_pin.control.base.ControlContext`, then
    ``torque(k, q, qd)`` at each period.

    The plant starts at rest (q_d(0), q̇_d(0)) with its loops closed. At each period k the
    sensors measure the plant, the controller computes Γ_k, Γ_k is saturated at
    ``torque_limit`` (default: the robot's motor limit) and held while the plant integrates
    to t_k+1.

    With more actuators than platform DOF (``project_redundancy`` None: automatic), Γ_k is first
    projected by eq. 52 at the measured configuration, as the paper does on the SPIDER4.

    ``reading`` (:class:`~pkm_pin.sim.reading.Reading`, default: the default reading) sets the
    torque limit (``"unlimited"``: no saturation, unless ``torque_limit`` is given) and the
    computation delay (1 period: Γ_k is applied on [t_k+1, t_k+2), Γ_0 also on [t_0, t_1)); it
    is recorded in the metadata. Its other fields act where the run is set up
    (:func:`pkm_pin.studies.scenarios.run_scenario`): the controller, its model, the sensors,
    the reference and ``feedforward``.

    If the plant diverges (:class:`~pkm_pin.exceptions.DivergenceError`), the run stops there and
    is returned marked incomplete (``meta.complete`` False, with the error); nothing raises.

    Args:
        sensors: the sensor model (default: the robot's setup file's, noise-free).
        progress: optional callback ``progress(done, total)`` after each period.
        scenario: the paper's scenario this run reproduces, recorded in the metadata.
        feedforward: the context's feedforward per sample (N, n) [N m], or a function
            returning it (called on first use), instead of the model at the samples.
        model: the controllers' simplified model of the context (default: the controller's
            ``model`` attribute, else the robot's simplified model).

    Returns:
        the recorded :class:`~pkm_pin.sim.runs.Run`.
    """
    if traj.q is None:
        traj.to_joint_space(robot)
    n_samples = len(traj.t)
    if n_samples < 2:
        raise ParameterError("trajectory", n_samples, "needs at least 2 samples")
    dt = float(traj.t[1] - traj.t[0])
    if sensors is None:
        sensors = SensorModel.from_setup(robot.require_setup("the default sensor model"))
    reading = Reading() if reading is None else reading
    if not isinstance(reading, Reading):
        raise ParameterError("reading", type(reading).__name__, "needs a pkm_pin.sim.Reading")
    if torque_limit is None:
        lim = np.inf if reading.torque_limit == "unlimited" else robot.params.torque_limit
    else:
        lim = float(torque_limit)
    ref = JointReference(traj.q, traj.qd, traj.qdd, t=traj.t, X=traj.X)
    if model is None:
        model = getattr(controller, "model", None)
        model = robot.simplified if not isinstance(model, SimplifiedModel) else model
    ctx = ControlContext(robot, model, ref, dt, torque_limit=lim, feedforward=feedforward)
    name = controller_name(controller)
    t_start = time.perf_counter()
    reset_controller(controller, ctx)
    sens = Sensors(sensors, dt)
    plant = robot.plant
    plant.reset_actuated(traj.q[0], traj.qd[0])
    sens.reset(plant.q_act, plant.qd_act)
    n = robot.n
    if project_redundancy is None:
        project_redundancy = n > robot.kin.dof
    if project_redundancy and n <= robot.kin.dof:
        raise ParameterError("project_redundancy", True, f"needs actuation redundancy: "
                             f"{robot.name} has {n} actuators for {robot.kin.dof} DOF")
    rec = {k: np.full((n_samples, n), np.nan) for k in ("q", "qd", "q_meas", "qd_meas", "tau")}
    rec["X"] = np.full((n_samples, 3), np.nan)
    rec["residual"] = np.full(n_samples, np.nan)
    rec["q_tree"] = np.full((n_samples, plant.model.nq), np.nan)
    n_rods = len(robot.mechanism.closures)
    redundant = n > robot.kin.dof
    rec["rod_force"] = np.full((n_samples, n_rods), np.nan)
    rec["rod_force_internal"] = np.zeros((n_samples, n_rods))
    rec["tau_internal"] = np.zeros((n_samples, n - robot.kin.dof))
    X_meas = np.full((n_samples, 3), np.nan)  # FK of the measured angles, when computed anyway
    error = None
    residual = robot.mechanism.residual_norm(plant.q)
    k_done = 0
    tau_prev = None  # the command of the previous period (computation delay)
    for k in range(n_samples):
        q_true, qd_true = plant.q_act, plant.qd_act
        q_m, qd_m = sens.measure(q_true, qd_true)
        # (n,) real numbers, or one line naming the controller (controller_torque)
        tau = controller_torque(controller, k, q_m, qd_m, traj.t[k])
        # One sum is finite exactly when every element is (an inf or a NaN stays in a sum),
        # unless finite elements overflow it: then the element test decides.
        tl = tau.tolist()
        if not math.isfinite(sum(tl)) and not np.isfinite(tau).all():
            error = (f"controller {name} returned a non-finite torque "
                     f"{np.asarray(tau).tolist()} N m at t = {traj.t[k]:.6f} s")
            break
        if redundant:
            X_m = X_meas[k] = robot.kin.fk(q_m, tol=MEASURED_FK_TOL)
            Jinv = robot.kin.inverse_jacobian(q_m, X_m)
            # One orthonormal basis N of the null space of J⁻¹ᵀ = Aᵀ (n x (n - 3); for 4 x 3
            # its cofactor vector, no SVD) serves both: eq. 52's (J_mᵀ)⁺ J_mᵀ = I - N Nᵀ.
            N = left_null_space(Jinv)
            if project_redundancy:
                tau = tau - N @ (N.T @ tau)
                tl = tau.tolist()
        # np.clip's values where an element is beyond the limit (NaN-free comparisons say so);
        # else the same values, copied (the controller may reuse its array).
        if max(tl) > lim or min(tl) < -lim:
            tau = np.minimum(np.maximum(tau, -lim), lim)
        else:
            tau = tau.copy()
        if reading.delay:
            tau, tau_prev = (tau if tau_prev is None else tau_prev), tau
        if redundant:
            # The applied torque's internal part (null space of Aᵀ at the measured pose) and
            # the rod forces it alone causes (the closure forces are affine in the torque: from
            # the same solve, Robot.rod_forces).
            c = N.T @ tau
            rec["tau_internal"][k] = c
            rec["rod_force"][k], rec["rod_force_internal"][k] = robot.rod_forces(
                plant.q, plant.v, tau, N @ c)
        else:
            rec["rod_force"][k] = robot.rod_forces(plant.q, plant.v, tau)
        rec["q"][k], rec["qd"][k], rec["q_meas"][k], rec["qd_meas"][k] = q_true, qd_true, q_m, qd_m
        rec["tau"][k] = tau
        rec["q_tree"][k] = plant.q
        rec["X"][k] = robot.plate_pose(plant.q).translation
        rec["residual"][k] = residual
        k_done = k + 1
        if progress is not None:
            progress(k_done, n_samples)
        if k == n_samples - 1:
            break
        try:
            residual = plant.step(tau, dt).residual
        except DivergenceError as exc:
            error = str(exc)
            break
    wall = time.perf_counter() - t_start
    sl = slice(0, k_done)
    arrays = {key: val[sl] for key, val in rec.items()}
    arrays["t"] = traj.t[sl]
    arrays["q_d"], arrays["qd_d"], arrays["X_d"] = traj.q[sl], traj.qd[sl], traj.X[sl]
    arrays["X_meas"] = X_meas[sl] if redundant else robot.kin.fk_many(
        arrays["q_meas"], tol=MEASURED_FK_TOL).reshape(-1, 3)
    setup = robot.setup
    # The model torque the reference asks for (the feedforward), against the limit: the
    # controller's own (ff), else the context's if the controller used it.
    ff = getattr(controller, "ff", None)
    if ff is None and ctx.feedforward_computed:
        ff = ctx.feedforward
    meta = RunMeta(
        robot=robot.name,
        robot_params=_params_dict(robot),
        payload_kg=robot.payload,
        controller=name,
        gains=gains_dict(controller),
        controller_model={"split": model.split, "payload_kg": model.payload},
        scenario=scenario,
        trajectory=traj.spec,
        control_period_s=dt,
        sensors=sensors.to_dict(),
        seeds={"sensors": sensors.seed},
        friction=None if plant.friction is None else {
            "viscous": plant.friction.viscous.tolist(), "coulomb": plant.friction.coulomb.tolist(),
            "smoothing": plant.friction.smoothing},
        plant={"max_step_s": plant.max_step, "residual_bound_m": plant.residual_bound,
               "integrator": plant.integrator},
        torque_limit=lim,
        redundancy_projection=bool(project_redundancy),
        reference_peak_torque_nm=float("nan") if ff is None else float(np.max(np.abs(ff))),
        replay=None if setup is None else {"scene_offset_m": setup.scene_offset.tolist(),
                                           "camera_position_m": setup.camera_position.tolist()},
        versions=VERSIONS,
        complete=error is None,
        error=error,
        reading=reading.to_dict(),
    )
    return Run(**{name: arrays[name] for name in ARRAYS}, meta=meta, wall_time_s=wall)
