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

With ``--compliant``: the compliant Delta (tools/robots/delta_flex) under RK4 at its setup's
step and under etd4 (the exponential integrator) at ``--etd-step``, side by side, open loop (the
rigid torques above, 100 ms) and closed loop (Table X's 30 G cell, PIDFF, exact velocity,
100 ms), each against RK4 at h/8: real-time factor, x floor, joints' and arm tips' deviation.

Usage: python tools/bench_plant.py [--repeat 3] [--mujoco] [--compliant [--etd-step MS]]
       [--compliant-only [--frontier]] [--json OUT]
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
from pkm_pin.exceptions import DivergenceError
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


#: etd4's step on the compliant Delta (6.7x RK4's 0.05 ms; docs/speed.md, session 7)
ETD_STEP = 1e-3 / 3


def _flex_path():
    tools = os.path.dirname(os.path.abspath(__file__))
    os.environ["PKM_PIN_ROBOT_PATH"] = os.pathsep.join(
        [os.path.join(tools, "robots"), *filter(None, [os.environ.get("PKM_PIN_ROBOT_PATH")])])


def arm_tips(robot, q_tree):
    """The arm-tip deflections (N, legs) [m] of tree configurations (N, nq): Σ θ_i (L - x_i)
    over each arm's hinges at x_i (tools/arm_compliance.py's measure)."""
    from pkm_pin.robot import arm_tube

    sp = robot.plant.springs
    th = q_tree[:, sp.idx_q].reshape(len(q_tree), robot.n, -1)
    length = arm_tube(robot.params).length
    x = (np.arange(1, th.shape[2] + 1) - 0.5) * length / th.shape[2]
    return th @ (length - x)


def _cd_calls(plant, h, dt, n):
    """constraintDynamics calls of a run: 4 a step (RK4 and etd4), 1 a linearisation, 4 a
    substep of a step etd4 redid in RK4 substeps."""
    st = getattr(plant._step, "stats", None)
    if st is None:
        return 4 * int(round(dt / h)) * n
    return 4 * st["steps"] + st["linearisations"] + 4 * st["substeps_redone"]


def _refresh(robot, refresh):
    """etd4's linearisation interval [s] (None: its default)."""
    if refresh is not None and hasattr(robot.plant._step, "refresh"):
        robot.plant._step.refresh = refresh


def _open_flex(h, integrator, taus, q0, qd0, dt, refresh=None):
    robot = pkm_pin.load_robot("delta_flex", max_step=h, integrator=integrator)
    _refresh(robot, refresh)
    plant = robot.plant
    plant.reset_actuated(q0, qd0)
    qs, drift = [], 0.0
    t0 = CLOCK()
    for tau in taus:
        drift = max(drift, plant.step(tau, dt).drift)
        qs.append(plant.q.copy())
    wall = CLOCK() - t0
    return wall, np.array(qs), drift, robot


def _closed_flex(h, integrator, n, refresh=None, friction=True, redo=True):
    """The Table X 30 G cell (delta_flex scenario 2) under PIDFF with the exact velocity (the
    reading under which the compliant loop is stable), its first n periods."""
    from pkm_pin.control.registry import controller_for
    from pkm_pin.control.sensors import SensorModel
    from pkm_pin.robot import setup_friction
    from pkm_pin.sim.closed_loop import simulate
    from pkm_pin.studies.scenarios import get_scenario, scenario_reference

    setup = robot_setup("delta_flex")
    robot = pkm_pin.load_robot("delta_flex", friction=setup_friction(setup) if friction else None,
                               max_step=h, integrator=integrator)
    _refresh(robot, refresh)
    if not redo and hasattr(robot.plant._step, "rough"):
        robot.plant._step.rough = None  # etd4 without its friction-band redo
    traj = scenario_reference(robot, setup, get_scenario(setup, 2), cycles=1).head(n)
    exact = SensorModel(counts_per_rev=131072, velocity_cutoff_hz=None,
                        velocity_estimator="exact")
    t0 = CLOCK()
    run = simulate(robot, controller_for(robot, "pidff"), traj, sensors=exact)
    wall = CLOCK() - t0
    if not run.complete:
        raise RuntimeError(f"closed loop {integrator} {h} s stopped: {run.meta.error}")
    return wall, run.q_tree, float(np.max(run.residual)), robot


def compliant(taus, q0, qd0, dt, repeat, n_closed=100, etd_step=ETD_STEP):
    """The compliant Delta plant (aluminium arms) at its setup's RK4 step and under etd4 at
    ``etd_step``, side by side: open loop under the rigid plant's torques (``taus``) and closed
    loop on the Table X 30 G cell; real-time factor, x floor, and the actuated joints' and arm
    tips' largest deviation from RK4 at h/8."""
    _flex_path()
    h = robot_setup("delta_flex").plant_max_step
    variants = [("rk4", h), ("etd4", etd_step)]
    cases = {"open loop": (lambda hh, ig: _open_flex(hh, ig, taus, q0, qd0, dt), len(taus)),
             "closed loop": (lambda hh, ig: _closed_flex(hh, ig, n_closed), n_closed)}
    out = {"max_step_ms": h * 1e3, "reference_step_ms": h / 8 * 1e3, "rows": []}
    for case, (fn, n) in cases.items():
        _, q_ref, _, robot = fn(h / 8, "rk4")
        iq, tip_ref = robot.plant._iq, arm_tips(robot, q_ref)
        walls = {v: [] for v in variants}
        last = {}
        for _ in range(repeat):  # interleaved: a load touches both alike
            for v in variants:
                wall, q, drift, rb = fn(v[1], v[0])
                walls[v].append(wall)
                last[v] = (q, drift, rb)
        for v in variants:
            q, drift, rb = last[v]
            wall = min(walls[v])
            out["rows"].append({
                "case": case, "integrator": v[0], "step_ms": v[1] * 1e3, "sim_time_s": n * dt,
                "wall_s": wall, "realtime_factor": n * dt / wall,
                "cd_calls": _cd_calls(rb.plant, v[1], dt, n),
                "stats": dict(getattr(rb.plant._step, "stats", {})),
                "joint_err_rad": float(np.abs(q[:, iq] - q_ref[:, iq]).max()),
                "tip_err_m": float(np.abs(arm_tips(rb, q) - tip_ref).max()),
                "max_residual_m": drift})
    plant = pkm_pin.load_robot("delta_flex").plant
    plant.reset_actuated(q0, qd0)
    zero = np.zeros(plant.model.nv)
    qq, vv = plant.q.copy(), plant.v.copy()
    cd = per_call(lambda: pin.constraintDynamics(plant.model, plant.data, qq, vv, zero,
                                                 plant.cmodels, plant.cdatas, plant.prox), 5000)
    # What etd4 makes at each linearisation of the compliant plant: the springs' part (one
    # constraintDynamics and the KKT inverse) and its matrix functions.
    lin = per_call(lambda: plant.spring_linearisation(qq, vv, np.zeros(3)), 200)
    spring = plant.spring_linearisation(qq, vv, np.zeros(3))
    phi = per_call(lambda: spring.etd_phi(etd_step), 50)
    for r in out["rows"]:
        r["x_floor"] = r["wall_s"] / (r["cd_calls"] * cd)
    out.update(cd_us=cd * 1e6, linearisation_us=lin * 1e6, phi_us=phi * 1e6, nv=plant.model.nv)
    return out


def per_call(f, n=20000):
    f()
    t0 = CLOCK()
    for _ in range(n):
        f()
    return (CLOCK() - t0) / n


def frontier(taus, q0, qd0, dt, n_closed=100):
    """etd4 over its step and linearisation interval, open and closed loop (the cases of
    :func:`compliant`), against RK4 at h/8: x real time (one run each) and the deviations."""
    _flex_path()
    h0 = robot_setup("delta_flex").plant_max_step
    cases = {"open": lambda hh, ig, rf: _open_flex(hh, ig, taus, q0, qd0, dt, rf),
             "closed": lambda hh, ig, rf: _closed_flex(hh, ig, n_closed, rf)}
    n = {"open": len(taus), "closed": n_closed}
    refs = {}
    for c, fn in cases.items():
        _, q, _, r = fn(h0 / 8, "rk4", None)
        refs[c] = (q, arm_tips(r, q), r.plant._iq)
    rows = [("rk4", h0, None)] + [("etd4", h, rf)
                                  for h in (0.125e-3, 0.2e-3, 0.25e-3, 1e-3 / 3, 0.5e-3)
                                  for rf in (0.0, 1.25e-3, 5e-3, 20e-3)]
    print("| integrator | step [ms] | linearised every [ms] | open loop: x real time | joints "
          "[rad] | tips [m] | closed loop: x real time | joints [rad] | tips [m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for ig, h, rf in rows:
        cells = []
        for c, fn in cases.items():
            try:
                wall, q, _, r = fn(h, ig, rf)
            except (RuntimeError, DivergenceError) as exc:
                cells.append(f"stopped: {str(exc)[:40]} | | ")
                continue
            qr, tr, iq = refs[c]
            cells.append(f"{n[c] * dt / wall:.2f} | {np.abs(q[:, iq] - qr[:, iq]).max():.1e} | "
                         f"{np.abs(arm_tips(r, q) - tr).max():.1e}")
        every = "—" if rf is None else ("every step" if rf == 0 else f"{rf * 1e3:g}")
        print(f"| {ig} | {h * 1e3:.4g} | {every} | " + " | ".join(cells) + " |", flush=True)
    print("\nOne factor at a time, closed loop (etd4 0.25 ms, linearised every 5 ms), each "
          "against RK4 at h/8 with the same friction:")
    print("| friction | integrator | joints [rad] | tips [m] |\n|---|---|---|---|")
    for fric in (True, False):
        _, qr, _, r = _closed_flex(h0 / 8, "rk4", n_closed, friction=fric)
        tr, iq = arm_tips(r, qr), r.plant._iq
        for label, ig, hh, redo in (("rk4 0.05 ms", "rk4", h0, True),
                                    ("etd4, its friction-band steps redone", "etd4", 0.25e-3, True),
                                    ("etd4, not redone", "etd4", 0.25e-3, False)):
            if not fric and not redo:
                continue  # no friction: nothing to redo
            _, q, _, rb = _closed_flex(hh, ig, n_closed, 5e-3, friction=fric, redo=redo)
            print(f"| {'setup' if fric else 'none'} | {label} | "
                  f"{np.abs(q[:, iq] - qr[:, iq]).max():.1e} | "
                  f"{np.abs(arm_tips(rb, q) - tr).max():.1e} |", flush=True)


def print_compliant(c, n_open):
    """The compliant rows, and whether etd4 is within RK4's accuracy."""
    print(f"compliant Delta (tools/robots/delta_flex, {c['nv']} DOF), against RK4 at "
          f"{c['reference_step_ms']:g} ms (h/8); open loop: the rigid plant's torques, "
          f"{n_open} ms; closed loop: Table X 30 G, PIDFF, exact velocity:")
    print(f"{'case':>11} {'integrator':>10} {'step':>9} {'cpu [s]':>8} {'x real time':>11} "
          f"{'x floor':>7} {'cD calls':>8} {'joints [rad]':>12} {'tips [m]':>9} "
          f"{'residual [m]':>12}")
    for r in c["rows"]:
        print(f"{r['case']:>11} {r['integrator']:>10} {r['step_ms']:7.4f}ms {r['wall_s']:8.3f} "
              f"{r['realtime_factor']:11.2f} {r['x_floor']:7.2f} {r['cd_calls']:8d} "
              f"{r['joint_err_rad']:12.2e} {r['tip_err_m']:9.2e} {r['max_residual_m']:12.1e}")
    for case in ("open loop", "closed loop"):
        rk, et = (r for r in c["rows"] if r["case"] == case)
        ok = et["joint_err_rad"] <= rk["joint_err_rad"] and et["tip_err_m"] <= rk["tip_err_m"]
        print(f"  {case}: etd4 {'within' if ok else 'NOT within'} RK4's accuracy (joints "
              f"{et['joint_err_rad'] / rk['joint_err_rad']:.2g}x, tips "
              f"{et['tip_err_m'] / rk['tip_err_m']:.2g}x RK4's); "
              f"{et['realtime_factor'] / rk['realtime_factor']:.2f}x RK4's speed; "
              f"etd4 {et['stats']}")
    print(f"  one constraintDynamics {c['cd_us']:.1f} us; one etd4 linearisation (the springs' "
          f"part) {c['linearisation_us']:.0f} us and its phi functions {c['phi_us']:.0f} us; "
          f"bound: >= 2x real time at RK4's accuracy")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mujoco", action="store_true",
                    help="also MuJoCo at 0.1 ms, side by side (needs the bench extra)")
    ap.add_argument("--compliant", action="store_true",
                    help="also the compliant Delta (tools/robots/delta_flex): RK4 at its setup's "
                    "step and etd4, open and closed loop, against RK4 at h/8")
    ap.add_argument("--etd-step", type=float, default=ETD_STEP * 1e3,
                    help="etd4's step on the compliant Delta [ms]")
    ap.add_argument("--compliant-only", action="store_true",
                    help="only the compliant Delta (implies --compliant)")
    ap.add_argument("--frontier", action="store_true",
                    help="with --compliant-only: etd4 over its step and linearisation interval")
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    robot = pkm_pin.load_robot("delta")
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 30 * G0)
    dt, n = 1e-3, 1000
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    if args.compliant_only and args.frontier:
        frontier(taus[:100], q0, qd0, dt)
        return 0
    if args.compliant_only:
        results = {"compliant": compliant(taus[:100], q0, qd0, dt, args.repeat,
                                          etd_step=args.etd_step * 1e-3)}
        print_compliant(results["compliant"], 100)
        if args.json:
            from pkm_pin.io import atomic_write_text

            atomic_write_text(args.json, json.dumps(results, indent=2) + "\n")
        return 0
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
        results["compliant"] = compliant(taus[:100], q0, qd0, dt, args.repeat,
                                         etd_step=args.etd_step * 1e-3)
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
        print_compliant(results["compliant"], 100)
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
