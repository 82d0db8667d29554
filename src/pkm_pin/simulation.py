"""Discrete-time closed loop: controller at its period, zero-order hold on the torque, the plant
integrated inside each period, the sensor model in the feedback path, torque saturation."""

from __future__ import annotations

import sys
import time
from importlib.metadata import version

import numpy as np

from .controllers import Controller, JointReference, redundancy_projection
from .exceptions import DivergenceError, ParameterError
from .kinematics import MEASURED_FK_TOL
from .robot import Robot
from .runs import Run
from .sensors import SensorModel, Sensors
from .trajectory import Trajectory


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("pkm-pin", "pin", "numpy", "scipy"):
        try:
            out[pkg] = version(pkg)
        except Exception:  # pragma: no cover - not installed as a distribution
            out[pkg] = "unknown"
    return out


def simulate(robot: Robot, controller: Controller, traj: Trajectory,
             sensors: SensorModel | None = None, torque_limit: float | None = None,
             progress: bool = False, meta: dict | None = None,
             project_redundancy: bool | None = None) -> Run:
    """Run ``controller`` on ``robot``'s plant along ``traj`` (sampled at the control period).

    The plant starts at rest (q_d(0), q̇_d(0)) with its loops closed. At each period k the
    sensors measure the plant, the controller computes Γ_k, Γ_k is saturated at
    ``torque_limit`` (default: the robot's motor limit) and held while the plant integrates
    to t_k+1.

    With more actuators than platform DOF (``project_redundancy`` None: automatic), Γ_k is first
    projected by eq. 52 at the measured configuration, as the paper does on the SPIDER4.

    If the plant diverges (:class:`~pkm_pin.exceptions.DivergenceError`), the run stops there and
    is returned marked incomplete (``meta["complete"] = False`` with the error); nothing raises.

    Returns:
        the recorded :class:`~pkm_pin.runs.Run`.
    """
    if traj.q is None:
        traj.to_joint_space(robot)
    n_samples = len(traj.t)
    if n_samples < 2:
        raise ParameterError("trajectory", n_samples, "needs at least 2 samples")
    dt = float(traj.t[1] - traj.t[0])
    sensors = SensorModel() if sensors is None else sensors
    lim = robot.params.torque_limit if torque_limit is None else float(torque_limit)
    ref = JointReference(traj.q, traj.qd, traj.qdd)
    t_start = time.perf_counter()
    controller.reset(ref, dt)
    sens = Sensors(sensors, dt)
    plant = robot.plant
    plant.reset_actuated(traj.q[0], traj.qd[0])
    sens.reset(plant.q_act, plant.qd_act)
    n = robot.n
    if project_redundancy is None:
        project_redundancy = n > 3
    rec = {k: np.full((n_samples, n), np.nan) for k in ("q", "qd", "q_meas", "qd_meas", "tau")}
    rec["X"] = np.full((n_samples, 3), np.nan)
    rec["residual"] = np.full(n_samples, np.nan)
    rec["q_tree"] = np.full((n_samples, plant.model.nq), np.nan)
    error = None
    residual = robot.mechanism.residual_norm(plant.q)
    iterator = range(n_samples)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(iterator, desc=f"{controller.name} {traj.spec.get('name', '')}",
                   unit="step", file=sys.stderr, leave=False, mininterval=0.5,
                   disable=None)  # None: silent when stderr is not a terminal
        iterator = bar
    k_done = 0
    for k in iterator:
        q_true, qd_true = plant.q_act, plant.qd_act
        q_m, qd_m = sens.measure(q_true)
        tau = controller.torque(k, q_m, qd_m)
        if project_redundancy:
            X_m = robot.kin.fk(q_m, tol=MEASURED_FK_TOL)
            tau = redundancy_projection(robot.kin.inverse_jacobian(q_m, X_m)) @ tau
        tau = np.clip(tau, -lim, lim)
        rec["q"][k], rec["qd"][k], rec["q_meas"][k], rec["qd_meas"][k] = q_true, qd_true, q_m, qd_m
        rec["tau"][k] = tau
        rec["q_tree"][k] = plant.q
        rec["X"][k] = robot.plate_pose(plant.q).translation
        rec["residual"][k] = residual
        k_done = k + 1
        if k == n_samples - 1:
            break
        try:
            residual = plant.step(tau, dt).residual
        except DivergenceError as exc:
            error = str(exc)
            break
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t_start
    sl = slice(0, k_done)
    arrays = {key: val[sl] for key, val in rec.items()}
    arrays["t"] = traj.t[sl]
    arrays["q_d"], arrays["qd_d"], arrays["X_d"] = traj.q[sl], traj.qd[sl], traj.X[sl]
    arrays["X_meas"] = np.array([robot.kin.fk(q, tol=MEASURED_FK_TOL) for q in arrays["q_meas"]])
    p = robot.params
    run_meta = {
        "robot": p.name,
        "robot_params": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                         for k, v in p.__dict__.items() if k != "sources"},
        "payload_kg": robot.payload,
        "controller": controller.name,
        "gains": controller.gains.to_dict(),
        "controller_model": {"split": controller.model.split,
                             "payload_kg": controller.model.payload},
        "trajectory": traj.spec,
        "control_period_s": dt,
        "sensors": sensors.to_dict(),
        "friction": None if plant.friction is None else {
            "viscous": plant.friction.viscous.tolist(), "coulomb": plant.friction.coulomb.tolist(),
            "smoothing": plant.friction.smoothing},
        "plant": {"max_step_s": plant.max_step, "residual_bound_m": plant.residual_bound},
        "torque_limit": lim,
        "redundancy_projection": bool(project_redundancy),
        # The model torque the reference asks for (the feedforward), against the limit.
        "reference_peak_torque_nm": float(np.max(np.abs(controller.ff)))
        if hasattr(controller, "ff") else float("nan"),
        "versions": _versions(),
        "complete": error is None,
        "error": error,
        **(meta or {}),
    }
    run = Run(arrays, run_meta)
    run.wall_time_s = wall  # not stored in the file (determinism)
    return run
