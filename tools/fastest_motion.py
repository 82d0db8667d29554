#!/usr/bin/env python3
"""The fastest feasible motion on each robot's paths: the README's comparison table.

For the Delta's pick-and-place and 25-305-25 cycles: the double-S at the paper's 30 G peak (and
the torque it needs), the double-S at the largest feasible peak (bisection on the peak, the
speed limit from the setup's sweep interpolation), the time-optimal timing under the simplified
model and under the plant's inverse dynamics. For the SPIDER4's Fig. 7 program: the double-S
feed plan at F2540 and x6, and the time-optimal timing at 3100 N m and 189 rpm with the paper's
2 m/s top speed as the Cartesian cap, with the equivalent feed. Then PIDFF and FF-ST-SMC in
closed loop on the Delta's time-optimal pick-and-place cycle, retimed at 100 % and at 80 % of the
motors' torque.

Usage: python tools/fastest_motion.py
"""

from __future__ import annotations

import time

import numpy as np

import pkm_pin
from pkm_pin.control import controller_for
from pkm_pin.exceptions import TrajectoryInfeasible
from pkm_pin.reference.motion import G0
from pkm_pin.reference.trajectory import adept_cycle, pick_and_place
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


def _row(name, plan, robot, picks, note=""):
    tr = plan.discretize(1e-4, robot)
    tau = np.array([robot.simplified.inverse_dynamics(q, qd, qdd)
                    for q, qd, qdd in zip(tr.q[::5], tr.qd[::5], tr.qdd[::5], strict=True)])
    ppm = "—" if picks is None else f"{60 * picks / plan.duration:.0f}"
    print(f"| {name} | {plan.duration:.3f} | {ppm} | {tr.peak_accel / G0:.1f} | "
          f"{tr.peak_speed:.2f} | {np.max(np.abs(tau)):.1f} | {note} |", flush=True)


def _largest_double_s(make, setup, robot):
    lo, hi = 1.0, 30.0
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        try:
            make(mid, setup.sweep.speed(mid), setup).discretize(1e-3, robot).check(robot)
            lo = mid
        except TrajectoryInfeasible:
            hi = mid
    return lo


def main() -> int:
    d = pkm_pin.load_robot("delta")
    setup = d.setup
    print("| path / timing | cycle [s] | picks/min | peak [G] | peak speed [m/s] | peak torque "
          "(simplified) [N m] | note |")
    print("|---|---|---|---|---|---|---|")
    for label, make, picks in (("pick-and-place", pick_and_place, len(setup.picks)),
                               ("25-305-25", adept_cycle, 1)):
        _row(f"{label}, double-S 30 G, 2.65 m/s", make(30.0, 2.65, setup), d, picks,
             "infeasible: > 23 N m")
        g = _largest_double_s(make, setup, d)
        _row(f"{label}, double-S at the largest feasible peak", make(g, setup.sweep.speed(g),
                                                                     setup), d, picks,
             f"{g:.1f} G requested, {setup.sweep.speed(g):.2f} m/s")
        for model in ("simplified", "plant"):
            t0 = time.perf_counter()
            plan, rep = make(1.0, 0.3, setup).retime_time_optimal(d, model=model)
            _row(f"{label}, time-optimal ({model} model)", plan, d, picks,
                 f"23 N m through the {model} model; retimed in "
                 f"{time.perf_counter() - t0:.1f} s")
    sp = pkm_pin.load_robot("spider4")
    ss = sp.setup
    for sc_id in (1, 2):
        plan = scenario_plan(sp, ss, ss.scenarios[sc_id])
        _row(f"SPIDER4 Fig. 7, feed plan x{ss.scenarios[sc_id].feed_override:g}", plan, sp, None,
             f"F{2540 * ss.scenarios[sc_id].feed_override:.0f} mm/min")
    plan, rep = scenario_plan(sp, ss, ss.scenarios[1]).retime_time_optimal(sp, speed=2.0)
    feed = 60e3 * plan.length / plan.duration
    _row("SPIDER4 Fig. 7, time-optimal", plan, sp, None,
         f"3100 N m, 189 rpm, 2 m/s cap: the program could run at F{feed:.0f} mm/min "
         f"(mean speed); peak torque {max(rep.peaks['torque_per_joint_nm']):.0f} N m")
    print()
    print("| closed loop, Delta time-optimal pick-and-place (1 cycle) | RMSE_T [mm] | "
          "RMSE_J [deg] | peak |Γ| [N m] | saturated |")
    print("|---|---|---|---|---|")
    # Retimed at the motors' 23 N m (all of it to the feedforward), and at 80 % of it (a margin
    # left for the feedback); run with the setup's friction, sensors and the 23 N m saturation.
    plant = pkm_pin.load_robot("delta", friction=setup_friction(setup))
    for frac in (1.0, 0.8):
        plan, _ = pick_and_place(1.0, 0.3, setup).retime_time_optimal(
            d, torque_limit=frac * d.params.torque_limit)
        tr = plan.discretize(setup.control_period, plant)
        for ctl in ("pidff", "ff-st-smc"):
            run = pkm_pin.simulate(plant, controller_for(plant, ctl), tr)
            m = run.metrics()
            print(f"| {ctl}, retimed at {100 * frac:.0f} % of 23 N m ({plan.duration:.3f} s) | "
                  f"{m.rmse_T_mm:.4f} | {m.rmse_J_deg:.4f} | {m.tau_max:.1f} | "
                  f"{100 * m.saturated_fraction:.1f} % |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
