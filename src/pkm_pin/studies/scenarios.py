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

import copy
import hashlib
import json
import pickle
from collections import OrderedDict
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..control.registry import controller_for
from ..control.sensors import SensorModel
from ..description.setup import RobotSetup, Scenario
from ..dynamics.integrators import INTEGRATORS
from ..exceptions import ParameterError, PkmError, TrajectoryError
from ..io import atomic_write_text
from ..models.simplified import SimplifiedModel
from ..progress import ProgressOption, resolve_progress
from ..reference.gcode import MachineLimits, load_gcode, program_path
from ..reference.motion import G0
from ..reference.trajectory import Plan, Trajectory, pick_and_place
from ..robot import check_refresh, load_robot, robot_setup, setup_friction
from ..sim.closed_loop import Progress, simulate
from ..sim.reading import Reading
from ..sim.runs import Run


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


def _pick_and_place_for(setup: RobotSetup, sc: Scenario, cycle: str) -> Plan:
    """The scenario's pick-and-place cycle under a reading's ``cycle`` (see
    :mod:`pkm_pin.sim.reading`)."""
    if cycle == "widened":
        return pick_and_place(sc.accel_g, sc.speed, setup)
    if cycle == "fig8":
        if setup.paper_picks is None:
            raise ParameterError("reading.cycle", cycle, f"robot '{setup.name}' has no "
                                 "pick_and_place.paper_picks in its setup file", setup.file)
        paper = replace(setup, picks=setup.paper_picks, places=setup.paper_places)
        return pick_and_place(sc.accel_g, reachable_speed(paper, sc.accel_g, sc.speed), paper)
    # "1s": the leading pairs whose cycle lasts closest to 1 s (the peaks unchanged).
    best = None
    for m in range(1, len(setup.picks) + 1):
        part = replace(setup, picks=setup.picks[:m], places=setup.places[:m])
        plan = pick_and_place(sc.accel_g, sc.speed, part)
        if best is None or abs(plan.duration - 1.0) < abs(best.duration - 1.0):
            best = plan
    return best


_REACHABLE: dict[tuple, float] = {}


def reachable_speed(setup: RobotSetup, accel_g: float, speed: float) -> float:
    """The fastest peak speed [m/s], at most ``speed``, that every move of the setup's
    pick-and-place cycle reaches within the peak acceleration ``accel_g`` [G] (bisection to
    1e-9 of ``speed``; memoised per points, peak and speed)."""
    key = (setup.picks.tobytes(), setup.places.tobytes(), setup.arc_height, float(accel_g),
           float(speed))
    if key not in _REACHABLE:
        try:
            pick_and_place(accel_g, speed, setup)
            _REACHABLE[key] = float(speed)
        except TrajectoryError:
            lo, hi = 0.0, float(speed)
            for _ in range(30):
                mid = 0.5 * (lo + hi)
                try:
                    pick_and_place(accel_g, mid, setup)
                    lo = mid
                except TrajectoryError:
                    hi = mid
            _REACHABLE[key] = lo
    return _REACHABLE[key]


def scenario_plan(robot, setup: RobotSetup, sc: Scenario, cycle: str = "widened") -> Plan:
    """The scenario's continuous-time reference: the pick-and-place cycle at its peaks (under a
    reading's ``cycle``), or its G-code program at its feed override and work offset (checked
    against the workspace first, naming the line)."""
    if sc.kind == "gcode":
        if cycle != "widened":
            raise ParameterError("reading.cycle", cycle, "applies to pick-and-place scenarios "
                                 f"only: scenario {sc.id} runs a G-code program", setup.file)
        plan = load_gcode(program_path(sc.program), MachineLimits.from_setup(setup), robot=robot,
                          origin=None if sc.origin is None else np.array(sc.origin),
                          feed_override=sc.feed_override)
    elif sc.timing == "time-optimal":  # only the path matters: any feasible timing carries it
        plan = _pick_and_place_for(setup, replace(sc, accel_g=1.0, speed=0.3), cycle)
    else:
        plan = _pick_and_place_for(setup, sc, cycle)
    if sc.timing == "time-optimal":
        # The fastest motion on this path within the motors' torque and joint-speed limits
        # through the controllers' model, the scenario's peaks as Cartesian caps.
        caps = {} if sc.kind == "gcode" else {"speed": sc.speed, "accel": sc.accel_g * G0}
        plan, _ = plan.retime_time_optimal(robot, **caps)
    return plan


def scenario_reference(robot, setup: RobotSetup, sc: Scenario, cycles: int | None = None,
                       cycle: str = "widened") -> Trajectory:
    """The scenario's reference sampled at the control period into the robot's joint space, and
    checked: reach, singularity and joint speed must hold (raises TrajectoryInfeasible); the
    torque may exceed the motors: it is saturated, as on the drives, and the run reports by how
    much."""
    plan = scenario_plan(robot, setup, sc, cycle)
    traj = plan.discretize(setup.control_period, robot,
                           n_cycles=sc.cycles if cycles is None else cycles)
    traj.check(robot, torque_limit=np.inf)
    return traj


#: 3-point Gauss-Legendre nodes on [0, 1] and weights: the mean over a hold period of a smooth
#: torque to O(T^6).
_GAUSS3 = ((0.5 - np.sqrt(15.0) / 10.0, 5.0 / 18.0), (0.5, 8.0 / 18.0),
           (0.5 + np.sqrt(15.0) / 10.0, 5.0 / 18.0))


def hold_feedforward(model: SimplifiedModel, traj: Trajectory, robot, timing: str
                     ) -> np.ndarray | None:
    """The feedforward per sample under a reading's ``feedforward`` timing: None for
    ``"sample"`` (the model at t_k, computed by the controller), the model at t_k + T/2 for
    ``"hold-mid"``, its mean over [t_k, t_k+1) for ``"hold-mean"``."""
    if timing == "sample":
        return None
    dt = float(traj.t[1] - traj.t[0])
    n_cycles = int(traj.spec["n_cycles"])
    nodes = ((0.5, 1.0),) if timing == "hold-mid" else _GAUSS3
    ff = np.zeros_like(traj.q)
    for frac, w in nodes:
        tr = traj.plan.discretize(dt, robot, n_cycles=n_cycles, offset=frac * dt)
        ff += w * model.inverse_dynamics_many(tr.q, tr.qd, tr.qdd, X=tr.X)
    return ff


#: The in-process cache of :func:`_cached_reference` (a study's worker plans each distinct
#: reference once): key -> (trajectory, its bytes), least recently used first, and its budget.
_REFERENCES: OrderedDict[bytes, tuple[Trajectory, int]] = OrderedDict()
#: Largest total size of the cached references' arrays [bytes] (0: no cache). A Delta study
#: reference is ~1 MB, the SPIDER4's 43.5 s scenario 1 ~25 MB.
REFERENCE_CACHE_BYTES = 256 * 2**20

_TRAJ_ARRAYS = ("t", "X", "Xd", "Xdd", "Xddd", "q", "qd", "qdd")


def _traj_copy(tr: Trajectory) -> Trajectory:
    """A copy whose arrays and spec are its own (the cached one stays as planned, whatever a
    run does with its reference); the plan, never changed, is shared."""
    return replace(tr, spec=copy.deepcopy(tr.spec), **{
        k: getattr(tr, k).copy() for k in _TRAJ_ARRAYS if getattr(tr, k) is not None})


def _reference_key(robot_name: str, robot, setup: RobotSetup, sc: Scenario,
                   cycles: int | None, cycle: str) -> bytes:
    """What the reference is a function of, by content: the robot's parameters (its files or
    the case's overrides) and files, the setup (with any override), the scenario (payload
    included), the cycles and the reading's cycle; for a G-code scenario, its program's bytes."""
    from .study import robot_files_hash

    h = hashlib.sha256()
    for part in (robot_name, robot.params, robot.payload, setup, sc, cycles, cycle):
        h.update(pickle.dumps(part, protocol=5))  # one at a time: no sharing between the parts
    h.update(robot_files_hash(robot_name).encode())
    if sc.kind == "gcode":
        h.update(program_path(sc.program).read_bytes())
    return h.digest()


def _cached_reference(robot_name: str, robot, setup: RobotSetup, sc: Scenario,
                      cycles: int | None, cycle: str) -> Trajectory:
    """:func:`scenario_reference`, planned once per distinct input in this process (the cases
    of a study share their references across controllers and most readings: the Delta's 798
    reproduction cases have 51). A copy is returned; a reference that fails its checks is not
    cached (it raises again). Bounded by :data:`REFERENCE_CACHE_BYTES`."""
    if REFERENCE_CACHE_BYTES <= 0:
        return scenario_reference(robot, setup, sc, cycles, cycle)
    try:
        key = _reference_key(robot_name, robot, setup, sc, cycles, cycle)
    except (OSError, PkmError, pickle.PicklingError, TypeError, AttributeError):
        # inputs without a content key (files that cannot be read, an object that does not
        # pickle): planned as without the cache
        return scenario_reference(robot, setup, sc, cycles, cycle)
    hit = _REFERENCES.get(key)
    if hit is not None:
        _REFERENCES.move_to_end(key)
        return _traj_copy(hit[0])
    traj = scenario_reference(robot, setup, sc, cycles, cycle)
    size = sum(getattr(traj, k).nbytes for k in _TRAJ_ARRAYS if getattr(traj, k) is not None)
    if size <= REFERENCE_CACHE_BYTES:
        _REFERENCES[key] = (_traj_copy(traj), size)
        while sum(n for _, n in _REFERENCES.values()) > REFERENCE_CACHE_BYTES:
            _REFERENCES.popitem(last=False)
    return traj


def plant_options(setup) -> dict:
    """The plant's settings of a setup file's ``[plant]`` section, as ``load_robot`` keywords:
    ``max_step`` [s], ``integrator`` (checked against the registry here, the first layer
    that knows it: a one-line error naming the file, the key and the names allowed) and etd4's
    ``refresh`` [s] (refused, naming the file and the key, with another integrator)."""
    plant: dict = {}
    if setup.plant_max_step is not None:
        plant["max_step"] = setup.plant_max_step
    if setup.plant_integrator is not None:
        if setup.plant_integrator not in INTEGRATORS:
            raise ParameterError("plant.integrator", setup.plant_integrator,
                                 f"one of {', '.join(INTEGRATORS.names())}", setup.file)
        plant["integrator"] = setup.plant_integrator
    if setup.plant_refresh is not None:
        plant["refresh"] = check_refresh(setup.plant_refresh, plant.get("integrator", "rk4"),
                                         "plant.refresh", "plant.integrator", setup.file)
    return plant


def _run(robot_name: str, controller: str, sc: Scenario, cycles: int | None,
         sensors: SensorModel | None, progress: Progress | None, record: bool,
         reading: Reading | None = None, gains: dict | None = None,
         overrides: dict | None = None, traj: Trajectory | None = None) -> Run:
    reading = Reading() if reading is None else reading
    setup, params, gains = _case_files(robot_name, controller, gains, overrides)
    plant = plant_options(setup)
    robot = load_robot(robot_name, payload=sc.payload, friction=setup_friction(setup),
                       setup=setup, params=params, **plant)
    model = SimplifiedModel(robot.params, robot.kin, split=reading.split_value(setup.model_split),
                            payload=sc.payload if reading.payload_known else setup.model_payload)
    ctl = controller_for(robot, controller, model, anti_windup=reading.anti_windup, gains=gains)
    if traj is None:
        traj = _cached_reference(robot_name, robot, setup, sc, cycles, reading.cycle)
    if sensors is None:
        counts = setup.counts_per_rev
        if reading.encoder_noise > 0 and counts is None:
            raise ParameterError("reading.encoder_noise", reading.encoder_noise,
                                 "is in encoder counts: needs sensors.counts_per_rev",
                                 setup.file)
        sensors = SensorModel.from_setup(
            setup, noise_std=0.0 if counts is None else reading.encoder_noise * 2 * np.pi / counts,
            seed=reading.noise_seed, velocity_estimator=reading.velocity)
    # The context's feedforward under the reading's timing, computed if the controller uses it.
    ff = None if reading.feedforward == "sample" else (
        lambda: hold_feedforward(model, traj, robot, reading.feedforward))
    return simulate(robot, ctl, traj, sensors=sensors, progress=progress,
                    scenario=asdict(sc) if record else None, reading=reading, feedforward=ff,
                    model=model)


def _case_files(robot_name: str, controller: str, gains: dict | None,
                overrides: dict | None):
    """The case's setup, parameters (None: the robot's files) and the controller's gains,
    with the overrides of :mod:`pkm_pin.studies.factors` applied."""
    from ..description.params import load_params, parse_params
    from ..description.resources import robot_file
    from ..description.setup import parse_setup
    from . import factors

    f = factors.facts(robot_name, overrides)
    params = None
    if f.params_data is not None:
        params = parse_params(f.params_data, f"{robot_file(robot_name, 'toml')} with "
                                             f"{sorted(k for k in overrides if k[:6] == 'robot.')}")
    if f.setup_data is None:
        setup = robot_setup(robot_name)
    else:
        n_legs = (params or load_params(robot_file(robot_name, "toml"))).n_legs
        setup = parse_setup(f.setup_data, n_legs, f"{robot_file(robot_name, 'setup')} with "
                                                  f"{sorted(k for k in overrides if k[:6] == 'setup.')}")
    if f.gains.get(controller) or controller in f.scales or "*" in f.scales:
        from ..control.imported import is_import_path

        if is_import_path(controller):
            base = gains
        else:
            # The file's gains at the joint (converted first when the, possibly overridden,
            # setup reads them at the motor): overrides and scales act on these, as
            # setup_gains' overrides do (a scale commutes with the conversion).
            from ..control.registry import file_gains_at_joint

            base = file_gains_at_joint(setup, controller)
            base = {**base, **(gains or {})}
        gains = factors.case_gains(controller, base, f)
    return setup, params, gains


def run_case(robot_name: str, controller: str, accel_g: float, speed: float, payload: float,
             cycles: int, sensors: SensorModel | None = None,
             progress: ProgressOption = "auto", reading: Reading | None = None,
             gains: dict | None = None, overrides: dict | None = None) -> Run:
    """One closed-loop run on the robot's plant under the scenario conditions above, on its
    pick-and-place cycle at ``accel_g`` [G] and ``speed`` [m/s] with ``payload`` [kg].
    ``progress``: as :func:`run_scenario`'s. ``gains``: the controller's (an import path's
    keyword arguments, or a registered one's replacements of the setup's); ``overrides``:
    factor -> value (:mod:`pkm_pin.studies.factors`)."""
    progress = resolve_progress(progress, f"{controller}, {accel_g:g} G", "step")
    sc = Scenario(id=0, payload=payload, cycles=cycles, table="", accel_g=accel_g, speed=speed)
    return _run(robot_name, controller, sc, None, sensors, progress, record=False,
                reading=reading, gains=gains, overrides=overrides)


def run_reference(robot_name: str, controller: str, traj: Trajectory, payload: float = 0.0,
                  sensors: SensorModel | None = None, progress: Progress | None = None,
                  reading: Reading | None = None, gains: dict | None = None,
                  scenario: dict | None = None) -> Run:
    """One closed-loop run along a given reference (a G-code program or a cycle sampled at the
    robot's period, e.g. by ``pkm-pin simulate --gcode``) under the scenario conditions above
    with ``payload`` [kg] (the reading's ``cycle`` does not apply)."""
    if reading is not None and reading.cycle != "widened":
        raise ParameterError("reading.cycle", reading.cycle, "applies to the setup's "
                             "pick-and-place scenarios only, not to a given reference")
    sc = Scenario(id=0, payload=payload, cycles=int(traj.spec.get("n_cycles", 1)), table="",
                  accel_g=1.0, speed=1.0)
    run = _run(robot_name, controller, sc, None, sensors, progress, record=False,
               reading=reading, gains=gains, traj=traj)
    if scenario is not None:
        run.meta = replace(run.meta, scenario=scenario)
    return run


def run_scenario(robot_name: str, scenario: int, controller: str,
                 sensors: SensorModel | None = None, progress: ProgressOption = "auto",
                 cycles: int | None = None, reading: Reading | None = None,
                 gains: dict | None = None, overrides: dict | None = None) -> Run:
    """Scenario ``scenario`` of the robot's setup file with one controller (``cycles``
    overrides the scenario's number of cycles), under ``reading`` (default: the default
    reading; :class:`~pkm_pin.sim.reading.Reading`): the controllers' model (payload known,
    split), anti-windup, the velocity estimator and encoder noise (unless ``sensors`` is
    given), the cycle, the feedforward's timing in the hold, the torque limit and the delay.

    ``progress``: ``"auto"`` (a bar in a terminal or a notebook), ``True``, ``False``/``None``
    or a callable ``progress(done, total)`` called after each control period
    (:mod:`pkm_pin.progress`)."""
    setup = robot_setup(robot_name)
    sc = get_scenario(setup, scenario)
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int)
                               or cycles < 1):
        raise ParameterError("cycles", cycles, "must be an integer >= 1")
    if cycles is not None:  # the run's scenario is the one run: its metadata says so
        sc = replace(sc, cycles=cycles)
    progress = resolve_progress(progress, f"{controller}, scenario {scenario}", "step")
    return _run(robot_name, controller, sc, None, sensors, progress, record=True,
                reading=reading, gains=gains, overrides=overrides)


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
    E_tau_per_cycle: float = float("nan")
    E_tau_per_s: float = float("nan")


def sweep_id(setup: RobotSetup) -> int:
    """The scenario number of the sweep: the one after the robot's last scenario (4 for the
    Delta, as the paper numbers it)."""
    return max(setup.scenarios, default=0) + 1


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
            "paper RMSE_T", "paper RMSE_J", "paper E_Γ", "E_Γ per cycle", "E_Γ per s",
            "peak |Γ| / ref. peak [N m]", "saturated", "peak |q̇| [rad/s]", "wall [s]"]
    for sc, ctls in by.items():
        for name, r in ctls.items():
            p = r.paper
            rows.append([str(sc), name, f"{r.rmse_T_mm:.4f}", f"{r.rmse_J_deg:.4f}",
                         f"{r.E_tau:.4g}", *(("—",) * 3 if p is None else
                                             (f"{p[0]:.4f}", f"{p[1]:.4f}", _fmt(p[2], ".4g"))),
                         _fmt(r.E_tau_per_cycle, ".4g"), _fmt(r.E_tau_per_s, ".4g"),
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
                         "", "", "", "", "", ""])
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
