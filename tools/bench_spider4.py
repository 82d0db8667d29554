#!/usr/bin/env python3
"""Benchmark of the SPIDER4 plant alone (run on demand; figures go in the README, never in a test).

Drives the SPIDER4 plant open loop with its own minimum-norm inverse-dynamics torques of
scenario 1's path (Fig. 7 at F2540 mm/min), held per 0.4 ms period (2.5 kHz ZOH), and reports
for each RK4 step: the real-time factor, the closure drift, the deviation of the joints from a
reference integration at h = 0.1 ms; then the per-step cost of the closed loop (PIDFF, eq. 52,
rod forces recorded) and the floor: one ``pin.constraintDynamics`` call on the 24 closure rows.

Usage: python tools/bench_spider4.py [--seconds 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pinocchio as pin

import pkm_pin
from pkm_pin.control import controller_for
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


def run(max_step, taus, q0, qd0, dt, integrator="rk4"):
    plant = pkm_pin.load_robot("spider4", max_step=max_step, integrator=integrator).plant
    plant.reset_actuated(q0, qd0)
    qs, drift = [], 0.0
    t0 = time.perf_counter()
    for tau in taus:
        drift = max(drift, plant.step(tau, dt).drift)
        qs.append(plant.q_act)
    return time.perf_counter() - t0, np.array(qs), drift


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    dt = setup.control_period
    plan = scenario_plan(robot, setup, setup.scenarios[1])
    n = int(round(args.seconds / dt))
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*plan.sample((k + 0.5) * dt)[:3]))
            for k in range(n)]
    X0, Xd0, _, _ = plan.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    _, q_ref, _ = run(0.1e-3, taus, q0, qd0, dt)
    print(f"SPIDER4 plant alone, scenario 1 path, {args.seconds:g} s simulated, ZOH {dt * 1e3:g} ms"
          f", best of {args.repeat}:")
    print(f"{'integrator, step':>15} {'wall [s]':>9} {'x real time':>12} {'max drift [m]':>14} "
          f"{'err vs h=0.1ms [rad]':>21}")
    for integrator, h in (("rk4", 0.4e-3), ("rk4", 0.2e-3), ("rk2", 0.4e-3), ("rk2", 0.2e-3)):
        wall = min(run(h, taus, q0, qd0, dt, integrator)[0] for _ in range(args.repeat))
        _, q, drift = run(h, taus, q0, qd0, dt, integrator)
        print(f"{integrator} {h * 1e3:5.3f}ms {wall:9.3f} {n * dt / wall:12.2f} {drift:14.2e} "
              f"{np.abs(q - q_ref).max():21.2e}")
    fr_robot = pkm_pin.load_robot("spider4", friction=setup_friction(setup))
    tr = plan.discretize(dt)
    tr.t, tr.X, tr.Xd, tr.Xdd = (a[:n] for a in (tr.t, tr.X, tr.Xd, tr.Xdd))
    tr.to_joint_space(fr_robot)
    ctl = controller_for(fr_robot, "pidff")
    t0 = time.perf_counter()
    pkm_pin.simulate(fr_robot, ctl, tr)
    wall = time.perf_counter() - t0
    print(f"closed loop (PIDFF, eq. 52, rod forces): {1e6 * wall / n:.0f} us per 0.4 ms step, "
          f"{n * dt / wall:.2f} x real time")
    plant = robot.plant
    qt = robot.assemble(X0)
    vt = robot.mechanism.complete_velocity(qt, qd0)
    tau = np.zeros(robot.mechanism.model.nv)
    m, d = plant.model, plant.data
    def f():
        pin.constraintDynamics(m, d, qt, vt, tau, plant.cmodels, plant.cdatas, plant.prox)

    f()
    t0 = time.perf_counter()
    for _ in range(5000):
        f()
    print(f"floor: pin.constraintDynamics on 24 rows {1e6 * (time.perf_counter() - t0) / 5000:.1f}"
          " us per call (RK4: 4 per step)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
