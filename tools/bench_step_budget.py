#!/usr/bin/env python3
"""The plant step's budget, piece by piece, beside the plant-alone loop it sums to (run on
demand; figures go in docs/speed.md, never in a test).

Two plant-alone loops under their own inverse-dynamics torques, held per control period:
the Delta with its setup's actuator friction, RK4 at 1 ms, on the 30 G C³ cycle (1 s); the
SPIDER4 without friction, RK2 at 0.4 ms, on scenario 1's path (1 s). For each: the loop's
cost a step (best of ``--repeat``), then each piece of one step at a state a third of the way
along, best of 5 x ``--calls`` calls: the ``constraintDynamics`` calls, the stage closure's
work beyond its call, the closure made once a step, the integrator's own arithmetic (the
accelerations held fixed), the closure residual, the finite check, the entry checks and the
report. The pieces sum to less than the loop: in the loop each runs with cold caches between
the others.

Usage: python tools/bench_step_budget.py [--repeat 4] [--calls 4000]
       (PKM_PIN_BENCH_CLOCK=cpu: CPU time of the process, as the other benchmarks)
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pinocchio as pin

import pkm_pin
from pkm_pin.checks import as_real_array
from pkm_pin.dynamics.plant import StepReport
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup, setup_friction
from pkm_pin.studies.scenarios import scenario_plan

CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter

#: stage calls of constraintDynamics per step
CALLS = {"rk4": 4, "ralston3": 3, "rk2": 2}


def delta_case():
    """The friction Delta, RK4 1 ms, 30 G cycle: (make_plant, torques, q0, qd0, dt)."""
    setup = robot_setup("delta")
    friction = setup_friction(setup)
    robot = pkm_pin.load_robot("delta", friction=friction)
    cyc = PointToPointCycle(setup.model_error_points, 30 * G0)
    dt, n = 1e-3, 1000
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    return (lambda: pkm_pin.load_robot("delta", friction=friction).plant), taus, q0, qd0, dt


def spider4_case():
    """The SPIDER4 without friction, RK2 0.4 ms, scenario 1's path."""
    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    dt = setup.control_period
    plan = scenario_plan(robot, setup, setup.scenarios[1])
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(
        *plan.sample((k + 0.5) * dt)[:3])) for k in range(int(round(1.0 / dt)))]
    X0, Xd0, _, _ = plan.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    return (lambda: pkm_pin.load_robot("spider4", integrator="rk2").plant), taus, q0, qd0, dt


def per_call(f, calls):
    best = math.inf
    for _ in range(5):
        t0 = CLOCK()
        for _ in range(calls):
            f()
        best = min(best, (CLOCK() - t0) / calls)
    return best * 1e6


def budget(plant, tau, dt, calls):
    """The pieces of one step at the plant's state [us], in the step's order."""
    q, v, m, d = plant.q, plant.v, plant.model, plant.data
    jt = plant.joint_torque(v, tau, q)
    n_cd = CALLS[plant.integrator]
    cd = per_call(lambda: pin.constraintDynamics(m, d, q, v, jt, plant.cmodels, plant.cdatas,
                                                 plant._prox_stage), calls)
    acc = plant._stage_function(tau)
    a_fixed = acc(q, v, tau)
    step = plant._step

    def entry():
        t = as_real_array(tau)
        _ = t.shape != (len(tau),)
        _ = isinstance(dt, bool) or not isinstance(dt, int | float | np.floating) or \
            not (math.isfinite(dt) and dt > 0)
        _ = max(1, math.ceil(dt / plant.max_step - 1e-9))
    add = np.add.reduce
    return {
        "entry checks (torque, dt, substeps)": per_call(entry, calls),
        "stage closure, made once a step": per_call(lambda: plant._stage_function(tau), calls),
        f"constraintDynamics x {n_cd}": n_cd * cd,
        f"stage closure beyond its call x {n_cd}": n_cd * (per_call(lambda: acc(q, v, tau),
                                                                    calls) - cd),
        "integrator's own arithmetic": per_call(
            lambda: step(lambda qq, vv, tt: a_fixed, np.add, q, v, tau, plant.max_step), calls),
        "finite check (two add.reduce sums)": per_call(lambda: math.isfinite(add(q) + add(v)), calls),
        "closure residual (Mechanism.residual_norm)": per_call(
            lambda: plant.mech.residual_norm(q), calls),
        "StepReport": per_call(lambda: StepReport(0.1, 1e-9, 1e-9, False), calls),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=4)
    ap.add_argument("--calls", type=int, default=4000)
    args = ap.parse_args(argv)
    for name, case in (("Delta, friction, RK4 1 ms", delta_case),
                       ("SPIDER4, RK2 0.4 ms", spider4_case)):
        make, taus, q0, qd0, dt = case()
        plant = make()
        best = math.inf
        for _ in range(args.repeat):
            plant.reset_actuated(q0, qd0)
            t0 = CLOCK()
            for tau in taus:
                plant.step(tau, dt)
            best = min(best, CLOCK() - t0)
        per_step = 1e6 * best / len(taus)
        print(f"{name}: plant alone {per_step:.1f} us a step, {dt * 1e6 / per_step:.2f} x real "
              f"time (best of {args.repeat})")
        plant.reset_actuated(q0, qd0)
        third = len(taus) // 3
        for tau in taus[:third]:
            plant.step(tau, dt)
        rows = budget(plant, taus[third], dt, args.calls)
        for k, val in rows.items():
            print(f"  {k:46s} {val:7.1f} us")
        print(f"  {'sum of the pieces':46s} {sum(rows.values()):7.1f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
