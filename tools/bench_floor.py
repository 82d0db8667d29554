#!/usr/bin/env python3
"""Which of issue 23's bounds the dynamics call permits at all (run on demand; figures go in
docs/speed.md, never in a test).

Every bound of issue 23 is a time budget per step. A step cannot cost less than its dynamics
calls, so a bound is out of reach for any Python around them (and, with ``bench_native.py``'s
figures, for a compiled caller too) when

    (the fewest calls a step that meets the bound's accuracy) x (the cheapest call) > budget.

This tool measures both factors, on the same machine in one run:

1. **The cheapest call** per robot, at a closed, moving state (CPU time, best of 3):
   ``constraintDynamics`` as the plant's stages make it; with mu = 0 and one iteration where
   the closure rows are full rank (the Delta; the same accelerations to round-off); Pinocchio
   4.1's ``lcaba`` (loop-constrained ABA) at 1 and 3 proximal iterations, with how far its
   accelerations are from ``constraintDynamics``'; and a *lower bound* of one evaluation in
   reduced (actuated) coordinates, Sᵀ M S q̈ₐ = Sᵀ (τ - h), from Python: the closure Jacobian
   (``computeJointJacobians``, each closure's ``calc``, ``getConstraintsJacobian``), ``crba``
   and ``rnea``, and the solve for S, without the bias term or the assembly (so the true cost
   is higher).
2. **The fewest calls** that meet the accuracy bound: the Delta plant alone under the 30 G
   cycle's inverse-dynamics torques held per 1 ms (``tools/bench_plant.py``'s protocol), RK4,
   Ralston's RK3 and the midpoint RK2 at 1, 1/2 and 1/4 ms, each against RK4 at h/8; the
   bound is 1e-7 rad.
3. **The verdict per bound**: the budget, the floor (calls x cheapest call, plus the residual
   the step must record), and whether the floor fits. The MuJoCo anchor (semi-implicit Euler at
   0.1 ms, ``tools/bench_mujoco.py``) needs the ``bench`` extra; without it that row is skipped.

    python tools/bench_floor.py [--calls 5000] [--delta-steps N] [--spider4-steps N]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pinocchio as pin

import pkm_pin
from pkm_pin.dynamics.integrators import INTEGRATORS
from pkm_pin.exceptions import DivergenceError
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # bench_plant, bench_mujoco

#: The clock: wall time, or with PKM_PIN_BENCH_CLOCK=cpu the process's CPU time.
CLOCK = time.process_time if os.environ.get("PKM_PIN_BENCH_CLOCK") == "cpu" \
    else time.perf_counter

#: dynamics calls a step of each scheme
STAGES = {"rk4": 4, "ralston3": 3, "rk2": 2}


def per_call(f, n):
    """Best of 3 rounds of n calls [s a call]."""
    f()
    best = np.inf
    for _ in range(3):
        t0 = CLOCK()
        for _ in range(n):
            f()
        best = min(best, (CLOCK() - t0) / n)
    return best


def moving_state(robot):
    """A closed state in motion: the Delta at (0.02, -0.03, -0.45) m, the SPIDER4 0.3 s into its
    scenario 1, each with joint speeds of 1-2 rad/s."""
    if robot.name == "delta":
        X = np.array([0.02, -0.03, -0.45])
    else:
        from pkm_pin.studies.scenarios import scenario_plan

        X = scenario_plan(robot, robot.setup, robot.setup.scenarios[1]).sample(0.3)[0]
    qt = robot.assemble(X)
    qd = np.array([1.0, -2.0, 0.5, 1.5][:robot.n])
    return qt, robot.mechanism.complete_velocity(qt, qd)


def cheapest_call(robot, n):
    """The per-call costs [us] of item 1, and lcaba's relative deviation."""
    plant = robot.plant
    m, d, cms, cds = plant.model, plant.data, plant.cmodels, plant.cdatas
    qt, vt = moving_state(robot)
    plant.reset(qt, vt)
    plant._rank_check(qt)  # the stage settings the plant's first step would choose
    tau = np.zeros(m.nv)
    tau[plant._iv] = 1.0
    out = {}
    ref = pin.constraintDynamics(m, d, qt, vt, tau, cms, cds, plant.prox).copy()
    stage = plant._prox_stage
    out["constraintDynamics (stages)"] = per_call(
        lambda: pin.constraintDynamics(m, d, qt, vt, tau, cms, cds, stage), n)
    J = robot.mechanism.closure_jacobian(qt)
    sv = np.linalg.svd(J, compute_uv=False)
    full_rank = int(np.sum(sv > 1e-10 * sv[0])) == J.shape[0]
    if full_rank:
        exact = pin.ProximalSettings(1e-14, 0.0, 1)
        a = pin.constraintDynamics(m, d, qt, vt, tau, cms, cds, exact).copy()
        out["constraintDynamics (mu = 0, 1 iteration)"] = per_call(
            lambda: pin.constraintDynamics(m, d, qt, vt, tau, cms, cds, exact), n)
        out["  its deviation"] = float(np.abs(a - ref).max() / np.abs(ref).max())
    d2 = m.createData()
    cds2 = pin.StdVec_RigidConstraintData()
    for cm in cms:
        cds2.append(cm.createData())
    pin.computeJointMinimalOrdering(m, d2, cms)
    for it in (1, 3):
        ps = pin.ProximalSettings(1e-14, 1e-8, it)
        a = pin.lcaba(m, d2, qt, vt, tau, cms, cds2, ps).copy()
        out[f"lcaba ({it} iteration{'s' * (it > 1)})"] = per_call(
            lambda ps=ps: pin.lcaba(m, d2, qt, vt, tau, cms, cds2, ps), n)
        out[f"  its deviation ({it})"] = float(np.abs(a - ref).max() / np.abs(ref).max())

    def jacobian():
        pin.computeJointJacobians(m, d, qt)
        for cm, cd in zip(cms, cds, strict=True):
            cm.calc(m, d, cd)
        return pin.getConstraintsJacobian(m, d, cms, cds)

    iv = list(plant._iv)
    ip = [i for i in range(m.nv) if i not in iv]
    Jc = jacobian()
    Jp, Ja = Jc[:, ip], Jc[:, iv]
    solve = (lambda: np.linalg.solve(Jp, Ja)) if Jp.shape[0] == Jp.shape[1] else \
        (lambda: np.linalg.lstsq(Jp, Ja, rcond=None))
    S = np.zeros((m.nv, len(iv)))
    M = pin.crba(m, d, qt)
    parts = {"closure Jacobian": per_call(jacobian, n),
             "crba + rnea": per_call(lambda: (pin.crba(m, d, qt), pin.rnea(m, d, qt, vt, tau)), n),
             "S from the Jacobian": per_call(solve, n),
             "Sᵀ M S": per_call(lambda: S.T @ M @ S, n)}
    out["reduced coordinates, lower bound"] = sum(parts.values())
    for k, v in parts.items():
        out[f"  {k}"] = v
    out["residual (Mechanism.residual_norm)"] = per_call(
        lambda: robot.mechanism.residual_norm(qt), n)
    return {k: (v * 1e6 if "deviation" not in k else v) for k, v in out.items()}, full_rank


def delta_schemes():
    """Item 2: the Delta plant alone, each scheme and step against RK4 at h/8 [rad]."""
    robot = pkm_pin.load_robot("delta")
    cyc = PointToPointCycle(robot_setup("delta").model_error_points, 30 * G0)
    dt, n = 1e-3, 1000
    taus = [robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))

    def run(h, integrator):
        plant = pkm_pin.load_robot("delta", max_step=h, integrator=integrator).plant
        plant.reset_actuated(q0, qd0)
        qs = []
        for tau in taus:
            plant.step(tau, dt)
            qs.append(plant.q_act)
        return np.array(qs)

    ref = run(0.125e-3, "rk4")
    rows = []
    for integrator in STAGES:
        if integrator not in INTEGRATORS.names():
            continue
        for sub in (1, 2, 4):
            try:
                err = float(np.abs(run(dt / sub, integrator) - ref).max())
            except DivergenceError as e:
                err = f"diverged at t = {e.t:.3f} s"
            rows.append((integrator, dt / sub, STAGES[integrator] * sub, err))
    return rows, (taus, q0, qd0, dt)


def mujoco_euler_per_ms(case):
    """MuJoCo's semi-implicit Euler at 0.1 ms over the same second [us a simulated ms], or None
    without the bench extra."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return None
    import bench_plant

    taus, q0, qd0, dt = case
    walls = [bench_plant.run_mj("Euler", taus, q0, qd0, dt, 1e-4)[0] for _ in range(2)]
    return min(walls) / (len(taus) * dt * 1e3) * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    # The studies' step counts, as tools/bench_reproduce.py counts them (its first line) on
    # session 8's main; give today's with these options.
    ap.add_argument("--delta-steps", type=int, default=3129446)
    ap.add_argument("--spider4-steps", type=int, default=3007332)
    args = ap.parse_args(argv)
    cheapest = {}
    for name in ("delta", "spider4"):
        costs, full = cheapest_call(pkm_pin.load_robot(name), args.calls)
        print(f"{name}: closure rows {'full rank' if full else 'redundant'}; per call [us]:")
        for k, v in costs.items():
            print(f"  {k:44s} {v:10.3g}" if "deviation" in k else f"  {k:44s} {v:8.1f}")
        calls = [v for k, v in costs.items() if k.startswith("constraintDynamics")]
        cheapest[name] = (min(calls), costs["residual (Mechanism.residual_norm)"],
                          costs["reduced coordinates, lower bound"])
    rows, case = delta_schemes()
    print("Delta plant alone, 30 G cycle, ZOH 1 ms, 1 s: joints against RK4 at h/8 [rad]")
    ok = [r for r in rows if not isinstance(r[3], str) and r[3] <= 1e-7]
    for integrator, h, calls, err in rows:
        e = err if isinstance(err, str) else f"{err:.2e}"
        print(f"  {integrator:9s} {h * 1e3:5.3f} ms  {calls:2d} calls a ms  {e}")
    fewest = min(r[2] for r in ok)
    print(f"  fewest calls a ms within 1e-7 rad: {fewest}")

    print("Verdict per bound (floor = calls x cheapest call + the residual a step records):")
    cd, res, red = cheapest["delta"]
    mj = mujoco_euler_per_ms(case)
    if mj is None:
        print("  Delta >= 2.5x MuJoCo: skipped (pip install .[bench])")
    else:
        budget = mj / 2.5
        floor = fewest * cd + res
        print(f"  Delta >= 2.5x MuJoCo Euler 0.1 ms ({mj:.1f} us a ms): budget {budget:.1f} us a "
              f"ms; floor {fewest} x {cd:.1f} + {res:.1f} = {floor:.1f} us; reduced-coordinate "
              f"floor >= {fewest} x {red:.1f} = {fewest * red:.1f} us -> "
              f"{'fits' if min(floor, fewest * red) <= budget else 'BELOW THE FLOOR'}")
    cd4, res4, _ = cheapest["spider4"]
    h4 = robot_setup("spider4").control_period
    for what, mult, calls in (("SPIDER4 plant alone >= 6x real time (RK2)", 6.0, 2),
                              ("SPIDER4 closed loop >= 2.5x real time (RK4, rod forces reused)",
                               2.5, 4)):
        budget = h4 / mult * 1e6
        floor = calls * cd4 + res4
        print(f"  {what}: budget {budget:.1f} us a step; floor {calls} x {cd4:.1f} + {res4:.1f} = "
              f"{floor:.1f} us, {budget - floor:.1f} us left for everything else")
    for name, steps, minutes, (c, r, _) in (("delta", args.delta_steps, 3.5, cheapest["delta"]),
                                            ("spider4", args.spider4_steps, 5.0,
                                             cheapest["spider4"])):
        budget = minutes * 60 * 2 / steps * 1e6  # 2 cores, CPU us a step
        floor = 4 * c + r
        print(f"  pkm-pin reproduce {name} <= {minutes:g} min on 2 cores ({steps} steps): budget "
              f"{budget:.1f} us a step; floor 4 x {c:.1f} + {r:.1f} = {floor:.1f} us, "
              f"{budget - floor:.1f} us left for everything else (controller, sensors, "
              "planning, recording)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
