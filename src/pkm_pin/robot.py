"""The user-facing robot object: parameters, analytic kinematics, plant and simplified model."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from .exceptions import ParameterError
from .kinematics import DeltaKinematics
from .mechanism import Mechanism, parse_side_file, read_side_file
from .params import RobotParams, load_params
from .plant import Friction, Plant
from .resources import robot_file
from .simplified import SimplifiedModel
from .urdfgen import ROD_SIGNS, generate_closures, generate_urdf

FOREARM_MODELS = ("distributed", "lumped")


def build_tree(params: RobotParams, urdf_path: Path | None = None, payload: float = 0.0,
               forearm: str = "distributed", split: float = 0.5) -> pin.Model:
    """Pinocchio tree of the robot with armature, payload and (optionally) lumped forearms.

    Args:
        params: robot parameters.
        urdf_path: URDF to load; None generates it from ``params``.
        payload: point mass at the plate centre [kg].
        forearm: "distributed" (uniform thin rods, the plant) or "lumped": massless rods with
            each rod's mass as two point masses, ``split`` at the arm tip and ``1 - split`` on the
            plate: the simplified model's Assumption 2, as a degenerate plant.
        split: elbow fraction of the lumped forearm mass.
    """
    if forearm not in FOREARM_MODELS:
        raise ParameterError("forearm", forearm, f"allowed: {list(FOREARM_MODELS)}")
    if not payload >= 0:
        raise ParameterError("payload", payload, "must be >= 0 [kg]")
    if urdf_path is not None:
        model = pin.buildModelFromUrdf(str(urdf_path))
    else:
        model = pin.buildModelFromXML(generate_urdf(params))
    for i in range(params.n_legs):
        jid = model.getJointId(f"leg{i}_motor")
        model.armature[model.joints[jid].idx_v] = params.actuator_inertia
    plate_j = model.getJointId("plate_rx")
    if payload > 0:
        model.inertias[plate_j] = model.inertias[plate_j] + pin.Inertia(
            payload, np.zeros(3), np.zeros((3, 3)))
    if forearm == "lumped":
        m_rod = params.rod_mass
        for i in range(params.n_legs):
            arm_j = model.getJointId(f"leg{i}_motor")
            for j, s in enumerate(ROD_SIGNS):
                rod_j = model.getJointId(f"leg{i}_rod{j}_u2")
                model.inertias[rod_j] = pin.Inertia.Zero()
                tip = np.array([params.arm_length, s * params.rod_spacing / 2, 0.0])
                model.inertias[arm_j] = model.inertias[arm_j] + pin.Inertia(
                    split * m_rod, tip, np.zeros((3, 3)))
                att = model.frames[model.getFrameId(f"plate_att{i}_{j}")].placement.translation
                model.inertias[plate_j] = model.inertias[plate_j] + pin.Inertia(
                    (1.0 - split) * m_rod, att, np.zeros((3, 3)))
    model.gravity = pin.Motion(np.asarray(params.gravity, dtype=float), np.zeros(3))
    return model


class Robot:
    """A Delta-like PKM: ``ik``/``fk``/``jacobian``, the ``plant`` and the ``simplified`` model.

    Use :func:`load_robot` to build one.

    Attributes:
        params: the robot parameters (SI).
        kin: analytic kinematics.
        mechanism: the Pinocchio tree + closures.
        plant: the high-fidelity constrained plant.
        simplified: the paper's simplified model (eqs. 42–51).
        payload: payload on the plant's plate [kg].
    """

    def __init__(self, params: RobotParams, mechanism: Mechanism, *, payload: float,
                 split: float, simplified_payload: float | None = None,
                 plant_options: dict[str, Any] | None = None):
        self.params = params
        self.kin = DeltaKinematics(params)
        self.mechanism = mechanism
        self.payload = payload
        m = mechanism.model
        self._iq_rods = np.array([[[m.joints[m.getJointId(f"leg{i}_rod{j}_u{k}")].idx_q
                                    for k in (1, 2)] for j in range(len(ROD_SIGNS))]
                                  for i in range(params.n_legs)])
        self._iq_plate = np.array([m.joints[m.getJointId(f"plate_{a}")].idx_q
                                   for a in ("x", "y", "z", "rz", "ry", "rx")])
        self.plant = Plant(mechanism, assemble=self.assemble_from_q, **(plant_options or {}))
        self.simplified = SimplifiedModel(
            params, self.kin, split=split,
            payload=payload if simplified_payload is None else simplified_payload)

    @property
    def n(self) -> int:
        """Number of actuators."""
        return self.params.n_legs

    def ik(self, X: np.ndarray) -> np.ndarray:
        """Joint angles [rad] for the plate centre X [m]."""
        return self.kin.ik(X)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """Plate centre [m] for joint angles q [rad]."""
        return self.kin.fk(q)

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J with Ẋ = J q̇ (3 x n) [m/rad]."""
        return self.kin.jacobian(q)

    def assemble(self, X: np.ndarray) -> np.ndarray:
        """Tree configuration (every passive joint) with the plate at X [m], loops closed.

        The result closes every loop to <= 1e-12 m (analytic; checked in the tests).
        """
        X = np.asarray(X, dtype=float)
        return self._tree_config(self.kin.ik(X), X)

    def assemble_from_q(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration for actuated angles q [rad] (through the forward kinematics)."""
        q = np.asarray(q, dtype=float)
        return self._tree_config(q, self.kin.fk(q))

    def _tree_config(self, q: np.ndarray, X: np.ndarray) -> np.ndarray:
        qt = np.zeros(self.mechanism.model.nq)
        qt[self.mechanism.idx_q_act] = q
        th = self.kin.rod_angles(q, X)
        for j in range(len(ROD_SIGNS)):
            qt[self._iq_rods[:, j, 0]] = th[:, 0]
            qt[self._iq_rods[:, j, 1]] = th[:, 1]
        qt[self._iq_plate[:3]] = X
        return qt

    def plate_pose(self, q_tree: np.ndarray) -> pin.SE3:
        """Placement of the plate frame in the base frame for a tree configuration."""
        m, d = self.mechanism.model, self.mechanism.data
        pin.framesForwardKinematics(m, d, q_tree)
        return d.oMf[self.mechanism.ee_frame].copy()


def load_robot(name: str = "delta", payload: float = 0.0, *, params: RobotParams | None = None,
               split: float = 0.5, forearm: str = "distributed",
               friction: Friction | None = None, simplified_payload: float | None = None,
               **plant_options: Any) -> Robot:
    """Load a robot by name (files under ``urdf/``) or from explicit parameters.

    Args:
        name: robot name, e.g. "delta".
        payload: payload on the plant's plate [kg] (the paper's is ``params.payload_mass``).
        params: parameters to use instead of ``urdf/<name>.toml``; the URDF is then generated
            in memory (e.g. a 4-leg variant).
        split: forearm-mass fraction at the elbow in the simplified model (paper: 0.5).
        forearm: "distributed" plant or "lumped" degenerate plant (see :func:`build_tree`).
        friction: actuated-joint friction of the plant.
        simplified_payload: payload the simplified model assumes (default: ``payload``).
        **plant_options: passed to :class:`~pkm_pin.plant.Plant` (max_step, residual_bound, ...).
    """
    if params is None:
        params = load_params(robot_file(name, "toml"))
        urdf = robot_file(name, "urdf")
        side = read_side_file(robot_file(name, "closures"))
        source = str(robot_file(name, "closures"))
    else:
        urdf = None
        source = f"<generated closures of {params.name}>"
        side = parse_side_file(generate_closures(params), source)
    model = build_tree(params, urdf, payload=payload, forearm=forearm, split=split)
    mech = Mechanism(model, side.closures, side.actuated, side.end_effector, source=source)
    if friction is not None:
        plant_options["friction"] = friction
    return Robot(params, mech, payload=payload, split=split,
                 simplified_payload=simplified_payload, plant_options=plant_options)
