#!/usr/bin/env python3
"""The Delta's plant in MuJoCo, built from the same tree, for a side-by-side benchmark.

:func:`mjcf_from_plant` writes an MJCF model from the Pinocchio tree that ``load_robot`` builds
from ``urdf/<robot>.urdf`` (itself generated from the robot's parameters): every joint with its
placement, axis and armature, every body's mass, centre of mass and inertia, gravity, and one
``connect`` equality per loop closure between sites at the closure's two frames. Chains of
massless bodies joined at the same point (a U-joint's cross, the plate's six freedoms) become one
MuJoCo body with several joints, which MuJoCo composes in the same order. Contacts are off (the
plant has none). MuJoCo's equality constraints are soft (``solref``, ``solimp``): with MuJoCo's
defaults (time constant 0.02 s, impedance 0.9-0.95) the closures give way by ~10 % of the
constraint force and the 30 G cycle ends 0.19 rad away, so the benchmark stiffens them to the
hardest MuJoCo recommends, :data:`STIFF` (time constant 2 timesteps, impedance 0.9999). The
tree's accelerations without the closures agree with ``pin.aba`` to 4e-9 relative (the rods'
raised axial inertia, below).

:func:`run_mujoco` drives it under a torque sequence held per period (ZOH), from the tree state
(q, v) of the Pinocchio plant (the joint order is the same).

Needs the ``bench`` extra (``pip install .[bench]``). Used by ``tools/bench_plant.py``;
``python tools/bench_mujoco.py`` prints the model's sizes and checks the closures at rest.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pinocchio as pin

#: The clock: wall time, or with PKM_PIN_BENCH_CLOCK=cpu the process's CPU time (a shared,
#: loaded machine: the CPU time is what one idle core would take; the code is single-threaded).
CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter

_AXIS = {"X": "1 0 0", "Y": "0 1 0", "Z": "0 0 1"}
#: Smallest principal inertia MuJoCo accepts on a moving body; a thin rod's about its own axis
#: (0 in the tree) is raised to it (1e-10 kg m²: 1e-7 of the rod's transverse inertia).
_MIN_INERTIA = 1e-10


#: solref (per timestep: time constant 2 h, critical damping) and solimp of the benchmark.
STIFF = {"solref": "{two_h!r} 1", "solimp": "0.9999 0.9999 0.001 0.5 2"}


def _fmt(a) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(a))


def _joint_xml(model: pin.Model, j: int) -> str:
    short = model.joints[j].shortname()
    kind, ax = short[len("JointModel"):-1], short[-1]
    if kind not in ("R", "P") or ax not in _AXIS:
        raise ValueError(f"joint {model.names[j]}: {short} has no MuJoCo counterpart here")
    typ = "hinge" if kind == "R" else "slide"
    arm = float(model.armature[model.joints[j].idx_v])
    return (f'<joint name="{model.names[j]}" type="{typ}" axis="{_AXIS[ax]}" '
            f'armature="{arm!r}" damping="0" limited="false"/>')


def mjcf_from_plant(plant, timestep: float = 1e-4, integrator: str = "Euler",
                    solref: str | None = "stiff", solimp: str | None = None) -> str:
    """MJCF text of the plant's tree and closures (see the module docstring). ``solref``:
    "stiff" (:data:`STIFF`), None (MuJoCo's defaults) or MJCF text."""
    model = plant.model
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)

    def merged(j: int) -> bool:
        """Joint j joins its parent's MuJoCo body: the parent is massless, j its only child,
        placed at the parent's joint frame."""
        p = model.parents[j]
        return p > 0 and model.inertias[p].mass == 0.0 and children[p] == [j] and \
            model.jointPlacements[j].isIdentity()

    sites: dict[int, list[str]] = {j: [] for j in range(model.njoints)}
    for name, (f1, f2) in zip([c.name for c in plant.mech.closures], plant.mech.frame_pairs,
                              strict=True):
        for tag, f in (("a", f1), ("b", f2)):
            fr = model.frames[f]
            sites[fr.parentJoint].append(
                f'<site name="{name}_{tag}" pos="{_fmt(fr.placement.translation)}"/>')

    def body(j: int, indent: str) -> list[str]:
        chain = [j]
        while len(children[chain[-1]]) == 1 and merged(children[chain[-1]][0]):
            chain.append(children[chain[-1]][0])
        last = chain[-1]
        M = model.jointPlacements[j]
        quat = pin.Quaternion(M.rotation)
        lines = [f'{indent}<body name="{model.names[last]}_body" pos="{_fmt(M.translation)}" '
                 f'quat="{quat.w!r} {quat.x!r} {quat.y!r} {quat.z!r}">']
        for k in chain:
            lines.append(f"{indent}  {_joint_xml(model, k)}")
        inertia = model.inertias[last]
        if inertia.mass > 0:
            Ic = np.array(inertia.inertia)
            Ic = Ic + np.diag(np.maximum(0.0, _MIN_INERTIA - np.diag(Ic)))
            lines.append(f'{indent}  <inertial pos="{_fmt(inertia.lever)}" '
                         f'mass="{float(inertia.mass)!r}" fullinertia="'
                         f'{_fmt([Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]])}"/>')
        for k in chain:
            lines += [f"{indent}  {s}" for s in sites[k]]
        for c in children[last]:
            lines += body(c, indent + "  ")
        lines.append(f"{indent}</body>")
        return lines

    if solref == "stiff":
        solref, solimp = STIFF["solref"].format(two_h=2.0 * timestep), STIFF["solimp"]
    sol = (f' solref="{solref}"' if solref else "") + (f' solimp="{solimp}"' if solimp else "")
    out = ['<mujoco model="pkm_pin_plant">',
           '  <compiler angle="radian" inertiafromgeom="false"/>',
           f'  <option timestep="{timestep!r}" integrator="{integrator}" '
           f'gravity="{_fmt(model.gravity.linear)}">',
           '    <flag contact="disable"/>',
           '  </option>',
           '  <worldbody>']
    out += [f"    {s}" for s in sites[0]]
    for c in children[0]:
        out += body(c, "    ")
    out.append("  </worldbody>")
    out.append("  <equality>")
    for c in plant.mech.closures:
        out.append(f'    <connect site1="{c.name}_a" site2="{c.name}_b"{sol}/>')
    out.append("  </equality>")
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def build(plant, **kw):
    """(mujoco.MjModel, mujoco.MjData) of the plant."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(mjcf_from_plant(plant, **kw))
    if m.nq != plant.model.nq or m.nv != plant.model.nv:
        raise RuntimeError(f"MuJoCo model has nq={m.nq}, nv={m.nv}; the tree {plant.model.nq}, "
                           f"{plant.model.nv}")
    return m, mujoco.MjData(m)


def run_mujoco(plant, taus, q0: np.ndarray, v0: np.ndarray, dt: float, timestep: float = 1e-4,
               python_loop: bool = False, **kw) -> tuple[float, np.ndarray]:
    """Wall time [s] and the actuated joints [rad] at the end of each period, under the torques
    ``taus`` (n_periods, n_act) [N m] held per period dt [s], from the tree state (q0, v0).
    The timesteps of a period are one ``mj_step(m, d, nstep)`` call (MuJoCo's own loop), or
    with ``python_loop`` one call each."""
    import mujoco

    m, d = build(plant, timestep=timestep, **kw)
    n_sub = int(round(dt / timestep))
    iv, iq = plant.mech.idx_v_act, plant.mech.idx_q_act
    d.qpos[:] = q0
    d.qvel[:] = v0
    mujoco.mj_forward(m, d)
    qs = np.empty((len(taus), len(iq)))
    step = mujoco.mj_step
    t0 = CLOCK()
    for k, tau in enumerate(taus):
        d.qfrc_applied[iv] = tau
        if python_loop:
            for _ in range(n_sub):
                step(m, d)
        else:
            step(m, d, n_sub)
        qs[k] = d.qpos[iq]
    return CLOCK() - t0, qs


def main() -> int:
    import mujoco

    import pkm_pin

    robot = pkm_pin.load_robot("delta")
    plant = robot.plant
    m, d = build(plant)
    q = robot.assemble(np.array([0.02, -0.03, -0.45]))
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    gap = max(np.linalg.norm(d.site_xpos[m.site(f"{c.name}_a").id]
                             - d.site_xpos[m.site(f"{c.name}_b").id])
              for c in plant.mech.closures)
    print(f"MuJoCo model: nq {m.nq}, nv {m.nv}, {m.nbody} bodies, {m.neq} connect constraints; "
          f"largest closure gap at an assembled pose {gap:.2e} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
