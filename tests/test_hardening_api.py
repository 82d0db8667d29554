"""Hostile input, the Python API and the commands' paths (issue 22 items 5, 12, 13, 17 and issue
21's bugs): what a notebook user passes to ``load_robot``, the plant, the kinematics, the sensors
and ``Run.plot``, a setup file's vectors and numbers, and a command whose output would replace
one of its inputs. Each input gets the project's own exception naming the argument (or key and
file), its value and what is allowed, or works; an input file is never overwritten."""

from __future__ import annotations

import os
import re
import warnings

import numpy as np
import pinocchio as pin
import pytest
from helpers import copy_robot

import pkm_pin
from pkm_pin.control.sensors import SensorModel
from pkm_pin.description.resources import ROBOT_PATH_ENV
from pkm_pin.exceptions import KinematicsError, ParameterError, UnknownNameError, UnreachableError
from pkm_pin.reference.gcode import program_path
from pkm_pin.ui.cli import main


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# -- item 5: a command's output never replaces its input -----------------------------------------

@pytest.fixture
def program(tmp_path, monkeypatch):
    """A copy of the shipped Delta demo program in a scratch directory (the working directory)."""
    monkeypatch.chdir(tmp_path)
    p = tmp_path / "prog.ngc"
    p.write_bytes(program_path("delta_demo.ngc").read_bytes())
    return p


def _alias(program, how: str) -> str:
    """Another name of the same file: the path itself, ./name, a symlink, a hard link."""
    if how == "path":
        return str(program)
    if how == "dot":
        return "./" + program.name
    alias = program.with_name(f"{how}.ngc")
    (os.symlink if how == "symlink" else os.link)(program, alias)
    return str(alias)


@pytest.mark.parametrize("flag", ["--json", "--plot"])
@pytest.mark.parametrize("how", ["path", "dot", "symlink", "hardlink"])
def test_trajectory_refuses_an_output_that_is_its_input_program(program, capsys, flag, how):
    before = program.read_bytes()
    out = _alias(program, how)
    rc = main(["trajectory", "--robot", "delta", "--gcode", str(program), flag, out])
    line = _one_line_error(capsys)
    assert rc == 2 and "is the input" in line and "--gcode" in line and flag in line, line
    assert program.read_bytes() == before  # the program is intact


@pytest.mark.parametrize("argv", [
    ["trajectory", "--cycle", "pick-place", "--accel-g", "2.5", "--speed", "1.5",
     "--json", "o.out", "--plot", "./o.out"],
    ["gcode", "{prog}", "--json", "o.out", "--plot", "o.out"],
])
def test_two_outputs_of_one_command_may_not_be_one_file(program, capsys, argv):
    """The second output would silently replace the first."""
    rc = main([a.replace("{prog}", str(program)) for a in argv])
    line = _one_line_error(capsys)
    assert rc == 2 and "same file" in line, line
    assert not (program.parent / "o.out").exists()


@pytest.mark.parametrize("argv", [
    ["trajectory", "--robot", "mine", "--cycle", "pick-place", "--accel-g", "2.5", "--speed",
     "1.5", "--json", "{dir}/mine.setup.toml"],
    ["workspace", "mine", "--counts", "3", "3", "3", "--plot", "{dir}/mine.urdf"],
    ["simulate", "mine", "--out", "{dir}/mine.toml"],
    ["simulate", "delta", "--out", "{dir}/mine.closures.toml"],  # any robot's files
    ["replay", "{dir}/run.npz", "--html", "{dir}/mine.urdf"],  # its robot is in the run file
])
def test_a_command_does_not_overwrite_the_robot_files_it_reads(tmp_path, monkeypatch, capsys,
                                                               argv):
    copy_robot("delta", "mine", tmp_path)
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    rc = main([a.replace("{dir}", str(tmp_path)) for a in argv])
    line = _one_line_error(capsys)
    assert rc == 2 and "is the input" in line and "robot file" in line, line
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_replay_and_gcode_still_refuse_a_hard_link_of_their_input(program, capsys):
    alias = _alias(program, "hardlink")
    before = program.read_bytes()
    assert main(["gcode", str(program), "--json", alias]) == 2
    assert "is the input" in _one_line_error(capsys)
    assert program.read_bytes() == before


# -- item 12: a setup file's vectors and numbers are finite and of a sane size --------------------

SETUP_EDITS = [
    # (pattern in delta.setup.toml, replacement, key named in the error)
    (r"up = \[0\.0, 0\.0, 1\.0\]", "up = [1e300, 1e300, 1e300]", "workspace.up"),
    (r"up = \[0\.0, 0\.0, 1\.0\]", "up = [0.0, 0.0, -1e200]", "workspace.up"),
    (r"across = \[1\.0, 0\.0, 0\.0\]", "across = [1e300, 0.0, 0.0]", "adept.across"),
    (r"accel_g = 2\.5\n", "accel_g = 1e300\n", "scenario[0].accel_g"),
    (r"speed_m_s = 1\.5\n", "speed_m_s = 1e300\n", "scenario[0].speed_m_s"),
    (r"(?m)^payload_kg = 0\.0$", "payload_kg = 1e300", "scenario[0].payload_kg"),
    (r"Kp = ", "Kp = 1e300 # ", "gains.pidff.Kp"),
    (r"accelerations_g = \[2\.5, 5\.0", "accelerations_g = [1e300, 5.0", "sweep.accelerations_g"),
    (r"payloads_kg = \[0\.0, 0\.21\]", "payloads_kg = [0.0, 1e300]", "sweep.payloads_kg"),
    (r"model_payload_kg = 0\.0", "model_payload_kg = 1e300", "scenarios.model_payload_kg"),
    (r"grid = \[5, 5, 3\]", "grid = [100000, 100000, 100000]", "model_error.grid"),
]


@pytest.mark.parametrize(("pattern", "new", "key"), SETUP_EDITS)
def test_setup_vectors_and_numbers_beyond_a_sane_size_are_refused(tmp_path, monkeypatch, pattern,
                                                                  new, key):
    from pkm_pin.robot import robot_setup

    copy_robot("delta", "mine", tmp_path)
    path = tmp_path / "mine.setup.toml"
    text, n = re.subn(pattern, new, path.read_text(), count=1)
    assert n == 1, pattern
    path.write_text(text)
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    with pytest.raises(ParameterError) as err:
        robot_setup("mine")
    e = err.value
    assert e.key == key and e.source == str(path), str(e)
    assert "at most" in e.allowed and "\n" not in str(e), str(e)  # the bound is stated


@pytest.mark.parametrize(("change", "key"), [
    ({"arm_length": 1e300}, "rear_arm.length"),
    ({"plate_mass": float("inf")}, "plate.mass"),
    ({"forearm_length": "0.48"}, "forearm.length"),
    ({"payload_mass": -0.1}, "plate.payload_mass"),
    ({"gravity": np.array([0.0, 0.0, -1e300])}, "base.gravity"),
    ({"plate_inertia": np.array([1e-4, 1e-4, 1j])}, "plate.inertia"),
    ({"n_legs": True}, "base.n_legs"),
])
def test_params_with_checks_each_value_as_the_file_would(delta_params, change, key):
    """``RobotParams.with_`` (a notebook's way to vary a robot) applies the file's checks."""
    with pytest.raises(ParameterError) as err:
        delta_params.with_(**change)
    assert err.value.key == key, str(err.value)


# -- item 13 and issue 21: the arguments of the Python API -----------------------------------------

@pytest.mark.parametrize("payload", [np.float32(0.21), np.int64(1), 0.21, 1])
def test_payload_of_numpy_scalars_is_the_payload(delta, payload):
    """The plant carries exactly the payload given: its total mass grows by it (pinocchio's sum of
    the bodies' masses, independent of how the payload was passed)."""
    rob = pkm_pin.load_robot("delta", payload)
    added = pin.computeTotalMass(rob.mechanism.model) - pin.computeTotalMass(delta.mechanism.model)
    assert rob.payload == float(payload) and type(rob.payload) is float
    assert added == pytest.approx(float(payload), abs=1e-12)  # a sum of a few doubles


@pytest.mark.parametrize("payload", ["0.2", None, [0.1], np.array([0.1]), float("inf"),
                                     float("nan"), 1e300, -1.0, True, np.bool_(True), 0.2 + 0j])
def test_payload_that_is_not_a_mass_is_refused_naming_payload(payload):
    with pytest.raises(ParameterError) as err:
        pkm_pin.load_robot("delta", payload)
    assert err.value.key == "payload" and "kg" in err.value.allowed, str(err.value)


def test_an_unknown_keyword_of_load_robot_names_it_and_lists_the_allowed():
    with pytest.raises(UnknownNameError) as err:
        pkm_pin.load_robot("delta", paylaod=0.21)
    msg = str(err.value)
    assert "'paylaod'" in msg and "did you mean 'payload'" in msg, msg
    assert isinstance(err.value, TypeError)  # what Python raises for an unknown keyword
    for allowed in ("payload", "simplified_payload", "friction", "max_step", "integrator",
                    "residual_bound", "max_substeps"):
        assert f"'{allowed}'" in msg, (allowed, msg)
    assert "in all" not in msg and "Plant" not in msg


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"split": "0.5"}, "split"), ({"simplified_payload": float("inf")}, "simplified_payload"),
    ({"max_step": "1e-3"}, "max_step"), ({"residual_bound": None}, "residual_bound"),
    ({"friction": 0.1}, "friction"), ({"setup": "delta.setup.toml"}, "setup"),
    ({"params": {"base": {}}}, "params"),
])
def test_other_load_robot_arguments_are_checked_by_name(kwargs, key):
    with pytest.raises(ParameterError) as err:
        pkm_pin.load_robot("delta", **kwargs)
    assert err.value.key == key, str(err.value)


@pytest.mark.parametrize("name", [None, ["delta"], 3])
def test_a_robot_name_that_is_not_a_string_is_refused_naming_it(name):
    with pytest.raises(ParameterError) as err:
        pkm_pin.load_robot(name)
    assert err.value.key == "name", str(err.value)


def test_an_unknown_estimator_argument_is_named_as_the_argument_not_the_file(delta):
    with pytest.raises(UnknownNameError) as err:
        SensorModel.from_setup(delta.setup, velocity_estimator="kalman")
    msg = str(err.value)
    assert "'kalman'" in msg and "velocity_estimator" in msg and "'alpha-beta'" in msg, msg
    assert delta.setup.file not in msg and "lowpass-difference' in" not in msg


def test_sensor_settings_of_numpy_scalars_are_those_numbers(delta):
    """np.int64 counts and np.float32 noise are numbers (they were refused as 'not a number');
    the model stores Python numbers, so that the run file's JSON metadata takes them."""
    import json

    m = SensorModel(np.int64(2**17), np.int64(100), noise_std=np.float32(1e-5),
                    seed=np.int64(3), observer_accel_std=np.float64(1000.0))
    d = m.to_dict()
    assert (d["counts_per_rev"], d["velocity_cutoff_hz"], d["seed"]) == (2**17, 100.0, 3)
    assert d["noise_std"] == float(np.float32(1e-5))
    json.dumps(d)  # raises on a numpy scalar
    for bad in ({"noise_std": True}, {"seed": np.bool_(True)}, {"noise_std": "0.1"}):
        with pytest.raises(ParameterError):
            SensorModel(2**17, 100.0, **bad)


@pytest.mark.parametrize(("call", "key"), [
    (lambda s: __import__("pkm_pin.reference.trajectory", fromlist=["x"]).pick_and_place(
        "a", 1.5, s), "accel_g"),
    (lambda s: __import__("pkm_pin.reference.trajectory", fromlist=["x"]).pick_and_place(
        2.5, True, s), "speed"),
])
def test_cycle_arguments_that_are_not_numbers_are_refused_by_name(delta, call, key):
    with pytest.raises(ParameterError) as err:
        call(delta.setup)
    assert err.value.key == key, str(err.value)


def test_numpy_integer_cycles_sample_like_python_ints(delta):
    from pkm_pin.reference.trajectory import pick_and_place

    plan = pick_and_place(2.5, 1.5, delta.setup)
    a, b = plan.discretize(1e-3, n_cycles=np.int64(2)), plan.discretize(1e-3, n_cycles=2)
    np.testing.assert_array_equal(a.X, b.X)


def test_a_target_in_millimetres_gets_a_units_hint(delta):
    with pytest.raises(UnreachableError) as err:
        delta.ik([20, -30, -450])
    msg = str(err.value)
    assert "metres" in msg and "mm" in msg and "[0.02, -0.03, -0.45]" in msg, msg
    delta.ik(np.array([20, -30, -450]) * 1e-3)  # the hint's suggestion is reachable


def test_a_target_just_out_of_reach_gets_no_units_hint(delta):
    with pytest.raises(UnreachableError) as err:
        delta.ik([0.0, 0.0, -0.9])  # arm 0.24 m + forearm 0.48 m: 0.9 m below is out of reach
    assert "metres" not in str(err.value)


@pytest.mark.parametrize(("call", "name"), [
    (lambda r: r.ik("abc"), "X"), (lambda r: r.ik(None), "X"), (lambda r: r.ik([1j, 0, -0.4]), "X"),
    (lambda r: r.fk("abc"), "q"), (lambda r: r.jacobian([1j, 0.5, 0.5]), "q"),
    (lambda r: r.kin.fk([True, False, True]), "q"),
])
def test_kinematics_arguments_that_are_not_real_numbers_name_the_parameter(delta, call, name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: refused, not truncated
        with pytest.raises(KinematicsError) as err:
            call(delta)
    assert str(err.value).startswith(f"{name} = "), str(err.value)


@pytest.fixture
def plant():
    rob = pkm_pin.load_robot("delta")
    rob.plant.reset_actuated(np.full(3, 0.5))
    return rob.plant


@pytest.mark.parametrize(("call", "key"), [
    (lambda p: p.reset_actuated("x"), "q_act"),
    (lambda p: p.reset_actuated([1e300] * 3), "q_act"),
    (lambda p: p.reset_actuated([0.5] * 3, [1j, 0, 0]), "qd_act"),
    (lambda p: p.reset_actuated([0.5] * 3, [np.inf, 0, 0]), "qd_act"),
    (lambda p: p.step(np.array([1 + 1j, 0, 0]), 1e-3), "tau_act"),
    (lambda p: p.step([True, False, True], 1e-3), "tau_act"),
    (lambda p: p.reset("abc"), "q"),
    (lambda p: p.assemble([0.5, "a", 0.5]), "q_act"),
    (lambda p: p.assemble([np.nan] * 3), "q_act"),
    (lambda p: p.inverse_dynamics([0.5] * 3, "a", [0.0] * 3), "qd"),
    (lambda p: p.inverse_dynamics([0.5] * 3, [0.0] * 3, [1j, 0, 0]), "qdd"),
    (lambda p: p.inverse_dynamics("abc", [0.0] * 3, [0.0] * 3), "q"),
])
def test_plant_arguments_are_refused_naming_them_before_any_change(plant, call, key):
    q0, v0, t0 = plant.q.copy(), plant.v.copy(), plant.t
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError) as err:
            call(plant)
    assert err.value.key == key, str(err.value)
    np.testing.assert_array_equal(plant.q, q0)
    np.testing.assert_array_equal(plant.v, v0)
    assert plant.t == t0


@pytest.mark.parametrize(("kwargs", "key"), [
    ({"viscous": "a", "coulomb": [0.0]}, "friction.viscous"),
    ({"viscous": [0.1], "coulomb": [1j]}, "friction.coulomb"),
    ({"viscous": [0.1], "coulomb": [0.0], "smoothing": "0.05"}, "friction.smoothing"),
])
def test_friction_arguments_are_refused_naming_them(kwargs, key):
    from pkm_pin.dynamics.plant import Friction

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError) as err:
            Friction(**kwargs)
    assert err.value.key == key, str(err.value)


@pytest.mark.parametrize(("call", "key"), [
    (lambda m: m.inverse_dynamics([0.5] * 3, "a", [0.0] * 3), "qd"),
    (lambda m: m.inverse_dynamics([0.5] * 3, [0.0] * 3, [1j, 0, 0]), "qdd"),
    (lambda m: m.M_C_G([0.5] * 3, [1j, 0, 0]), "qd"),
    (lambda m: m.inverse_dynamics_many(np.full((2, 3), 0.5), "a", np.zeros((2, 3))), "qd"),
])
def test_simplified_model_arguments_are_refused_naming_them(delta, call, key):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ParameterError) as err:
            call(delta.simplified)
    assert err.value.key == key, str(err.value)


def test_valid_arguments_of_other_real_types_still_work(delta):
    """Lists, ints and float32 are real numbers: the same results as float64 arrays."""
    q = delta.ik(np.array([0.01, -0.02, -0.45]))
    np.testing.assert_array_equal(delta.ik([0.01, -0.02, -0.45]), q)
    np.testing.assert_array_equal(delta.fk(q.tolist()), delta.fk(q))
    tau = delta.simplified.inverse_dynamics(q, [0, 0, 0], [1, 2, 3])
    np.testing.assert_array_equal(tau, delta.simplified.inverse_dynamics(
        q, np.zeros(3), np.array([1.0, 2.0, 3.0])))


# -- item 17 / issue 21: simulate --cycles --------------------------------------------------------

def test_simulate_cycles_is_what_is_printed_and_recorded(tmp_path, capsys):
    from pkm_pin.sim.runs import Run

    out = tmp_path / "r.npz"
    rc = main(["simulate", "delta", "--controller", "pidff", "--scenario", "3", "--cycles", "1",
               "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0 and "1 cycle(s)" in printed and "2 cycle(s)" not in printed, printed
    meta = Run.load(out).meta
    assert meta.scenario["cycles"] == meta.trajectory["n_cycles"] == 1


# -- issue 21: Run.plot's paths and labels ----------------------------------------------------------

@pytest.fixture(scope="module")
def short_run():
    from pkm_pin.control import controller_for
    from pkm_pin.reference.trajectory import pick_and_place

    rob = pkm_pin.load_robot("delta")
    ctl = controller_for(rob, "pidff")
    tr = pick_and_place(2.5, 1.5, rob.setup).discretize(1e-3, rob)
    tr.t, tr.X, tr.q, tr.qd, tr.qdd = (a[:30] for a in (tr.t, tr.X, tr.q, tr.qd, tr.qdd))
    return pkm_pin.simulate(rob, ctl, tr)


@pytest.mark.parametrize(("given", "written"), [
    ("x.png", ["x_torques.png", "x_tracking.png"]),
    ("x", ["x_torques.png", "x_tracking.png"]),
    ("figs/run.PNG", ["run_torques.png", "run_tracking.png"]),
])
def test_run_plot_writes_stem_tracking_and_torques(short_run, tmp_path, given, written):
    (tmp_path / "figs").mkdir()
    short_run.plot(tmp_path / given)
    where = (tmp_path / given).parent
    assert sorted(p.name for p in where.iterdir() if p.is_file()) == written
    for name in written:
        assert (where / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_run_plot_refuses_a_suffix_it_would_not_write(short_run, tmp_path):
    with pytest.raises(ParameterError) as err:
        short_run.plot(tmp_path / "x.pdf")
    assert err.value.key == "path" and ".png" in err.value.allowed
    assert list(tmp_path.iterdir()) == []


def test_run_plot_takes_the_users_legend_labels(short_run):
    track, torques = short_run.plot(label="my law $k$")
    for fig in (track, torques):
        texts = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert texts == [r"my law \$k\$"], texts  # '$' escaped: shown as typed, not mathtext
    track, _ = short_run.plot(others=[short_run], label=["a", "b"])
    assert [t.get_text() for t in track.axes[0].get_legend().get_texts()] == ["a", "b"]
    with pytest.raises(ParameterError) as err:
        short_run.plot(others=[short_run], label=["only one"])
    assert err.value.key == "label"


def test_a_robot_file_nested_too_deeply_is_one_line(tmp_path):
    """tomllib recurses per nesting level: 5000 nested arrays used to end in a RecursionError
    traceback (found by the study-hardening round); now a ParameterError naming the file."""
    from pkm_pin.description.params import load_params
    from pkm_pin.exceptions import ParameterError

    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(ParameterError, match=r"deep.toml.*nests arrays or tables too deeply"):
        load_params(deep)
