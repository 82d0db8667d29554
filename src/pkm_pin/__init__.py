"""pkm_pin: a Pinocchio-based rigid-body reference implementation of parallel kinematic manipulators.

Quick start::

    import numpy as np
    import pkm_pin
    robot = pkm_pin.load_robot("delta", payload=0.0)
    q = robot.ik([0.0, 0.0, -0.45])                              # [rad]
    qd, qdd = np.zeros(3), np.array([50.0, 0.0, 0.0])            # [rad/s], [rad/s^2]
    tau_plant = robot.plant.inverse_dynamics(q, qd, qdd)         # constrained tree [N m]
    tau_model = robot.simplified.inverse_dynamics(q, qd, qdd)    # paper eqs. 42-51 [N m]

Layers (imports point down only): ``description`` (robot files) -> ``dynamics`` (tree, closures,
plant) and ``models`` (the Delta-like family) -> ``robot`` (this facade's robot) -> ``reference``
(trajectories) -> ``control`` -> ``sim`` (closed loop, run files) -> ``studies`` -> ``ui``.
"""

from ._version import __version__
from .control import CONTROLLERS, controller_for, make_controller
from .description import RobotParams, RobotSetup, available_robots, load_params
from .dynamics import INTEGRATORS, Friction, Plant
from .exceptions import (
    ClosureFileError,
    DivergenceError,
    GCodeError,
    KinematicsError,
    ParameterError,
    PkmError,
    RobotFileError,
    RunFileError,
    SingularityError,
    TrajectoryError,
    TrajectoryInfeasible,
    UnknownNameError,
    UnreachableError,
)
from .models import SimplifiedModel
from .robot import Robot, load_robot
from .sim import Run, RunMeta, simulate

__all__ = [
    "CONTROLLERS",
    "INTEGRATORS",
    "ClosureFileError",
    "DivergenceError",
    "Friction",
    "GCodeError",
    "KinematicsError",
    "ParameterError",
    "PkmError",
    "Plant",
    "Robot",
    "RobotFileError",
    "RobotParams",
    "RobotSetup",
    "Run",
    "RunFileError",
    "RunMeta",
    "SimplifiedModel",
    "SingularityError",
    "TrajectoryError",
    "TrajectoryInfeasible",
    "UnknownNameError",
    "UnreachableError",
    "__version__",
    "available_robots",
    "controller_for",
    "load_params",
    "load_robot",
    "make_controller",
    "simulate",
]
