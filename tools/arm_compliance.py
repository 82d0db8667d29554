#!/usr/bin/env python3
"""The compliant rear arm (Table X): the numbers behind its robot files (run on demand; the
figures go in the README).

1. Segment count: the hinge chain's first bending frequency against the Euler–Bernoulli beam's,
   bare and with the tip mass, N = 1..8 (the static tip deflection matches for every N).
2. The loaded mechanism's natural frequencies at the nominal pose (motors locked), per material.
3. The closed loop on the 2.5 G cell's first 0.4 s with PIDFF, one factor at a time: the
   velocity estimator (the setup's 200 Hz filtered difference, or exact), the loss factor, E x 100.
4. The integrator step on the stable case (exact velocity): halved until the joints move
   < 1e-6 rad and the plate < 1 um; the x real time of each step.

5. With ``--table-x DIR``: Table X on the compliant plants from the studies
   ``tools/robots/tablex-<robot>.toml`` run into DIR with ``--keep-runs``: RMSE_T, the RMS of
   the plate's acceleration error above 50 Hz, the largest arm-tip deflection, and the error
   spectrum at 30 G.

6. With ``--sensitivity DIR``: the 30 G improvement against the tube's diameter (16, 20, 25 mm)
   and the carbon modulus (70, 110, 135 GPa), exact velocity, with and without the torque limit.

Usage: python tools/arm_compliance.py [--skip-steps] [--table-x DIR] [--sensitivity DIR]
"""

from __future__ import annotations

import argparse
import itertools
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# The compliant variants are not shipped robots (their closed loop is not settled, see the
# README): their files live beside this tool.
os.environ["PKM_PIN_ROBOT_PATH"] = os.pathsep.join(
    [os.path.join(os.path.dirname(os.path.abspath(__file__)), "robots"),
     *filter(None, [os.environ.get("PKM_PIN_ROBOT_PATH")])])

import numpy as np

from pkm_pin.control.registry import controller_for
from pkm_pin.models.beam import beam_frequency, chain_frequency
from pkm_pin.robot import arm_tip_mass, arm_tube, load_robot, robot_setup, setup_friction
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.studies.scenarios import get_scenario, scenario_reference

ROBOTS = ("delta_flex", "delta_carbon_flex")


def segment_table() -> None:
    for name in ROBOTS:
        robot = load_robot(name)
        tube, tip = arm_tube(robot.params), arm_tip_mass(robot.params)
        fb0, fb = beam_frequency(tube, 0.0), beam_frequency(tube, tip)
        print(f"{name}: EI = {tube.EI:.1f} N m^2, tube {tube.tube_mass * 1e3:.1f} g of the arm's "
              f"{tube.mass * 1e3:.1f} g; beam f1 bare {fb0:.2f} Hz, with the {tip * 1e3:.0f} g tip "
              f"{fb:.2f} Hz")
        for n in range(1, 9):
            f0, f = chain_frequency(tube, n, 0.0), chain_frequency(tube, n, tip)
            print(f"  N = {n}: bare {f0:8.2f} Hz ({100 * (f0 - fb0) / fb0:+.2f} %), "
                  f"tip {f:7.2f} Hz ({100 * (f - fb) / fb:+.2f} %)")


def modes() -> None:
    for name in ROBOTS:
        robot = load_robot(name)
        X = 0.5 * (robot.setup.workspace_low + robot.setup.workspace_high)
        q = robot.plant.static_equilibrium(robot.ik(X))
        f, _ = robot.plant.stiffness_modes(q)
        sp = robot.plant.springs
        th = q[sp.idx_q].reshape(robot.n, -1)
        tube = arm_tube(robot.params)
        x = (np.arange(1, th.shape[1] + 1) - 0.5) * tube.length / th.shape[1]
        tip = th @ (tube.length - x)
        print(f"{name}: natural frequencies at X = {np.round(X * 1e3).tolist()} mm, motors "
              f"locked: {', '.join(f'{v:.1f}' for v in f[:4])} ... Hz; static tip sag under "
              f"gravity {np.max(np.abs(tip)) * 1e6:.1f} um")


def _run(name, h, n, sensors=None, **change):
    from dataclasses import replace

    from pkm_pin.control.sensors import SensorModel

    setup = robot_setup(name)
    params = load_robot(name).params
    if change:
        params = params.with_(compliance=replace(params.compliance, **change))
    robot = load_robot(params=params, setup=setup, friction=setup_friction(setup), max_step=h)
    traj = scenario_reference(robot, setup, get_scenario(setup, 1), cycles=1).head(n)
    sens = SensorModel.from_setup(setup) if sensors is None else sensors
    t0 = time.perf_counter()
    run = simulate(robot, controller_for(robot, "pidff"), traj, sensors=sens)
    wall = time.perf_counter() - t0
    flex = run.q_tree[:, robot.plant.springs.idx_q] if robot.plant.springs is not None else \
        np.zeros((1, 1))
    return run, wall, float(np.max(np.abs(flex)))


def stability() -> None:
    from pkm_pin.control.sensors import SensorModel

    exact = SensorModel(counts_per_rev=131072, velocity_cutoff_hz=None, velocity_estimator="exact")
    for name in ROBOTS:
        eta = load_robot(name).params.compliance.loss_factor
        E = load_robot(name).params.compliance.youngs_modulus
        for label, kw in (("setup (200 Hz filtered velocity)", {}),
                          ("exact velocity", {"sensors": exact}),
                          ("loss factor x 10", {"loss_factor": 10 * eta}),
                          ("E x 100 (h = 5 us)", {"youngs_modulus": 100 * E})):
            h = 5e-6 if "E x 100" in label else 5e-5
            run, _, flex = _run(name, h, 400, **kw)
            err = np.max(np.linalg.norm(run.X - run.X_d, axis=1)) * 1e3
            print(f"  {name}, {label}: max |hinge| {flex:.2e} rad, max |X - X_d| {err:.3f} mm, "
                  f"peak |tau| {np.max(np.abs(run.tau)):.1f} N m"
                  + ("" if run.complete else f" (stopped: {run.meta.error[:60]})"))


def steps() -> None:
    from pkm_pin.control.sensors import SensorModel

    exact = SensorModel(counts_per_rev=131072, velocity_cutoff_hz=None, velocity_estimator="exact")
    for name in ROBOTS:
        runs = {}
        for h in (5e-5, 2.5e-5, 1.25e-5):
            run, wall, _ = _run(name, h, 400, sensors=exact)
            runs[h] = run
            print(f"  {name} h = {h * 1e3:.4f} ms: {run.t[-1] / wall:.3f} x real time")
        hs = sorted(runs, reverse=True)
        for a, b in itertools.pairwise(hs):
            ra, rb = runs[a], runs[b]
            dq = np.max(np.abs(ra.q - rb.q))
            dx = np.max(np.linalg.norm(ra.X - rb.X, axis=1))
            print(f"  {name}: h {a * 1e3:.4f} -> {b * 1e3:.4f} ms: joints {dq:.2e} rad, plate "
                  f"{dx * 1e6:.4f} um")


def sensitivity(out: str, workers: int = 2) -> None:
    """The 30 G improvement of carbon on aluminium against the assumed tube diameter and the
    carbon tube's modulus (the wall 1.5 mm): variant robot files written into ``out``/robots
    (the tools/robots files with one [arm_compliance] value changed, the step scaled with the
    hinges' stiffness), the 30 G cell with the exact velocity, with and without the torque limit,
    both controllers, through the study engine."""
    import re
    from pathlib import Path

    from pkm_pin.description.params import load_params
    from pkm_pin.description.urdfgen import generate_closures, generate_urdf
    from pkm_pin.sim.reading import Reading
    from pkm_pin.studies.executor import CaseCache, run_cases
    from pkm_pin.studies.study import CaseSpec

    here = Path(__file__).resolve().parent / "robots"
    rdir = Path(out) / "robots"
    rdir.mkdir(parents=True, exist_ok=True)
    os.environ["PKM_PIN_ROBOT_PATH"] = os.pathsep.join([str(rdir), os.environ["PKM_PIN_ROBOT_PATH"]])
    variants = [("delta_flex", d, 69.0) for d in (16.0, 20.0, 25.0)] + \
        [("delta_carbon_flex", d, e) for d in (16.0, 20.0, 25.0) for e in (70.0, 110.0, 135.0)]
    names = {}
    for base, d, e in variants:
        name = f"{base}_d{int(d)}_e{int(e)}"
        toml = (here / f"{base}.toml").read_text()
        toml = toml.replace(f'name = "{base}"', f'name = "{name}"', 1)
        toml = re.sub(r'outer_diameter = \{ value = [0-9.]+', f"outer_diameter = {{ value = {d}", toml)
        toml = re.sub(r'youngs_modulus = \{ value = [0-9.]+', f"youngs_modulus = {{ value = {e}", toml)
        (rdir / f"{name}.toml").write_text(toml)
        p = load_params(rdir / f"{name}.toml")
        (rdir / f"{name}.urdf").write_text(generate_urdf(p))
        (rdir / f"{name}.closures.toml").write_text(generate_closures(p).replace(
            f"{base}.urdf", f"{name}.urdf"))
        tube = arm_tube(p)
        h = 4e-5 * min(1.0, np.sqrt(413.0 / tube.EI))  # the carbon reference's stable step, scaled
        setup = (here / f"{base}.setup.toml").read_text().replace(f'name = "{base}"',
                                                                  f'name = "{name}"', 1)
        setup = re.sub(r'max_step = \{ value = [0-9.]+, unit = "ms"',
                       f'max_step = {{ value = {h * 1e3:.6f}, unit = "ms"', setup)
        (rdir / f"{name}.setup.toml").write_text(setup)
        names[(base, d, e)] = (name, tube.EI)
    cases = []
    for name, _ in names.values():
        for lim in ("paper", "unlimited"):
            for ctl in ("pidff", "ff-st-smc"):
                cases.append(CaseSpec(name, 2, "2", ctl, Reading(velocity="exact",
                                                                  torque_limit=lim).to_dict()))
    rows = run_cases(cases, cache=CaseCache(out), workers=workers)
    rm = {(r["robot"], r["controller"], r["reading.torque_limit"]): r for r in rows}
    print("| tube D [mm] | carbon E [GPa] | carbon EI / aluminium EI [N m²] | limit | PIDFF: Al -> C "
          "[mm] | change | FF-ST-SMC: Al -> C [mm] | change |")
    print("|---|---|---|---|---|---|---|---|")
    for (base, d, e), (name, ei) in names.items():
        if base != "delta_carbon_flex":
            continue
        al, ei_al = names[("delta_flex", d, 69.0)]
        for lim in ("paper", "unlimited"):
            cells = []
            for ctl in ("pidff", "ff-st-smc"):
                a, c = rm[(al, ctl, lim)], rm[(name, ctl, lim)]
                if a["status"] == "ok" and c["status"] == "ok":
                    cells.append(f"{a['rmse_T_mm']:.3f} -> {c['rmse_T_mm']:.3f} | "
                                 f"{100 * (c['rmse_T_mm'] - a['rmse_T_mm']) / a['rmse_T_mm']:+.1f} %")
                else:
                    cells.append(f"{a['status']} / {c['status']} | —")
            print(f"| {d:g} | {e:g} | {ei:.0f} / {ei_al:.0f} | {lim} | " + " | ".join(cells) + " |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-steps", action="store_true")
    ap.add_argument("--table-x", metavar="DIR", help="only: Table X from the tablex-<robot> "
                    "studies run in DIR with --keep-runs (tools/robots/tablex-*.toml)")
    ap.add_argument("--sensitivity", metavar="DIR", help="only: the 30 G improvement against "
                    "the tube diameter and the carbon modulus (a small study run into DIR)")
    args = ap.parse_args()
    if args.sensitivity:
        sensitivity(args.sensitivity)
        return 0
    if args.table_x:
        table_x_flex(args.table_x)
        return 0
    segment_table()
    modes()
    stability()
    if not args.skip_steps:
        steps()
    return 0



def vibration(run, robot) -> tuple[float, float]:
    """(RMS of the plate's acceleration error above 50 Hz [m/s²], largest arm-tip deflection
    [m]): the acceleration error from second differences of X and X_d, high-passed by FFT."""
    dt = float(run.meta.control_period_s)
    a = np.diff(run.X, 2, axis=0) / dt**2 - np.diff(run.X_d, 2, axis=0) / dt**2
    spec = np.fft.rfft(a, axis=0)
    spec[np.fft.rfftfreq(len(a), dt) <= 50.0] = 0.0
    hp = np.fft.irfft(spec, n=len(a), axis=0)
    rms = float(np.sqrt(np.mean(np.sum(hp**2, axis=1))))
    sp = robot.plant.springs
    th = run.q_tree[:, sp.idx_q].reshape(len(run.t), robot.n, -1)
    tube = arm_tube(robot.params)
    x = (np.arange(1, th.shape[2] + 1) - 0.5) * tube.length / th.shape[2]
    tip = th @ (tube.length - x)
    return rms, float(np.max(np.abs(tip)))


def table_x_flex(out: str) -> None:
    """Table X on the compliant plants from the tablex-<robot> studies in ``out`` (run with
    --keep-runs): RMSE_T, the vibration above 50 Hz, the arm tip deflection."""
    from pathlib import Path

    from pkm_pin.sim.runs import Run
    from pkm_pin.studies.study import read_table
    from pkm_pin.ui.plots import plot_error_spectrum

    spectra = []
    for name in ROBOTS:
        robot = load_robot(name)
        rows = read_table(Path(out) / f"tablex-{name}.parquet")
        for r in rows:
            cell = "2.5 G" if r["scenario"] == 1 else "30 G"
            reading = "default" if r["reading.velocity"] != "exact" else (
                "exact velocity" + (", no limit" if r["reading.torque_limit"] == "unlimited"
                                    else ""))
            runfile = Path(out) / "runs" / f"{r['key']}.npz"
            extra = ""
            if runfile.is_file():
                run = Run.load(runfile)
                rms, tip = vibration(run, robot)
                extra = f" | {rms:.3g} | {tip * 1e6:.1f}"
                if reading == "exact velocity" and cell == "30 G":
                    spectra.append((run, f"{name} {r['controller']}"))
            print(f"| {name} | {cell} | {reading} | {r['controller']} | {r['status']} | "
                  f"{r['rmse_T_mm']:.4f}{extra} |")
    if spectra:
        plot_error_spectrum([s[0] for s in spectra], [s[1] for s in spectra],
                            Path(out) / "spectrum_30g.png")
        print(f"wrote {Path(out) / 'spectrum_30g.png'}")


if __name__ == "__main__":
    raise SystemExit(main())
