"""Generate a Delta-like PKM's URDF tree and its loop-closure side file from :class:`RobotParams`.

The tree (URDF has no loops):

* ``base`` → per leg ``i``: ``leg{i}_motor`` (revolute, actuated) → ``leg{i}_arm``
  → per rod ``j`` of the parallelogram: ``leg{i}_rod{j}_u1`` / ``_u2`` (a universal joint at the
  elbow, through the massless ``leg{i}_rod{j}_cross``) → ``leg{i}_rod{j}`` → fixed ``leg{i}_rod{j}_end``.
* ``base`` → ``plate_x/y/z`` (prismatic) → ``plate_rz/ry/rx`` (revolute) → ``plate`` with fixed
  attachment frames ``plate_att{i}_{j}``. The plate has all six freedoms in the tree: that it only
  translates is a consequence of the closures, not an assumption.

Why a universal joint at the elbow and a ball at the plate: a uniform thin rod has zero inertia
about its own axis, so with balls at both ends its spin would be a massless freedom (singular mass
matrix) that carries no energy. The universal joint removes exactly that spin and nothing else.
Its first axis is parallel to the motor axis; it is singular only when a rod lies along the motor
axis, which is far outside the workspace.

The closures (rod end = plate attachment, a 3D point constraint: a ball joint) go into a TOML side
file next to the URDF, together with the actuated joints.
"""

from __future__ import annotations

import numpy as np

from . import naming as nm
from .naming import ROD_SIGNS
from .params import RobotParams, leg_frames

_COLOURS = {
    "base": "0.55 0.55 0.58 1",
    "arm": "0.12 0.35 0.80 1",
    "rod": "0.95 0.55 0.10 1",
    "plate": "0.15 0.70 0.30 1",
}


def _f(x: float) -> str:
    """Float formatting that round-trips exactly (deterministic files)."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _inertial(mass: float, com: tuple[float, float, float], diag: tuple[float, float, float]) -> str:
    return (
        f'    <inertial>\n      <origin xyz="{_v(*com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(diag[0])}" ixy="0" ixz="0" iyy="{_f(diag[1])}" iyz="0" '
        f'izz="{_f(diag[2])}"/>\n    </inertial>\n'
    )


def _visual(geom: str, xyz: tuple[float, float, float], rpy: tuple[float, float, float],
            colour: str) -> str:
    return (
        f'    <visual>\n      <origin xyz="{_v(*xyz)}" rpy="{_v(*rpy)}"/>\n'
        f"      <geometry>{geom}</geometry>\n"
        f'      <material name="{colour}"/>\n    </visual>\n'
    )


def _joint(name: str, kind: str, parent: str, child: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0),
           axis=None, limit=None) -> str:
    s = f'  <joint name="{name}" type="{kind}">\n'
    s += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    s += f'    <origin xyz="{_v(*xyz)}" rpy="{_v(*rpy)}"/>\n'
    if axis is not None:
        s += f'    <axis xyz="{_v(*axis)}"/>\n'
    if limit is not None:
        lo, hi, effort, vel = limit
        s += (f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" '
              f'velocity="{_f(vel)}"/>\n')
    return s + "  </joint>\n"


def _segmented_arm(out: list[str], p: RobotParams, i: int) -> tuple[str, float]:
    """A compliant rear arm: N hinges (about the motor-axis direction, y of the arm frame) at
    x_k = (k - 1/2) L/N, the uniform tube cut into N + 1 pieces between them, the rest of the
    inertia about the motor axis (the hub) on the first piece. As a rigid body the pieces have the
    rigid arm's mass, COM and inertia about the motor axis. Returns the last piece and where the
    elbow is in it [m]."""
    c, L = p.compliance, p.arm_length
    n = c.segments
    x = [(k - 0.5) * L / n for k in range(1, n + 1)]
    bounds = [0.0, *x, L]
    hub = p.arm_inertia_axis - p.arm_mass * L**2 / 3.0
    link = nm.arm_link(i)
    for k in range(n + 1):
        a, b = bounds[k], bounds[k + 1]
        ln = b - a
        m = p.arm_mass * ln / L
        i_y = m * ln**2 / 12.0 + (hub if k == 0 else 0.0)
        com = ln / 2.0
        ixx = p.arm_inertia_long * ln / L
        if k > 0:
            parent = link
            link = nm.arm_segment(i, k)
            kind = "fixed" if c.welded else "revolute"
            out.append(_joint(nm.flex_joint(i, k), kind, parent, link,
                              xyz=(bounds[k] - bounds[k - 1], 0.0, 0.0),
                              axis=None if c.welded else (0.0, 1.0, 0.0),
                              limit=None if c.welded else (-0.5, 0.5, 0.0, 100.0)))
        out.append(f'  <link name="{link}">\n')
        # The hub is inertia without mass (a parallel-axis shift adds m d² = 0): the same value
        # about the piece's COM as about the motor axis.
        out.append(_inertial(m, (com, 0.0, 0.0), (ixx, i_y, i_y)))
        out.append(_visual(f'<box size="{_v(ln, 0.02, 0.012)}"/>', (com, 0.0, 0.0),
                           (0.0, 0.0, 0.0), "arm"))
        out.append("  </link>\n")
    return link, L - bounds[-2]


def generate_urdf(p: RobotParams) -> str:
    """The URDF text of the robot's tree (deterministic: same parameters, same bytes)."""
    L, l_rod, d = p.arm_length, p.forearm_length, p.rod_spacing
    m_rod = p.rod_mass
    i_rod = m_rod * l_rod**2 / 12.0
    out = ['<?xml version="1.0"?>\n',
           f"<!-- Generated by tools/generate_urdf.py from {p.name}.toml: do not edit by hand. -->\n",
           f"<!-- Loop closures and actuated joints: {p.name}.closures.toml (URDF has no loops). -->\n",
           f'<robot name="{p.name}">\n']
    for key, rgba in _COLOURS.items():
        out.append(f'  <material name="{key}">\n    <color rgba="{rgba}"/>\n  </material>\n')
    base_r = p.base_radius + 0.03
    out.append(f'  <link name="{nm.BASE}">\n')
    out.append(_visual(f'<cylinder radius="{_f(base_r)}" length="0.02"/>', (0.0, 0.0, 0.03),
                       (0.0, 0.0, 0.0), "base"))
    out.append("  </link>\n")
    big = 2.0 * np.pi
    for i in range(p.n_legs):
        u, _ = leg_frames(p, i)
        phi = float(p.leg_azimuths[i])
        arm = nm.arm_link(i)
        out.append(_joint(nm.motor_joint(i), "revolute", nm.BASE, arm,
                          xyz=tuple(p.base_radius * u), rpy=(0.0, 0.0, phi), axis=(0.0, 1.0, 0.0),
                          limit=(-np.pi, np.pi, p.torque_limit, 100.0)))
        tip_link, tip_x = arm, L
        if p.compliance is None:
            out.append(f'  <link name="{arm}">\n')
            out.append(_inertial(p.arm_mass, (p.arm_com, 0.0, 0.0), p.arm_inertia_com))
            out.append(_visual(f'<box size="{_v(L, 0.02, 0.012)}"/>', (L / 2, 0.0, 0.0),
                               (0.0, 0.0, 0.0), "arm"))
            out.append("  </link>\n")
        else:
            tip_link, tip_x = _segmented_arm(out, p, i)
        for j, s in enumerate(ROD_SIGNS):
            cross, rod, end = nm.rod_cross(i, j), nm.rod_name(i, j), nm.rod_end(i, j)
            out.append(_joint(nm.rod_joint(i, j, 1), "revolute", tip_link, cross,
                              xyz=(tip_x, s * d / 2, 0.0), axis=(0.0, 1.0, 0.0),
                              limit=(-big, big, 0.0, 100.0)))
            out.append(f'  <link name="{cross}"/>\n')
            out.append(_joint(nm.rod_joint(i, j, 2), "revolute", cross, rod, axis=(1.0, 0.0, 0.0),
                              limit=(-big, big, 0.0, 100.0)))
            out.append(f'  <link name="{rod}">\n')
            out.append(_inertial(m_rod, (0.0, 0.0, -l_rod / 2), (i_rod, i_rod, 0.0)))
            out.append(_visual(f'<cylinder radius="{_f(p.rod_radius)}" length="{_f(l_rod)}"/>',
                               (0.0, 0.0, -l_rod / 2), (0.0, 0.0, 0.0), "rod"))
            out.append("  </link>\n")
            out.append(_joint(f"{end}_joint", "fixed", rod, end, xyz=(0.0, 0.0, -l_rod)))
            out.append(f'  <link name="{end}"/>\n')
    kinds = ("prismatic",) * 3 + ("revolute",) * 3
    ex, ey, ez = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
    axes = (ex, ey, ez, ez, ey, ex)  # x y z, then rz ry rx
    chain = list(zip(nm.PLATE_JOINTS, kinds, axes, strict=True))
    parent = nm.BASE
    for k, (name, kind, axis) in enumerate(chain):
        child = nm.PLATE if k == len(chain) - 1 else f"{name}_link"
        lim = (-2.0, 2.0, 0.0, 100.0) if kind == "prismatic" else (-big, big, 0.0, 100.0)
        out.append(_joint(name, kind, parent, child, axis=axis, limit=lim))
        if child != nm.PLATE:
            out.append(f'  <link name="{child}"/>\n')
        parent = child
    out.append(f'  <link name="{nm.PLATE}">\n')
    out.append(_inertial(p.plate_mass, (0.0, 0.0, 0.0), tuple(p.plate_inertia)))
    out.append(_visual(f'<cylinder radius="{_f(p.plate_radius + 0.01)}" length="0.01"/>',
                       (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), "plate"))
    out.append("  </link>\n")
    for i in range(p.n_legs):
        u, t = leg_frames(p, i)
        for j, s in enumerate(ROD_SIGNS):
            att = nm.plate_attachment(i, j)
            out.append(_joint(f"{att}_joint", "fixed", nm.PLATE, att,
                              xyz=tuple(p.plate_radius * u + s * d / 2 * t)))
            out.append(f'  <link name="{att}"/>\n')
    out.append("</robot>\n")
    return "".join(out)


def generate_closures(p: RobotParams) -> str:
    """The loop-closure side file (TOML) that goes with :func:`generate_urdf`."""
    lines = [
        f"# Loop closures and actuation of {p.name}.urdf: URDF has no loop tag.",
        f"# Generated by tools/generate_urdf.py from {p.name}.toml: do not edit by hand.",
        "# type = \"point\": the origins of frame1 and frame2 coincide (a ball joint, 3 rows).",
        f'urdf = "{p.name}.urdf"',
        f'end_effector = "{nm.PLATE}"',
        "actuated = [" + ", ".join(f'"{nm.motor_joint(i)}"' for i in range(p.n_legs)) + "]",
        "",
    ]
    for i in range(p.n_legs):
        for j in range(len(ROD_SIGNS)):
            lines += [
                "[[closure]]",
                f'name = "{nm.rod_name(i, j)}"',
                'type = "point"',
                f'frame1 = "{nm.rod_end(i, j)}"',
                f'frame2 = "{nm.plate_attachment(i, j)}"',
                "",
            ]
    return "\n".join(lines)
