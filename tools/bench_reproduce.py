#!/usr/bin/env python3
"""Estimate of ``pkm-pin reproduce ROBOT`` (the default reading and every shipped robustness
study, empty cache) on 2 cores, from a sample of its cases (run on demand; never a test).

A full reproduction cannot be timed on a loaded, shared machine, so it is estimated from CPU
time: every case the command computes (the default-reading cases and the studies' cases, each
distinct case key once) has its reference planned (each distinct reference once here; its
sample count gives the case's steps), and every ``--every``-th case is run, truncated to its
first ``--seconds`` of reference (0: the whole run). Then

    total CPU = (per-step CPU of the sampled runs) x (steps of every case)
                + (set-up CPU of a case, without the reference) x cases
                + planning CPU: every case plans its reference (the code before issue 23's
                  cache), or each distinct reference once per worker (the cache),

and the wall time on 2 cores is total / 2 (perfect balance: Dask's ~2 ms a task and the last
case's tail are left out). The floor is the ``constraintDynamics`` calls alone: 4 per step
(1 for the rod forces, reused by the first RK4 stage, and 3 stages; before session 7 the SPIDER4
added 1 for its rod forces' internal part), at the cost of one call measured here.

Usage: python tools/bench_reproduce.py ROBOT [--every 20] [--seconds 0] [--workers 2]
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

from pkm_pin.description.setup import Scenario
from pkm_pin.robot import load_robot, setup_friction
from pkm_pin.sim.reading import Reading
from pkm_pin.studies import scenarios as sc_mod
from pkm_pin.studies.executor import case_keys
from pkm_pin.studies.reproduce import default_cases, robustness_studies

CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter


def _inputs(spec):
    """The case's robot, setup, scenario, cycles and reading, as scenarios._run builds them."""
    reading = Reading(**spec.reading)
    setup, params, _ = sc_mod._case_files(spec.robot, spec.controller, spec.gains,
                                          spec.overrides)
    if spec.accel_g is not None:
        sc = Scenario(id=0, payload=spec.payload_kg, cycles=spec.cycles, table="",
                      accel_g=spec.accel_g, speed=spec.speed_m_s)
        cycles = None
    else:
        sc, cycles = sc_mod.get_scenario(setup, spec.scenario), spec.cycles
    plant = sc_mod.plant_options(setup)
    robot = load_robot(spec.robot, payload=sc.payload, friction=setup_friction(setup),
                       setup=setup, params=params, **plant)
    return robot, setup, sc, cycles, reading


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=0.0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    cases = default_cases(args.robot)
    for st in robustness_studies(args.robot):
        cases += list(st.cases)
    seen, unique = set(), []
    for spec, key in zip(cases, case_keys(cases), strict=True):
        if key not in seen:
            seen.add(key)
            unique.append(spec)
    cached = hasattr(sc_mod, "_cached_reference")  # the code after issue 23's cache
    refs, plan_cpu, steps = {}, {}, []
    for spec in unique:
        robot, setup, sc, cycles, reading = _inputs(spec)
        key = (spec.robot, repr(sorted((spec.overrides or {}).items())), repr(sc), cycles,
               reading.cycle)
        if key not in refs:
            t0 = CLOCK()
            try:
                refs[key] = sc_mod.scenario_reference(robot, setup, sc, cycles, reading.cycle)
            except Exception:  # an infeasible case: it stops at its check, no steps
                refs[key] = None
            plan_cpu[key] = CLOCK() - t0
        steps.append((spec, key, 0 if refs[key] is None else len(refs[key].t)))
    sample = steps[::args.every]
    run_cpu = run_steps = setup_cpu = 0.0
    orig = sc_mod.simulate
    acc = {"sim": 0.0}

    def timed(*a, **k):
        t0 = CLOCK()
        try:
            return orig(*a, **k)
        finally:
            acc["sim"] += CLOCK() - t0

    orig_ff = sc_mod.hold_feedforward

    def head_ff(model, traj, robot, timing):  # the whole run's, cut to the truncated run
        out = orig_ff(model, acc["full"], robot, timing)
        return None if out is None else out[:len(traj.t)]

    sc_mod.simulate, sc_mod.hold_feedforward = timed, head_ff
    for spec, key, n in sample:
        if refs[key] is None:
            continue
        tr = acc["full"] = refs[key]
        m = n if args.seconds <= 0 else min(n, max(2, int(args.seconds / (tr.t[1] - tr.t[0]))))
        tr = tr.head(m)
        tr.q, tr.qd, tr.qdd = tr.q.copy(), tr.qd.copy(), tr.qdd.copy()
        robot, setup, sc, cycles, reading = _inputs(spec)
        acc["sim"] = 0.0
        t0 = CLOCK()
        sc_mod._run(spec.robot, spec.controller, sc, cycles, None, None, record=False,
                    reading=reading, gains=spec.gains, overrides=spec.overrides, traj=tr)
        total = CLOCK() - t0
        run_cpu += acc["sim"]
        run_steps += m
        setup_cpu += total - acc["sim"]
    sc_mod.simulate, sc_mod.hold_feedforward = orig, orig_ff
    n_run = sum(1 for _, k, _ in sample if refs[k] is not None)
    per_step = run_cpu / run_steps
    all_steps = sum(n for _, _, n in steps)
    plan_mean = sum(plan_cpu.values()) / len(plan_cpu)
    planning = (plan_mean * min(len(steps), len(refs) * args.workers) if cached
                else sum(plan_cpu[k] for _, k, _ in steps))
    total = per_step * all_steps + setup_cpu / n_run * len(steps) + planning
    # floor: one constraintDynamics call on the robot's plant, at a closed state
    robot = load_robot(args.robot)
    p = robot.plant
    q, v = p.q.copy(), p.v.copy()
    tau = np.zeros(p.model.nv)
    prox = getattr(p, "_prox_stage", p.prox)
    pin.constraintDynamics(p.model, p.data, q, v, tau, p.cmodels, p.cdatas, prox)
    t0 = CLOCK()
    for _ in range(3000):
        pin.constraintDynamics(p.model, p.data, q, v, tau, p.cmodels, p.cdatas, prox)
    cd = (CLOCK() - t0) / 3000
    # The SPIDER4's rod forces' internal part: a second solve before session 7, from the same
    # solve since (Robot.rod_forces(..., internal)).
    second = "internal" not in inspect.signature(type(robot).rod_forces).parameters
    calls = 4 + (robot.n > robot.kin.dof and second)
    print(f"pkm-pin reproduce {args.robot}: {len(steps)} cases computed ({len(cases)} rows), "
          f"{len(refs)} distinct references, {all_steps} steps; sampled {n_run} cases "
          f"(every {args.every}th{'' if args.seconds <= 0 else f', first {args.seconds:g} s'})")
    print(f"  per step {per_step * 1e6:.0f} us ({per_step / (calls * cd):.2f} x floor: "
          f"{calls} constraintDynamics at {cd * 1e6:.1f} us); set-up {setup_cpu / n_run:.3f} s "
          f"a case; planning {planning:.0f} s CPU ({'cached per worker' if cached else 'every case'}"
          f", {plan_mean:.3f} s a reference)")
    print(f"  total {total:.0f} s CPU -> est. {total / args.workers / 60:.1f} min on "
          f"{args.workers} cores (floor {calls * cd * all_steps / args.workers / 60:.1f} min)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
