"""The robot as data: parameter files, setup files, the URDF generator, the naming contract, the
closure side files, and where the files are (the robot registry)."""

from .params import RobotParams, load_params
from .resources import available_robots, robot_file
from .setup import RobotSetup, load_setup

__all__ = ["RobotParams", "RobotSetup", "available_robots", "load_params", "load_setup",
           "robot_file"]
