"""The ``pkm-pin`` command line.

Every subcommand prints an example in its help; user errors print one line on stderr and exit 2.
Heavy imports (matplotlib, meshcat, tqdm) happen only inside the command that needs them. The
choices of robots and controllers come from the registries.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from ..exceptions import PkmError

EPILOG_MAIN = """examples:
  pkm-pin info
  pkm-pin model-error delta --json model_error.json --plot model_error.png
  pkm-pin trajectory --robot delta --cycle pick-place --accel-g 30 --speed 2.65 --json t.json
  pkm-pin trajectory --robot delta --gcode delta_demo.ngc --plot path.png
  pkm-pin simulate delta --controller ff-st-smc --scenario 1 --out run.npz
  pkm-pin reproduce delta --json reproduce.json
  pkm-pin workspace spider4 --json ws.json --plot ws.png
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
_TOOL_TABLE_HELP = ("a LinuxCNC tool table ('T1 P1 D6 Z+20 ;remark'): the radii of G41/G42 "
                    "and the lengths of G43")


class _UserError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """argparse with the project's error format: one line on stderr, exit status 2."""

    def error(self, message: str):
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def _progress_factory(args: argparse.Namespace):
    """A ``progress(label)`` factory of tqdm bars on stderr (silent off a terminal, or -q)."""
    if args.quiet:
        return None
    from tqdm import tqdm

    def factory(label: str):
        bar = None

        def progress(done: int, total: int) -> None:
            nonlocal bar
            if bar is None:
                bar = tqdm(total=total, desc=label, unit="step", file=sys.stderr, leave=False,
                           mininterval=0.5, disable=None)  # None: silent off a terminal
            bar.update(done - bar.n)
            if done == total:
                bar.close()

        return progress

    return factory


def _cmd_info(args: argparse.Namespace) -> int:
    import numpy as np
    import pinocchio as pin

    from .._version import __version__
    from ..control.registry import CONTROLLERS
    from ..control.sensors import VELOCITY_ESTIMATORS
    from ..description.resources import ROBOT_FILES, available_robots, search_path
    from ..dynamics.integrators import INTEGRATORS

    print(f"pkm_pin {__version__}")
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}")
    print("robot search path: " + ", ".join(str(p) for p in search_path()))
    for name in available_robots():
        print(f"  {name}: " + ", ".join(f"{name}{suf}" for suf in ROBOT_FILES.values()))
    print("controllers: " + ", ".join(CONTROLLERS.names()))
    print("integrators: " + ", ".join(INTEGRATORS.names()))
    print("velocity estimators: " + ", ".join(VELOCITY_ESTIMATORS.names()))
    return 0


def _cmd_check(args: argparse.Namespace) -> int:
    import json

    from ..io import atomic_write_text
    from ..models.structure import analyse
    from ..robot import load_closed_loop

    if not 0 <= args.swing <= 60:
        raise _UserError(f"--swing {args.swing}: allowed 0 to 60 s")
    if not 1e-6 <= args.swing_step <= 1e-2:
        raise _UserError(f"--swing-step {args.swing_step}: allowed 1e-6 to 1e-2 s")
    if args.swing / args.swing_step > 2e6:
        raise _UserError(f"--swing {args.swing} --swing-step {args.swing_step}: more than "
                         "2e6 steps")
    _check_outputs({"--json": None if args.json == "-" else args.json, "--replay": args.replay},
                   {"FILE": args.file, "--closures": args.closures})
    robot = load_closed_loop(args.file, args.closures)
    rep = analyse(robot, swing_s=args.swing, swing_step=args.swing_step)
    if args.replay:
        import pinocchio as pin

        from ..models.structure import free_swing
        from .viz_closed_loop import export_closed_loop_html

        if not rep.assembled or rep.swing_error or args.swing <= 0:
            raise _UserError(f"--replay {args.replay}: no swing to replay ("
                             + (rep.assembly_error or rep.swing_error or "--swing 0") + ")")
        neutral = pin.neutral(robot.mechanism.model)
        q0 = robot.kin.assemble(neutral[robot.mechanism.idx_q_act], q_start=neutral)
        t, q, _v, _d = free_swing(robot, q0, args.swing, args.swing_step)
        export_closed_loop_html(robot, t, q, args.replay)
        if not args.quiet:
            print(f"wrote {args.replay}")
    if args.json:
        text = json.dumps(rep.to_dict(), indent=2, sort_keys=True) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            atomic_write_text(args.json, text)
            if not args.quiet:
                print(f"wrote {args.json}")
    if not args.json or (args.json != "-" and not args.quiet):
        print(rep.format_text())
    return 0


def _cmd_model_error(args: argparse.Namespace) -> int:
    from ..robot import robot_setup
    from ..studies.model_error import model_error

    _check_outputs({"--json": args.json, "--plot": args.plot}, {})
    accels = tuple(args.accel) if args.accel else None
    grid = robot_setup(args.robot).workspace_grid((3, 3, 1)) if args.quick else None

    def progress(k, n, label):
        print(f"[{k}/{n}] {label}", file=sys.stderr)

    # -v: a line per case; -q: nothing; else a bar on a terminal.
    rep = model_error(args.robot, accels_g=accels, grid=grid,
                      progress=progress if args.verbose else not args.quiet and "auto")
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

    from ..exceptions import TrajectoryInfeasible
    from ..reference.gcode import MachineLimits, load_gcode, program_path
    from ..reference.motion import G0
    from ..reference.trajectory import adept_cycle, pick_and_place
    from ..robot import load_robot

    if (args.cycle is None) == (args.gcode is None):
        raise _UserError("give exactly one of --cycle (pick-place, adept) or --gcode FILE")
    if args.tool_table is not None and args.gcode is None:
        raise _UserError("--tool-table goes with --gcode")
    program = None
    if args.gcode is not None:
        program = Path(args.gcode)
        if not program.exists():
            program = program_path(args.gcode)
    _check_outputs({"--json": args.json, "--plot": args.plot}, {"--gcode": program})
    robot = load_robot(args.robot)
    setup = robot.require_setup("pkm-pin trajectory")
    lim = MachineLimits.from_setup(setup)
    speed = lim.speed if args.speed is None else args.speed
    accel = lim.accel if args.accel_g is None else args.accel_g * G0
    if args.gcode is not None:
        path = program
        origin = None if args.origin is None else np.array(args.origin) * 1e-3
        limits = MachineLimits(speed=speed, accel=accel,
                               jerk=lim.jerk if args.jerk is None else args.jerk)
        plan = load_gcode(path, limits, robot=robot, origin=origin,
                          feed_override=args.feed_override, machine=args.machine,
                          **_tool_table_arg(args))
        if not args.quiet:
            for w in plan.warnings:  # what --machine fresh assumed
                print(f"warning: {path}:{w['line']}: {w['message']}")
    elif args.time_optimal:  # only the path matters: any feasible timing carries it
        plan = (pick_and_place if args.cycle == "pick-place" else adept_cycle)(1.0, 0.3, setup)
    elif args.cycle == "pick-place":
        plan = pick_and_place(accel / G0, speed, setup)
    else:
        plan = adept_cycle(accel / G0, speed, setup)
    retime = None
    if args.time_optimal:  # the robot was loaded without friction: the plant's ID is exact
        plan, retime = plan.retime_time_optimal(
            robot, torque_limit=args.torque_limit, model=args.model,
            speed=10.0 if args.speed is None else args.speed,
            accel=100 * G0 if args.accel_g is None else args.accel_g * G0)
    traj = plan.discretize(args.period, n_cycles=args.cycles)
    try:
        # The check's torque is the simplified model's: with --model plant the retiming has
        # verified the plant's torque instead.
        margins = traj.check(robot, torque_limit=np.inf if args.model == "plant"
                             else args.torque_limit)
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
    extra = None
    if retime is not None:
        pk = retime.peaks
        picks = len(setup.picks) if args.cycle == "pick-place" else None
        extra = {"cycle_time_s": retime.duration, "model": retime.model,
                 "picks_per_min": None if picks is None else 60.0 * picks / retime.duration,
                 "peak_fraction_of_limit": {k: pk[k] for k in ("torque", "joint_speed",
                                                               "speed", "accel")},
                 "peak_torque_per_joint_nm": pk["torque_per_joint_nm"],
                 "torque_limit_nm": retime.limits.torque, "peak_jerk_m_s3": pk["jerk_m_s3"]}
        if not args.quiet:
            print(f"time-optimal ({retime.model} model): cycle {retime.duration:.4f} s"
                  + ("" if picks is None else f", {extra['picks_per_min']:.1f} picks/min")
                  + ", peak torque per joint " + ", ".join(
                      f"{x:.2f}" for x in pk["torque_per_joint_nm"])
                  + f" N m (limit {retime.limits.torque:g})")
    if args.json:
        traj.write_json(args.json, verdict if extra is None else {**verdict, "time_optimal": extra})
    if args.plot:
        if retime is None:
            traj.plot(args.plot)
        else:
            from ..reference.retiming import active_constraints
            from .plots import plot_trajectory

            plot_trajectory(traj, args.plot,
                            active_constraints(traj, robot, retime.limits, retime.model))
    return 0 if verdict["feasible"] else 1


def _check_output(path, inputs=()) -> None:
    """Fail before the work, not after it, when an output cannot be written or would overwrite
    one of the command's inputs (see :func:`_check_outputs`)."""
    _check_outputs({"output": path}, {"input": list(inputs)})


def _robot_inputs() -> list:
    """The files of every robot on the search path: a command reads its robot's (replay and
    plot the one a run file names), and no output may replace any of them."""
    from ..description.resources import ROBOT_FILES, available_robots, robot_file

    return [robot_file(name, kind) for name in available_robots() for kind in ROBOT_FILES]


def _check_outputs(outputs: dict, inputs: dict) -> None:
    """One check for every command (pkm_pin.io.check_outputs), before its work: each output
    (option -> path or None) can be written and is neither an input (label -> path or list of
    paths), nor a robot file, nor another output."""
    from ..io import check_outputs

    ins = [(label, p) for label, v in inputs.items()
           for p in (v if isinstance(v, list | tuple) else [v])]
    ins += [("robot file", p) for p in _robot_inputs()]
    check_outputs(outputs.items(), ins)


def _load_results(path):
    """The rows of a 'pkm-pin reproduce --json' file, or a one-line error naming it."""
    import json
    from pathlib import Path

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise _UserError(f"{path}: cannot be read ({exc.strerror})") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _UserError(f"{path}: not a JSON file of 'pkm-pin reproduce --json' ({exc})") \
            from None
    rows = data.get("results") if isinstance(data, dict) else None
    keys = ("scenario", "controller", "rmse_T_mm", "rmse_J_deg")
    if not isinstance(rows, list) or not all(
            isinstance(r, dict) and all(k in r for k in keys)
            and isinstance(r["scenario"], int | str) and isinstance(r["controller"], str)
            and all(isinstance(r[k], int | float) for k in keys[2:]) for r in rows):
        raise _UserError(f"{path}: not the output of 'pkm-pin reproduce --json' (needs "
                         f"'results': a list of objects with {list(keys)})")
    return rows


def _import_paths_ready(names) -> None:
    """Controllers named by import path are the user's modules: the current directory is on
    the search path as with ``python -m`` (and reaches local Dask workers with sys.path)."""
    import os

    from ..control.imported import is_import_path

    if any(is_import_path(n) for n in names) and os.getcwd() not in sys.path and \
            "" not in sys.path:
        sys.path.insert(0, os.getcwd())


def _gain_value(text: str, where: str):
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise _UserError(f"{where}: expected NAME=NUMBER or NAME=N1,N2,... (one per joint)") \
            from None
    return vals[0] if len(vals) == 1 else vals


def _gains_arg(args: argparse.Namespace, controllers: list[str]) -> dict[str, dict]:
    """--gains FILE (TOML: NAME = number or [numbers], or a table per controller) and
    --gain NAME=VALUE: controller -> its gains (an import path's keyword arguments, or a
    registered controller's replacements of the setup's). Flat gains go to the one controller
    named by import path (or, in simulate, the controller)."""
    from ..control.imported import check_gains, is_import_path
    from ..description.quantities import read_toml

    out: dict[str, dict] = {}
    flat: dict = {}
    if getattr(args, "gains", None):
        data = read_toml(args.gains)
        for k, v in data.items():
            if isinstance(v, dict):
                if k not in controllers:
                    raise _UserError(f"{args.gains}: table [{k}] names no controller given "
                                     f"({controllers})")
                out[k] = check_gains(k, v, args.gains, key=k)
            else:
                flat[k] = v
    for item in getattr(args, "gain", None) or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip().isidentifier():
            raise _UserError(f"--gain {item!r}: expected NAME=NUMBER or NAME=N1,N2,...")
        flat[name.strip()] = _gain_value(value, f"--gain {item!r}")
    if flat:
        targets = controllers if len(controllers) == 1 else [
            c for c in controllers if is_import_path(c)]
        if len(targets) != 1:
            raise _UserError(f"gains without a controller table apply to one controller named "
                             f"by import path; given {controllers}: put them in a table "
                             "[\"module:Class\"] of --gains")
        out[targets[0]] = {**out.get(targets[0], {}),
                           **check_gains(targets[0], flat, getattr(args, "gains", None))}
    return out


def _reading_arg(items: list[str] | None):
    """--reading key=value[,key=value] (repeatable) as a Reading, each value checked against
    the field's levels (one line naming the field, the value and the allowed ones)."""
    from ..sim.reading import LEVELS, Reading

    fields = list(Reading.__dataclass_fields__)
    given: dict = {}
    for item in items or []:
        for part in item.split(","):
            key, sep, text = part.partition("=")
            key, text = key.strip(), text.strip()
            if not sep or key not in fields:
                raise _UserError(f"--reading {part!r}: expected FIELD=VALUE, fields {fields}")
            if key in LEVELS:
                match = [lv for lv in LEVELS[key] if str(lv).lower() == text.lower()]
                if not match:
                    raise _UserError(f"--reading {key}={text}: allowed "
                                     f"{[str(lv) for lv in LEVELS[key]]}")
                given[key] = match[0]
            else:
                try:
                    given[key] = int(text) if key == "noise_seed" else float(text)
                except ValueError:
                    given[key] = text
    try:
        return Reading(**given)
    except PkmError as exc:
        raise _UserError(f"--reading: {exc}") from None


def _simulate_run(args: argparse.Namespace, setup, progress):
    """The run of ``pkm-pin simulate`` and what it ran: a scenario, a G-code program or a
    cycle of the setup, under --reading, with the controller's --gains."""
    from dataclasses import asdict, replace

    import numpy as np

    from ..control.sensors import SensorModel
    from ..reference.gcode import MachineLimits, load_gcode, program_path
    from ..reference.trajectory import adept_cycle
    from ..robot import load_robot
    from ..studies.scenarios import get_scenario, run_case, run_reference, run_scenario

    _import_paths_ready([args.controller])
    reading = _reading_arg(args.reading)
    gains = _gains_arg(args, [args.controller]).get(args.controller)
    sensors = None
    if args.noise is not None or args.seed is not None:
        sensors = SensorModel.from_setup(setup, noise_std=args.noise or 0.0, seed=args.seed or 0,
                                         velocity_estimator=reading.velocity)
    kinds = [k for k in ("scenario", "gcode", "cycle") if getattr(args, k) is not None]
    if len(kinds) > 1:
        raise _UserError(f"give one of --scenario, --gcode, --cycle (given {kinds})")
    if args.cycle is None:
        for opt in ("accel_g", "speed", "payload"):
            if getattr(args, opt) is not None and not (args.gcode and opt == "payload"):
                raise _UserError(f"--{opt.replace('_', '-')} goes with --cycle")
    if args.payload is not None:  # the robot's limits.payload_max, named as the option
        setup.check_payload(args.payload, "--payload")
    if args.gcode is None and (args.origin is not None or args.work_offset
                               or args.feed_override != 1.0 or args.tool_table is not None
                               or args.machine is not None):
        raise _UserError("--origin, --work-offset, --feed-override, --tool-table and --machine "
                         "go with --gcode")
    kw = {"sensors": sensors, "progress": progress, "reading": reading, "gains": gains}
    if args.gcode is not None:
        path = Path(args.gcode)
        if not path.exists():
            path = program_path(args.gcode)
        robot = load_robot(args.robot)
        plan = load_gcode(path, MachineLimits.from_setup(setup), robot=robot,
                          origin=None if args.origin is None else np.array(args.origin) * 1e-3,
                          work_offsets=_parse_work_offsets(args.work_offset),
                          feed_override=args.feed_override, machine=args.machine,
                          **_tool_table_arg(args))
        if not args.quiet:
            for w in plan.warnings:  # what --machine fresh assumed
                print(f"warning: {path}:{w['line']}: {w['message']}")
        traj = plan.discretize(setup.control_period, robot, n_cycles=args.cycles or 1)
        traj.check(robot, torque_limit=np.inf)
        what = {"gcode": str(path), "origin_mm": args.origin,
                "work_offsets_mm": args.work_offset or [], "feed_override": args.feed_override,
                "machine": args.machine, "payload_kg": args.payload or 0.0,
                "cycles": args.cycles or 1}
        run = run_reference(args.robot, args.controller, traj, payload=args.payload or 0.0,
                            scenario=what, **kw)
        return run, f"{path.name} x{args.feed_override:g} feed", what
    if args.cycle is not None:
        if args.accel_g is None or args.speed is None:
            raise _UserError(f"--cycle {args.cycle} needs --accel-g G and --speed M/S")
        payload = 0.0 if args.payload is None else args.payload
        label = (f"{args.cycle} cycle at {args.accel_g:g} G, {args.speed * 1e3:.0f} mm/s, "
                 f"payload {payload * 1e3:.0f} g")
        if args.cycle == "pick-place":
            run = run_case(args.robot, args.controller, args.accel_g, args.speed, payload,
                           args.cycles or 1, **kw)
        else:
            robot = load_robot(args.robot)
            traj = adept_cycle(args.accel_g, args.speed, setup).discretize(
                setup.control_period, robot, n_cycles=args.cycles or 1)
            traj.check(robot, torque_limit=np.inf)
            run = run_reference(args.robot, args.controller, traj, payload=payload, **kw)
        what = {"cycle": args.cycle, "accel_g": args.accel_g, "speed": args.speed,
                "payload_kg": payload, "cycles": args.cycles or 1}
        run.meta = replace(run.meta, scenario=what)
        return run, label, what
    sc = get_scenario(setup, 1 if args.scenario is None else args.scenario)
    run = run_scenario(args.robot, sc.id, args.controller, cycles=args.cycles, **kw)
    n = int(run.meta.trajectory.get("n_cycles", sc.cycles))
    return run, f"scenario {sc.id} ({replace(sc, cycles=n).label})", asdict(sc)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..robot import robot_setup

    _check_outputs({"--out": args.out}, {})
    setup = robot_setup(args.robot)
    factory = _progress_factory(args)
    run, label, _ = _simulate_run(args, setup,
                                  None if factory is None else factory(args.controller))
    run.save(args.out)
    m = run.metrics()
    if not args.quiet:
        print(f"{label}, {args.controller}: RMSE_T {m.rmse_T_mm:.4f} mm, "
              f"RMSE_J {m.rmse_J_deg:.4f} deg, E_tau {m.E_tau:.5g} N m, peak |tau| "
              f"{m.tau_max:.2f} N m, wall {run.wall_time_s:.1f} s")
        print(f"wrote {args.out}")
    if not run.complete:
        print(f"pkm-pin simulate: run incomplete (written, marked so): {run.meta.error}",
              file=sys.stderr)
        return 1
    return 0


def _case_bar(args: argparse.Namespace, desc: str):
    """An ``on_done(done, total, row)`` that draws a tqdm bar of cases with its ETA (stderr;
    silent off a terminal or with -q)."""
    if args.quiet:
        return None, lambda: None
    from tqdm import tqdm

    state = {"bar": None}

    def on_done(done: int, total: int, row: dict) -> None:
        if state["bar"] is None:
            state["bar"] = tqdm(total=total, desc=desc, unit="case", file=sys.stderr,
                                mininterval=0.5, disable=None, smoothing=0.05)
        state["bar"].update(done - state["bar"].n)

    def close() -> None:
        if state["bar"] is not None:
            state["bar"].close()

    return on_done, close


def _workers(args: argparse.Namespace) -> int:
    from ..studies.executor import default_workers

    w = default_workers() if args.workers is None else args.workers
    if w < 0 or w > 1024:
        raise _UserError(f"--workers {w}: must be in 0..1024 (0: in this process)")
    return w


def _run_study_cases(args, cases, cache, desc):
    from ..studies.executor import run_cases

    on_done, close = _case_bar(args, desc)
    try:
        return run_cases(cases, cache=cache, workers=_workers(args), scheduler=args.scheduler,
                         keep_runs=getattr(args, "keep_runs", False), on_done=on_done,
                         progress=None)  # the bar is on_done's (and -q silences it)
    finally:
        close()


def _reproduce_controllers(args: argparse.Namespace):
    """reproduce's --controllers, checked (a registered name, or an importable module:Class),
    and their --gains (None, None: the setup's)."""
    from ..control.imported import is_import_path, load_controller_class
    from ..control.registry import CONTROLLERS

    if args.controllers is None:
        if args.gains or args.gain:
            raise _UserError("--gains and --gain go with --controllers")
        return None, None
    _import_paths_ready(args.controllers)
    for c in args.controllers:
        if is_import_path(c):
            load_controller_class(c)
        else:
            CONTROLLERS.get(c)
    return list(dict.fromkeys(args.controllers)), _gains_arg(args, args.controllers)


def _with_controllers(cases, controllers, gains):
    """A study's cases with --controllers instead of its own (each point once per controller)."""
    from dataclasses import replace

    if controllers is None:
        return cases
    out, seen = [], set()
    for c in cases:
        for ctl in controllers:
            new = replace(c, controller=ctl, gains=(gains or {}).get(ctl))
            key = repr(new)
            if key not in seen:
                seen.add(key)
                out.append(new)
    return out


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..studies.executor import CaseCache
    from ..studies.reproduce import default_cases, results_of, robustness_studies
    from ..studies.scenarios import results_table, write_results_json

    _check_outputs({"--json": args.json, "--figure": args.figure}, {})
    kw = {"sweep_accels": (2.5, 30.0), "cycles_override": 1} if args.quick else {}
    studies = [] if args.default_only or args.quick else robustness_studies(args.robot)
    cache = None if args.out is None and not studies else CaseCache(
        Path(args.out or f"pkm-pin-{args.robot}-studies"))
    ctls, gains = _reproduce_controllers(args)
    cases = default_cases(args.robot, scenarios=None if args.scenarios is None
                          else tuple(args.scenarios), controllers=ctls, gains=gains, **kw)
    rows = _run_study_cases(args, cases, cache, "default reading")
    results = results_of(rows, args.robot)
    if not args.quiet and args.markdown:
        print(results_table(results, markdown=True))
    if args.json:
        write_results_json(results, args.json)
        if not args.quiet:
            print(f"wrote {args.json}")
    ok = all(r.complete for r in results)
    summary, all_rows = None, list(rows)
    if studies:
        from ..studies.robustness import oat_table, robustness_table, summarize
        from ..studies.study import write_table

        st_rows_all = []
        for st in studies:
            cases = [c for c in st.cases if args.scenarios is None or c.scenario in args.scenarios]
            cases = _with_controllers(cases, ctls, gains)
            st_rows = _run_study_cases(args, cases, cache, st.name)
            write_table(st_rows, cache.root / f"{st.name}.parquet")
            st_rows_all += st_rows
        all_rows += st_rows_all
        summary = summarize(st_rows_all)
        n_read = len({tuple(sorted(r.items())) for st in studies for r in
                      (x.to_dict() for x in st.readings)})
        if not args.quiet and args.markdown:
            print(f"\nRobustness over {n_read} readings of the unstated settings "
                  f"({len(st_rows_all)} runs: {', '.join(st.name for st in studies)}; tables in "
                  f"{cache.root}):")
            print(robustness_table(summary, markdown=True))
            print("\nOne factor at a time (improvement of FF-ST-SMC on PIDFF in RMSE_T; ⇄: the "
                  "ranking flips):")
            print(oat_table(summary, markdown=True))
        elif not args.quiet:
            print(f"{len(st_rows_all)} runs over {n_read} readings "
                  f"({', '.join(st.name for st in studies)})")
    if not args.quiet and not args.markdown:
        _print_reproduce_summary(args.robot, results, summary, all_rows, cache)
    if studies:
        from .plots import plot_robustness

        fig_path = args.figure or cache.root / "robustness.png"
        plot_robustness(summary, fig_path)
        if not args.quiet:
            print(f"wrote {fig_path}")
    return 0 if ok else 1


def _print_reproduce_summary(robot, results, summary, rows, cache) -> None:
    """The claims at a glance (100 columns), the failed cases named with their reasons, and
    where the full tables are (``DIR/reproduce-ROBOT.md``, written here)."""
    from ..io import atomic_write_text
    from ..studies.summary import claims_table, failed_cases, full_tables

    print(claims_table(robot, results, summary))
    failed = failed_cases(rows)
    if failed:
        print(f"{len(failed)} failed case(s), not counted above:")
        print("\n".join(failed))
    if cache is not None:
        cache.root.mkdir(parents=True, exist_ok=True)
        path = atomic_write_text(cache.root / f"reproduce-{robot}.md",
                                 full_tables(robot, results, summary, rows))
        print(f"full tables: {path}")
    else:
        print("full tables: --markdown, or --out DIR to write them to DIR/reproduce-"
              f"{robot}.md")


def _controller_arguments(p, names: list[str]) -> None:
    """--controller (a registered name or an import path) and its --gains / --gain."""
    p.add_argument("--controller", default="ff-st-smc", metavar="NAME",
                   help=f"{', '.join(names)}, or your own as module:Class (docs/controllers.md; "
                   "default ff-st-smc)")
    _gain_arguments(p)


def _gain_arguments(p) -> None:
    p.add_argument("--gains", metavar="FILE.toml",
                   help="gains as NAME = number or [numbers] (a table per controller with "
                   "several): a module:Class's keyword arguments, or replacements of a "
                   "registered controller's setup gains")
    p.add_argument("--gain", action="append", metavar="NAME=VALUE",
                   help="one gain (repeatable), as --gains")


def _controllers_arguments(p) -> None:
    """reproduce's --controllers (registered names or import paths) and their gains."""
    p.add_argument("--controllers", nargs="+", metavar="NAME",
                   help="controllers instead of the setup's (registered names, or module:Class)")
    _gain_arguments(p)


def _execution_arguments(p) -> None:
    """--workers and --scheduler (of a parser or a mutually exclusive group)."""
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core; "
                   "0: in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, "
                   "tcp://HOST:PORT")


def _cmd_study(args: argparse.Namespace) -> int:
    import time

    from ..studies.executor import CaseCache, case_keys
    from ..studies.study import load_study, write_table

    if args.allow_import:
        _import_paths_ready(["module:Class"])  # the study names them: cwd on the path
    st = load_study(args.file, allow_imports=args.allow_import)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise _UserError(f"--out {out}: not a directory")
    cache = CaseCache(out)
    if args.dry_run:
        keys = case_keys(st.cases)
        missing = [c for c, k in zip(st.cases, keys, strict=True) if cache.get(k, c) is None]
        # Identical cases (one key) run once: the estimate and the count take each key once.
        distinct = list({k: c for c, k in zip(st.cases, keys, strict=True)
                         if cache.get(k, c) is None}.values())
        est = _estimate(st, distinct, _workers(args) if args.scheduler is None else None)
        n_shared = len(missing) - len(distinct)
        shared = f" ({n_shared} more identical to one of them)" if n_shared else ""
        print(f"{st.name}: {len(st.cases)} cases ({len(st.readings)} readings), "
              f"{len(st.cases) - len(missing)} cached, {len(distinct)} to run{shared}; estimate "
              f"{est['cpu_s']:.0f} s of one core"
              + (f", about {est['wall_s']:.0f} s on {est['workers']} workers"
                 if est["workers"] else ""))
        return 0
    table = out / f"{st.name}.parquet"
    # load_study allows plain names only; the table is checked to stay in --out all the same.
    if table.parent.resolve() != out.resolve():
        raise _UserError(f"study name {st.name!r}: the table would be written outside --out")
    out.mkdir(parents=True, exist_ok=True)
    keys = case_keys(st.cases)
    n_cached = sum(cache.get(k, c) is not None
                   for c, k in zip(st.cases, keys, strict=True))
    # Identical cases (one key) run once: the others share its row, they are not computed.
    n_distinct = len({k for c, k in zip(st.cases, keys, strict=True) if cache.get(k, c) is None})
    t0 = time.perf_counter()
    try:
        rows = _run_study_cases(args, st.cases, cache, st.name)
    except KeyboardInterrupt:
        done = sum(cache.get(k, c) is not None
                   for c, k in zip(st.cases, case_keys(st.cases), strict=True))
        print(f"pkm-pin study: interrupted: {done} of {len(st.cases)} cases are kept in "
              f"{cache.cases}; run the same command again to compute the rest", file=sys.stderr)
        return 130
    paths = write_table(rows, table, csv=args.csv)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "incomplete", "error",
                                                                "lost")}
    if not args.quiet:
        n_shared = len(rows) - n_cached - n_distinct
        shared = f", {n_shared} identical to a computed one" if n_shared else ""
        print(f"{st.name}: {len(rows)} cases ({n_distinct} computed{shared}, {n_cached} from "
              f"the cache) in {time.perf_counter() - t0:.1f} s: "
              + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
              + f"; wrote {', '.join(str(p) for p in paths)}")
        for r in rows:
            if r["status"] in ("error", "lost"):
                print(f"  {r['label']} {r['controller']} [{r['key']}]: {r['error']}",
                      file=sys.stderr)
        _print_sensitivity(st, rows)
    return 0 if counts["ok"] == len(rows) else 1


def _print_sensitivity(st, rows) -> None:
    """A sampled design's summary: which factors the who-wins verdict is most sensitive to."""
    from ..studies.designs import SAMPLED, sensitivity, sensitivity_text

    if st.design not in SAMPLED:
        return
    sens = sensitivity(rows, st.design_factors)
    if sens:
        print("Global sensitivity of the verdict (improvement of ff-st-smc in RMSE_T; SALib "
              "delta, S1):")
        print(sensitivity_text(sens))


def _estimate(st, cases, workers: int | None) -> dict:
    """Time of the missing cases: their samples (one plan per distinct reference) times the
    cost per sample measured on a short run here."""
    import time

    from ..studies.study import CaseSpec, run_case_spec

    if not cases:
        return {"cpu_s": 0.0, "wall_s": 0.0, "workers": workers}
    from ..description.setup import Scenario
    from ..robot import load_robot, robot_setup
    from ..studies.scenarios import scenario_plan

    setup = robot_setup(st.robot)
    robot = load_robot(st.robot)
    durations: dict[tuple, float] = {}
    samples = 0.0
    for c in cases:
        cycle = c.reading["cycle"]
        if c.accel_g is not None:
            sc = Scenario(id=0, payload=c.payload_kg, cycles=c.cycles, table="",
                          accel_g=c.accel_g, speed=c.speed_m_s)
        else:
            sc = setup.scenarios[c.scenario]
        k = (c.scenario, c.accel_g, cycle)
        if k not in durations:
            try:
                durations[k] = scenario_plan(robot, setup, sc, cycle).duration
            except Exception:  # a failing case costs its set-up only
                durations[k] = 0.0
        samples += durations[k] * (c.cycles or sc.cycles) / setup.control_period
    # Calibrate: the first case on a short reference (its set-up plus 1 cycle).
    first = cases[0]
    probe = CaseSpec(**{**first.to_dict(), "cycles": 1})
    t0 = time.perf_counter()
    row = run_case_spec(probe)
    per = (time.perf_counter() - t0) / max(row.get("duration_s") or 1e-3, 1e-3) \
        * setup.control_period
    cpu = samples * per
    return {"cpu_s": cpu, "wall_s": None if workers is None else cpu / max(workers, 1) + 3.0,
            "workers": workers}


def _cmd_workspace(args: argparse.Namespace) -> int:
    import numpy as np

    from ..robot import load_robot
    from ..studies.scenarios import get_scenario, scenario_plan
    from ..studies.workspace import analyse_workspace

    _check_outputs({"--json": args.json, "--plot": args.plot}, {})
    robot = load_robot(args.robot)
    setup = robot.require_setup("pkm-pin workspace")
    path = None
    if setup.scenarios:
        sc = get_scenario(setup, min(setup.scenarios) if args.scenario is None else args.scenario)
        plan = scenario_plan(robot, setup, sc)
        path = plan.sample_many(np.linspace(0.0, plan.duration, 4000))[0]
    rep = analyse_workspace(robot, counts=tuple(args.counts), bound=args.bound, path_points=path)
    s = rep.summary()
    if not args.quiet:
        def mm(v):
            return "none" if v is None else "(" + ", ".join(f"{x * 1e3:.0f}" for x in v) + ") mm"

        print(f"{robot.name}: {100 * s['reachable_fraction']:.1f} % of the grid reachable, "
              f"cond(A) from {s['cond_A']['min']:.3f} (median {s['cond_A']['median']:.3f}), "
              f"parallel measure >= {s['parallel_measure_min']:.3f}")
        print(f"largest box with cond(A) <= {rep.bound:g}: {mm(s['box_low'])} to "
              f"{mm(s['box_high'])}")
        if path is not None:
            print(f"scenario path: {mm(s['path_low'])} to {mm(s['path_high'])}: "
                  + ("inside the box" if s["path_fits"] else "NOT inside the box")
                  + ("" if not s["offsets"] else
                     f"; it stays inside for shifts from {mm(s['offsets']['shift_low_m'])} to "
                     f"{mm(s['offsets']['shift_high_m'])}"))
    if args.json:
        rep.write_json(args.json)
    if args.plot:
        rep.plot(args.plot)
    return 0


def _parse_work_offsets(items: list[str] | None) -> dict:
    """``G55=X,Y,Z`` (mm) items as {"G55": [x, y, z] m}."""
    out = {}
    for item in items or []:
        name, sep, vals = item.partition("=")
        try:
            xyz = [float(v) * 1e-3 for v in vals.split(",")]
        except ValueError:
            xyz = []
        if not sep or len(xyz) != 3:
            raise _UserError(f"--work-offset {item!r}: expected G55=X,Y,Z (mm)")
        out[name.strip()] = xyz
    return out


def _tool_table_arg(args: argparse.Namespace) -> dict:
    """``--tool-table FILE`` as the ``tool_table`` setting (LinuxCNC's format, lengths in
    ``--tool-table-units``, mm by default); {} without it. A bad line is a located error
    (file:line:column)."""
    if getattr(args, "tool_table", None) is None:
        return {}
    from ..reference.gcode import INCH, read_tool_table

    units = INCH if getattr(args, "tool_table_units", "mm") == "inch" else 1e-3
    return {"tool_table": read_tool_table(args.tool_table, units)}


def _cmd_gcode(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    import numpy as np

    from ..exceptions import GCodeError, NoMotionError
    from ..io import atomic_write_text
    from ..reference.gcode import MachineLimits, load_gcode, program_path, scan_unsupported
    from ..robot import load_robot

    path = Path(args.file)
    if not path.exists():
        path = program_path(args.file)
    _check_outputs({"--json": args.json, "--plot": args.plot}, {"FILE": path})
    lim = MachineLimits.from_setup(load_robot(args.robot).require_setup("pkm-pin gcode"))
    limits = MachineLimits(speed=lim.speed if args.speed is None else args.speed,
                           accel=lim.accel if args.accel is None else args.accel,
                           jerk=lim.jerk if args.jerk is None else args.jerk)
    text = path.read_bytes().decode("utf-8", errors="replace")
    unsupported = scan_unsupported(text, str(path))
    kw = {"work_offsets": _parse_work_offsets(args.work_offset)}
    if args.start is not None:
        kw["start"] = np.array(args.start) * 1e-3
    if args.origin is not None:
        kw["origin"] = np.array(args.origin) * 1e-3
    if args.g28 is not None:
        kw["g28_position"] = np.array(args.g28) * 1e-3
    if args.g30 is not None:
        kw["g30_position"] = np.array(args.g30) * 1e-3
    if args.tool_length:
        try:
            kw["tool_lengths"] = {int(h): float(v) * 1e-3 for h, v in
                                  (t.split("=", 1) for t in args.tool_length)}
        except ValueError:
            raise _UserError(f"--tool-length {args.tool_length}: expected H=MM") from None
        if args.tool_table is not None:
            raise _UserError("--tool-length and --tool-table: give the tool lengths once (the "
                             "tool table's Z, or --tool-length)")
    kw.update(_tool_table_arg(args))
    try:
        plan = load_gcode(path, limits, feed_override=args.feed_override,
                          machine=args.machine, **kw)
    except NoMotionError as exc:  # it runs, moves nothing: its events, no plan (exit 0)
        return _report_motionless(args, path, exc, unsupported)
    except GCodeError as exc:
        report = {"file": str(path), "plans": False, "error": str(exc),
                  "unsupported": unsupported}
        if args.json:
            atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
        for u in unsupported:
            print(f"{u['where']}: unsupported: {u['feature']}: '{u['text']}'", file=sys.stderr)
        raise
    stats = plan.program_stats()
    report = {"file": str(path), "plans": True, **stats, "events": plan.events,
              "warnings": plan.warnings, "unsupported": unsupported,
              "limits": {"speed_m_s": limits.speed, "accel_m_s2": limits.accel,
                         "jerk_m_s3": limits.jerk}}
    if args.json:
        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
    if args.plot:
        from .plots import plot_program

        plot_program(plan, path.name, args.plot)
    if not args.quiet:
        lo, hi = (np.array(v) * 1e3 for v in stats["bbox_m"])
        print(f"{path}: {stats['blocks']} blocks, path {stats['path_length_m'] * 1e3:.3f} mm, "
              f"planned {stats['duration_s']:.4f} s = {stats['duration_over_length_feed']:.3f}"
              f" x length/feed ({stats['length_over_feed_s']:.4f} s)")
        print("bounding box [mm]: " + " ".join(f"{a:.3f}..{b:.3f}" for a, b in zip(lo, hi,
                                                                                 strict=True)))
        _print_program_notes(path, plan.events, unsupported, plan.warnings)
    return 0


def _print_program_notes(path, events: list, unsupported: list, warnings: list) -> None:
    """A program's events (line, time, kind, details), unsupported features and warnings, a
    line each: what ``pkm-pin gcode`` prints after a plan and for a motionless program."""
    for e in events:
        extra = {k: v for k, v in e.items() if k not in ("kind", "line", "time_s")}
        print(f"  event line {e['line']} t={e['time_s']:.4f} s: {e['kind']}"
              + (f" {extra}" if extra else ""))
    for u in unsupported:
        print(f"  {u['where']}: unsupported: {u['feature']}: '{u['text']}'")
    for w in warnings:
        print(f"  warning: {path}:{w['line']}: {w['message']}")


def _report_motionless(args: argparse.Namespace, path, exc, unsupported: list) -> int:
    """``pkm-pin gcode`` on a program that runs but moves nothing (it prints or computes):
    what it did (its events: PRINT/DEBUG messages, M-codes), ``plans: false`` and ``motion:
    false``; trajectory and simulate refuse it (no path)."""
    import json

    from ..io import atomic_write_text

    note = "no motion: nothing to plan (trajectory and simulate refuse it)"
    report = {"file": str(path), "plans": False, "motion": False, "note": note,
              "events": exc.events, "warnings": exc.warnings, "unsupported": unsupported}
    if args.plot:
        raise _UserError(f"--plot {args.plot}: {path} has no motion, nothing to plot")
    if args.json:
        atomic_write_text(args.json, json.dumps(report, indent=2) + "\n")
    if not args.quiet:
        print(f"{path}: {note}; {len(exc.events)} events")
        _print_program_notes(path, exc.events, unsupported, exc.warnings)
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    import time

    from .viz import export_html

    _check_outputs({"--html": args.html}, {"RUN": args.run})
    t0 = time.perf_counter()
    path = export_html(args.run, args.html, fps=args.fps, magnify=args.magnify)
    if not args.quiet:
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB) in "
              f"{time.perf_counter() - t0:.1f} s")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..sim.runs import Run
    from .plots import plot_rmse_sweep, plot_runs

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise _UserError(f"--out {out}: not a directory")
    out.mkdir(parents=True, exist_ok=True)
    _check_outputs({f"--out {name}": out / name for name in ("tracking.png", "torques.png",
                                                             "rmse_sweep.png")},
                   {"run file": list(args.runs), "--reproduce": args.reproduce})
    runs = [Run.load(p) for p in args.runs]
    written = plot_runs(runs, out) if runs else []
    if args.reproduce:
        p = out / "rmse_sweep.png"
        out.mkdir(parents=True, exist_ok=True)
        plot_rmse_sweep(_load_results(args.reproduce), p)
        written.append(p)
    if not written:
        raise _UserError("nothing to plot: give run files and/or --reproduce JSON")
    if not args.quiet:
        for p in written:
            print(f"wrote {p}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests); robot and controller choices
    come from the registries."""
    from ..control.registry import CONTROLLERS
    from ..description.resources import available_robots

    robots = ", ".join(available_robots())
    parser = _Parser(
        prog="pkm-pin", description="Pinocchio reference plant and simplified model of PKMs.",
        epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="print progress")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    # -q/-v are accepted after the subcommand too (SUPPRESS keeps the global value otherwise).
    common = _Parser(add_help=False)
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
        "check", help="structure analysis of any closed-loop robot file",
        description="Load a closed-loop robot (URDF + .closures.toml, Extended URDF = URDF + "
        "YAML, or MJCF with <equality>) and report its structure: tree DOF, closure rows and "
        "their rank (redundant rows named), the mobility, whether the actuated joints "
        "parameterise the motion, the degree of actuation redundancy, the assembly residual, "
        "and a torque-free swing's energy and closure drift.",
        epilog="examples:\n  pkm-pin check urdf/delta.urdf\n"
        "  pkm-pin check robot.urdf --closures robot.yaml --json -\n"
        "  pkm-pin check fivebar.xml --swing 0",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="the URDF or MJCF file")
    p.add_argument("--closures", metavar="FILE",
                   help="the URDF's closure file (.closures.toml or Extended-URDF .yaml; "
                   "default: the one beside it)")
    p.add_argument("--swing", type=float, default=1.0, metavar="S",
                   help="length of the torque-free swing [s] (0: none; default 1)")
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON ('-': stdout)")
    p.add_argument("--swing-step", type=float, default=2.5e-4, metavar="H",
                   help="the plant's RK4 step in the swing [s] (default 2.5e-4)")
    p.add_argument("--replay", metavar="HTML",
                   help="write the swing's replay as one offline HTML file")
    p.set_defaults(func=_cmd_check)

    p = sub.add_parser(
        "model-error", help="cross-check the simplified model against the plant",
        description="Torque error of the paper's simplified model (eqs. 42-51) against the "
        "constrained plant, along a point-to-point cycle and over a workspace grid.",
        epilog="example:\n  pkm-pin model-error delta --json me.json --plot me.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help=f"robot name ({robots})")
    p.add_argument("--accel", type=float, nargs="+", metavar="G",
                   help="peak accelerations in G (default: the robot's setup file)")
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
    p.add_argument("--robot", default="delta", help=f"robot name ({robots}; default delta)")
    p.add_argument("--cycle", choices=["pick-place", "adept"],
                   help="a cycle of the robot's setup file")
    p.add_argument("--gcode", metavar="FILE", help="a G-code program (.ngc)")
    p.add_argument("--accel-g", type=float,
                   help="peak acceleration [G] (cycles), acceleration limit (G-code); default: "
                   "the setup's [gcode] limit")
    p.add_argument("--speed", type=float,
                   help="peak speed [m/s] (cycles), top/rapid speed (G-code); default: the "
                   "setup's [gcode] limit")
    p.add_argument("--jerk", type=float, help="jerk limit [m/s^3] (G-code; default: the setup's)")
    p.add_argument("--feed-override", type=float, default=1.0,
                   help="factor on programmed feeds (G-code)")
    p.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="program zero in the base frame [mm] (G-code)")
    p.add_argument("--machine", choices=["fresh"], default=None,
                   help="G-code: a fresh LinuxCNC configuration's data for what is not given "
                   "(work offsets 0, tool lengths 0, G28/G30 at machine zero), each one a "
                   "warning; default: refuse a program that uses data not given")
    p.add_argument("--tool-table", metavar="FILE", help=_TOOL_TABLE_HELP + " (G-code)")
    p.add_argument("--tool-table-units", choices=["mm", "inch"], default="mm",
                   help="the tool table's length units (default mm)")
    p.add_argument("--period", type=float, default=1e-3, help="sampling period [s]")
    p.add_argument("--cycles", type=int, default=1, help="number of cycles")
    p.add_argument("--json", metavar="PATH", help="write duration, peaks and verdict as JSON")
    p.add_argument("--plot", metavar="PATH", help="3D path + speed/acceleration PNG")
    p.add_argument("--time-optimal", action="store_true",
                   help="retime to the fastest smoothed motion within the torque and joint-speed "
                   "limits (TOPP-RA); --speed and --accel-g are then Cartesian caps")
    p.add_argument("--torque-limit", type=float, metavar="NM",
                   help="torque limit [N m] (default: the robot's motors)")
    p.add_argument("--model", choices=["simplified", "plant"], default="simplified",
                   help="inverse dynamics the torque limit is imposed through (--time-optimal)")
    p.set_defaults(func=_cmd_trajectory)

    p = sub.add_parser(
        "simulate", help="one closed-loop run of a paper scenario, written as a run file",
        description="Closed loop on the constrained plant: controller at the robot's period, ZOH "
        "torque, encoder model, motor saturation, friction and payload the controller does not "
        "know (all from the robot's files).",
        epilog="example:\n  pkm-pin simulate delta --controller ff-st-smc --scenario 1 "
        "--out run.npz\n\nExit status: 0 complete, 1 plant diverged (the file is written, "
        "marked incomplete), 2 bad input.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help=f"robot name ({robots})")
    _controller_arguments(p, CONTROLLERS.names())
    p.add_argument("--scenario", type=int,
                   help="a scenario of the robot's setup file (Delta: 1, 2, 3, Tables VII-IX; "
                   "default 1)")
    p.add_argument("--gcode", metavar="FILE",
                   help="run a G-code program (a path, or a shipped program's name) instead")
    p.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="program zero (G54) in the base frame [mm] (--gcode)")
    p.add_argument("--work-offset", action="append", metavar="G55=X,Y,Z",
                   help="a work offset [mm], base frame (--gcode; repeatable)")
    p.add_argument("--feed-override", type=float, default=1.0,
                   help="factor on programmed feeds (--gcode)")
    p.add_argument("--tool-table", metavar="FILE", help=_TOOL_TABLE_HELP + " (--gcode)")
    p.add_argument("--tool-table-units", choices=["mm", "inch"], default="mm",
                   help="the tool table's length units (default mm)")
    p.add_argument("--machine", choices=["fresh"], default=None,
                   help="a fresh LinuxCNC configuration's data for what is not given (work "
                   "offsets 0, tool lengths 0, G28/G30 at machine zero), each one a warning "
                   "(--gcode); default: refuse a program that uses data not given")
    p.add_argument("--cycle", choices=["pick-place", "adept"],
                   help="run a cycle of the setup file instead (with --accel-g and --speed)")
    p.add_argument("--accel-g", type=float, help="peak acceleration [G] (--cycle)")
    p.add_argument("--speed", type=float, help="peak speed [m/s] (--cycle)")
    p.add_argument("--payload", type=float, metavar="KG",
                   help="payload on the plate, unknown to the controller [kg] (--cycle, "
                   "--gcode; default 0; at most the robot's limits.payload_max)")
    p.add_argument("--reading", action="append", metavar="FIELD=VALUE[,FIELD=VALUE]",
                   help="a reading of the unstated settings (pkm_pin.sim.reading: torque_limit, "
                   "payload_known, velocity, feedforward, delay, anti_windup, split, cycle, "
                   "encoder_noise, noise_seed; repeatable)")
    p.add_argument("--cycles", type=int, help="override the scenario's number of cycles")
    p.add_argument("--noise", type=float, help="encoder noise std [rad] (default: the reading's)")
    p.add_argument("--seed", type=int, help="seed of the noise (default: the reading's)")
    p.add_argument("--out", required=True, metavar="RUN.npz", help="the run file to write")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "reproduce", help="the paper's scenarios beside its tables, and their robustness",
        description="The paper's scenarios at the default reading of its unstated settings, "
        "beside its tables; then (unless --default-only) the shipped robustness studies of the "
        "robot over every reading: in how many FF-ST-SMC beats PIDFF, by how much, and which "
        "factor alone flips the ranking. Runs on a local Dask cluster (one worker per core), "
        "cached in --out: a rerun computes only what is missing.",
        epilog="example:\n  pkm-pin reproduce delta --default-only --json reproduce.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help=f"robot name ({robots})")
    p.add_argument("--scenarios", type=int, nargs="+",
                   help="scenario numbers (default: all, and the sweep)")
    p.add_argument("--json", metavar="PATH", help="write the default-reading figures as JSON")
    p.add_argument("--markdown", action="store_true", help="print the tables as Markdown")
    p.add_argument("--quick", action="store_true",
                   help="1 cycle each, 2-point sweep, no robustness (tests)")
    p.add_argument("--default-only", action="store_true",
                   help="the default reading only (no robustness studies)")
    p.add_argument("--out", metavar="DIR", help="cache and tables (default with the studies: "
                   "./pkm-pin-ROBOT-studies; without: no cache)")
    p.add_argument("--figure", metavar="PNG", help="the robustness figure (default: in --out)")
    _controllers_arguments(p)
    _execution_arguments(p)
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser(
        "study", help="run a study file (factors x scenarios x controllers) on Dask",
        description="Run the cases of a study file (see pkm_pin.studies.study), cached under "
        "their content hash in DIR/cases; the table, one row per run, goes to "
        "DIR/<name>.parquet. Interrupting keeps every finished case.",
        epilog="example:\n  pkm-pin study src/pkm_pin/studies/files/delta-oat.toml --out oat "
        "--dry-run",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="study file (TOML)")
    p.add_argument("--out", required=True, metavar="DIR", help="cache and table directory")
    _execution_arguments(p.add_mutually_exclusive_group())
    p.add_argument("--dry-run", action="store_true",
                   help="print the number of cases and an estimate of the time, run nothing")
    p.add_argument("--csv", action="store_true", help="also write the table as CSV")
    p.add_argument("--keep-runs", action="store_true", help="also keep each run file in DIR/runs")
    p.add_argument("--allow-import", action="store_true",
                   help="let the study file name controllers by import path (module:Class): "
                   "importing runs that module's code (docs/controllers.md)")
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser(
        "workspace", help="reachability, cond(A), the largest well-conditioned box",
        description="Grid the workspace (the setup's box, doubled): reachability, cond(A) of "
        "A = dq/dX and the parallel-singularity measure; the largest axis-aligned box with "
        "cond(A) below a bound, and whether the scenario's path fits in it.",
        epilog="example:\n  pkm-pin workspace spider4 --json ws.json --plot ws.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help=f"robot name ({robots})")
    p.add_argument("--bound", type=float, default=2.5, help="cond(A) bound of the box")
    p.add_argument("--counts", type=int, nargs=3, default=[21, 21, 15], metavar=("NX", "NY", "NZ"),
                   help="grid points per axis")
    p.add_argument("--scenario", type=int, help="scenario whose path is placed (default: first)")
    p.add_argument("--json", metavar="PATH", help="write the figures and the grid as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a PNG of cond(A) slices")
    p.set_defaults(func=_cmd_workspace)

    p = sub.add_parser(
        "gcode", help="check and plan a G-code file with no robot attached",
        epilog="example:\n  pkm-pin gcode part.ngc --work-offset G55=0,0,-450 --json g.json",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", help="G-code file (or a shipped program's name)")
    p.add_argument("--json", metavar="OUT", help="write the report as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="write the XY path and the speed")
    p.add_argument("--work-offset", action="append", metavar="G55=X,Y,Z",
                   help="a work offset [mm], base frame (repeatable)")
    p.add_argument("--origin", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="the G54 offset [mm]")
    p.add_argument("--start", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="tool position before the program [mm] (default: the first move's)")
    p.add_argument("--g28", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="stored G28 position [mm]")
    p.add_argument("--g30", type=float, nargs=3, metavar=("X", "Y", "Z"),
                   help="stored G30 position [mm]")
    p.add_argument("--tool-length", action="append", metavar="H=MM",
                   help="tool length of H [mm] for G43 (repeatable)")
    p.add_argument("--tool-table", metavar="FILE", help=_TOOL_TABLE_HELP)
    p.add_argument("--tool-table-units", choices=["mm", "inch"], default="mm",
                   help="the tool table's length units (LinuxCNC's machine units; default mm)")
    p.add_argument("--machine", choices=["fresh"], default=None,
                   help="G-code: a fresh LinuxCNC configuration's data for what is not given "
                   "(work offsets 0, tool lengths 0, G28/G30 at machine zero), each one a "
                   "warning; default: refuse a program that uses data not given")
    p.add_argument("--robot", default="delta", help="robot whose [gcode] limits are used")
    p.add_argument("--speed", type=float, help="top speed [m/s]")
    p.add_argument("--accel", type=float, help="acceleration limit [m/s^2]")
    p.add_argument("--jerk", type=float, help="jerk limit [m/s^3]")
    p.add_argument("--feed-override", type=float, default=1.0)
    p.set_defaults(func=_cmd_gcode)

    p = sub.add_parser(
        "replay", help="a run file as one self-contained offline HTML (meshcat)",
        epilog="example:\n  pkm-pin simulate delta --scenario 3 --out run.npz && "
        "pkm-pin replay run.npz --html r.html",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("run", help="run file (.npz) written by 'pkm-pin simulate'")
    p.add_argument("--html", required=True, metavar="OUT.html")
    p.add_argument("--fps", type=float, default=30.0, help="display rate of the animation")
    p.add_argument("--magnify", type=float, default=1.0, metavar="N",
                   help="draw compliant arms with their deflection x N (labelled in the title)")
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


#: The G-code interpreter's hints name its Python arguments (``load_gcode(..., work_offsets=)``);
#: on the command line they are options, named as far as the command has them (the attribute
#: argparse gives each): hint -> ((option's attribute, what the command line says), ...).
_CLI_HINTS = {
    "pass tool_lengths": (("tool_table", "--tool-table FILE"), ("tool_length", "--tool-length H=MM")),
    "pass work_offsets": (("work_offset", "--work-offset G55=X,Y,Z [mm]"),),
    "pass g28_position": (("g28", "--g28 X Y Z [mm]"),),
    "pass g30_position": (("g30", "--g30 X Y Z [mm]"),),
    "machine='fresh'": (("machine", "--machine fresh"),),
}


def _cli_message(exc: BaseException, args: argparse.Namespace) -> str:
    """An error's one line with the library's argument hints given as this command's options
    (a hint the command has no option for stays as it is)."""
    text = str(exc)
    for hint, options in _CLI_HINTS.items():
        if hint not in text:
            continue
        given = [o for attr, o in options if hasattr(args, attr)]
        if hint.startswith("machine"):
            text = text.replace(hint, given[0]) if given else text
        elif given:
            text = text.replace(hint, "give " + " or ".join(given))
        elif hasattr(args, "machine"):  # no option for it here: what this command can do
            text = text.replace(hint, f"no option of this command gives it: --machine fresh, "
                                f"or load_gcode's {hint[5:]} in Python")
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pkm-pin``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error already printed (2)
        return int(exc.code or 0)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    # Options given before or after the subcommand both count.
    args.quiet = getattr(args, "quiet", False)
    args.verbose = getattr(args, "verbose", False)
    try:
        return int(args.func(args) or 0)
    except (PkmError, _UserError, OSError) as exc:
        print(f"pkm-pin {args.command}: error: {_cli_message(exc, args)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # a Ctrl-C the command does not handle (e.g. in its imports)
        print(f"pkm-pin {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
