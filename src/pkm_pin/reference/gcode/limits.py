"""The feed planner's Cartesian limits."""

from __future__ import annotations

from dataclasses import dataclass

from ...description.setup import RobotSetup


@dataclass(frozen=True)
class MachineLimits:
    """Cartesian limits of the feed planner.

    Attributes:
        speed: top speed, also the G0 rapid speed [m/s].
        accel: acceleration limit (tangential and centripetal together) [m/s²].
        jerk: jerk limit [m/s³].
    """

    speed: float
    accel: float
    jerk: float

    @classmethod
    def from_setup(cls, setup: RobotSetup) -> MachineLimits:
        """The feed planner's limits of a robot (``[gcode]`` of its setup file)."""
        lim = setup.gcode_limits
        return cls(speed=lim["speed"], accel=lim["accel"], jerk=lim["jerk"])
