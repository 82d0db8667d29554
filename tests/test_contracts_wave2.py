"""Contract tests for the second wave's features (issue 26, item 3): each states what a user
sees, with the expected value worked out by hand from the G-code standard / LinuxCNC's
documentation, the documented formula or the documented check, never read back from the code.
Written for the reviewer bugs the suite missed (docs/planted_wave2.md); each was seen failing on
its planted bug (``tools/planted_bugs.py --review --wave 2 --plus tests/test_contracts_wave2.py``)
and passing on the clean code."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError
from pkm_pin.reference.gcode import parse_program

INCH = 0.0254  # m, exact by definition


def _ends_mm(text: str, **kw) -> list[list[float]]:
    """End points [mm] of the blocks of a program."""
    return [(b.segment.end() * 1e3).tolist() for b in parse_program(text, "w.ngc", **kw)]


# -- G-code ----------------------------------------------------------------------------------

def test_g73_default_peck_clearance_is_0_05_inch_under_g20():
    # LinuxCNC (rs274ngc_pre.cc): the default peck retract is 0.050 in under G20 (1 mm under
    # G21). G73 from Z1 in, R0.1, Q0.1, Z-0.3: feed to 0.0 in, rapid up by 0.05 in = 1.27 mm.
    blocks = parse_program("G20 G90 G17\nG0 X0 Y0 Z1\nG99 G73 X0 Y0 Z-0.3 R0.1 Q0.1 F10\n",
                           "w.ngc")
    zs = [(b.rapid, round(float(b.segment.end()[2]) / INCH, 9)) for b in blocks]
    # rapid to R, feed to 0.0, rapid to 0.05, feed to -0.1, up to -0.05, feed -0.2, up -0.15,
    # feed to the bottom -0.3, rapid back to R (G99).
    assert zs == [(True, 0.1), (False, 0.0), (True, 0.05), (False, -0.1), (True, -0.05),
                      (False, -0.2), (True, -0.15), (False, -0.3), (True, 0.1)], zs


def test_g64_q_is_read_in_inches_under_g20():
    # Q is a length in the program's units: Q0.0002 in = 0.00508 mm. The middle point is
    # 0.00016 in (0.004064 mm) off the chord: within Q, so one line to (2 in, 0).
    text = "G20 G90 G17\nG0 X0 Y0 Z0\nG64 P0.001 Q0.0002\nG1 X1 Y0.00016 F10\nG1 X2 Y0\n"
    np.testing.assert_allclose(_ends_mm(text), [[2 * 25.4, 0.0, 0.0]], atol=1e-9)


def test_naive_cam_measures_the_distance_to_the_segment_not_the_line():
    # LinuxCNC's linkable(): a merged point's distance is to the SEGMENT start -> new point.
    # (0,0) -> (2,0) -> (1,0): (2,0) lies on the line through (0,0),(1,0) but 1 mm past the
    # segment's end: far beyond Q = 0.005 mm, so the excursion to X2 is kept (two lines).
    text = "G21 G90 G17\nG0 X0 Y0 Z0\nG64 P0.01 Q0.005\nG1 X2 Y0 F600\nG1 X1 Y0\n"
    np.testing.assert_allclose(_ends_mm(text), [[2.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)


def test_fresh_g28_goes_to_machine_zero_whatever_the_work_offset():
    # A fresh configuration's stored G28 position is machine zero (the robot base frame's
    # origin), not the program's zero: with the program zero at (100, 20, -400) mm, G28 ends
    # at (0, 0, 0) of the base frame.
    ends = _ends_mm("G21 G90\nG0 X0 Y0 Z0\nG28\n", origin=np.array([0.1, 0.02, -0.4]),
                    machine="fresh")
    np.testing.assert_allclose(ends[-1], [0.0, 0.0, 0.0], atol=1e-9)


def test_fresh_work_system_not_given_is_zero_not_g54():
    # G54 is the origin (10 mm in X); G55 is not given: a fresh configuration's G55 is 0, so
    # G55 X5 ends at X = 5 mm of the base frame (not 15, which would be G54's offset).
    ends = _ends_mm("G21 G90\nG0 X0 Y0 Z0\nG55 G1 X5 F600\n",
                    origin=np.array([0.01, 0.0, 0.0]), machine="fresh")
    np.testing.assert_allclose(ends, [[5.0, 0.0, 0.0]], atol=1e-9)


def test_minimum_feed_is_compared_in_metres_per_second():
    # The smallest feed is 1e-10 m/s (dialect.MIN_FEED). F in mm/min is F * 1e-3 / 60 m/s:
    # F0.000003 = 5e-11 m/s is below it (refused, at the F word); F0.00001 = 1.67e-10 m/s is
    # above (accepted).
    with pytest.raises(GCodeError) as err:
        parse_program("G21 G90\nG0 X0 Y0 Z0\nG1 X1 F0.000003\n", "w.ngc")
    assert (err.value.line, err.value.column) == (3, 7), str(err.value)
    assert "smallest feed" in str(err.value)
    parse_program("G21 G90\nG0 X0 Y0 Z0\nG1 X1 F0.00001\n", "w.ngc")


# -- the controller protocol and imported controllers ----------------------------------------

def _reference(n_samples: int = 4, n: int = 3):
    from pkm_pin.control.base import JointReference

    z = np.zeros((n_samples, n))
    return JointReference(z, z.copy(), z.copy())


@pytest.mark.parametrize("kw, key", [
    ({"period": 0.0}, "period"),            # a period must be > 0 s: 0 is no control period
    ({"period": 0}, "period"),
    ({"period": 1e-3, "torque_limit": 0.0}, "torque_limit"),   # > 0 N m (inf: none)
    ({"period": 1e-3, "torque_limit": float("nan")}, "torque_limit"),
])
def test_control_context_refuses_a_zero_period_and_a_zero_or_nan_torque_limit(kw, key):
    from pkm_pin.control.base import ControlContext
    from pkm_pin.exceptions import ParameterError

    with pytest.raises(ParameterError) as err:
        ControlContext(None, None, _reference(), **kw)
    assert err.value.key == key, str(err.value)
    # the documented good values pass
    ctx = ControlContext(None, None, _reference(), period=1e-3, torque_limit=np.inf)
    assert ctx.period == 1e-3 and ctx.torque_limit == np.inf


def test_control_context_refuses_a_feedforward_with_nan():
    # "feedforward ... [N m]": finite values of the reference's shape (N, n).
    from pkm_pin.control.base import ControlContext
    from pkm_pin.exceptions import ParameterError

    ff = np.zeros((4, 3))
    ff[2, 1] = np.nan
    ctx = ControlContext(None, None, _reference(), period=1e-3, feedforward=ff)
    with pytest.raises(ParameterError) as err:
        ctx.feedforward
    assert err.value.key == "feedforward"
    ok = ControlContext(None, None, _reference(), period=1e-3, feedforward=np.ones((4, 3)))
    np.testing.assert_array_equal(ok.feedforward, np.ones((4, 3)))


def test_import_path_is_dotted_identifiers_colon_identifier_never_a_file_path(tmp_path,
                                                                              monkeypatch):
    # docs: a controller is 'module:Class' with a dotted module name importable from
    # sys.path; no file path. A '/' is refused both by the format and by the loader.
    from pkm_pin.control.imported import IMPORT_PATH, load_controller_class
    from pkm_pin.exceptions import ParameterError

    assert IMPORT_PATH.fullmatch("pkg.my_ctl:PD")
    for bad in ("ctl/my:PD", "pkg/mod.sub:PD", "a/b:C"):
        assert IMPORT_PATH.fullmatch(bad) is None, bad
    (tmp_path / "ctl").mkdir()
    (tmp_path / "ctl" / "my.py").write_text("class PD:\n    def reset(self, ctx): pass\n"
                                            "    def torque(self, k, q, qd): return 0 * q\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ParameterError) as err:
        load_controller_class("ctl/my:PD")
    assert err.value.key == "controller" and "\n" not in str(err.value)


def test_a_class_without_reset_is_not_a_controller(tmp_path, monkeypatch):
    # docs/controllers.md: a controller has reset(ctx) and torque(k, q, qd).
    from pkm_pin.control.imported import load_controller_class
    from pkm_pin.exceptions import ParameterError

    (tmp_path / "w2_noreset.py").write_text(
        "class OnlyTorque:\n    def torque(self, k, q, qd):\n        return 0 * q\n"
        "class Both(OnlyTorque):\n    def reset(self, ctx):\n        pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ParameterError, match="reset"):
        load_controller_class("w2_noreset:OnlyTorque")
    assert load_controller_class("w2_noreset:Both").__name__ == "Both"


@pytest.mark.parametrize("bad", [True, False, [1.0, True]])
def test_imported_controller_gains_refuse_booleans(bad):
    # A gain is a finite number or a list of them; a TOML boolean is not a number (True
    # would silently become 1.0).
    from pkm_pin.control.imported import check_gains
    from pkm_pin.exceptions import ParameterError

    with pytest.raises(ParameterError) as err:
        check_gains("m:C", {"Kp": bad})
    assert "Kp" in err.value.key
    assert check_gains("m:C", {"Kp": 2, "Kd": [1.0, 3]}) == {"Kp": 2.0, "Kd": [1.0, 3.0]}


@pytest.mark.parametrize("payload", [-0.1, -1e-9])
def test_load_robot_refuses_a_negative_payload(payload):
    # a payload is a mass [kg]: >= 0.
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.robot import load_robot

    with pytest.raises(ParameterError) as err:
        load_robot("delta", payload=payload)
    assert err.value.key == "payload"


# -- studies: factors, designs, the verdict, row_problem, the worker check -------------------

def test_a_cases_gain_factor_wins_over_the_setups_gains_then_the_scale_applies():
    # case_gains: "base ... with the case's gain overrides, scaled": the factor Kp = 100
    # replaces the setup's 720, Kd keeps 5; a scale 2 doubles both: Kp 200, Kd 10.
    from pkm_pin.studies.factors import CaseFacts, case_gains

    base = {"Kp": 720.0, "Kd": 5.0}
    f = CaseFacts(setup_data=None, params_data=None, gains={"pidff": {"Kp": 100.0}},
                  scales={})
    assert case_gains("pidff", base, f) == {"Kp": 100.0, "Kd": 5.0}
    f2 = CaseFacts(setup_data=None, params_data=None, gains={"pidff": {"Kp": 100.0}},
                   scales={"pidff": 2.0})
    assert case_gains("pidff", base, f2) == {"Kp": 200.0, "Kd": 10.0}


@pytest.mark.parametrize("key, want", [
    ("gains.pidff.Kp", ("pidff", "Kp")),
    ("gains.pkg.mod:PD.Kp", ("pkg.mod:PD", "Kp")),   # an import path holds dots: the gain is
    ("gains.pkg.mod:PD.*", ("pkg.mod:PD", "*")),     # the LAST dotted part
])
def test_a_gain_key_splits_at_its_last_dot(key, want):
    from pkm_pin.studies.factors import split_gain_key

    assert split_gain_key(key) == want


def test_a_level_is_picked_by_floor_so_each_level_has_an_equal_share_of_u():
    # Three levels over u in [0, 1): [0, 1/3) -> a, [1/3, 2/3) -> b, [2/3, 1) -> c (each a
    # third; rounding would give the end levels a sixth each).
    from pkm_pin.studies.designs import Factor

    f = Factor("x", levels=("a", "b", "c"))
    got = [f.at(u) for u in (0.0, 0.2, 0.3, 0.34, 0.5, 0.65, 0.67, 0.9, 0.999)]
    assert got == ["a", "a", "a", "b", "b", "b", "c", "c", "c"]


def test_sampled_designs_have_an_upper_bound_on_samples():
    # A study file is data: samples is an integer in [1, MAX_SAMPLES] = [1, 4096].
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.studies.designs import Factor, sample

    f = [Factor("x", low=0.0, high=1.0)]
    for bad in (4097, 10**9, 0):
        with pytest.raises(ParameterError) as err:
            sample(f, "latin-hypercube", bad, 0, "s.toml")
        assert err.value.key == "study.samples"
    assert len(sample(f, "latin-hypercube", 7, 0, "s.toml")) == 7


def _vrow(ctl, rmse, status="ok", delay=1):
    return {"label": "3", "controller": ctl, "rmse_T_mm": rmse, "status": status,
            "reading.delay": delay}


def test_the_verdict_is_the_proposed_controllers_gain_and_ignores_incomplete_runs():
    # Improvement of ff-st-smc on pidff in RMSE_T = 100 (a - b) / a, > 0 when ff-st-smc wins:
    # pidff 2.0 mm, ff-st-smc 1.5 mm -> +25 %; reversed -> 100 (1.5 - 2) / 1.5 = -33.3 %.
    from pkm_pin.studies.designs import verdicts

    v = verdicts([_vrow("pidff", 2.0), _vrow("ff-st-smc", 1.5)], ["delay"])
    assert [round(x, 9) for _, x in v["3"]] == [25.0]
    v = verdicts([_vrow("pidff", 1.5), _vrow("ff-st-smc", 2.0)], ["delay"])
    assert [round(x, 9) for _, x in v["3"]] == [round(-100 / 3, 9)]
    # "for each point where both ran to completion": an incomplete run is no verdict.
    rows = [_vrow("pidff", 2.0), _vrow("ff-st-smc", 1.5, status="incomplete"),
            _vrow("pidff", 2.0, delay=2), _vrow("ff-st-smc", 1.0, delay=2)]
    v = verdicts(rows, ["delay"])
    assert [(p, round(x, 9)) for p, x in v["3"]] == [({"delay": 2}, 50.0)]


def _case():
    from pkm_pin.sim.reading import Reading
    from pkm_pin.studies.study import CaseSpec

    return CaseSpec("delta", 3, "3", "pidff", Reading(delay=1).to_dict(), cycles=1)


def _ok_row(spec, key):
    from pkm_pin.studies.study import METRIC_COLUMNS, _row

    row = _row(spec, key)
    row.update({m: 0.5 for m in METRIC_COLUMNS}, n_cycles=1, wall_s=0.1, status="ok")
    return row


def test_row_problem_compares_the_cases_fields_by_type_and_refuses_a_lost_status():
    # "the case's own fields equal to the spec's (same type)": reading.delay = 1 (an int
    # number of periods) is not True nor 1.0; "a stored status": never 'lost'.
    from pkm_pin.studies.study import case_key, robot_files_hash, row_problem

    spec = _case()
    key = case_key(spec, robot_files_hash("delta"))
    good = _ok_row(spec, key)
    assert row_problem(good, spec, key) is None
    assert type(good["reading.delay"]) is int and good["reading.delay"] == 1
    for v in (True, 1.0):
        assert "reading.delay" in row_problem({**good, "reading.delay": v}, spec, key)
    assert type(good["scenario"]) is int
    assert "scenario" in row_problem({**good, "scenario": 3.0}, spec, key)
    assert "status" in row_problem({**good, "status": "lost"}, spec, key)
    for s in ("ok", "incomplete", "error"):
        assert row_problem({**good, "status": s}, spec, key) is None


def test_the_worker_refuses_a_case_whose_key_is_not_its_own():
    # The hashes all agree but the key sent is another case's: the worker does not compute it
    # (an uncached WorkerMismatch error row naming the case key).
    from dataclasses import replace

    from pkm_pin._version import __version__
    from pkm_pin.studies import executor
    from pkm_pin.studies.study import case_key, robot_files_hash, source_hash

    spec = _case()
    other_key = case_key(replace(spec, controller="ff-st-smc"), robot_files_hash("delta"))
    key = case_key(spec, robot_files_hash("delta"))
    assert other_key != key
    client = {"robot files": robot_files_hash("delta"), "package source": source_hash(),
              "package version": __version__, "controller source": None}
    calls = []

    def fn(s, k, keep):
        calls.append(k)
        return _ok_row(s, k)

    assert executor._checked_case(fn, spec, key, False, client)["status"] == "ok"
    row = executor._checked_case(fn, spec, other_key, False, client)
    assert calls == [key]
    assert row["status"] == "error" and row["_uncached"] is True
    assert "case key" in row["error"]


# -- pkm-pin simulate and check_outputs ------------------------------------------------------

def test_simulate_gcode_honours_feed_override(tmp_path):
    # G1 X2 at F600 = 600 mm/min = 10 mm/s; --feed-override 0.5 makes it 5 mm/s: the
    # reference's peak plate speed is 5 mm/s (a 1 kHz first difference on the feed plateau;
    # 1 % covers the ramps' discretisation), not 10.
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    prog = tmp_path / "f.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z0\nG1 X2 F600\nM2\n")
    out = tmp_path / "f.npz"
    assert main(["-q", "simulate", "delta", "--controller", "pidff", "--gcode", str(prog),
                 "--origin", "0", "0", "-450", "--feed-override", "0.5",
                 "--out", str(out)]) == 0
    run = Run.load(out)
    v = np.linalg.norm(np.diff(run.X_d, axis=0), axis=1) / np.diff(run.t)
    assert v.max() == pytest.approx(0.005, rel=0.01)
    np.testing.assert_allclose(run.X_d[-1], [0.002, 0.0, -0.450], atol=1e-9)


@pytest.mark.parametrize("extra", [["--scenario", "3", "--cycle", "adept"],
                                   ["--scenario", "3", "--gcode", "p.ngc"],
                                   ["--gcode", "p.ngc", "--cycle", "adept"]])
def test_simulate_refuses_two_of_scenario_gcode_cycle(tmp_path, capsys, extra):
    # "give one of --scenario, --gcode, --cycle": two are as ambiguous as three.
    from pkm_pin.ui.cli import main

    (tmp_path / "p.ngc").write_text("G21 G90\nG0 X0 Y0 Z0\nG1 X1 F600\n")
    extra = [str(tmp_path / e) if e == "p.ngc" else e for e in extra]
    assert main(["-q", "simulate", "delta", "--controller", "pidff", *extra,
                 "--out", str(tmp_path / "x.npz")]) == 2
    err = capsys.readouterr().err
    assert "give one of --scenario, --gcode, --cycle" in err and err.count("\n") == 1
    assert not (tmp_path / "x.npz").exists()


def test_check_outputs_refuses_an_output_under_a_regular_file(tmp_path):
    # An output's directory must be a directory: 'notes.txt/run.json' cannot be written.
    from pkm_pin.exceptions import OutputPathError
    from pkm_pin.io import check_outputs

    f = tmp_path / "notes.txt"
    f.write_text("x")
    with pytest.raises(OutputPathError, match=r"notes\.txt"):
        check_outputs([("--json", f / "run.json")])
    check_outputs([("--json", tmp_path / "run.json")])  # a directory that exists: fine


# -- the explorers ---------------------------------------------------------------------------

# m/s²: the G of every accel_g, as reference/motion.py documents it (the paper's 9.81, not the
# CGPM's 9.80665: a 5e-4 relative difference the test would see).
G_PROJECT = 9.81


def test_model_error_explorer_takes_its_acceleration_in_g():
    # accel_g = 2, direction -y: the plate's acceleration is (0, -2 x 9.81, 0) m/s² at rest;
    # the plant's torque is its inverse dynamics on that joint motion.
    from pkm_pin.ui.explorer import ModelErrorExplorer

    ex = ModelErrorExplorer("delta")
    out = ex.update(accel_g=2.0, direction="-y", X_mm=[10.0, 0.0, -450.0])
    rob = ex.robot
    q, qd, qdd = rob.kin.joint_motion(np.array([0.01, 0.0, -0.45]), np.zeros(3),
                                      np.array([0.0, -2 * G_PROJECT, 0.0]))
    np.testing.assert_allclose(out["plant"]["total"], rob.plant.inverse_dynamics(q, qd, qdd),
                               rtol=1e-9, atol=1e-9)


class _Stop(BaseException):
    """Raised by the stand-in for simulate: what the explorer would run is recorded."""


@pytest.fixture
def delta_explorer(monkeypatch):
    """A Delta explorer whose simulate, model and sensors are recorded, not run."""
    import pkm_pin.ui.explorer as ex_mod

    seen = {}
    real_model, real_sensors = ex_mod.SimplifiedModel, ex_mod.SensorModel.from_setup

    def model(*a, **kw):
        seen["model_payload"] = kw.get("payload")
        return real_model(*a, **kw)

    def sensors(*a, **kw):
        seen["noise_std"] = kw.get("noise_std")
        return real_sensors(*a, **kw)

    def sim(robot, ctl, traj, **kw):
        seen["ctl"] = ctl
        raise _Stop

    monkeypatch.setattr(ex_mod, "SimplifiedModel", model)
    monkeypatch.setattr(ex_mod.SensorModel, "from_setup", staticmethod(sensors))
    monkeypatch.setattr(ex_mod, "simulate", sim)
    ex = ex_mod.DeltaExplorer("delta", controller="pidff", accel_g=3.0)

    def update(**kw):
        seen.clear()
        with pytest.raises(_Stop):
            ex.update(**kw)
        return dict(seen)

    return ex, update


def test_delta_explorer_gives_the_model_the_payload_only_when_known(delta_explorer):
    # Reading.payload_known: the controllers' model carries the payload (0.5 kg); unknown: the
    # setup's model payload (delta.setup.toml: 0 kg).
    ex, update = delta_explorer
    assert update(payload_kg=0.5, reading={"payload_known": True})["model_payload"] == 0.5
    assert update(reading={"payload_known": False})["model_payload"] == ex.setup.model_payload
    assert ex.setup.model_payload != 0.5


def test_delta_explorer_encoder_noise_counts_to_radians(delta_explorer):
    # encoder_noise is in counts: std [rad] = counts x 2π / counts_per_rev; Delta's encoders
    # have 2^17 = 131072 counts per turn: 2 counts = 4π / 131072 = 9.587e-5 rad.
    ex, update = delta_explorer
    assert ex.setup.counts_per_rev == 131072
    got = update(reading={"encoder_noise": 2.0})["noise_std"]
    assert got == pytest.approx(4 * np.pi / 131072, rel=1e-12)


def test_delta_explorer_keeps_gains_given_with_a_controller_change(delta_explorer):
    # update(controller=..., gains=...): the gains given in the same update are the ones run
    # (only a controller change alone resets them to the new controller's setup gains).
    ex, update = delta_explorer
    g = dict(ex.settings["gains"])
    g[next(iter(g))] = 123.0
    name = next(iter(g))
    ctl = update(controller="pidff", gains=g)["ctl"]
    assert ex.settings["gains"][name] == 123.0
    assert np.all(np.asarray(getattr(ctl.gains, name)) == 123.0)


def test_spider4_explorer_segment_is_seconds_over_the_control_period():
    # spider4.setup.toml: control period 0.4 ms; a 0.02 s segment is 0.02 / 0.0004 = 50
    # samples.
    from pkm_pin.ui.explorer import Spider4Explorer

    ex = Spider4Explorer(seconds=0.02)
    assert ex.setup.control_period == pytest.approx(4e-4)
    assert len(ex._reference().t) == 50


# -- progress= and the reproduce summary -----------------------------------------------------

@pytest.mark.parametrize("shell_name, kernel", [("ZMQInteractiveShell", True),
                                                ("TerminalInteractiveShell", False)])
def test_only_a_jupyter_kernels_shell_counts_as_a_kernel(monkeypatch, shell_name, kernel):
    # in_jupyter_kernel: "IPython's running shell is the kernel's" (ZMQInteractiveShell); a
    # terminal IPython draws text bars, not widgets.
    import sys
    import types

    from pkm_pin.progress import in_jupyter_kernel

    shell = type(shell_name, (), {})()
    fake = types.ModuleType("IPython")
    fake.get_ipython = lambda: shell
    monkeypatch.setitem(sys.modules, "IPython", fake)
    assert in_jupyter_kernel() is kernel


def test_the_progress_bar_is_closed_when_done_reaches_total(monkeypatch):
    # tqdm_callback: "closes it at done == total".
    import pkm_pin.ui.progress as prog_mod

    bars = []

    class Bar:
        def __init__(self, total, **kw):
            self.total, self.n, self.closed = total, 0, False
            bars.append(self)

        def update(self, k):
            self.n += k

        def set_postfix_str(self, *a, **kw):
            pass

        def close(self):
            self.closed = True

    monkeypatch.setattr(prog_mod, "_bar_class", lambda: (Bar, {}))
    cb = prog_mod.tqdm_callback("cases", "case")
    cb(1, 3, "a")
    cb(2, 3, "b")
    assert len(bars) == 1 and not bars[0].closed
    cb(3, 3, "c")
    assert bars[0].closed and bars[0].n == 3


def test_the_studies_holds_in_is_shown_only_against_the_studied_controller():
    # claims_table: "the studies compare `other` only" (pidff): the readings count belongs to
    # the pidff line; another controller's line is judged at the default reading only.
    from pkm_pin.studies.robustness import PointSummary
    from pkm_pin.studies.scenarios import ScenarioResult
    from pkm_pin.studies.summary import claims_table

    def res(ctl, rmse):
        return ScenarioResult(3, "30 G", ctl, rmse, 0.1, 1e4, 2.0, 23.0, 0.2, 40.0, 11.0, 0.5,
                              True, None)

    summary = [PointSummary("3", n_readings=53, wins=8, median=-60.0, low=-100.0, high=14.0,
                            default=-50.0, failed=0)]
    text = claims_table("delta", [res("pidff", 1.0), res("ff-st-smc", 0.8),
                                  res("ct-st-smc", 0.5)], summary)
    lines = {ln[41:51].strip(): ln for ln in text.splitlines() if ln.startswith("3 Table")}
    assert "8/53 readings" in lines["pidff"]
    # ct-st-smc 0.5 mm beats ff-st-smc 0.8: 100 (0.5 - 0.8) / 0.5 = -60 %: "no".
    assert "8/53" not in lines["ct-st-smc"]
    assert "default reading only: no" in lines["ct-st-smc"] and "-60.0 %" in lines["ct-st-smc"]


# -- the scheduler probe ---------------------------------------------------------------------

def _one_answer_server(reply_map: dict) -> int:
    """A 127.0.0.1 server that answers one connection with a well-framed Dask-style message
    whose only frame is ``reply_map`` (msgpack), then stops. Returns its port."""
    import socket
    import struct
    import threading

    import msgpack

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    srv.settimeout(10)

    def serve():
        with srv:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(10)
                (n,) = struct.unpack("Q", conn.recv(8, socket.MSG_WAITALL))
                conn.recv(n, socket.MSG_WAITALL)
                frame = msgpack.dumps(reply_map)
                body = struct.pack("QQ", 1, len(frame)) + frame
                conn.sendall(struct.pack("Q", len(body)) + body)

    threading.Thread(target=serve, daemon=True).start()
    return srv.getsockname()[1]


def test_the_probe_takes_only_a_dask_handshake_map_for_a_scheduler():
    # A Dask handshake is a map with the peer's "compression" (distributed/comm/tcp.py); any
    # other well-framed msgpack map is some other server.
    import time

    from pkm_pin.studies.executor import _probe

    with pytest.raises(ValueError, match="not a Dask handshake"):
        _probe("127.0.0.1", _one_answer_server({"op": "hello"}), time.monotonic() + 10)
    _probe("127.0.0.1", _one_answer_server({"compression": None, "python": (3, 12, 0),
                                            "pickle-protocol": 5}), time.monotonic() + 10)
