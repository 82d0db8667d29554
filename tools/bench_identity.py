#!/usr/bin/env python3
"""Save, then compare, the figures a speed change must not move (run on demand, not a test).

``save DIR`` records, with the code as it is: the paper's closed-loop scenarios (every array of
the run file and its metrics) of the Delta (scenarios 1-3, each controller) and of the SPIDER4
(scenarios 1 and 2, each controller; ``--quick`` keeps the first ``--spider4-seconds`` of each),
one compliant-Delta closed loop, and open-loop plant trajectories of the three plants.
``compare DIR`` recomputes the same with the current code and prints, per record, the largest
difference relative to the array's largest magnitude; it exits 1 if one exceeds ``--rtol``
(1e-9 by default: the bar of issue 23, "identical to round-off"). Two kinds are not compared
relative to themselves: closure residuals, round-off by nature, absolutely (:data:`ABSOLUTE`),
and the internal parts of a projected torque relative to the whole (:data:`SCALE_OF`).

Usage:
    python tools/bench_identity.py save /tmp/ref [--quick]
    python tools/bench_identity.py compare /tmp/ref [--quick] [--only delta,spider4,plant,flex]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# The compliant variant lives beside the tools (tools/robots), as for tools/arm_compliance.py.
os.environ["PKM_PIN_ROBOT_PATH"] = os.pathsep.join(
    [os.path.join(os.path.dirname(os.path.abspath(__file__)), "robots"),
     *filter(None, [os.environ.get("PKM_PIN_ROBOT_PATH")])])

import numpy as np

import pkm_pin
from pkm_pin.control import controller_for
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup, setup_friction
from pkm_pin.sim.reading import Reading
from pkm_pin.sim.runs import ARRAYS
from pkm_pin.studies.scenarios import (
    get_scenario,
    hold_feedforward,
    run_case,
    run_scenario,
    scenario_controllers,
    scenario_plan,
    scenario_reference,
)

#: Arrays that are round-off when their physical counterpart is not (the internal part of a
#: projected torque, its rod forces): compared relative to the counterpart's scale.
SCALE_OF = {"arr.rod_force_internal": "arr.rod_force", "arr.tau_internal": "arr.tau",
            "metric.internal_rod_force_rms": "metric.rod_force_max",
            "metric.internal_rod_force_max": "metric.rod_force_max",
            "metric.internal_torque_rms": "metric.tau_max"}
#: The SPIDER4's rod forces carry the one hyperstatic component of its closure forces (24 rows of
#: rank 23), which the proximal solver sets to iterations x (n·γ)/mu, n·γ being round-off: a 1-ulp
#: change of the initial state moves them by 1.1e-7 relative with the code as it was (docs/
#: speed.md). They are held to NOISY instead of rtol.
NOISY = {"arr.rod_force": 1e-6, "metric.rod_force_max": 1e-6,
         "arr.rod_force_internal": 1e-7, "metric.internal_rod_force_rms": 1e-7,
         "metric.internal_rod_force_max": 1e-7}
#: Closure residuals [m] are themselves round-off (~1e-15 m): compared in absolute terms, to
#: 1e-13 m (the plant's bound is 1e-6 m).
ABSOLUTE = {"arr.residual": 1e-13, "drift": 1e-13}


def _run_arrays(run) -> dict[str, np.ndarray]:
    out = {f"arr.{k}": np.asarray(getattr(run, k), dtype=float) for k in ARRAYS}
    for k, v in asdict(run.metrics()).items():
        if isinstance(v, int | float) and not isinstance(v, bool):
            out[f"metric.{k}"] = np.asarray(float(v))
    out["complete"] = np.asarray(float(run.meta.complete))
    return out


def _spider4_head(scenario: int, controller: str, seconds: float):
    """run_scenario's set-up (default reading) on the first ``seconds`` of the reference."""
    name = "spider4"
    setup = robot_setup(name)
    sc = get_scenario(setup, scenario)
    reading = Reading()
    robot = pkm_pin.load_robot(name, payload=sc.payload, friction=setup_friction(setup))
    model = SimplifiedModel(robot.params, robot.kin, split=reading.split_value(setup.model_split),
                            payload=setup.model_payload)
    ctl = controller_for(robot, controller, model, anti_windup=reading.anti_windup)
    traj = scenario_reference(robot, setup, sc, None, reading.cycle)
    ff = hold_feedforward(model, traj, robot, reading.feedforward) if ctl.has_feedforward \
        else None
    n = int(round(seconds / setup.control_period))
    traj = traj.head(n)
    ff = None if ff is None else ff[:n]
    return pkm_pin.simulate(robot, ctl, traj, reading=reading, feedforward=ff)


def _plant_traj(name: str, seconds: float, **kw) -> dict[str, np.ndarray]:
    """Open loop: the plant under the rigid plant's inverse-dynamics torques of a cycle."""
    rigid = pkm_pin.load_robot("spider4" if name == "spider4" else "delta")
    robot = pkm_pin.load_robot(name, **kw)
    setup = robot.setup
    if name == "spider4":
        dt = setup.control_period
        plan = scenario_plan(rigid, setup, setup.scenarios[1])

        def sample(t):
            return plan.sample(t)[:3]
    else:
        dt = 1e-3
        cyc = PointToPointCycle(robot_setup("delta").model_error_points, 10 * G0)
        sample = cyc.sample
    n = int(round(seconds / dt))
    taus = [rigid.plant.inverse_dynamics(*rigid.kin.joint_motion(*sample((k + 0.5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = sample(0.0)
    q0, qd0, _ = rigid.kin.joint_motion(X0, Xd0, np.zeros(3))
    plant = robot.plant
    plant.reset_actuated(q0, qd0)
    qs, vs, res = [], [], []
    for tau in taus:
        rep = plant.step(tau, dt)
        qs.append(plant.q.copy())
        vs.append(plant.v.copy())
        res.append(rep.drift)
    return {"q_tree": np.array(qs), "v_tree": np.array(vs), "drift": np.array(res)}


def records(quick: bool, spider4_seconds: float, only: set[str]):
    """(name, thunk) of every record."""
    out = []
    if "delta" in only:
        setup = robot_setup("delta")
        for s in (1, 2, 3):
            ctls = ("pidff", "ct-st-smc", "ff-st-smc") if s == 3 else \
                scenario_controllers(setup, get_scenario(setup, s))
            for c in ctls:
                out.append((f"delta.s{s}.{c}", lambda s=s, c=c: _run_arrays(
                    run_scenario("delta", s, c))))
    if "spider4" in only:
        setup = robot_setup("spider4")
        for s in (1, 2):
            for c in scenario_controllers(setup, get_scenario(setup, s)):
                if quick:
                    out.append((f"spider4.s{s}.{c}", lambda s=s, c=c: _run_arrays(
                        _spider4_head(s, c, spider4_seconds))))
                else:
                    out.append((f"spider4.s{s}.{c}", lambda s=s, c=c: _run_arrays(
                        run_scenario("spider4", s, c))))
    if "flex" in only:
        out.append(("delta_flex.case", lambda: _run_arrays(run_case(
            "delta_flex", "pidff", 2.5, 0.5, 0.0, 1,
            reading=Reading(velocity="exact")))))
    if "plant" in only:
        out.append(("plant.delta", lambda: _plant_traj("delta", 0.5)))
        out.append(("plant.spider4", lambda: _plant_traj("spider4", 1.0)))
        flex_step = robot_setup("delta_flex").plant_max_step
        out.append(("plant.delta_flex", lambda: _plant_traj("delta_flex", 0.05,
                                                            max_step=flex_step)))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=("save", "compare"))
    ap.add_argument("dir")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--spider4-seconds", type=float, default=2.0)
    ap.add_argument("--only", default="delta,spider4,plant,flex")
    ap.add_argument("--rtol", type=float, default=1e-9)
    ap.add_argument("--match", default="", help="only the records whose name contains this")
    args = ap.parse_args(argv)
    d = Path(args.dir)
    d.mkdir(parents=True, exist_ok=True)
    worst = 0.0
    for name, thunk in records(args.quick, args.spider4_seconds, set(args.only.split(","))):
        if args.match not in name:
            continue
        t0 = time.perf_counter()
        rec = thunk()
        wall = time.perf_counter() - t0
        path = d / f"{name}{'.quick' if args.quick else ''}.npz"
        if args.action == "save":
            np.savez(path, **rec)
            print(f"{name:28s} saved ({wall:.1f} s)", flush=True)
            continue
        ref = dict(np.load(path))
        rel_max, where, noisy = 0.0, "", 0.0
        for k, a in ref.items():
            b = rec[k]
            if a.shape != b.shape:
                rel_max, where = np.inf, f"{k} shape {a.shape} -> {b.shape}"
                break
            both = np.isfinite(a) & np.isfinite(b)
            if not np.array_equal(np.isfinite(a), np.isfinite(b)):
                rel_max, where = np.inf, f"{k} finiteness"
                break
            diff = float(np.max(np.abs(a[both] - b[both]))) if both.any() else 0.0
            if k in ABSOLUTE:
                rel = diff / ABSOLUTE[k] * args.rtol
            else:
                ref_arr = ref.get(SCALE_OF.get(k, k), a)
                ok = np.isfinite(ref_arr)
                scale = float(np.max(np.abs(ref_arr[ok]))) if ok.any() else 0.0
                rel = diff / scale if scale > 0 else diff
            if k in NOISY and name.startswith("spider4"):
                noisy = max(noisy, rel / NOISY[k])
                continue
            if rel > rel_max:
                rel_max, where = rel, k
        worst = max(worst, rel_max, noisy * args.rtol)
        flag = "OK " if rel_max <= args.rtol and noisy <= 1.0 else "BAD"
        print(f"{flag} {name:28s} max rel diff {rel_max:9.2e} ({where}); rod forces at "
              f"{noisy:.2f} of their NOISY bound ({wall:.1f} s)", flush=True)
    if args.action == "compare":
        print(f"worst {worst:.2e} (bound {args.rtol:g})")
        return 0 if worst <= args.rtol else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
