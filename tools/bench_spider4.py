#!/usr/bin/env python3
"""Benchmark of the SPIDER4 plant alone (run on demand; figures go in the README, never in a test).

Drives the SPIDER4 plant open loop with its own minimum-norm inverse-dynamics torques of
scenario 1's path (Fig. 7 at F2540 mm/min), held per 0.4 ms period (2.5 kHz ZOH), and reports
for each RK4 step: the real-time factor, the closure drift, the deviation of the joints from a
reference integration at h = 0.1 ms (h/4); then the per-step cost of the closed loop (PIDFF,
eq. 52, rod forces recorded), with RK4, Ralston's RK3 and RK2, its largest closure residual and its
joints' distance from the same closed loop with the plant at h = 0.1 ms; and the floor: one
``pin.constraintDynamics`` call on the 24 closure rows. Each figure is also given as a ratio to
its floor, its constraintDynamics calls alone at the floor's cost per call (RK4: 4 per step,
RK3: 3, RK2: 2; the closed loop adds 2 per step for its rod forces before session 7, 1 since
(the internal part from the same solve), the first stage reusing one of them).
The variants are timed interleaved, best of the repeats, so that a load touches them alike.

Usage: python tools/bench_spider4.py [--seconds 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import inspect
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pinocchio as pin

import pkm_pin
from pkm_pin.control import controller_for
from pkm_pin.dynamics.integrators import INTEGRATORS
from pkm_pin.reference.trajectory import Trajectory
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan

#: The clock: wall time, or with PKM_PIN_BENCH_CLOCK=cpu the process's CPU time (a shared,
#: loaded machine: the CPU time is what one idle core would take; the code is single-threaded).
CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter


def run(max_step, taus, q0, qd0, dt, integrator="rk4"):
    plant = pkm_pin.load_robot("spider4", max_step=max_step, integrator=integrator).plant
    plant.reset_actuated(q0, qd0)
    qs, drift = [], 0.0
    t0 = CLOCK()
    for tau in taus:
        drift = max(drift, plant.step(tau, dt).drift)
        qs.append(plant.q_act)
    return CLOCK() - t0, np.array(qs), drift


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
    cd_us = floor_us(robot, X0, qd0)  # as the stages solve it
    cd_full_us = floor_us(robot, X0, qd0, stage=False)  # as closure_forces does (rod forces)
    # The code before issue 23 re-solves the rod forces' problem in the first stage.
    reuse = 1 if hasattr(robot.plant, "_memo") else 0
    # Since session 6 the rod forces are solved with the stages' settings (3 iterations).
    rod_us = cd_us if "_stage_acceleration" in inspect.getsource(
        type(robot.plant).closure_forces) or hasattr(type(robot.plant), "_solve_closure") \
        else cd_full_us
    # Since session 7 the rod forces' internal part comes from the same solve: 1 a period.
    rod_solves = 1 if "internal" in inspect.signature(type(robot).rod_forces).parameters else 2
    _, q_ref, _ = run(0.1e-3, taus, q0, qd0, dt)
    known = INTEGRATORS.names()  # the same script times the code before issue 23 (no ralston3)
    plant_rows = [(i, h) for i, h in (("rk4", 0.4e-3), ("rk4", 0.2e-3), ("ralston3", 0.4e-3),
                                      ("rk2", 0.4e-3), ("rk2", 0.2e-3)) if i in known]
    loop_rows = [i for i in ("rk4", "ralston3", "rk2") if i in known]
    walls = {v: [] for v in plant_rows + loop_rows}
    tr = plan.discretize(dt).head(n)
    for _ in range(args.repeat):
        for integrator, h in plant_rows:
            walls[(integrator, h)].append(run(h, taus, q0, qd0, dt, integrator)[0])
        for integrator in loop_rows:
            walls[integrator].append(closed_loop(setup, tr, integrator)[0])
    print(f"SPIDER4 plant alone, scenario 1 path, {args.seconds:g} s simulated, ZOH {dt * 1e3:g} ms"
          f", best of {args.repeat}:")
    print(f"{'integrator, step':>18} {'wall [s]':>9} {'x real time':>12} {'x floor':>8} "
          f"{'max drift [m]':>14} {'err vs h=0.1ms [rad]':>21}")
    for integrator, h in plant_rows:
        wall = min(walls[(integrator, h)])
        _, q, drift = run(h, taus, q0, qd0, dt, integrator)
        calls = STAGES[integrator] * int(round(dt / h)) * n
        print(f"{integrator:>8} {h * 1e3:5.3f}ms {wall:9.3f} {n * dt / wall:12.2f} "
              f"{wall / (calls * cd_us * 1e-6):8.2f} {drift:14.2e} "
              f"{np.abs(q - q_ref).max():21.2e}")
    _, run_ref = closed_loop(setup, tr, "rk4", max_step=0.1e-3)
    for integrator in loop_rows:
        wall = min(walls[integrator])
        _, r = closed_loop(setup, tr, integrator)
        floor = n * 1e-6 * (rod_solves * rod_us + (STAGES[integrator] - reuse) * cd_us)
        print(f"closed loop (PIDFF, eq. 52, rod forces), {integrator} 0.4 ms: "
              f"{1e6 * wall / n:.0f} us per 0.4 ms step, {n * dt / wall:.2f} x real time, "
              f"{wall / floor:.2f} x floor; residual <= "
              f"{np.nanmax(r.residual):.1e} m, joints {np.abs(r.q - run_ref.q).max():.1e} rad "
              "from the plant at h = 0.1 ms")
    print(f"floor: pin.constraintDynamics on 24 rows {cd_us:.1f} us per call as the stages "
          f"solve it, {cd_full_us:.1f} with all iterations; the rod forces at {rod_us:.1f}; "
          "x floor: over "
          f"the calls alone (plant: RK4 4 per step, RK3 3, RK2 2; closed loop: {rod_solves} for "
          f"the rod forces, the stages less the first one"
          f"{' (reused)' if reuse else ' (not reused)'})")
    return 0


#: constraintDynamics calls per step of each integrator.
STAGES = {"rk4": 4, "ralston3": 3, "rk2": 2}


def closed_loop(setup, tr, integrator, max_step=None):
    """Wall time and run of PIDFF on the plant with friction (the scenarios' set-up)."""
    kw = {} if max_step is None else {"max_step": max_step}
    robot = pkm_pin.load_robot("spider4", friction=setup_friction(setup), integrator=integrator,
                               **kw)
    tr = Trajectory(t=tr.t, X=tr.X, Xd=tr.Xd, Xdd=tr.Xdd, Xddd=tr.Xddd, spec=dict(tr.spec))
    tr.to_joint_space(robot)  # a fresh copy per run: simulate fills it
    ctl = controller_for(robot, "pidff")
    t0 = CLOCK()
    r = pkm_pin.simulate(robot, ctl, tr)
    return CLOCK() - t0, r


def floor_us(robot, X0, qd0, n=5000, stage=True):
    """One pin.constraintDynamics call on the plant's rows, as the integrator's stages make it
    (its solver settings; ``stage`` False: the plant's full settings) [us]."""
    plant = robot.plant
    qt = robot.assemble(X0)
    vt = robot.mechanism.complete_velocity(qt, qd0)
    plant.reset(qt, vt)
    tau = np.zeros(robot.mechanism.model.nv)
    m, d = plant.model, plant.data
    prox = getattr(plant, "_prox_stage", plant.prox) if stage else plant.prox

    def f():
        pin.constraintDynamics(m, d, qt, vt, tau, plant.cmodels, plant.cdatas, prox)

    f()
    t0 = CLOCK()
    for _ in range(n):
        f()
    return 1e6 * (CLOCK() - t0) / n


if __name__ == "__main__":
    raise SystemExit(main())
