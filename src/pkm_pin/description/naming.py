"""The naming contract between the generated URDF and the code that reads it.

Every joint and frame name the models look up is built here, once: the URDF generator writes
these names and :mod:`pkm_pin.models.tree` looks them up (and says which name is missing, with
the nearest ones the model has, when a hand-written URDF does not follow the contract).
"""

from __future__ import annotations

#: Lateral side (along the motor-axis direction) of each rod of a parallelogram: -d/2 and +d/2.
ROD_SIGNS = (-1.0, 1.0)
#: The plate's six tree freedoms, in chain order from the base: three prismatic, three revolute.
PLATE_JOINTS = ("plate_x", "plate_y", "plate_z", "plate_rz", "plate_ry", "plate_rx")
PLATE_AXES = ("x", "y", "z", "rz", "ry", "rx")
#: The plate body (the end effector) and its frame.
PLATE = "plate"
BASE = "base"


def motor_joint(leg: int) -> str:
    """The actuated revolute of a leg."""
    return f"leg{leg}_motor"


#: :func:`motor_joint` and :func:`flex_joint` names as regular expressions, for code that finds
#: them among a model's joints without knowing the leg and segment counts.
MOTOR_JOINT_PATTERN = r"leg\d+_motor"
FLEX_JOINT_PATTERN = r"leg\d+_flex\d+"


def arm_link(leg: int) -> str:
    return f"leg{leg}_arm"


def flex_joint(leg: int, k: int) -> str:
    """Hinge ``k`` (1..N, from the motor) of a compliant rear arm, about the motor-axis direction."""
    return f"leg{leg}_flex{k}"


def arm_segment(leg: int, k: int) -> str:
    """The segment of a compliant rear arm after hinge ``k`` (the first is :func:`arm_link`)."""
    return f"leg{leg}_arm_s{k}"


def rod_name(leg: int, rod: int) -> str:
    """Rod ``rod`` (0, 1) of the parallelogram of ``leg``; also its closure's name."""
    return f"leg{leg}_rod{rod}"


def rod_joint(leg: int, rod: int, k: int) -> str:
    """Axis ``k`` (1: parallel to the motor axis, 2: the cross axis) of a rod's universal joint."""
    return f"leg{leg}_rod{rod}_u{k}"


def rod_cross(leg: int, rod: int) -> str:
    return f"leg{leg}_rod{rod}_cross"


def rod_end(leg: int, rod: int) -> str:
    """The frame at the far end of a rod (a closure's frame1)."""
    return f"leg{leg}_rod{rod}_end"


def plate_attachment(leg: int, rod: int) -> str:
    """The plate frame a rod end closes on (a closure's frame2)."""
    return f"plate_att{leg}_{rod}"
