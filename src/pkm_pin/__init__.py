"""pkm_pin: a Pinocchio-based rigid-body reference implementation of parallel kinematic manipulators.

Quick start::

    import numpy as np
    import pkm_pin
    robot = pkm_pin.load_robot("delta", payload=0.0)
    q = robot.ik([0.0, 0.0, -0.45])                              # [rad]
    qd, qdd = np.zeros(3), np.array([50.0, 0.0, 0.0])            # [rad/s], [rad/s^2]
    tau_plant = robot.plant.inverse_dynamics(q, qd, qdd)         # constrained tree [N m]
    tau_model = robot.simplified.inverse_dynamics(q, qd, qdd)    # paper eqs. 42-51 [N m]
"""

from importlib.metadata import PackageNotFoundError, version

from .exceptions import (
    ClosureFileError,
    DivergenceError,
    KinematicsError,
    ParameterError,
    PkmError,
    SingularityError,
    UnreachableError,
)
from .params import RobotParams, load_params
from .plant import Friction, Plant
from .robot import Robot, load_robot
from .simplified import SimplifiedModel

try:
    __version__ = version("pkm-pin")
except PackageNotFoundError:  # pragma: no cover - running from a source tree without install
    __version__ = "0+unknown"

__all__ = [
    "ClosureFileError",
    "DivergenceError",
    "Friction",
    "KinematicsError",
    "ParameterError",
    "PkmError",
    "Plant",
    "Robot",
    "RobotParams",
    "SimplifiedModel",
    "SingularityError",
    "UnreachableError",
    "__version__",
    "load_params",
    "load_robot",
]
