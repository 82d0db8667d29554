#!/usr/bin/env python3
"""Benchmark of the plant alone (run on demand; figures go in the README, never in a test).

Drives the Delta plant open-loop with its own inverse-dynamics torques of the 30 G C³ cycle,
held per 1 ms period (ZOH), for 1 s of simulated time, and reports for each RK4 step size:
the real-time factor, the closure drift, and the deviation of the actuated joints from a
reference integration at h = 0.125 ms (h/8). It also reports the floor: the bare cost of one
``pin.aba`` and one ``pin.constraintDynamics`` call on the same tree, and for each row the ratio
of its wall time to its floor (its constraintDynamics calls alone: 4 per RK4 step).

Side by side in the same run (``--mujoco``, needs the ``bench`` extra): the same mechanism in
MuJoCo (``tools/bench_mujoco.py`` builds it from the same tree), semi-implicit Euler and RK4 at
0.1 ms, under the same torques from the same state, with the same error measure.

Usage: python tools/bench_plant.py [--repeat 3] [--mujoco] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys

import numpy as np
import pinocchio as pin

import pkm_pin
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

#: The clock: wall time, or with PKM_PIN_BENCH_CLOCK=cpu the process's CPU time (a shared,
#: loaded machine: the CPU time is what one idle core would take; the code is single-threaded).
CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter

#: The Delta's C3 point-to-point cycle ([model_error] cycle of its setup file) [m].
DELTA_P2P_POINTS = robot_setup("delta").model_error_points
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # tools/bench_mujoco.py


def run(max_step, taus, q0, qd0, dt):
    robot = pkm_pin.load_robot("delta", max_step=max_step)
    plant = robot.plant
    plant.reset_actuated(q0, qd0)
    qs, drift = [], 0.0
    t0 = CLOCK()
    for tau in taus:
        rep = plant.step(tau, dt)
        drift = max(drift, rep.drift)
        qs.append(plant.q_act)
    return CLOCK() - t0, np.array(qs), drift


def run_mj(integrator, taus, q0, qd0, dt, timestep=1e-4):
    """MuJoCo ("Euler", "RK4"; "Euler-pyloop": one mj_step call per timestep from Python)."""
    import bench_mujoco

    robot = pkm_pin.load_robot("delta")
    plant = robot.plant
    plant.reset_actuated(q0, qd0)
    pyloop = integrator.endswith("-pyloop")
    return bench_mujoco.run_mujoco(plant, taus, plant.q, plant.v, dt, timestep=timestep,
                                   integrator=integrator.removesuffix("-pyloop"),
                                   python_loop=pyloop)


def compliant(taus, q0, qd0, dt, repeat):
    """The compliant Delta plant (aluminium arms, its setup's RK4 step) under the rigid
    plant's torques: wall time and ratio to its floor."""
    tools = os.path.dirname(os.path.abspath(__file__))
    os.environ["PKM_PIN_ROBOT_PATH"] = os.pathsep.join(
        [os.path.join(tools, "robots"), *filter(None, [os.environ.get("PKM_PIN_ROBOT_PATH")])])
    h = robot_setup("delta_flex").plant_max_step
    walls = []
    for _ in range(repeat):
        plant = pkm_pin.load_robot("delta_flex", max_step=h).plant
        plant.reset_actuated(q0, qd0)
        t0 = CLOCK()
        for tau in taus:
            plant.step(tau, dt)
        walls.append(CLOCK() - t0)
    nv = plant.model.nv
    zero = np.zeros(nv)
    q, v = plant.q.copy(), plant.v.copy()
    cd = per_call(lambda: pin.constraintDynamics(plant.model, plant.data, q, v, zero,
                                                 plant.cmodels, plant.cdatas, plant.prox), 5000)
    wall = min(walls)
    calls = 4 * int(round(dt / h)) * len(taus)
    return {"max_step_ms": h * 1e3, "sim_time_s": len(taus) * dt, "wall_s": wall,
            "realtime_factor": len(taus) * dt / wall, "cd_us": cd * 1e6, "nv": nv,
            "x_floor": wall / (calls * cd)}


def per_call(f, n=20000):
    f()
    t0 = CLOCK()
    for _ in range(n):
        f()
    return (CLOCK() - t0) / n


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mujoco", action="store_true",
                    help="also MuJoCo at 0.1 ms, side by side (needs the bench extra)")
    ap.add_argument("--compliant", action="store_true",
                    help="also the compliant Delta (tools/robots/delta_flex) at its RK4 step")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    robot = pkm_pin.load_robot("delta")
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 30 * G0)
    dt, n = 1e-3, 1000
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    _, q_ref, _ = run(0.125e-3, taus, q0, qd0, dt)
    results = {"sim_time_s": n * dt, "rows": [], "mujoco": []}
    # Interleaved: each repeat times every variant once, so that a load on the machine touches
    # them alike (best of the repeats).
    variants = [("rk4", h) for h in (1e-3, 0.5e-3, 0.25e-3)]
    if args.mujoco:
        variants += [("mj-Euler", 1e-4), ("mj-Euler-pyloop", 1e-4), ("mj-RK4", 1e-4)]
    walls = {v: [] for v in variants}
    for _ in range(args.repeat):
        for v in variants:
            if v[0] == "rk4":
                walls[v].append(run(v[1], taus, q0, qd0, dt)[0])
            else:
                walls[v].append(run_mj(v[0][3:], taus, q0, qd0, dt, v[1])[0])
    for v in variants:
        wall = min(walls[v])
        if v[0] == "rk4":
            _, q, drift = run(v[1], taus, q0, qd0, dt)
            row = {"max_step_ms": v[1] * 1e3, "wall_s": wall, "realtime_factor": n * dt / wall,
                   "max_drift_m": drift, "err_vs_ref_rad": float(np.abs(q - q_ref).max()),
                   "cd_calls": 4 * int(round(dt / v[1])) * n}
            results["rows"].append(row)
        else:
            q = run_mj(v[0][3:], taus, q0, qd0, dt, v[1])[1]
            results["mujoco"].append({"integrator": v[0][3:], "timestep_ms": v[1] * 1e3,
                                      "wall_s": wall, "realtime_factor": n * dt / wall,
                                      "err_vs_ref_rad": float(np.abs(q - q_ref).max())})
    if args.compliant:
        results["compliant"] = compliant(taus[:100], q0, qd0, dt, args.repeat)
    plant = robot.plant
    qt = robot.assemble(np.array([0.02, -0.03, -0.45]))
    vt = robot.mechanism.complete_velocity(qt, np.array([1.0, -2.0, 0.5]))
    tau = np.zeros(robot.mechanism.model.nv)
    m, d = plant.model, plant.data
    results["floor_us"] = {
        "pin.aba": 1e6 * per_call(lambda: pin.aba(m, d, qt, vt, tau)),
        "pin.constraintDynamics": 1e6 * per_call(lambda: pin.constraintDynamics(
            m, d, qt, vt, tau, plant.cmodels, plant.cdatas, plant.prox)),
        "Plant.acceleration": 1e6 * per_call(lambda: plant.acceleration(qt, vt, np.zeros(3))),
        "Mechanism.residual_norm": 1e6 * per_call(lambda: robot.mechanism.residual_norm(qt)),
    }
    cd_us = results["floor_us"]["pin.constraintDynamics"]
    print(f"Delta plant alone, 30 G cycle, 1 s simulated, ZOH 1 ms, best of {args.repeat}:")
    print(f"{'RK4 step':>9} {'wall [s]':>9} {'x real time':>12} {'x floor':>8} "
          f"{'max drift [m]':>14} {'err vs h=0.125ms [rad]':>23}")
    for r in results["rows"]:
        r["x_floor"] = r["wall_s"] / (r["cd_calls"] * cd_us * 1e-6)
        print(f"{r['max_step_ms']:7.3f}ms {r['wall_s']:9.3f} {r['realtime_factor']:12.1f} "
              f"{r['x_floor']:8.2f} {r['max_drift_m']:14.2e} {r['err_vs_ref_rad']:23.2e}")
    for r in results["mujoco"]:
        r["plant_1ms_speedup"] = r["wall_s"] / results["rows"][0]["wall_s"]
        print(f"MuJoCo {r['integrator']} {r['timestep_ms']:g} ms: {r['wall_s']:.3f} s, "
              f"{r['realtime_factor']:.1f} x real time, {r['err_vs_ref_rad']:.2e} rad from the "
              f"reference; our RK4 1 ms is {r['plant_1ms_speedup']:.2f} x as fast")
    if args.compliant:
        c = results["compliant"]
        print(f"compliant Delta (tools/robots/delta_flex), RK4 {c['max_step_ms']:g} ms, "
              f"{c['sim_time_s']:g} s: {c['wall_s']:.3f} s, {c['realtime_factor']:.2f} x real "
              f"time, {c['x_floor']:.2f} x floor ({c['cd_us']:.1f} us per constraintDynamics "
              f"on its {c['nv']} DOF, 4 per step)")
    print("floor (one call, µs): " + ", ".join(f"{k} {v:.1f}"
                                              for k, v in results["floor_us"].items()))
    print("x floor: wall time over its constraintDynamics calls alone (4 per RK4 step) at the "
          "floor's cost per call")
    if args.json:
        from pkm_pin.io import atomic_write_text

        atomic_write_text(args.json, json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
