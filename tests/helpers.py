"""Test helpers: a computed-torque tracking loop around the plant (the controllers of the paper
come later; this only keeps the plant on a reference so that its accuracy can be measured)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from pkm_pin.description.resources import ROBOT_FILES, robot_file


def track(robot, cycle, t_end, dt=1e-3, kp=4e4, kd=4e2, plant=None):
    """Follow ``cycle`` with τ = ID_plant(q_d) + I (kp e + kd ė); returns per-step records.

    Returns:
        dict of arrays: t, q, q_d, drift (closure drift before projection) [m].
    """
    plant = robot.plant if plant is None else plant
    X0, Xd0, _ = cycle.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    plant.reset_actuated(q0, qd0)
    n = int(round(t_end / dt))
    out = {"t": [], "q": [], "q_d": [], "drift": []}
    inertia = robot.simplified.I_arm
    for k in range(n):
        t = k * dt
        # Feedforward at mid-period: the ZOH torque then errs by O(dt^2), not O(dt).
        q_m, qd_m, qdd_m = robot.kin.joint_motion(*cycle.sample(t + 0.5 * dt))
        q_ref, qd_ref, _ = robot.kin.joint_motion(*cycle.sample(t))
        e, ed = q_ref - plant.q_act, qd_ref - plant.qd_act
        tau = robot.plant.inverse_dynamics(q_m, qd_m, qdd_m) + inertia * (kp * e + kd * ed)
        rep = plant.step(tau, dt)
        out["t"].append(rep.t)
        out["q"].append(plant.q_act)
        out["q_d"].append(robot.kin.ik(cycle.sample(rep.t)[0]))
        out["drift"].append(rep.drift)
    return {k: np.array(v) for k, v in out.items()}


def copy_robot(src: str, dst: str, directory: Path) -> None:
    """What a user does to add a robot like ``src``: copy its files under the new name."""
    for suffix in ROBOT_FILES.values():
        text = robot_file(src, "toml").with_name(src + suffix).read_text(encoding="utf-8")
        (directory / f"{dst}{suffix}").write_text(re.sub(rf"\b{src}\b", dst, text),
                                                  encoding="utf-8")


def delta_with_setup_section(directory: Path, section: str) -> Path:
    """The shipped Delta's files copied into ``directory`` (put it on the robot path), its setup
    file ending with the TOML ``section``; returns that setup file."""
    copy_robot("delta", "delta", directory)
    setup = directory / "delta.setup.toml"
    setup.write_text(setup.read_text(encoding="utf-8") + "\n" + section + "\n", encoding="utf-8")
    return setup


#: The Delta's aluminium rear arm as a tube (Table X's Al row): 20 mm x 1.5 mm, 69 GPa.
AL_TUBE = dict(outer_diameter=0.02, wall=0.0015, youngs_modulus=69e9, density=2700.0,
               loss_factor=0.002)


def al_arm():
    """That tube as a :class:`~pkm_pin.models.beam.TubeArm` of the Delta's arm (0.24 m, 65.3 g)."""
    from pkm_pin.models.beam import TubeArm

    return TubeArm(length=0.24, mass=0.0653, **AL_TUBE)


def compliant_robot(E=69e9, loss_factor=AL_TUBE["loss_factor"], *, params=None, **plant):
    """The Delta with 3-segment aluminium rear arms (Young's modulus ``E``, structural
    ``loss_factor``) in the plant; ``params``: other robot parameters changed (``with_``)."""
    import pkm_pin
    from pkm_pin.description.params import ArmCompliance
    from pkm_pin.robot import robot_setup

    p = pkm_pin.load_robot("delta").params
    c = ArmCompliance(3, AL_TUBE["outer_diameter"], AL_TUBE["wall"], E, AL_TUBE["density"],
                      loss_factor)
    return pkm_pin.load_robot(params=p.with_(compliance=c, **(params or {})),
                              setup=robot_setup("delta"), **plant)


class Returns:
    """A controller whose torque is ``value`` at every sample, as it is (a float64 array of one
    shape or another, float32, integers, a list, a string): for the tests of what the loops do
    with a controller's output."""

    def __init__(self, value):
        self.value = value

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return self.value
