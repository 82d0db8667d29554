"""A controller of the user's own: the public protocol (reset(ctx), torque(k, q, qd)), the
optional Controller helper, controllers by import path 'module:Class' in simulate, reproduce and
studies, and the cache key that follows the controller's source file."""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import PIDFF, Controller, PIDGains
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


class PlainPDFF:
    """No base class, no registration: PD + the context's feedforward."""

    def __init__(self, Kp, Kd):
        self.Kp, self.Kd = np.asarray(Kp, float), np.asarray(Kd, float)
        self.gains = {"Kp": Kp, "Kd": Kd}

    def reset(self, ctx):
        self.ref, self.ff = ctx.reference, ctx.feedforward
        assert ctx.reference.t is not None and ctx.reference.X.shape[1] == 3
        assert ctx.period > 0 and ctx.torque_limit > 0 and ctx.model is not None

    def torque(self, k, q, qd):
        return self.ff[k] + self.Kp * (self.ref.q[k] - q) + self.Kd * (self.ref.qd[k] - qd)


def _short(robot, sc_id, seconds):
    setup = robot.setup
    k = int(round(seconds / setup.control_period))
    tr = scenario_plan(robot, setup, setup.scenarios[sc_id]).discretize(setup.control_period)
    return tr.head(k).to_joint_space(robot)


def _same_record(a, b):
    """Everything the loop records from the torque on, bit for bit."""
    for name in ("tau", "q", "X", "rod_force", "rod_force_internal", "tau_internal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.metrics() == b.metrics()
    assert a.meta.reference_peak_torque_nm == b.meta.reference_peak_torque_nm
    assert a.meta.controller_model == b.meta.controller_model


@pytest.mark.parametrize("robot_name, seconds", [("delta", 0.3), ("spider4", 0.08)])
def test_a_plain_object_is_recorded_as_the_shipped_law_it_equals(robot_name, seconds):
    """PD + feedforward written as a plain object equals PIDFF with Ki = 0 term for term
    (Ki·∫e adds exactly 0.0), so the loop must record the same run bit for bit: the torques, the
    states, E_Γ, saturation, the feedforward's peak and, on the redundant SPIDER4 (eq. 52 after
    torque()), the internal torque and the rod forces it causes."""
    robot = pkm_pin.load_robot(robot_name, friction=setup_friction(
        pkm_pin.robot.robot_setup(robot_name)))
    tr = _short(robot, 1 if robot_name == "delta" else 2, seconds)
    kp, kd = (800.0, 4.0) if robot_name == "delta" else (3500.0, 40.0)
    shipped = pkm_pin.simulate(robot, PIDFF(robot.simplified, PIDGains(Kp=kp, Kd=kd, Ki=0.0)),
                               tr)
    own = pkm_pin.simulate(robot, PlainPDFF(kp, kd), tr)
    assert own.complete and shipped.complete
    _same_record(own, shipped)
    assert own.meta.controller == "PlainPDFF"
    assert own.meta.gains == {"Kp": kp, "Kd": kd}
    if robot_name == "spider4":
        assert own.meta.redundancy_projection and own.metrics().internal_torque_rms < 1e-9


def test_the_controller_helper_needs_no_private_hook_and_gives_the_feedforward(delta):
    """Subclassing Controller: only torque() is written; has_feedforward = True fills self.ff
    with the context's feedforward (the model's torque along the reference)."""

    class FFOnly(Controller):
        name = "ff-only"
        has_feedforward = True

        def torque(self, k, q, qd):
            return self.ff[k]

    tr = _short(delta, 1, 0.1)
    ctl = FFOnly()
    run = pkm_pin.simulate(delta, ctl, tr)
    hand = delta.simplified.inverse_dynamics_many(tr.q, tr.qd, tr.qdd)
    np.testing.assert_allclose(ctl.ff, hand, rtol=0, atol=1e-12)  # same call: round-off only
    # Open loop: the applied torque is the feedforward itself (unsaturated at the Delta's 23 N m).
    np.testing.assert_array_equal(run.tau, ctl.ff)
    assert run.meta.controller == "ff-only" and ctl.model is delta.simplified


def test_a_torque_of_the_wrong_shape_is_one_line(delta):
    class Bad:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return np.zeros(2)

    with pytest.raises(pkm_pin.exceptions.ParameterError, match=r"controller Bad.*shape \(3,\)"):
        pkm_pin.simulate(delta, Bad(), _short(delta, 1, 0.01))


# -- a controller written from docs/controllers.md only, by import path --------------------------

DOCS = Path(__file__).resolve().parent.parent / "docs" / "controllers.md"


def _docs_controller() -> str:
    """The PD + gravity controller's code block of docs/controllers.md, as the user copies it."""
    text = DOCS.read_text(encoding="utf-8")
    section = text[text.index("## A PD + gravity controller"):]
    start = section.index("```python\n") + len("```python\n")
    return section[start:section.index("\n```", start)]


@pytest.fixture
def user_dir(tmp_path, monkeypatch):
    """A working directory with my_ctl.py from the docs (the module imported afresh)."""
    # One module per test and per pytest session (tmp_path's name repeats across sessions in one
    # process, e.g. mutmut's stats run then its forked mutant runs: a stale import).
    mod = f"my_ctl_{tmp_path.name.replace('-', '_')}_{zlib.crc32(str(tmp_path).encode()):08x}"
    (tmp_path / f"{mod}.py").write_text(_docs_controller() + "\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path, f"{mod}:PDGravity"


def _pd_gravity_by_hand(run, kp, kd):
    """PD + gravity written out from the recorded signals: G(q_meas) + Kp e + Kd ė."""
    robot = pkm_pin.load_robot("delta")
    return np.array([robot.simplified.G(q) + kp * (qd_ - q) + kd * (vd - v)
                     for q, v, qd_, vd in zip(run.q_meas, run.qd_meas, run.q_d, run.qd_d,
                                              strict=True)])


def test_docs_controller_runs_in_simulate(user_dir):
    """pkm-pin simulate --controller module:Class --gain ...: the run is the documented law
    with the given gains, sample for sample (the Delta's 23 N m limit is not reached: checked)."""
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    tmp, path = user_dir
    assert main(["-q", "simulate", "delta", "--controller", path, "--gain", "Kp=800",
                 "--gain", "Kd=4", "--cycle", "pick-place", "--accel-g", "5", "--speed", "1.5",
                 "--out", str(tmp / "pdg.npz")]) == 0
    run = Run.load(tmp / "pdg.npz")
    assert run.meta.controller == "pd-gravity" and run.meta.gains == {"Kp": 800.0, "Kd": 4.0}
    assert run.metrics().saturated_fraction == 0.0
    # Same formula, evaluated here: only the order of floating-point operations can differ.
    np.testing.assert_allclose(run.tau, _pd_gravity_by_hand(run, 800.0, 4.0), rtol=0,
                               atol=1e-9)


def test_docs_controller_runs_in_reproduce(user_dir):
    """pkm-pin reproduce --controllers ff-st-smc module:Class: both rows, and the own
    controller's figures are those of the same case run directly (one engine, one result)."""
    import json

    from pkm_pin.studies.scenarios import run_scenario
    from pkm_pin.ui.cli import main

    tmp, path = user_dir
    out = tmp / "rep.json"
    assert main(["-q", "reproduce", "delta", "--quick", "--scenarios", "1", "--workers", "0",
                 "--controllers", "ff-st-smc", path, "--gain", "Kp=800", "--gain", "Kd=4",
                 "--json", str(out)]) == 0
    rows = {r["controller"]: r for r in json.loads(out.read_text())["results"]}
    assert set(rows) == {"ff-st-smc", path}
    direct = run_scenario("delta", 1, path, cycles=1, gains={"Kp": 800.0, "Kd": 4.0}).metrics()
    assert rows[path]["rmse_T_mm"] == direct.rmse_T_mm and rows[path]["E_tau"] == direct.E_tau


def _study(tmp, path, kps=(400.0, 1600.0)):
    f = tmp / "pdg.toml"
    f.write_text(f"""[study]
name = "pdg"
robot = "delta"
scenarios = [1]
controllers = ["ff-st-smc", "{path}"]
design = "full-factorial"
cycles = 1

[gains."{path}"]
Kp = 800.0
Kd = 4.0

[factors]
"gains.{path}.Kp" = {list(kps)}
""", encoding="utf-8")
    return f


def test_docs_controller_runs_in_a_study_on_two_workers(user_dir):
    """A study file naming the controller, on 2 local Dask workers: needs --allow-import; then
    every case runs, the Kp column is in the table, a stiffer PD tracks better (the error a PD
    loop leaves against the unmodelled inertia falls as Kp rises), and FF-ST-SMC's rows do not
    depend on the other controller's gain."""
    from pkm_pin.studies.study import read_table
    from pkm_pin.ui.cli import main

    tmp, path = user_dir
    f = _study(tmp, path)
    assert main(["-q", "study", str(f), "--out", str(tmp / "o"), "--workers", "2"]) == 2
    assert main(["-q", "study", str(f), "--out", str(tmp / "o"), "--workers", "2",
                 "--allow-import"]) == 0
    rows = read_table(tmp / "o" / "pdg.parquet")
    assert [r["status"] for r in rows] == ["ok"] * 4
    col = f"gains.{path}.Kp"
    pd = {r[col]: r["rmse_T_mm"] for r in rows if r["controller"] == path}
    ff = [r["rmse_T_mm"] for r in rows if r["controller"] == "ff-st-smc"]
    assert pd[1600.0] < pd[400.0]
    assert ff[0] == ff[1]


def test_an_edited_controller_recomputes_its_cached_cases(user_dir):
    """The cache key holds the controller file's hash: after an edit, its cases are computed
    again (with the new code: doubling Kd changes the result) and FF-ST-SMC's are served from
    the cache."""
    from pkm_pin.studies.executor import CaseCache, case_keys, run_cases
    from pkm_pin.studies.study import load_study, run_case_spec

    tmp, path = user_dir
    st = load_study(_study(tmp, path, kps=(800.0,)), allow_imports=True)
    cache = CaseCache(tmp / "c")
    first = run_cases(st.cases, cache=cache, workers=0)
    keys = case_keys(st.cases)
    calls = []

    def counted(spec, key, keep):
        calls.append(spec.controller)
        return run_case_spec(spec, key, keep)

    run_cases(st.cases, cache=cache, workers=0, fn=counted)
    assert calls == []  # all from the cache
    mod = tmp / f"{path.split(':')[0]}.py"
    mod.write_text(mod.read_text().replace("self.Kd * ed", "2.0 * self.Kd * ed"))
    keys2 = case_keys(st.cases)
    ctl = [c.controller for c in st.cases]
    assert [k1 == k2 for k1, k2, c in zip(keys, keys2, ctl, strict=True)] == \
        [c == "ff-st-smc" for c in ctl]
    second = run_cases(st.cases, cache=cache, workers=0, fn=counted)
    assert calls == [path]
    old, new = (next(r for r in rows if r["controller"] == path) for rows in (first, second))
    assert new["rmse_T_mm"] != old["rmse_T_mm"]


def test_a_module_that_does_not_import_is_a_one_line_row(tmp_path):
    """A case whose controller's module cannot be imported (as on a worker without the user's
    path): a row with status error and one line naming the module; never a traceback."""
    from pkm_pin.studies.study import CaseSpec, run_case_spec

    row = run_case_spec(CaseSpec("delta", 1, "1", "no_such_ctl_module:PD", {
        f: getattr(pkm_pin.sim.Reading(), f) for f in pkm_pin.sim.Reading.__dataclass_fields__},
        cycles=1))
    assert row["status"] == "error" and "\n" not in row["error"]
    assert "cannot import module 'no_such_ctl_module'" in row["error"]


def test_a_study_file_cannot_name_a_file_path(tmp_path):
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.studies.study import load_study

    f = _study(tmp_path, "../evil.py:PD")
    with pytest.raises(ParameterError, match=r"import path 'module:Class'.*no file path"):
        load_study(f, allow_imports=True)


# -- any reference in simulate ----------------------------------------------------------------------

PROGRAM = """G21 G90 G17 G94
G1 X0 Y0 Z0 F3000
G1 X10 Y0
G55
G1 X10 Y10 Z0
M2
"""


def test_simulate_runs_a_gcode_program_at_its_origin_and_work_offset(tmp_path):
    """--gcode with --origin (G54) and --work-offset: the run's reference starts at the G54 zero
    and ends, after G55, at the G55 offset + (10, 10, 0) mm, as the program says; the metadata
    says which program ran."""
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    prog = tmp_path / "p.ngc"
    prog.write_text(PROGRAM)
    out = tmp_path / "g.npz"
    assert main(["-q", "simulate", "delta", "--controller", "pidff", "--gcode", str(prog),
                 "--origin", "0", "0", "-450", "--work-offset", "G55=5,-5,-455",
                 "--out", str(out)]) == 0
    run = Run.load(out)
    # The planner ends exactly at the programmed point; 1e-9 m covers its round-off.
    np.testing.assert_allclose(run.X_d[0], [0.0, 0.0, -0.450], atol=1e-9)
    np.testing.assert_allclose(run.X_d[-1], [0.015, 0.005, -0.455], atol=1e-9)
    assert run.complete and run.meta.scenario["gcode"] == str(prog)
    assert run.metrics().rmse_T_mm < 1.0  # a slow 50 mm/s program: sub-mm tracking


def test_simulate_runs_a_cycle_at_the_given_peak_and_payload(tmp_path):
    """--cycle adept --accel-g 4 --speed 1: the reference's peak Cartesian acceleration is the
    one asked (second differences at 1 kHz of the jerk-limited law: within 2 %), the payload is on
    the plant."""
    from pkm_pin.reference.motion import G0
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    out = tmp_path / "a.npz"
    assert main(["-q", "simulate", "delta", "--cycle", "adept", "--accel-g", "4", "--speed", "1",
                 "--payload", "0.1", "--out", str(out)]) == 0
    run = Run.load(out)
    dt = run.meta.control_period_s
    acc = np.linalg.norm(np.diff(run.X_d, 2, axis=0), axis=1) / dt**2
    assert acc.max() == pytest.approx(4 * G0, rel=0.02)
    assert run.meta.payload_kg == 0.1 and run.complete


def test_simulate_reading_fields_are_checked_one_line(tmp_path, capsys):
    """--reading sets every field of the reading (recorded in the run); a bad value is one line
    naming the field and the allowed values."""
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    out = tmp_path / "r.npz"
    assert main(["-q", "simulate", "delta", "--cycle", "pick-place", "--accel-g", "2.5",
                 "--speed", "1.0", "--reading", "velocity=exact,delay=1",
                 "--reading", "encoder_noise=0.5,noise_seed=3,payload_known=true",
                 "--out", str(out)]) == 0
    rd = Run.load(out).meta.reading
    assert (rd["velocity"], rd["delay"], rd["encoder_noise"], rd["noise_seed"],
            rd["payload_known"]) == ("exact", 1, 0.5, 3, True)
    for bad, msg in (("delay=2", r"--reading delay=2: allowed \['0', '1'\]"),
                     ("velocity=kalman", r"allowed \['lowpass-difference', 'difference'"),
                     ("encoder_noise=-1", r"encoder_noise.*-1\.0.*>= 0"),
                     ("colour=red", r"expected FIELD=VALUE, fields \['torque_limit'")):
        assert main(["simulate", "delta", "--reading", bad, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and __import__("re").search(msg, err[0]), err


# -- what a new user met (issue 21's timing run, session 6) ----------------------------------------

def test_a_controller_that_raises_is_one_line_naming_its_class(user_dir, capsys):
    """A per-joint gain list of the wrong length (two gains on the 3-joint Delta) made numpy
    raise inside the user's torque(): a traceback and exit 1 ("plant diverged"). Now: exit 2
    (bad input) and one line naming the controller's module:Class, the call, the time of the
    first sample and numpy's message."""
    from pkm_pin.ui.cli import main

    tmp, path = user_dir
    assert main(["-q", "simulate", "delta", "--controller", path, "--gain", "Kp=800,800",
                 "--gain", "Kd=4", "--cycles", "1", "--out", str(tmp / "x.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    assert f"({path})" in err and "torque(0, q, qd) at t = 0.000000 s raised ValueError" in err


def test_a_file_path_controller_says_the_module_name_to_give(user_dir, capsys):
    from pkm_pin.ui.cli import main

    tmp, path = user_dir
    mod, cls = path.split(":")
    assert main(["-q", "simulate", "delta", "--controller", f"{mod}.py:{cls}", "--cycles", "1",
                 "--out", str(tmp / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert f"give {mod}:{cls}" in err and "Traceback" not in err, err


def test_the_study_line_says_how_many_cases_came_from_the_cache(tmp_path, capsys):
    """The second run of the same study computes nothing, and says so (a user needed --dry-run
    to see that an edit recomputed)."""
    from pkm_pin.ui.cli import main

    f = tmp_path / "one.toml"
    f.write_text('[study]\nname = "one"\nrobot = "delta"\nscenarios = [1]\n'
                 'controllers = ["pidff"]\ndesign = "list"\ncycles = 1\n'
                 '[[case]]\ndelay = 0\n', encoding="utf-8")
    for expect in ("1 computed, 0 from the cache", "0 computed, 1 from the cache"):
        assert main(["study", str(f), "--out", str(tmp_path / "o"), "--workers", "0"]) == 0
        assert expect in capsys.readouterr().out


def test_a_study_gain_the_class_does_not_take_is_refused_when_read(user_dir):
    """[gains."my_ctl:PDGravity"] with a name its __init__ does not take (Ki on a PD), or
    without a required one, was accepted by --dry-run and failed as cached error rows; it is
    refused when the file is read, naming the gain and what the class takes."""
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.studies.study import load_study

    tmp, path = user_dir
    f = _study(tmp, path)
    f.write_text(f.read_text().replace("Kd = 4.0\n", "Kd = 4.0\nKi = 1.0\n"))
    with pytest.raises(ParameterError, match=r"gains\.\"[^\"]+\"\.Ki.*unknown gain: .* takes "
                                             r"\['Kp', 'Kd'\]"):
        load_study(f, allow_imports=True)
    f.write_text(f.read_text().replace("Kd = 4.0\nKi = 1.0\n", ""))
    with pytest.raises(ParameterError, match=r"misses \['Kd'\]"):
        load_study(f, allow_imports=True)
