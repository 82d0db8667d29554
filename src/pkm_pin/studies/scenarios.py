"""The paper's scenarios on a robot (its ``[[scenario]]`` and ``[sweep]`` tables: for the Delta
§VI-C, Tables VII–IX, Figs. 23–24) and their reproduction.

Plant conditions (what the controllers' simplified model does not contain): rod inertia and the
plate as a free body (the constrained plant), actuator friction (the setup's ``[friction]``; the
paper neglects friction in its model, Assumption 1, and does not identify it), the payload (the
scenario's; the controllers' model has the setup's ``model_payload_kg``), the encoder and velocity
estimator of ``[sensors]``, the motor torque saturation. Controller period and gains: the setup's
``[control]`` and ``[gains.*]``.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ..control.registry import controller_for
from ..control.sensors import SensorModel
from ..description.setup import RobotSetup, Scenario
from ..exceptions import ParameterError
from ..io import atomic_write_text
from ..models.simplified import SimplifiedModel
from ..reference.gcode import MachineLimits, load_gcode, program_path
from ..reference.motion import G0
from ..reference.trajectory import Plan, Trajectory, pick_and_place
from ..robot import load_robot, robot_setup, setup_friction
from ..sim.closed_loop import Progress, simulate
from ..sim.runs import Run

#: progress_factory(label) -> a progress callback for that run (or None).
ProgressFactory = Callable[[str], Progress | None]


def _scenarios(setup: RobotSetup) -> dict[int, Scenario]:
    if not setup.scenarios:
        raise ParameterError("scenario", None, f"robot '{setup.name}' has no [[scenario]] in "
                             "its setup file", setup.file)
    return setup.scenarios


def get_scenario(setup: RobotSetup, scenario: int) -> Scenario:
    """Scenario ``scenario`` of the robot.

    Raises:
        ParameterError: the robot has no such scenario (lists those it has).
    """
    scs = _scenarios(setup)
    if scenario not in scs:
        extra = " (the sweep runs with 'reproduce')" if setup.sweep is not None else ""
        raise ParameterError("scenario", scenario, f"allowed: {sorted(scs)}{extra}", setup.file)
    return scs[scenario]


def scenario_plan(robot, setup: RobotSetup, sc: Scenario) -> Plan:
    """The scenario's continuous-time reference: the pick-and-place cycle at its peaks, or its
    G-code program at its feed override and work offset (checked against the workspace first,
    naming the line)."""
    if sc.kind == "gcode":
        plan = load_gcode(program_path(sc.program), MachineLimits.from_setup(setup), robot=robot,
                          origin=None if sc.origin is None else np.array(sc.origin),
                          feed_override=sc.feed_override)
    elif sc.timing == "time-optimal":  # only the path matters: any feasible timing carries it
        plan = pick_and_place(1.0, 0.3, setup)
    else:
        plan = pick_and_place(sc.accel_g, sc.speed, setup)
    if sc.timing == "time-optimal":
        # The fastest motion on this path within the motors' torque and joint-speed limits
        # through the controllers' model, the scenario's peaks as Cartesian caps.
        caps = {} if sc.kind == "gcode" else {"speed": sc.speed, "accel": sc.accel_g * G0}
        plan, _ = plan.retime_time_optimal(robot, **caps)
    return plan


def scenario_reference(robot, setup: RobotSetup, sc: Scenario, cycles: int | None = None
                       ) -> Trajectory:
    """The scenario's reference sampled at the control period into the robot's joint space, and
    checked: reach, singularity and joint speed must hold (raises TrajectoryInfeasible); the
    torque may exceed the motors: it is saturated, as on the drives, and the run reports by how
    much."""
    traj = scenario_plan(robot, setup, sc).discretize(
        setup.control_period, robot, n_cycles=sc.cycles if cycles is None else cycles)
    traj.check(robot, torque_limit=np.inf)
    return traj


def _run(robot_name: str, controller: str, sc: Scenario, cycles: int | None,
         sensors: SensorModel | None, progress: Progress | None, record: bool) -> Run:
    setup = robot_setup(robot_name)
    robot = load_robot(robot_name, payload=sc.payload, friction=setup_friction(setup))
    model = SimplifiedModel(robot.params, robot.kin, split=setup.model_split,
                            payload=setup.model_payload)
    ctl = controller_for(robot, controller, model)
    traj = scenario_reference(robot, setup, sc, cycles)
    return simulate(robot, ctl, traj, sensors=sensors, progress=progress,
                    scenario=asdict(sc) if record else None)


def run_case(robot_name: str, controller: str, accel_g: float, speed: float, payload: float,
             cycles: int, sensors: SensorModel | None = None,
             progress: Progress | None = None) -> Run:
    """One closed-loop run on the robot's plant under the scenario conditions above, on its
    pick-and-place cycle at ``accel_g`` [G] and ``speed`` [m/s] with ``payload`` [kg]."""
    sc = Scenario(id=0, payload=payload, cycles=cycles, table="", accel_g=accel_g, speed=speed)
    return _run(robot_name, controller, sc, None, sensors, progress, record=False)


def run_scenario(robot_name: str, scenario: int, controller: str,
                 sensors: SensorModel | None = None, progress: Progress | None = None,
                 cycles: int | None = None) -> Run:
    """Scenario ``scenario`` of the robot's setup file with one controller (``cycles``
    overrides the scenario's number of cycles)."""
    setup = robot_setup(robot_name)
    sc = get_scenario(setup, scenario)
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int)
                               or cycles < 1):
        raise ParameterError("cycles", cycles, "must be an integer >= 1")
    return _run(robot_name, controller, sc, cycles, sensors, progress, record=True)


def scenario_controllers(setup: RobotSetup, sc: Scenario) -> tuple[str, ...]:
    """The controllers the paper compares in scenario ``sc``."""
    return setup.scenario_controllers if sc.controllers is None else sc.controllers


@dataclass
class ScenarioResult:
    scenario: int | str
    label: str
    controller: str
    rmse_T_mm: float
    rmse_J_deg: float
    E_tau: float
    max_T_mm: float
    tau_max: float
    saturated_fraction: float
    reference_peak_torque_nm: float
    joint_speed_max: float
    wall_s: float
    complete: bool
    paper: tuple[float, float, float] | None = None


def _result(sc_id, label, ctl, run: Run, paper=None) -> ScenarioResult:
    m = run.metrics()
    return ScenarioResult(sc_id, label, ctl, m.rmse_T_mm, m.rmse_J_deg, m.E_tau, m.max_T_mm,
                          m.tau_max, m.saturated_fraction, run.meta.reference_peak_torque_nm,
                          m.joint_speed_max,
                          run.wall_time_s, run.complete, paper)


def sweep_id(setup: RobotSetup) -> int:
    """The scenario number of the sweep: the one after the robot's last scenario (4 for the
    Delta, as the paper numbers it)."""
    return max(setup.scenarios, default=0) + 1


def reproduce(robot_name: str, scenarios=None, controllers=None, sweep_accels=None,
              cycles_override: int | None = None,
              progress: ProgressFactory | None = None) -> list[ScenarioResult]:
    """Run the paper's scenarios of a robot, each with every compared controller; the number
    after the last scenario is the acceleration sweep (with and without payload).

    Args:
        scenarios: scenario numbers (default: all, and the sweep if the robot has one).
        controllers: default: the setup's ``scenarios.controllers``.
        sweep_accels: accelerations of the sweep [G] (default: the setup's).
        cycles_override: cycles of every run instead of the setup's.
        progress: ``progress(label)`` returns the progress callback of each run.
    """
    setup = robot_setup(robot_name)
    sweep_no = sweep_id(setup) if setup.sweep is not None else None
    if scenarios is None:
        scenarios = (*sorted(_scenarios(setup)), *(() if sweep_no is None else (sweep_no,)))
    allowed = sorted(_scenarios(setup)) + ([] if sweep_no is None else [sweep_no])
    for sc_id in scenarios:
        if sc_id not in allowed:
            raise ParameterError("scenario", sc_id, f"allowed: {allowed}", setup.file)

    def cb(label):
        return None if progress is None else progress(label)

    out = []
    for sc_id in scenarios:
        if sc_id != sweep_no:
            sc = setup.scenarios[sc_id]
            for ctl in (scenario_controllers(setup, sc) if controllers is None else controllers):
                run = _run(robot_name, ctl, sc, cycles_override, None, cb(f"{ctl} {sc_id}"),
                           record=True)
                out.append(_result(sc_id, sc.label, ctl, run, sc.paper.get(ctl)))
            continue
        sw = setup.sweep
        for payload in sw.payloads:
            for a in (sw.accels_g if sweep_accels is None else sweep_accels):
                for ctl in (setup.scenario_controllers if controllers is None else controllers):
                    run = run_case(robot_name, ctl, a, sw.speed(a), payload,
                                   cycles_override or sw.cycles,
                                   progress=cb(f"{ctl} {a:g} G {payload * 1e3:.0f} g"))
                    out.append(_result(f"{sc_id} ({a:g} G, {payload * 1e3:.0f} g)",
                                       f"{a:g} G, {sw.speed(a) * 1e3:.0f} mm/s, payload "
                                       f"{payload * 1e3:.0f} g", ctl, run))
    return out


def _improvement(a: float, b: float) -> float:
    return 100.0 * (a - b) / a


def _fmt(x: float, spec: str) -> str:
    return "—" if not np.isfinite(x) else format(x, spec)


def results_table(results: list[ScenarioResult], markdown: bool = False,
                  proposed: str = "ff-st-smc") -> str:
    """Per scenario: each controller simulated (and the paper's), and the improvement of the
    ``proposed`` controller on each other one in % (one row "improvement" when there is one
    other, "improvement on X" for each when there are more, as the paper's Table IV)."""
    by = {}
    for r in results:
        by.setdefault(r.scenario, {})[r.controller] = r
    rows = []
    head = ["scenario", "controller", "RMSE_T [mm]", "RMSE_J [deg]", "E_Γ [N m]",
            "paper RMSE_T", "paper RMSE_J", "paper E_Γ", "peak |Γ| / ref. peak [N m]",
            "saturated", "peak |q̇| [rad/s]", "wall [s]"]
    for sc, ctls in by.items():
        for name, r in ctls.items():
            p = r.paper
            rows.append([str(sc), name, f"{r.rmse_T_mm:.4f}", f"{r.rmse_J_deg:.4f}",
                         f"{r.E_tau:.4g}", *(("—",) * 3 if p is None else
                                             (f"{p[0]:.4f}", f"{p[1]:.4f}", _fmt(p[2], ".4g"))),
                         f"{r.tau_max:.1f} / {r.reference_peak_torque_nm:.1f}",
                         f"{100 * r.saturated_fraction:.1f} %", f"{r.joint_speed_max:.2f}",
                         f"{r.wall_s:.1f}"])
        others = [c for c in ctls if c != proposed] if proposed in ctls else []
        for other in others:
            a, b = ctls[other], ctls[proposed]
            p1, p2 = a.paper, b.paper
            imp = [_improvement(a.rmse_T_mm, b.rmse_T_mm), _improvement(a.rmse_J_deg, b.rmse_J_deg),
                   _improvement(a.E_tau, b.E_tau)]
            pimp = None if p1 is None or p2 is None else [
                _improvement(x, y) for x, y in zip(p1, p2, strict=True)]
            label = "improvement" if len(others) == 1 else f"improvement on {other}"
            rows.append([str(sc), label, *(f"{x:+.1f} %" for x in imp),
                         *(("—",) * 3 if pimp is None else
                           (f"{x:+.1f} %" if np.isfinite(x) else "—" for x in pimp)),
                         "", "", "", ""])
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:{w}}}" for w in widths)
    return "\n".join([fmt.format(*head), fmt.format(*("-" * w for w in widths))]
                     + [fmt.format(*r) for r in rows])


def write_results_json(results: list[ScenarioResult], path: str | Path) -> Path:
    data = {"units": {"rmse_T": "mm", "rmse_J": "deg", "E_tau": "N m", "wall": "s"},
            "paper_columns": ["rmse_T_mm", "rmse_J_deg", "E_tau"],
            "results": [asdict(r) for r in results]}
    return atomic_write_text(path, json.dumps(data, indent=2) + "\n")
