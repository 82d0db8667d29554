"""The paper's scenarios reproduced: the default-reading table (beside the paper's), and the
robustness of its claims over the shipped studies' readings (``studies/files/<robot>-*.toml``).

Both go through the study engine (:mod:`pkm_pin.studies.executor`): the default reading's
cases are the same specs as the studies' baseline cases, so a cache shared by the two computes
them once.
"""

from __future__ import annotations

from pathlib import Path

from ..exceptions import ParameterError
from ..progress import ProgressOption
from ..robot import robot_setup
from ..sim.reading import Reading
from .executor import CaseCache, OnDone, run_cases
from .scenarios import ScenarioResult, _scenarios, scenario_controllers, sweep_id
from .study import CaseSpec, Study, load_study

#: The shipped study files.
STUDY_DIR = Path(__file__).resolve().parent / "files"


def shipped_studies(robot: str) -> list[Path]:
    """The robustness studies shipped for ``robot`` (``<robot>-*.toml``), sorted."""
    return sorted(STUDY_DIR.glob(f"{robot}-*.toml"))


def default_cases(robot_name: str, scenarios=None, controllers=None, sweep_accels=None,
                  cycles_override: int | None = None, reading: Reading | None = None,
                  gains: dict[str, dict] | None = None) -> list[CaseSpec]:
    """The cases of the paper's scenarios (and the sweep, numbered after the last scenario)
    with each compared controller, at one reading (default: the default reading); ``gains``:
    controller -> its gains (an import path's keyword arguments, or replacements of the
    setup's)."""
    gains = gains or {}
    setup = robot_setup(robot_name)
    rd = (Reading() if reading is None else reading).to_dict()
    sweep_no = sweep_id(setup) if setup.sweep is not None else None
    allowed = sorted(_scenarios(setup)) + ([] if sweep_no is None else [sweep_no])
    if scenarios is None:
        scenarios = allowed
    for sc_id in scenarios:
        if sc_id not in allowed:
            raise ParameterError("scenario", sc_id, f"allowed: {allowed}", setup.file)
    cases = []
    for sc_id in scenarios:
        if sc_id != sweep_no:
            sc = setup.scenarios[sc_id]
            for ctl in (scenario_controllers(setup, sc) if controllers is None else controllers):
                cases.append(CaseSpec(robot_name, sc_id, str(sc_id), ctl, rd,
                                      cycles=cycles_override, gains=gains.get(ctl)))
            continue
        sw = setup.sweep
        for payload in sw.payloads:
            for a in (sw.accels_g if sweep_accels is None else sweep_accels):
                for ctl in (setup.scenario_controllers if controllers is None else controllers):
                    cases.append(CaseSpec(robot_name, sc_id, f"{sc_id} ({a:g} G, "
                                          f"{payload * 1e3:.0f} g)", ctl, rd, accel_g=float(a),
                                          speed_m_s=float(sw.speed(a)),
                                          payload_kg=float(payload),
                                          cycles=cycles_override or sw.cycles,
                                          gains=gains.get(ctl)))
    return cases


def results_of(rows: list[dict], robot_name: str) -> list[ScenarioResult]:
    """The rows of default-reading cases as :class:`ScenarioResult` (with the paper's
    figures)."""
    setup = robot_setup(robot_name)
    out = []
    for r in rows:
        sweep = r["accel_g"] is not None
        if sweep:
            a, p = r["accel_g"], r["payload_kg"]
            sc_id, label, paper = r["label"], (f"{a:g} G, {setup.sweep.speed(a) * 1e3:.0f} mm/s,"
                                               f" payload {p * 1e3:.0f} g"), None
        else:
            sc = setup.scenarios[r["scenario"]]
            sc_id, label, paper = r["scenario"], sc.label, sc.paper.get(r["controller"])
        out.append(ScenarioResult(
            sc_id, label, r["controller"], r["rmse_T_mm"], r["rmse_J_deg"], r["E_tau"],
            r["max_T_mm"], r["tau_max"], r["saturated_fraction"],
            r.get("reference_peak_torque_nm", float("nan")), r["joint_speed_max"], r["wall_s"],
            r["status"] == "ok", paper, r["E_tau_per_cycle"], r["E_tau_per_s"]))
    return out


def reproduce(robot_name: str, scenarios=None, controllers=None, sweep_accels=None,
              cycles_override: int | None = None, workers: int = 0,
              scheduler: str | None = None, cache: CaseCache | None = None,
              on_done: OnDone | None = None, progress: ProgressOption = "auto"
              ) -> list[ScenarioResult]:
    """Run the paper's scenarios of a robot at the default reading, each with every compared
    controller; the number after the last scenario is the acceleration sweep (with and
    without payload).

    Args:
        scenarios: scenario numbers (default: all, and the sweep if the robot has one).
        controllers: default: the setup's ``scenarios.controllers``.
        sweep_accels: accelerations of the sweep [G] (default: the setup's).
        cycles_override: cycles of every run instead of the setup's.
        workers, scheduler, cache, on_done, progress: as
            :func:`pkm_pin.studies.executor.run_cases` (default: in this process, no cache, a
            bar of cases in a terminal or a notebook).
    """
    cases = default_cases(robot_name, scenarios, controllers, sweep_accels, cycles_override)
    rows = run_cases(cases, cache=cache, workers=workers, scheduler=scheduler, on_done=on_done,
                     progress=progress)
    return results_of(rows, robot_name)


def robustness_studies(robot_name: str) -> list[Study]:
    """The shipped studies of the robot, loaded."""
    return [load_study(p) for p in shipped_studies(robot_name)]
