"""Contract tests of session 6's core features (issue 26, item 3, wave 3, area ``core``), written
for the reviewer bugs of tools/planted_wave3_core.py that the suite missed (docs/planted_wave3_core.json):
ControllerError's line, the setup's gains under overrides, a study's gain replacement under
``gains.*`` and its check against the class's ``__init__``, SALib's indices of the verdict, the
study's "N computed, M from the cache" line and the cache's accounting, the in-process
reference cache, and the plant's fast paths (the same numbers as the straightforward
computation, a divergence's time and last finite state, the true closure gap).

Every expected value is worked out here independently: by hand (a scale times a gain, a count of
wins), from the robot's own TOML file, from Pinocchio's or SALib's own calls (never the code under
test read back).
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import tomllib
import warnings
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from pkm_pin.control.base import controller_label, controller_torque, reset_controller
from pkm_pin.control.imported import load_controller_class
from pkm_pin.control.registry import controller_for, setup_gains
from pkm_pin.description.resources import robot_file
from pkm_pin.dynamics.plant import Friction
from pkm_pin.exceptions import ControllerError, DivergenceError, ParameterError
from pkm_pin.robot import load_robot, robot_setup
from pkm_pin.ui import cli

# -- helpers --------------------------------------------------------------------------------------

CTL_SRC = '''
import numpy as np
from pkm_pin.control.laws import PIDFF


class Bad:
    def reset(self, ctx):
        raise KeyError("Kp")

    def torque(self, k, q, qd):
        return [1.0, 2.0][k]


class BadTorque:
    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return np.zeros(len(q)) if k < 3 else 1.0 / 0.0


class MyPID(PIDFF):
    pass


class NoneTorque:
    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return [None] * len(q)


class PD:
    def __init__(self, Kp, Kd=1.0):
        self.Kp, self.Kd = Kp, Kd

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return -self.Kp * q
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    """A user's controller module on sys.path (a fresh name per test: no import cache)."""
    name = "w3core_" + re.sub(r"\W", "_", tmp_path.name)
    (tmp_path / f"{name}.py").write_text(CTL_SRC)
    monkeypatch.syspath_prepend(str(tmp_path))
    return name


def _file_gains(robot: str, controller: str) -> dict:
    """The gains as the robot's setup TOML states them (read here with tomllib)."""
    with open(robot_file(robot, "setup"), "rb") as fh:
        table = tomllib.load(fh)["gains"][controller]
    return {k: v for k, v in table.items() if k != "source"}


def _cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(argv)
    return code, out.getvalue(), err.getvalue()


# -- ControllerError ------------------------------------------------------------------------------

def test_controller_error_line_names_module_class_the_call_and_the_time_in_seconds(user_module):
    bad = load_controller_class(f"{user_module}:Bad")()
    # reset raises a KeyError (not a ValueError/TypeError): still one ControllerError line.
    with pytest.raises(ControllerError) as e:
        reset_controller(bad, None)
    assert str(e.value) == f"controller Bad ({user_module}:Bad): reset(ctx) raised KeyError: 'Kp'"
    # sample 7 at t = 12.5 ms is printed in seconds, 6 decimals: 0.012500 s.
    with pytest.raises(ControllerError) as e:
        controller_torque(bad, 7, np.zeros(3), np.zeros(3), 0.0125)
    assert str(e.value) == (f"controller Bad ({user_module}:Bad): torque(7, q, qd) at t = "
                            "0.012500 s raised IndexError: list index out of range")


def test_controller_label_module_class_only_for_a_users_class(user_module):
    robot = load_robot("delta")
    shipped = controller_for(robot, "pidff")
    assert controller_label(shipped) == "pidff"  # pkm_pin's own: its run name alone
    mine = load_controller_class(f"{user_module}:MyPID")(None, shipped.gains)
    # a user's subclass inherits the shipped name: the module:Class tells them apart
    assert controller_label(mine) == f"pidff ({user_module}:MyPID)"


def test_cli_simulate_reports_a_raising_controller_in_one_line_exit_2(user_module, tmp_path):
    period = robot_setup("delta").control_period  # the setup file's period [s]
    code, _, err = _cli(["simulate", "delta", "--controller", f"{user_module}:BadTorque",
                         "--cycles", "1", "--out", str(tmp_path / "r.npz")])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    # it raises at sample 3: t = 3 periods, in seconds
    assert lines[0] == (f"pkm-pin simulate: error: controller BadTorque ({user_module}:BadTorque):"
                        f" torque(3, q, qd) at t = {3 * period:.6f} s raised ZeroDivisionError: "
                        "float division by zero")
    code, _, err = _cli(["simulate", "delta", "--controller", f"{user_module}:Bad", "--cycles",
                         "1", "--out", str(tmp_path / "r.npz")])
    assert code == 2
    assert err.strip() == (f"pkm-pin simulate: error: controller Bad ({user_module}:Bad): "
                           "reset(ctx) raised KeyError: 'Kp'")


@pytest.mark.parametrize("spec", ["ctls/my_ctl.py:PDGravity", "ctls/sub/my_ctl:PDGravity",
                                  "my_ctl.py:PDGravity", "C:\\ctls\\my_ctl.py:PDGravity",
                                  "ctls\\my_ctl.py:PDGravity"])
def test_a_file_path_controller_is_told_the_bare_module_name(spec, tmp_path):
    with pytest.raises(ParameterError) as e:
        load_controller_class(spec)
    assert str(e.value).endswith("put the file's folder on PYTHONPATH and give my_ctl:PDGravity")
    code, _, err = _cli(["simulate", "delta", "--controller", spec, "--out",
                         str(tmp_path / "r.npz")])
    assert code == 2 and err.strip().endswith("give my_ctl:PDGravity"), err


def test_a_torque_that_is_not_numbers_is_one_line_not_a_traceback(user_module, tmp_path):
    """(A real bug found in the review: a torque of None entries raised numpy's TypeError out of
    the closed loop, a traceback and exit 1.)"""
    code, _, err = _cli(["simulate", "delta", "--controller", f"{user_module}:NoneTorque",
                         "--cycles", "1", "--out", str(tmp_path / "r.npz")])
    assert code == 2
    assert err.strip().splitlines() == [
        f"pkm-pin simulate: error: parameter 'controller NoneTorque ({user_module}:NoneTorque): "
        "torque(0, q, qd)' = [None, None, None]: must return an array of shape (3,) of real "
        "numbers [N m]"]
    from pkm_pin.robot import load_closed_loop
    from pkm_pin.sim.generic_loop import track

    five = load_closed_loop(Path(__file__).resolve().parent.parent / "urdf" / "collection"
                            / "gepetto" / "5bar_linkage_iso3d" / "robot.urdf")
    m = five.mechanism
    q0 = five.kin.assemble(pin.neutral(m.model)[m.idx_q_act],
                           q_start=pin.neutral(m.model))[m.idx_q_act]
    q = np.tile(q0, (3, 1))
    with pytest.raises(ParameterError, match="of real numbers"):  # the any-robot tracker too
        track(five, load_controller_class(f"{user_module}:NoneTorque")(),
              np.array([0.0, 1e-3, 2e-3]), q, np.zeros_like(q), np.zeros_like(q))


# -- joint-side gains -----------------------------------------------------------------------------

def test_setup_gains_overrides_do_not_change_the_setup_files_gains():
    robot = load_robot("delta")
    file = _file_gains("delta", "pidff")  # Kp 720, Kd 2, Ki 3600 (paper Table VI)
    g = setup_gains(robot, "pidff", {"Kp": 5.0})
    assert g.to_dict()["Kp"] == [5.0] and g.to_dict()["Kd"] == [file["Kd"]]
    # the next case, without the override, has the file's gains again
    assert setup_gains(robot, "pidff").to_dict()["Kp"] == [file["Kp"]]
    assert controller_for(robot, "pidff").gains.to_dict()["Kp"] == [file["Kp"]]
    assert robot.setup.gain_table("pidff").values["Kp"] == file["Kp"]


# -- the gains.* factor ---------------------------------------------------------------------------

def test_a_study_gain_replacement_is_scaled_by_gains_star_not_replaced_by_the_file():
    from pkm_pin.studies.scenarios import _case_files

    file = _file_gains("delta", "pidff")
    _, _, gains = _case_files("delta", "pidff", {"Kp": 7.0}, {"gains.*": 2.0})
    # the study's Kp = 7 replaces the file's 720, then every gain x 2
    assert gains == {"Kp": 14.0, "Kd": 2 * file["Kd"], "Ki": 2 * file["Ki"]}


def _study(tmp_path, ctl: str, gains: str, factors: str = '"gains.*" = [0.5, 2.0]'):
    from pkm_pin.studies.study import load_study

    p = tmp_path / "s.toml"
    p.write_text('[study]\nrobot = "delta"\nscenarios = [1]\ndesign = "full-factorial"\n'
                 f'controllers = ["{ctl}"]\n[factors]\n{factors}\n[gains."{ctl}"]\n{gains}\n')
    return load_study(p, allow_imports=True)


def test_a_study_case_runs_the_replaced_gain_times_gains_star(tmp_path, monkeypatch):
    """Wiring: the study file's [gains."pidff"] Kp and a gains.* level reach the controller a
    case runs (the simulation itself replaced: it records the controller's gains)."""
    import pkm_pin.studies.scenarios as scenarios
    from pkm_pin.studies.study import run_case_spec

    st = _study(tmp_path, "pidff", "Kp = 7.0", '"gains.*" = [3.0]')
    seen = []

    def fake(robot, ctl, traj, **kw):
        seen.append(ctl.gains.to_dict())
        raise RuntimeError("recorded")
    monkeypatch.setattr(scenarios, "simulate", fake)
    (case,) = st.cases
    run_case_spec(case, "k")
    file = _file_gains("delta", "pidff")
    assert seen == [{"Kp": [21.0], "Kd": [3 * file["Kd"]], "Ki": [3 * file["Ki"]]}]


def test_an_imported_controllers_study_gains_are_checked_against_its_init(tmp_path, user_module):
    ctl = f"{user_module}:PD"  # PD(Kp, Kd=1.0)
    st = _study(tmp_path, ctl, "Kp = 2.0")
    assert [c.gains for c in st.cases] == [{"Kp": 2.0}, {"Kp": 2.0}]
    assert [c.overrides for c in st.cases] == [{"gains.*": 0.5}, {"gains.*": 2.0}]
    with pytest.raises(ParameterError) as e:  # Kp has no default: required
        _study(tmp_path, ctl, "Kd = 2.0")
    assert "misses ['Kp']" in str(e.value) and "s.toml" in str(e.value)
    with pytest.raises(ParameterError) as e:
        _study(tmp_path, ctl, "Kp = 2.0\nKi = 1.0")
    assert "unknown gain" in str(e.value) and "['Kp', 'Kd']" in str(e.value)


# -- SALib's indices of the verdict ---------------------------------------------------------------

def _rows(points, rmse_ff, label="1", status="ok"):
    out = []
    for p, b in zip(points, rmse_ff, strict=True):
        out.append({"label": label, "status": "ok", "controller": "pidff", "rmse_T_mm": 1.0, **p})
        out.append({"label": label, "status": status, "controller": "ff-st-smc",
                    "rmse_T_mm": b, **p})
    return out


def test_verdict_is_the_improvement_on_the_others_rmse_of_completed_runs():
    from pkm_pin.studies.designs import verdicts

    rows = [{"label": "x", "status": "ok", "controller": "pidff", "rmse_T_mm": 2.0},
            {"label": "x", "status": "ok", "controller": "ff-st-smc", "rmse_T_mm": 1.0}]
    assert verdicts(rows, []) == {"x": [({}, 50.0)]}  # 100 (2 - 1) / 2
    rows[1]["status"] = "incomplete"  # the proposed run did not finish: no verdict
    assert verdicts(rows, []) == {}


def _factors():
    from pkm_pin.studies.designs import Factor

    return [Factor("gains.*", low=0.5, high=2.0), Factor("setup.friction.coulomb", low=0.0,
                                                          high=0.1)]


def _points(n):
    return [{"gains.*": 0.5 + 1.5 * ((7 * i) % n) / n, "setup.friction.coulomb": 0.1 * i / n}
            for i in range(n)]


def test_sensitivity_counts_the_wins_and_takes_32_points(capsys, monkeypatch):
    import functools

    import pkm_pin.studies.designs as designs
    from pkm_pin.studies.designs import sensitivity

    fs = _factors()
    pts = _points(40)
    # ff-st-smc's RMSE 0.5 (wins, +50 %) where gains.* < 0.875, else 1.5 (loses): 10 of 40
    ff = [0.5 if p["gains.*"] < 0.875 else 1.5 for p in pts]
    assert sum(b < 1.0 for b in ff) == 10
    # (2 resamples: the confidence intervals are not what is tested, and SALib's are slow)
    sens = sensitivity(_rows(pts, ff), fs, resamples=2)
    assert [(e["wins"], e["points"]) for e in sens["1"]] == [(10, 40), (10, 40)]
    assert sens["1"][0]["factor"] == "gains.*"  # the verdict depends on it alone
    # MIN_POINTS = 32 (SALib's delta needs ~32): 32 points get indices, 31 none
    for n, has in ((32, True), (31, False)):
        p = _points(n)
        s = sensitivity(_rows(p, [0.5 if q["gains.*"] < 0.875 else 1.5 for q in p]), fs,
                        resamples=2)
        assert bool(s["1"]) is has, n
    # wiring: the study command's summary line (sensitivity() itself, with fewer resamples)
    monkeypatch.setattr(designs, "sensitivity", functools.partial(sensitivity, resamples=2))
    cli._print_sensitivity(SimpleNamespace(design="latin-hypercube", design_factors=fs),
                           _rows(pts, ff))
    assert "ff-st-smc wins at 10 of 40 points" in capsys.readouterr().out


def test_delta_indices_are_salibs_delta_raw_and_its_own_confidence():
    from SALib.analyze import delta

    from pkm_pin.studies.designs import delta_indices

    fs = _factors()
    pts = _points(40)
    y = [p["gains.*"] ** 2 + 3.0 * p["setup.friction.coulomb"] for p in pts]
    got = {e["factor"]: e for e in delta_indices(fs, pts, y, seed=3, resamples=3)}
    x = np.array([[p["gains.*"], p["setup.friction.coulomb"]] for p in pts])  # range values
    fmt = warnings.formatwarning  # SALib replaces it and prints bin notices: both kept here
    try:
        with warnings.catch_warnings(record=True):
            ref = delta.analyze({"num_vars": 2, "names": ["gains.*", "setup.friction.coulomb"],
                                 "bounds": [[0.5, 2.0], [0.0, 0.1]]}, x, np.array(y),
                                num_resamples=3, seed=3, print_to_console=False)
    finally:
        warnings.formatwarning = fmt
    for i, name in enumerate(["gains.*", "setup.friction.coulomb"]):
        # the same call on the same sample and seed: equal to round-off
        assert got[name]["delta"] == pytest.approx(ref["delta_raw"][i], abs=1e-12)
        assert got[name]["delta_conf"] == pytest.approx(ref["delta_raw_conf"][i], abs=1e-12)
        assert got[name]["S1"] == pytest.approx(ref["S1"][i], abs=1e-12)
        assert got[name]["S1_conf"] == pytest.approx(ref["S1_conf"][i], abs=1e-12)


# -- the study's report line and the cache accounting --------------------------------------------

STUDY = ('[study]\nname = "w3"\nrobot = "delta"\nscenarios = ["sweep"]\ncontrollers = ["pidff"]\n'
         'design = "list"\ncycles = 1\nsweep_accels_g = [5.0]\nsweep_payloads_kg = [0.0, 0.1]\n'
         '[[case]]\ndelay = 0\n[[case]]\ndelay = 1\n')


def test_study_last_line_counts_computed_and_cached_cases(tmp_path):
    (tmp_path / "s.toml").write_text(STUDY)  # 2 payloads x 2 readings x 1 controller: 4 cases
    argv = ["study", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workers", "0"]

    def line():
        code, out, _ = _cli(argv)
        assert code == 0
        return re.search(r"\((\d+) computed, (\d+) from the cache\)", out).groups()
    assert line() == ("4", "0")
    assert line() == ("0", "4")
    files = sorted((tmp_path / "out" / "cases").glob("*.json"))
    files[0].unlink()
    assert line() == ("1", "3")
    row = json.loads(files[1].read_text())
    row["controller"] = "ff-st-smc"  # an entry that is not its case's row: recomputed
    files[1].write_text(json.dumps(row))
    assert line() == ("1", "3")


def test_error_rows_are_cached_and_uncached_rows_are_not(tmp_path):
    from pkm_pin.studies.executor import CaseCache, run_cases
    from pkm_pin.studies.study import CaseSpec, _row

    calls = []

    def fn(spec, key, keep):
        calls.append(spec.reading["delay"])
        r = _row(spec, key)
        r.update(status="error", error="ValueError: boom")
        if spec.reading["delay"] == 2:
            r["_uncached"] = True  # e.g. a worker whose files differ
        return r
    cache = CaseCache(tmp_path)
    specs = [CaseSpec("delta", 1, "1", "pidff", {"delay": k}) for k in (0, 2)]
    run_cases(specs, cache=cache, workers=0, fn=fn, progress=None)
    assert calls == [0, 2] and len(list(cache.cases.glob("*.json"))) == 1
    calls.clear()
    rows = run_cases(specs, cache=cache, workers=0, fn=fn, progress=None)
    assert calls == [2]  # the error row came from the cache; the uncached one ran again
    assert [r["status"] for r in rows] == ["error", "error"]


# -- the in-process reference cache ---------------------------------------------------------------

@pytest.fixture
def reference_cache(monkeypatch):
    """The scenarios module with an empty cache and a planner that counts its calls (it hands
    out a copy of one real Delta reference per cycles count: the cache's bookkeeping is what is
    tested, the planning itself has its own tests)."""
    import pkm_pin.studies.scenarios as scenarios

    setup = robot_setup("delta")
    robot = load_robot("delta")
    sc = scenarios.get_scenario(setup, 1)
    real = {n: scenarios.scenario_reference(robot, setup, sc, n) for n in (1, 2)}
    calls = []

    def planner(rb, st, scn, cycles=None, cycle="widened"):
        calls.append((scn.payload, cycles, cycle))
        return scenarios._traj_copy(real[cycles or 1])
    monkeypatch.setattr(scenarios, "scenario_reference", planner)
    monkeypatch.setattr(scenarios, "_REFERENCES", type(scenarios._REFERENCES)())
    return SimpleNamespace(S=scenarios, robot=robot, setup=setup, sc=sc, calls=calls, real=real)


def _ref(rc, payload=0.0, cycles=1):
    return rc.S._cached_reference("delta", rc.robot, rc.setup, replace(rc.sc, payload=payload),
                                  cycles, "widened")


def test_reference_cache_plans_once_per_input_and_hands_out_copies(reference_cache):
    rc = reference_cache
    a = _ref(rc)
    q40 = a.q[40].copy()
    a.q[:] = 0.0  # what a run does with its reference stays its own
    b = _ref(rc)
    assert len(rc.calls) == 1 and b is not a
    np.testing.assert_array_equal(b.q[40], q40)
    c = _ref(rc, cycles=2)  # 2 cycles: another reference, with more samples
    assert len(rc.calls) == 2 and len(c.t) == len(rc.real[2].t) > len(b.t)


def test_reference_cache_budget_is_in_bytes_and_evicts_the_least_recently_used(reference_cache,
                                                                                monkeypatch):
    rc = reference_cache
    one = sum(getattr(rc.real[1], k).nbytes for k in ("t", "X", "Xd", "Xdd", "Xddd", "q", "qd",
                                                       "qdd") if getattr(rc.real[1], k) is not None)
    monkeypatch.setattr(rc.S, "REFERENCE_CACHE_BYTES", int(2.5 * one))  # room for 2
    _ref(rc, 0.0)   # A
    _ref(rc, 0.01)  # B
    _ref(rc, 0.0)   # A again: a hit, now the most recently used
    _ref(rc, 0.02)  # C: 3 x one > 2.5 x one, the least recently used (B) goes
    assert len(rc.calls) == 3 and len(rc.S._REFERENCES) == 2
    _ref(rc, 0.0)   # A: still cached
    _ref(rc, 0.02)  # C: still cached
    assert len(rc.calls) == 3
    _ref(rc, 0.01)  # B: planned again
    assert len(rc.calls) == 4


# -- the plant's fast paths -----------------------------------------------------------------------

FRICTION = Friction(viscous=np.array([0.02, 0.05, 0.1]), coulomb=np.array([0.3, 0.1, 0.2]),
                    smoothing=0.05)


def test_plant_stage_acceleration_is_constraint_dynamics_with_the_friction_by_hand(monkeypatch):
    """The stages' held torque and friction: the first stage of a step is Pinocchio's
    constraintDynamics with the tree torque built here, τ - (b q̇ + c tanh(q̇/s)) at the
    actuated joints (bit-identical: the same operations on the same numbers)."""
    from pkm_pin.dynamics import integrators

    rk4 = integrators.INTEGRATORS.get("rk4")
    first = []

    def recording(acc, integ, q, v, tau, h):
        first.append((q.copy(), v.copy(), acc(q, v, tau)))
        return rk4(acc, integ, q, v, tau, h)
    name = "w3core-recording-rk4"
    integrators.INTEGRATORS.register(name)(recording)
    try:  # the registry is the process's: undone, or a later test sees a fifth integrator
        robot = load_robot("delta", friction=FRICTION, integrator=name)
        p = robot.plant
        p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.1]))
        tau = np.array([1.0, -2.0, 0.5])
        p.step(tau, 2e-3)
        p.step(tau, 2e-3)
    finally:
        integrators.INTEGRATORS.unregister(name)
    q, v, a = first[-1]
    tree = np.zeros(p.model.nv)
    iv = p.mech.idx_v_act
    qd = v[iv]
    tree[iv] = tau - (FRICTION.viscous * qd + FRICTION.coulomb * np.tanh(qd / FRICTION.smoothing))
    data = p.model.createData()
    cdatas = pin.StdVec_RigidConstraintData()
    for cm in p.cmodels:
        cdatas.append(cm.createData())
    pin.initConstraintDynamics(p.model, data, p.cmodels, cdatas)
    expected = pin.constraintDynamics(p.model, data, q, v, tree, p.cmodels, cdatas, p.prox)
    # tanh and the products on floats vs numpy's: 1 ulp apart at most, ~1e-15 relative
    np.testing.assert_allclose(a, expected, rtol=1e-12, atol=1e-12)


def test_divergence_reports_the_time_and_the_last_finite_state():
    robot = load_robot("delta")
    p = robot.plant
    p.reset_actuated(np.array([0.5, 0.6, 0.7]))
    for _ in range(3):
        p.step(np.array([1.0, 1.0, 1.0]), 1e-3)  # max_step 1 ms: one substep a step
    q_ok, v_ok = p.q.copy(), p.v.copy()
    with pytest.raises(DivergenceError) as e:
        p.step(np.array([1e200, -1e200, 1e200]), 1e-3)  # inf - inf: NaN in the first substep
    assert e.value.t == pytest.approx(0.003, abs=1e-15)  # the last finite state's time
    np.testing.assert_array_equal(e.value.q, q_ok)
    np.testing.assert_array_equal(e.value.v, v_ok)
    assert "non-finite state" in str(e.value)


def _closure_gap(mech, q) -> float:
    """max over closures of the distance of its two frames, all frames placed by Pinocchio."""
    data = mech.model.createData()
    pin.framesForwardKinematics(mech.model, data, q)
    return max(float(np.linalg.norm(data.oMf[a].translation - data.oMf[b].translation))
               for a, b in mech.frame_pairs)


def test_residual_norm_is_the_largest_closure_gap_at_the_given_q():
    robot = load_robot("delta")
    mech = robot.mechanism
    q0 = robot.assemble_from_q(np.array([0.5, 0.6, 0.7]))
    q1 = q0.copy()
    q1[6] += 1e-3  # one passive joint bent: its leg's closures open
    q2 = q1.copy()
    q2[9] -= 2e-3
    gaps = []
    for q in (q1, q2):
        mech.residual_norm(q0)  # the model's data last computed at another configuration
        gaps.append(mech.residual_norm(q))
        # math.dist vs the norm of the difference: ~1 ulp of a 1e-3 m gap
        assert gaps[-1] == pytest.approx(_closure_gap(mech, q), rel=1e-12)
    assert gaps[0] > 1e-5 and gaps[1] > gaps[0]


def test_plate_pose_is_the_forward_kinematics_of_the_given_tree_configuration():
    robot = load_robot("delta")
    q_act = np.array([0.4, 0.45, 0.5])
    q1 = robot.assemble_from_q(q_act)
    robot.mechanism.residual_norm(robot.assemble_from_q(np.array([0.5, 0.6, 0.7])))
    # the analytic forward kinematics of the same angles; the assembled tree closes to 1e-12 m
    np.testing.assert_allclose(robot.plate_pose(q1).translation, robot.kin.fk(q_act),
                               atol=1e-10)


def test_spider4_step_after_its_rod_forces_is_the_step_alone_to_the_bit():
    """The rod forces' solve is kept for the next step's first stage: it must be exactly what
    that stage computes (the stages' settings), so a step after closure_forces is bit-identical
    to the same step without it."""
    s4 = load_robot("spider4")
    q0 = s4.kin.ik(np.array([0.03, -0.02, -0.75]))
    tau = np.array([2.0, -1.0, 0.5, 1.0])
    out = []
    for with_forces in (False, True):
        p = s4.plant
        p.reset_actuated(q0)
        if with_forces:
            s4.rod_forces(p.q, p.v, tau)
        p.step(tau, 4e-4)
        out.append((p.q.copy(), p.v.copy()))
    np.testing.assert_array_equal(out[0][0], out[1][0])
    np.testing.assert_array_equal(out[0][1], out[1][1])
