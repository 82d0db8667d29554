#!/usr/bin/env python3
"""The plant's accuracy figures of the README, measured (the tests assert bounds on the same
quantities; this prints the values).

Usage: python tools/plant_accuracy.py
"""

from __future__ import annotations

import numpy as np

import pkm_pin
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

#: The Delta's C3 point-to-point cycle ([model_error] cycle of its setup file) [m].
DELTA_P2P_POINTS = robot_setup("delta").model_error_points


def open_loop(robot_kw, taus, q0, qd0, dt):
    robot = pkm_pin.load_robot("delta", **robot_kw)
    robot.plant.reset_actuated(q0, qd0)
    qs, drift = [], 0.0
    for tau in taus:
        drift = max(drift, robot.plant.step(tau, dt).drift)
        qs.append(robot.plant.q_act)
    return np.array(qs), drift, robot


def main() -> int:
    robot = pkm_pin.load_robot("delta")
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 30 * G0)
    dt = 1e-3
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
            for k in range(1000)]
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    q1, drift1, r1 = open_loop({"max_step": 1e-3}, taus, q0, qd0, dt)
    q2, _, _ = open_loop({"max_step": 0.5e-3}, taus, q0, qd0, dt)
    rot = np.abs(r1.plate_pose(r1.plant.q).rotation - np.eye(3)).max()
    print(f"30 G cycle torques, 1 s, RK4 h = 1 ms: max closure drift {drift1:.2e} m, "
          f"plate rotation deviation {rot:.1e}")
    print(f"halving the step (1 ms -> 0.5 ms): max |dq| {np.abs(q1 - q2).max():.2e} rad")

    en = pkm_pin.load_robot("delta", max_step=0.25e-3)
    en.plant.reset_actuated(en.ik(np.array([0.05, 0.02, -0.42])), np.array([2.0, -1.0, 0.5]))
    e0, de, kmax = en.plant.energy(), 0.0, 0.0
    for _ in range(1000):
        en.plant.step(np.zeros(3), 1e-3)
        de = max(de, abs(en.plant.energy() - e0))
        kmax = max(kmax, en.mechanism.energy(en.plant.q, en.plant.v)[0])
    print(f"torque-free 1 s, h = 0.25 ms: max |dE| {de:.2e} J, peak kinetic energy {kmax:.2f} J")

    c10 = PointToPointCycle(DELTA_P2P_POINTS, 10 * G0)
    rep = pkm_pin.load_robot("delta")
    rep.plant.reset_actuated(rep.ik(c10.sample(0.0)[0]))
    err, h = 0.0, 2e-4
    for k in range(int(0.5 / h)):
        tau = robot.plant.inverse_dynamics(*robot.kin.joint_motion(*c10.sample((k + 0.5) * h)))
        rep.plant.step(tau, h)
        err = max(err, np.linalg.norm(rep.fk(rep.plant.q_act) - c10.sample((k + 1) * h)[0]))
    print(f"plant ID replayed open loop (10 G, 5 kHz ZOH), 0.5 s: max error {err * 1e6:.2f} µm")

    c20 = PointToPointCycle(DELTA_P2P_POINTS, 20 * G0)
    worst = 0.0
    for split in (0.5, 2 / 3):
        lumped = pkm_pin.load_robot("delta", forearm="lumped", split=split)
        sm = SimplifiedModel(lumped.params, lumped.kin, split=split)
        for t in np.arange(0.0, c20.period, 2e-3):
            m = lumped.kin.joint_motion(*c20.sample(t))
            a, b = lumped.plant.inverse_dynamics(*m), sm.inverse_dynamics(*m)
            worst = max(worst, np.linalg.norm(a - b) / max(np.linalg.norm(b), 1.0))
    print(f"lumped-forearm plant vs simplified model, 20 G cycle: max relative {worst:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
