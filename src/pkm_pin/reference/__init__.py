"""Reference trajectories: paths, time laws, plans and their sampling, cycles, G-code."""

from .gcode import MachineLimits, load_gcode
from .trajectory import Plan, Trajectory, adept_cycle, pick_and_place

__all__ = ["MachineLimits", "Plan", "Trajectory", "adept_cycle", "load_gcode", "pick_and_place"]
