"""The paper's Delta scenarios (§VI-C, Tables VII–IX, Figs. 23–24) and their reproduction.

Plant conditions (what the controllers' simplified model does not contain): rod inertia and the
plate as a free body (the constrained plant), actuator friction (assumed: viscous
0.01 N m s/rad, Coulomb 0.05 N m, tanh-smoothed over 0.05 rad/s; the paper neglects friction in
its model, Assumption 1, and does not identify it), the payload (scenario 2 and the sweep's
payload half; the controllers' model has none), the encoder of :mod:`pkm_pin.sensors`, the
23 N m torque saturation. Controller period 1 ms. Gains: Table VI.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .controllers import make_controller
from .exceptions import ParameterError
from .io import atomic_write_text
from .plant import Friction
from .robot import load_robot
from .runs import Run
from .sensors import SensorModel
from .simplified import SimplifiedModel
from .simulation import simulate
from .trajectory import pick_and_place

DELTA_FRICTION = Friction(viscous=np.full(3, 0.01), coulomb=np.full(3, 0.05))
CONTROL_PERIOD = 1e-3  #: Delta controller period [s] (paper §VI-A1b: 1 kHz)


@dataclass(frozen=True)
class Scenario:
    """One experiment: a pick-and-place cycle, its payload and number of cycles."""

    id: int
    accel_g: float
    speed: float
    payload: float
    cycles: int
    table: str

    @property
    def label(self) -> str:
        return (f"{self.accel_g:g} G, {self.speed * 1e3:.0f} mm/s, payload "
                f"{self.payload * 1e3:.0f} g, {self.cycles} cycle(s)")


DELTA_SCENARIOS = {
    1: Scenario(1, 2.5, 1.5, 0.0, 10, "VII"),
    2: Scenario(2, 20.0, 2.15, 0.21, 2, "VIII"),
    3: Scenario(3, 30.0, 2.65, 0.0, 2, "IX"),
}

#: The paper's measured figures: RMSE_T [mm], RMSE_J [deg], E_Γ [N m].
PAPER_TABLES = {
    1: {"pidff": (0.1392, 0.0362, 2.9486e4), "ff-st-smc": (0.1031, 0.025, 2.3737e4)},
    2: {"pidff": (1.9177, 0.4355, 1.5025e4), "ff-st-smc": (0.8064, 0.2024, 1.1706e4)},
    3: {"pidff": (1.0732, 0.2916, 1.1556e4), "ff-st-smc": (0.8058, 0.2074, 9.7987e3)},
}

SWEEP_ACCELS_G = (2.5, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)


def sweep_speed(accel_g: float) -> float:
    """Speed limit for an acceleration of the sweep [m/s]: piecewise linear through the
    paper's (2.5 G, 1.5), (20 G, 2.15), (30 G, 2.65)."""
    return float(np.interp(accel_g, [2.5, 20.0, 30.0], [1.5, 2.15, 2.65]))


def run_delta(controller: str, accel_g: float, speed: float, payload: float, cycles: int,
              sensors: SensorModel | None = None, progress: bool = False,
              meta: dict | None = None) -> Run:
    """One closed-loop run on the Delta plant under the scenario conditions above."""
    robot = load_robot("delta", payload=payload, friction=DELTA_FRICTION)
    model = SimplifiedModel(robot.params, robot.kin, split=0.5, payload=0.0)
    ctl = make_controller(controller, model)
    plan = pick_and_place(accel_g, speed)
    traj = plan.discretize(CONTROL_PERIOD, robot, n_cycles=cycles)
    # Reach, singularity and joint speed must hold (raises TrajectoryInfeasible); the torque may
    # exceed the motors: it is saturated, as on the drives, and the run reports by how much.
    traj.check(robot, torque_limit=np.inf)
    return simulate(robot, ctl, traj, sensors=sensors, progress=progress, meta=meta)


def run_scenario(scenario: int, controller: str, sensors: SensorModel | None = None,
                 progress: bool = False) -> Run:
    """Scenario 1, 2 or 3 of the paper with one controller."""
    if scenario not in DELTA_SCENARIOS:
        raise ParameterError("scenario", scenario, f"allowed: {sorted(DELTA_SCENARIOS)} "
                             "(4, the sweep, runs with 'reproduce')")
    sc = DELTA_SCENARIOS[scenario]
    return run_delta(controller, sc.accel_g, sc.speed, sc.payload, sc.cycles, sensors,
                     progress, meta={"scenario": asdict(sc)})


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
    wall_s: float
    complete: bool
    paper: tuple[float, float, float] | None = None


def _result(sc_id, label, ctl, run: Run) -> ScenarioResult:
    m = run.metrics()
    paper = PAPER_TABLES.get(sc_id, {}).get(ctl) if isinstance(sc_id, int) else None
    return ScenarioResult(sc_id, label, ctl, m.rmse_T_mm, m.rmse_J_deg, m.E_tau, m.max_T_mm,
                          m.tau_max, m.saturated_fraction,
                          run.meta.get("reference_peak_torque_nm", float("nan")),
                          getattr(run, "wall_time_s", float("nan")), run.complete, paper)


def reproduce_delta(scenarios=(1, 2, 3, 4), controllers=("pidff", "ff-st-smc"),
                    sweep_accels=SWEEP_ACCELS_G, sweep_cycles: int = 2, progress: bool = False,
                    cycles_override: int | None = None) -> list[ScenarioResult]:
    """Run the paper's Delta scenarios; scenario 4 is the RMSE sweep with/without payload."""
    out = []
    for sc_id in scenarios:
        if sc_id in DELTA_SCENARIOS:
            sc = DELTA_SCENARIOS[sc_id]
            cyc = cycles_override or sc.cycles
            for ctl in controllers:
                run = run_delta(ctl, sc.accel_g, sc.speed, sc.payload, cyc, progress=progress)
                out.append(_result(sc_id, sc.label, ctl, run))
        elif sc_id == 4:
            for payload in (0.0, 0.21):
                for a in sweep_accels:
                    for ctl in controllers:
                        run = run_delta(ctl, a, sweep_speed(a), payload,
                                        cycles_override or sweep_cycles, progress=progress)
                        out.append(_result(f"4 ({a:g} G, {payload * 1e3:.0f} g)",
                                           f"{a:g} G, {sweep_speed(a) * 1e3:.0f} mm/s, payload "
                                           f"{payload * 1e3:.0f} g", ctl, run))
        else:
            raise ParameterError("scenario", sc_id, "allowed: 1, 2, 3, 4")
    return out


def _improvement(a: float, b: float) -> float:
    return 100.0 * (a - b) / a


def results_table(results: list[ScenarioResult], markdown: bool = False) -> str:
    """Per scenario: PIDFF and FF-ST-SMC simulated (and the paper's), improvement in %."""
    by = {}
    for r in results:
        by.setdefault(r.scenario, {})[r.controller] = r
    rows = []
    head = ["scenario", "controller", "RMSE_T [mm]", "RMSE_J [deg]", "E_Γ [N m]",
            "paper RMSE_T", "paper RMSE_J", "paper E_Γ", "peak |Γ| / ref. peak [N m]",
            "saturated", "wall [s]"]
    for sc, ctls in by.items():
        for name, r in ctls.items():
            p = r.paper
            rows.append([str(sc), name, f"{r.rmse_T_mm:.4f}", f"{r.rmse_J_deg:.4f}",
                         f"{r.E_tau:.4g}", *(("—",) * 3 if p is None else
                                             (f"{p[0]:.4f}", f"{p[1]:.4f}", f"{p[2]:.4g}")),
                         f"{r.tau_max:.1f} / {r.reference_peak_torque_nm:.1f}",
                         f"{100 * r.saturated_fraction:.1f} %", f"{r.wall_s:.1f}"])
        if "pidff" in ctls and "ff-st-smc" in ctls:
            a, b = ctls["pidff"], ctls["ff-st-smc"]
            p1, p2 = a.paper, b.paper
            imp = [_improvement(a.rmse_T_mm, b.rmse_T_mm), _improvement(a.rmse_J_deg, b.rmse_J_deg),
                   _improvement(a.E_tau, b.E_tau)]
            pimp = None if p1 is None else [_improvement(x, y) for x, y in zip(p1, p2,
                                                                                strict=True)]
            rows.append([str(sc), "improvement", *(f"{x:+.1f} %" for x in imp),
                         *(("—",) * 3 if pimp is None else (f"{x:+.1f} %" for x in pimp)),
                         "", "", ""])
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
