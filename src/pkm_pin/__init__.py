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

from importlib import import_module
from typing import TYPE_CHECKING

from ._version import __version__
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

#: The facade's names and the module of each, imported on first use: ``import pkm_pin`` (and the
#: command line, before its ``main`` runs) stays free of Pinocchio's seconds of import, a window
#: in which a Ctrl-C could only give a traceback.
_LAZY = {"CONTROLLERS": "control", "controller_for": "control", "make_controller": "control",
         "RobotParams": "description", "RobotSetup": "description",
         "available_robots": "description", "load_params": "description",
         "INTEGRATORS": "dynamics", "Friction": "dynamics", "Plant": "dynamics",
         "SimplifiedModel": "models", "Robot": "robot", "load_robot": "robot", "Run": "sim",
         "RunMeta": "sim", "simulate": "sim"}

if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs
    from .control import CONTROLLERS, controller_for, make_controller
    from .description import RobotParams, RobotSetup, available_robots, load_params
    from .dynamics import INTEGRATORS, Friction, Plant
    from .models import SimplifiedModel
    from .robot import Robot, load_robot
    from .sim import Run, RunMeta, simulate


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in ("control", "description", "dynamics", "models", "reference", "robot", "sim",
                "studies", "ui", "io", "registry"):
        return import_module(f".{name}", __name__)
    raise AttributeError(f"module 'pkm_pin' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY})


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
