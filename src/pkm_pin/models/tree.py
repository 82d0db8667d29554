"""Tree assembly of the Delta-like family: the Pinocchio tree from its URDF (armature, payload,
optionally lumped forearms), the joint indices the naming contract promises, and the closed tree
configuration of an actuated pose (analytic, through the family's kinematics)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..description import naming as nm
from ..description.naming import ROD_SIGNS
from ..description.params import RobotParams
from ..description.urdfgen import generate_urdf
from ..exceptions import ParameterError, RobotFileError, did_you_mean
from .kinematics import DeltaKinematics

FOREARM_MODELS = ("distributed", "lumped")


def _contract_id(model: pin.Model, kind: str, name: str, source: str) -> int:
    """Id of the joint or frame ``name`` the naming contract promises, or a located error."""
    exists, get, names = ((model.existJointName, model.getJointId, list(model.names)[1:])
                          if kind == "joint" else
                          (model.existFrame, model.getFrameId, [f.name for f in model.frames]))
    if not exists(name):
        raise RobotFileError(f"URDF {source}: {kind} '{name}' of the naming contract is missing"
                             f"{did_you_mean(name, names)} (see pkm_pin.description.naming)")
    return get(name)


def _joint_id(model: pin.Model, name: str, source: str) -> int:
    return _contract_id(model, "joint", name, source)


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

    Raises:
        ParameterError: unknown forearm model, negative payload.
        RobotFileError: the URDF cannot be read or lacks a name of the naming contract.
    """
    if forearm not in FOREARM_MODELS:
        raise ParameterError("forearm", forearm, f"allowed: {list(FOREARM_MODELS)}")
    if not payload >= 0:
        raise ParameterError("payload", payload, "must be >= 0 [kg]")
    if forearm == "lumped" and params.compliance is not None:
        raise ParameterError("forearm", forearm, "the lumped forearm model is for rigid arms: "
                             f"{params.name} has [arm_compliance]")
    source = str(urdf_path) if urdf_path is not None else f"<generated from {params.name}>"
    try:
        if urdf_path is not None:
            model = pin.buildModelFromUrdf(str(urdf_path))
        else:
            model = pin.buildModelFromXML(generate_urdf(params))
    except (RuntimeError, ValueError, OSError) as exc:
        raise RobotFileError(f"URDF {source}: cannot be built ({str(exc).splitlines()[0]})") \
            from exc
    for i in range(params.n_legs):
        jid = _joint_id(model, nm.motor_joint(i), source)
        model.armature[model.joints[jid].idx_v] = params.actuator_inertia
    plate_j = _joint_id(model, nm.PLATE_JOINTS[-1], source)
    if payload > 0:
        model.inertias[plate_j] = model.inertias[plate_j] + pin.Inertia(
            payload, np.zeros(3), np.zeros((3, 3)))
    if forearm == "lumped":
        m_rod = params.rod_mass
        for i in range(params.n_legs):
            arm_j = _joint_id(model, nm.motor_joint(i), source)
            for j, s in enumerate(ROD_SIGNS):
                rod_j = _joint_id(model, nm.rod_joint(i, j, 2), source)
                model.inertias[rod_j] = pin.Inertia.Zero()
                tip = np.array([params.arm_length, s * params.rod_spacing / 2, 0.0])
                model.inertias[arm_j] = model.inertias[arm_j] + pin.Inertia(
                    split * m_rod, tip, np.zeros((3, 3)))
                att = model.frames[_contract_id(model, "frame", nm.plate_attachment(i, j), source)]
                model.inertias[plate_j] = model.inertias[plate_j] + pin.Inertia(
                    (1.0 - split) * m_rod, att.placement.translation, np.zeros((3, 3)))
    model.gravity = pin.Motion(np.asarray(params.gravity, dtype=float), np.zeros(3))
    return model


def flex_joint_indices(model: pin.Model, params: RobotParams, source: str = "<tree>"
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(idx_q, idx_v) of the compliant arms' hinges, leg by leg from the motor out (empty for
    rigid or welded arms)."""
    c = params.compliance
    if c is None or c.welded:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
    ids = [_joint_id(model, nm.flex_joint(i, k), source) for i in range(params.n_legs)
           for k in range(1, c.segments + 1)]
    return (np.array([model.joints[j].idx_q for j in ids]),
            np.array([model.joints[j].idx_v for j in ids]))


class TreeLayout:
    """Where the naming contract's joints sit in q, and the closed tree configuration of a pose.

    Args:
        model: the tree.
        kin: the family's analytic kinematics (IK, FK, rod angles).
        idx_q_act: q indices of the actuated joints.
        source: the URDF, for messages.

    Raises:
        RobotFileError: a joint of the naming contract is missing.
    """

    def __init__(self, model: pin.Model, kin: DeltaKinematics, idx_q_act: np.ndarray,
                 source: str = "<tree>"):
        self.kin = kin
        self.nq = model.nq
        self.idx_q_act = np.asarray(idx_q_act, dtype=int)

        def iq(name: str) -> int:
            return model.joints[_joint_id(model, name, source)].idx_q

        self.iq_rods = np.array([[[iq(nm.rod_joint(i, j, k)) for k in (1, 2)]
                                  for j in range(len(ROD_SIGNS))] for i in range(kin.n)])
        self.iq_plate = np.array([iq(name) for name in nm.PLATE_JOINTS])

    def from_pose(self, X: np.ndarray) -> np.ndarray:
        """Tree configuration with the plate at X [m], loops closed (analytic, <= 1e-12 m)."""
        X = np.asarray(X, dtype=float)
        return self.config(self.kin.ik(X), X)

    def from_q(self, q: np.ndarray) -> np.ndarray:
        """Tree configuration for actuated angles q [rad] (through the forward kinematics)."""
        q = np.asarray(q, dtype=float)
        return self.config(q, self.kin.fk(q))

    def config(self, q: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Tree configuration of the consistent pair (q [rad], X [m])."""
        qt = np.zeros(self.nq)
        qt[self.idx_q_act] = q
        th = self.kin.rod_angles(q, X)
        for j in range(len(ROD_SIGNS)):
            qt[self.iq_rods[:, j, 0]] = th[:, 0]
            qt[self.iq_rods[:, j, 1]] = th[:, 1]
        qt[self.iq_plate[:3]] = X
        return qt
