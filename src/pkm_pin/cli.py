"""The ``pkm-pin`` command line.

Every subcommand prints an example in its help; user errors print one line on stderr and exit 2.
Heavy imports (matplotlib) happen only inside the command that needs them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .exceptions import PkmError

EPILOG_MAIN = """examples:
  pkm-pin info
  pkm-pin model-error delta --json model_error.json --plot model_error.png
  pkm-pin trajectory --robot delta --cycle pick-place --accel-g 30 --speed 2.65 --json t.json
  pkm-pin trajectory --robot delta --gcode delta_demo.ngc --plot path.png
  pkm-pin simulate delta --controller ff-st-smc --scenario 1 --out run.npz
  pkm-pin reproduce delta --json reproduce.json
  pkm-pin replay run.npz --html replay.html
  pkm-pin plot run_a.npz run_b.npz --out figs
"""

EPILOG_TRAJ = """examples:
  pkm-pin trajectory --robot delta --cycle pick-place --accel-g 30 --speed 2.65 --json t.json
  pkm-pin trajectory --robot delta --cycle adept --accel-g 10 --speed 2 --plot adept.png
  pkm-pin trajectory --robot delta --gcode delta_demo.ngc --json g.json --plot g.png

--gcode takes a path, or the name of a program shipped with pkm_pin (delta_demo.ngc,
spider4_fig7.ngc). Exit status: 0 feasible, 1 infeasible (the verdict says where and why),
2 bad input.
"""


class _UserError(Exception):
    pass


def _cmd_info(args: argparse.Namespace) -> int:
    import numpy as np
    import pinocchio as pin

    from . import __version__
    from .resources import available_robots, robots_dir

    print(f"pkm_pin {__version__}")
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}")
    print(f"robot files: {robots_dir()}")
    for name in available_robots():
        print(f"  {name}: {name}.toml, {name}.urdf, {name}.closures.toml")
    return 0


def _cmd_model_error(args: argparse.Namespace) -> int:
    from .model_error import DEFAULT_ACCELS_G, model_error, workspace_grid

    accels = tuple(args.accel) if args.accel else DEFAULT_ACCELS_G
    grid = workspace_grid(n_xy=3, z_levels=(-0.45,)) if args.quick else None

    def progress(k, n, label):
        if args.verbose:
            print(f"[{k}/{n}] {label}", file=sys.stderr)

    rep = model_error(args.robot, accels_g=accels, grid=grid, progress=progress)
    if not args.quiet:
        print(rep.markdown() if args.markdown else rep.table())
    if args.json:
        rep.write_json(args.json)
        if not args.quiet:
            print(f"wrote {args.json}")
    if args.plot:
        rep.plot(args.plot)
        if not args.quiet:
            print(f"wrote {args.plot}")
    return 0


def _cmd_trajectory(args: argparse.Namespace) -> int:
    from pathlib import Path

    import numpy as np

    from . import load_robot
    from .gcode import MachineLimits, load_gcode, program_path
    from .motion import G0
    from .trajectory import TrajectoryInfeasible, adept_cycle, pick_and_place

    robot = load_robot(args.robot)
    if (args.cycle is None) == (args.gcode is None):
        raise _UserError("give exactly one of --cycle (pick-place, adept) or --gcode FILE")
    if args.gcode is not None:
        path = Path(args.gcode)
        if not path.exists() and program_path(args.gcode).exists():
            path = program_path(args.gcode)
        origin = None if args.origin is None else np.array(args.origin) * 1e-3
        limits = MachineLimits(speed=args.speed, accel=args.accel_g * G0, jerk=args.jerk)
        plan = load_gcode(path, limits, robot=robot, origin=origin,
                          feed_override=args.feed_override)
    elif args.cycle == "pick-place":
        plan = pick_and_place(args.accel_g, args.speed)
    else:
        plan = adept_cycle(args.accel_g, args.speed)
    traj = plan.discretize(args.period, n_cycles=args.cycles)
    try:
        margins = traj.check(robot)
        verdict = {"feasible": True, **margins}
    except TrajectoryInfeasible as exc:
        verdict = {"feasible": False, "t_s": exc.t, "quantity": exc.quantity,
                   "value": exc.value, "limit": exc.limit, "message": str(exc)}
    summ = traj.summary()
    if not args.quiet:
        print(f"{summ['spec'].get('name')}: duration {summ['duration_s']:.4f} s, "
              f"peak acceleration {summ['peak_accel_m_s2']:.3f} m/s^2 "
              f"({summ['peak_accel_g']:.3f} G), peak speed {summ['peak_speed_m_s'] * 1e3:.1f} "
              f"mm/s, path {summ['spec']['path_length_m'] * 1e3:.1f} mm per cycle")
        print("feasible" if verdict["feasible"] else f"INFEASIBLE: {verdict['message']}")
    if args.json:
        traj.write_json(args.json, verdict)
    if args.plot:
        traj.plot(args.plot)
    return 0 if verdict["feasible"] else 1


def _check_output(path) -> None:
    """Fail before the work, not after it, when an output cannot be written."""
    from pathlib import Path

    parent = Path(path).parent
    if not parent.is_dir():
        raise _UserError(f"cannot write {path}: directory {parent} does not exist")


def _robot_is_delta(robot: str) -> None:
    if robot != "delta":
        raise _UserError(f"robot '{robot}': the paper's scenarios exist for: delta")


def _cmd_simulate(args: argparse.Namespace) -> int:
    from .runs import Run  # noqa: F401 (documents the output type)
    from .scenarios import DELTA_SCENARIOS, run_delta
    from .sensors import SensorModel

    _robot_is_delta(args.robot)
    _check_output(args.out)
    if args.scenario not in DELTA_SCENARIOS:
        raise _UserError(f"--scenario {args.scenario}: allowed {sorted(DELTA_SCENARIOS)} "
                         "(the sweep, 4, runs with 'pkm-pin reproduce')")
    sc = DELTA_SCENARIOS[args.scenario]
    sensors = SensorModel(noise_std=args.noise, seed=args.seed)
    from dataclasses import asdict

    run = run_delta(args.controller, sc.accel_g, sc.speed, sc.payload,
                    args.cycles or sc.cycles, sensors, progress=not args.quiet,
                    meta={"scenario": asdict(sc)})
    run.save(args.out)
    m = run.metrics()
    if not args.quiet:
        print(f"scenario {sc.id} ({sc.label}), {args.controller}: RMSE_T {m.rmse_T_mm:.4f} mm, "
              f"RMSE_J {m.rmse_J_deg:.4f} deg, E_tau {m.E_tau:.5g} N m, peak |tau| "
              f"{m.tau_max:.2f} N m, wall {run.wall_time_s:.1f} s")
        print(f"wrote {args.out}")
    if not run.complete:
        print(f"pkm-pin simulate: run incomplete (written, marked so): {run.meta['error']}",
              file=sys.stderr)
        return 1
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .scenarios import reproduce_delta, results_table, write_results_json

    _robot_is_delta(args.robot)
    kw = {"sweep_accels": (2.5, 30.0), "cycles_override": 1} if args.quick else {}
    results = reproduce_delta(scenarios=tuple(args.scenarios), progress=not args.quiet, **kw)
    if not args.quiet:
        print(results_table(results, markdown=args.markdown))
    if args.json:
        write_results_json(results, args.json)
        if not args.quiet:
            print(f"wrote {args.json}")
    return 0 if all(r.complete for r in results) else 1


def _cmd_replay(args: argparse.Namespace) -> int:
    import time

    from .viz import export_html

    _check_output(args.html)
    t0 = time.perf_counter()
    path = export_html(args.run, args.html, fps=args.fps)
    if not args.quiet:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) in "
              f"{time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .plots import plot_rmse_sweep, plot_runs
    from .runs import Run

    out = Path(args.out)
    runs = [Run.load(p) for p in args.runs]
    written = plot_runs(runs, out) if runs else []
    if args.reproduce:
        import matplotlib.pyplot as plt

        p = out / "rmse_sweep.png"
        out.mkdir(parents=True, exist_ok=True)
        plt.close(plot_rmse_sweep(args.reproduce, p))
        written.append(p)
    if not written:
        raise _UserError("nothing to plot: give run files and/or --reproduce JSON")
    if not args.quiet:
        for p in written:
            print(f"wrote {p}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(
        prog="pkm-pin", description="Pinocchio reference plant and simplified model of PKMs.",
        epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="print progress")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    # -q/-v are accepted after the subcommand too (SUPPRESS keeps the global value otherwise).
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                        help="print only errors")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="print progress")
    _add = sub.add_parser

    def add_parser(*a, **k):
        return _add(*a, parents=[common], **k)

    sub.add_parser = add_parser

    p = sub.add_parser("info", help="versions and where the robot files are",
                       epilog="example:\n  pkm-pin info",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser(
        "model-error", help="cross-check the simplified model against the plant",
        description="Torque error of the paper's simplified model (eqs. 42-51) against the "
        "constrained plant, along a point-to-point cycle and over a workspace grid.",
        epilog="example:\n  pkm-pin model-error delta --json me.json --plot me.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help="robot name (see 'pkm-pin info')")
    p.add_argument("--accel", type=float, nargs="+", metavar="G",
                   help="peak accelerations in G (default 2.5 10 20 30)")
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a PNG plot")
    p.add_argument("--quick", action="store_true", help="coarse workspace grid (for tests)")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    p.set_defaults(func=_cmd_model_error)

    p = sub.add_parser(
        "trajectory", help="plan a reference (pick-and-place cycle or G-code) and check it",
        description="Plan a reference trajectory, sample it, check it against the robot "
        "(reach, singularity, joint speed, motor torque) and report its peaks.",
        epilog=EPILOG_TRAJ, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="delta", help="robot name (default delta)")
    p.add_argument("--cycle", choices=["pick-place", "adept"], help="a Delta cycle")
    p.add_argument("--gcode", metavar="FILE", help="a G-code program (.ngc)")
    p.add_argument("--accel-g", type=float, default=2.0,
                   help="peak acceleration [G] (cycles), acceleration limit (G-code)")
    p.add_argument("--speed", type=float, default=2.0,
                   help="peak speed [m/s] (cycles), top/rapid speed (G-code)")
    p.add_argument("--jerk", type=float, default=2000.0, help="jerk limit [m/s^3] (G-code)")
    p.add_argument("--feed-override", type=float, default=1.0,
                   help="factor on programmed feeds (G-code)")
    p.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="program zero in the base frame [mm] (G-code)")
    p.add_argument("--period", type=float, default=1e-3, help="sampling period [s]")
    p.add_argument("--cycles", type=int, default=1, help="number of cycles")
    p.add_argument("--json", metavar="PATH", help="write duration, peaks and verdict as JSON")
    p.add_argument("--plot", metavar="PATH", help="3D path + speed/acceleration PNG")
    p.set_defaults(func=_cmd_trajectory)

    p = sub.add_parser(
        "simulate", help="one closed-loop run of a paper scenario, written as a run file",
        description="Closed loop on the constrained plant: controller at 1 kHz, ZOH torque, "
        "encoder model, 23 N m saturation, friction and payload the controller does not know.",
        epilog="example:\n  pkm-pin simulate delta --controller ff-st-smc --scenario 1 "
        "--out run.npz\n\nExit status: 0 complete, 1 plant diverged (the file is written, "
        "marked incomplete), 2 bad input.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help="robot name (delta)")
    p.add_argument("--controller", default="ff-st-smc",
                   choices=["pidff", "ct-st-smc", "ff-st-smc"])
    p.add_argument("--scenario", type=int, default=1, help="1, 2 or 3 (paper Tables VII-IX)")
    p.add_argument("--cycles", type=int, help="override the scenario's number of cycles")
    p.add_argument("--noise", type=float, default=0.0, help="encoder noise std [rad]")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise")
    p.add_argument("--out", required=True, metavar="RUN.npz", help="the run file to write")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "reproduce", help="all the paper's Delta scenarios, simulated beside its tables",
        epilog="example:\n  pkm-pin reproduce delta --json reproduce.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help="robot name (delta)")
    p.add_argument("--scenarios", type=int, nargs="+", default=[1, 2, 3, 4])
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    p.add_argument("--quick", action="store_true", help="1 cycle each, 2-point sweep (tests)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser(
        "replay", help="a run file as one self-contained offline HTML (meshcat)",
        epilog="example:\n  pkm-pin simulate delta --scenario 3 --out run.npz && "
        "pkm-pin replay run.npz --html r.html",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", help="run file (.npz) written by 'pkm-pin simulate'")
    p.add_argument("--html", required=True, metavar="OUT.html")
    p.add_argument("--fps", type=float, default=30.0, help="display rate of the animation")
    p.set_defaults(func=_cmd_replay)

    p = sub.add_parser(
        "plot", help="tracking errors and torques of runs; RMSE against acceleration",
        epilog="examples:\n  pkm-pin plot pidff.npz ffstsmc.npz --out figs\n"
        "  pkm-pin plot --reproduce reproduce.json --out figs",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", help="run files, overlaid")
    p.add_argument("--reproduce", metavar="JSON", help="'pkm-pin reproduce --json' output")
    p.add_argument("--out", required=True, metavar="DIR")
    p.set_defaults(func=_cmd_plot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pkm-pin``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    # Options given before or after the subcommand both count.
    args.quiet = getattr(args, "quiet", False)
    args.verbose = getattr(args, "verbose", False)
    try:
        return int(args.func(args) or 0)
    except (PkmError, _UserError, OSError) as exc:
        print(f"pkm-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
