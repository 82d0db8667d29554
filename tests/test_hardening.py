"""Hostile input, part one: robot files (parameters, setup, closures), the plant's step, files
written, CLI argument vectors. Every input gets the project's own exception (one line from the
CLI, exit 2) or succeeds; never anything else. The fuzz suites run with a fixed seed
(``derandomize``) and a budget that keeps them to seconds."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from helpers import copy_robot
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pkm_pin
from pkm_pin.description.params import load_params
from pkm_pin.description.resources import ROBOT_PATH_ENV, robot_file
from pkm_pin.description.sidefile import parse_side_file
from pkm_pin.exceptions import ClosureFileError, DivergenceError, ParameterError, PkmError
from pkm_pin.io import atomic_write_text
from pkm_pin.ui.cli import main

FUZZ = settings(derandomize=True, deadline=None, max_examples=60,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

HOSTILE_VALUES = ["1" + "0" * 400, "1e300", "-1e300", "-1", "0", "nan", "inf", "true", '"x"',
                  "[]", "[1, 2]", "{}", "{ value = 1 }", '{ value = 1e400, unit = "m" }',
                  '{ value = "a", unit = "m", source = "s" }', "5"]


def _mutate_toml(text: str, data) -> str:
    """Replace one value (right of an '=') of the file with a hostile one, or drop a line, or
    make a section a scalar, or append junk."""
    lines = text.splitlines()
    idx = [i for i, line in enumerate(lines) if "=" in line and not line.startswith("#")]
    inner = [k for k in idx if "value =" in lines[k]]
    kinds = ["value", "drop", "section", "junk"] + (["inner"] if inner else [])
    kind = data.draw(st.sampled_from(kinds))
    if kind == "value":
        i = data.draw(st.sampled_from(idx))
        key = lines[i].split("=", 1)[0]
        lines[i] = f"{key}= {data.draw(st.sampled_from(HOSTILE_VALUES))}"
    elif kind == "inner":  # a hostile value inside a {value = ..., unit = ...} table
        i = data.draw(st.sampled_from(inner))
        head, tail = lines[i].split("value =", 1)
        rest = tail.split(",", 1)[1] if "," in tail and not tail.strip().startswith("[") else \
            tail.split("]", 1)[-1].lstrip(",")
        lines[i] = f"{head}value = {data.draw(st.sampled_from(HOSTILE_VALUES))},{rest}"
    elif kind == "drop":
        del lines[data.draw(st.sampled_from(idx))]
    elif kind == "section":
        heads = [i for i, line in enumerate(lines) if line.startswith("[")]
        i = data.draw(st.sampled_from(heads))
        lines[i] = lines[i].strip("[]") + " = 5"
    else:
        lines.append(data.draw(st.text(max_size=30)))
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def robot_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    copy_robot("delta", "fuzzed", d)
    return d


@FUZZ
@given(data=st.data())
def test_fuzz_parameter_files(robot_dir, data):
    path = robot_dir / "p.toml"
    path.write_text(_mutate_toml(robot_file("delta", "toml").read_text(), data))
    try:
        load_params(path)
    except ParameterError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)


@FUZZ
@given(data=st.data())
def test_fuzz_setup_and_closure_files(robot_dir, data, monkeypatch):
    """A mutated setup or closure file of a robot: load_robot raises our error or loads."""
    kind = data.draw(st.sampled_from(["setup", "closures"]))
    src = {"setup": ".setup.toml", "closures": ".closures.toml"}[kind]
    pristine = robot_file("delta", "toml").with_name("delta" + src).read_text()
    target = robot_dir / f"fuzzed{src}"
    target.write_text(_mutate_toml(pristine.replace("delta", "fuzzed"), data))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(robot_dir))
    try:
        pkm_pin.load_robot("fuzzed")
    except PkmError as exc:
        assert "\n" not in str(exc)
    finally:
        target.write_text(pristine.replace("delta", "fuzzed"))


@FUZZ
@given(raw=st.binary(max_size=200))
def test_fuzz_random_bytes_as_robot_files(tmp_path_factory, raw):
    d = tmp_path_factory.mktemp("bytes")
    (d / "p.toml").write_bytes(raw)
    with pytest.raises(PkmError):
        load_params(d / "p.toml")
    with pytest.raises(PkmError):
        pkm_pin.description.sidefile.read_side_file(d / "p.toml")


# -- what the audit found, one test each -----------------------------------------------------------

@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("value = 3,", "value = 1" + "0" * 400 + ",", r"base\.n_legs.*401 digits.*finite number"),
        ("length = { value = 0.240", "length = { value = 1e300",
         r"rear_arm\.length.*1e\+300.*at most 100"),
        ("leg_azimuths = { value = [0.0, 120.0, 240.0]", "leg_azimuths = { value = [0.0, 0.0, 0.0]",
         r"base\.leg_azimuths.*legs 0 and 1 are 0 deg apart"),
    ],
)
def test_bad_parameter_files_are_located(tmp_path, old, new, message):
    text = robot_file("delta", "toml").read_text()
    assert old in text
    p = tmp_path / "bad.toml"
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(ParameterError, match=message) as err:
        load_params(p)
    assert "bad.toml" in str(err.value)


def test_a_section_that_is_not_a_table():
    import tomllib

    from pkm_pin.description.params import parse_params

    data = tomllib.loads(robot_file("delta", "toml").read_text())
    data["base"] = 5
    with pytest.raises(ParameterError, match=r"'base' in x\.toml = 5: must be a table"):
        parse_params(data, "x.toml")


def test_non_utf8_files_name_the_file(tmp_path):
    p = tmp_path / "latin.toml"
    p.write_bytes(robot_file("delta", "toml").read_bytes() + b"# caf\xe9\n")
    with pytest.raises(ParameterError, match=r"latin\.toml.*not UTF-8.*byte \d+"):
        load_params(p)
    with pytest.raises(ClosureFileError, match=r"latin\.toml.*not UTF-8"):
        pkm_pin.description.sidefile.read_side_file(p)


CLOSURE_OK = '[[closure]]\nname = "a"\ntype = "point"\nframe1 = "x"\nframe2 = "y"\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('actuated = ["m"]\nclosure = 5\n', r"'closure' must be an array of tables"),
        ('actuated = ["m"]\nclosure = [1, 2]\n', r"'closure' must be an array of tables"),
        ('actuated = ["m"]\n', r"no \[\[closure\]\].*fall free"),
        ('actuated = ["m"]\nend_effector = 5\n' + CLOSURE_OK, r"'end_effector' must be a string"),
        ('actuated = ["m", "m"]\n' + CLOSURE_OK, r"\['m'\] are listed twice"),
        ('actuated = ["m"]\n' + CLOSURE_OK.replace('"y"', '"x"'), r"'x' on itself"),
        ('actuated = ["m"]\n' + CLOSURE_OK * 2, r"closure name 'a' is used twice"),
    ],
)
def test_bad_closure_files_are_refused_with_the_reason(text, message):
    with pytest.raises(ClosureFileError, match=r"c\.toml: .*" + message):
        parse_side_file(text, "c.toml")


def test_two_actuated_joints_for_three_legs(tmp_path, monkeypatch):
    copy_robot("delta", "short", tmp_path)
    c = tmp_path / "short.closures.toml"
    c.write_text(c.read_text().replace(', "leg2_motor"', ""))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    with pytest.raises(ClosureFileError, match=r"2 actuated joints for 3 legs"):
        pkm_pin.load_robot("short")


def test_unreachable_nominal_pose_is_refused(delta):
    with pytest.raises(ParameterError, match=r"nominal pose.*cannot serve it.*no assembly"):
        pkm_pin.load_robot(params=delta.params.with_(forearm_length=0.2))


@pytest.fixture
def plant():
    rob = pkm_pin.load_robot("delta")
    rob.plant.reset_actuated(np.full(3, 0.5))
    return rob.plant


@pytest.mark.parametrize(
    ("tau", "dt", "message"),
    [
        (np.zeros(3), 1e3, r"'dt' = 1000\.0: needs 1e\+06 substeps.*max_substeps = 100000"),
        (np.zeros(3), 1e300, r"'dt' = 1e\+300: needs .* substeps"),
        (np.zeros(3), float("inf"), r"'dt' = inf: must be a finite number > 0"),
        (np.zeros(3), "1e-3", r"'dt' = '1e-3': must be a finite number"),
        ("abc", 1e-3, r"'tau_act' = 'abc': needs 3 torques"),
        (np.zeros(2), 1e-3, r"'tau_act'.*needs 3 torques"),
    ],
)
def test_plant_step_bounds_its_work_and_checks_its_input(plant, tau, dt, message):
    q0 = plant.q.copy()
    with pytest.raises(ParameterError, match=message):
        plant.step(tau, dt)
    np.testing.assert_array_equal(plant.q, q0)  # refused before any work


def test_divergence_is_caught_at_the_first_non_finite_substep(plant):
    """1e6 N m for 10 s: the state blows up within milliseconds; the error comes at once with
    the last finite state and its time, not after 10^4 NaN substeps at t = 10 s."""
    with pytest.raises(DivergenceError) as err:
        plant.step(np.full(3, 1e6), 10.0)
    e = err.value
    assert 0.0 <= e.t < 0.1 and np.all(np.isfinite(e.q)) and np.all(np.isfinite(e.v))


def test_non_finite_controller_torque_ends_the_run_marked_incomplete():
    from pkm_pin.control import controller_for
    from pkm_pin.reference.trajectory import pick_and_place

    rob = pkm_pin.load_robot("delta")
    ctl = controller_for(rob, "pidff")
    tr = pick_and_place(2.5, 1.5, rob.setup).discretize(1e-3, rob)
    tr.t, tr.X, tr.q, tr.qd, tr.qdd = (a[:50] for a in (tr.t, tr.X, tr.q, tr.qd, tr.qdd))
    tr.qdd = tr.qdd.copy()
    tr.qdd[20] = np.nan  # a broken reference: the feedforward is NaN there
    run = pkm_pin.simulate(rob, ctl, tr)
    assert not run.complete and "non-finite torque" in run.meta.error and len(run.t) == 20
    assert np.isfinite(run.metrics().E_tau)


def test_atomic_write_fsyncs_and_removes_stale_temps(tmp_path, monkeypatch):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".out.txt.{dead.pid}.x.tmp"
    stale.write_text("partial write of a killed process")
    mine = tmp_path / f".out.txt.{os.getpid()}.y.tmp"
    mine.write_text("a write in progress of a live process")
    synced = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (synced.append(fd), real(fd)))
    atomic_write_text(tmp_path / "out.txt", "data")
    assert (tmp_path / "out.txt").read_text() == "data"
    assert not stale.exists() and mine.exists()
    assert len(synced) == 2  # the data before the rename, the directory after it

    def broken(p):
        p.write_text("half")
        raise RuntimeError("disk full")

    from pkm_pin.io import atomic_write

    with pytest.raises(RuntimeError):
        atomic_write(tmp_path / "out.txt", broken)
    assert (tmp_path / "out.txt").read_text() == "data"  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == [mine.name, "out.txt"]


# -- the command line -------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["simulate", "delta", "--seed", "-1", "--out", "{tmp}/r.npz"], r"'seed' = -1"),
        (["simulate", "delta", "--cycles", "0", "--out", "{tmp}/r.npz"], r"'cycles' = 0"),
        (["simulate", "delta", "--scenario", "9", "--out", "{tmp}/r.npz"],
         r"'scenario' in .*setup\.toml = 9: allowed: \[1, 2, 3\]"),
        (["simulate", "nosuch", "--out", "{tmp}/r.npz"], r"unknown robot 'nosuch'"),
        (["replay", "{tmp}/r.npz", "--html", "{tmp}/r.npz"], r"is the input"),
        (["replay", "{tmp}/r.npz", "--html", "{tmp}/o.html", "--fps", "0"], r"fps = 0\.0"),
        (["replay", "{tmp}/r.npz", "--html", "{tmp}/o.html", "--fps", "nan"], r"fps = nan"),
        (["plot", "--reproduce", "{tmp}/bad.json", "--out", "{tmp}"], r"not a JSON file"),
        (["plot", "--reproduce", "{tmp}/list.json", "--out", "{tmp}"], r"not the output of"),
        (["trajectory", "--cycle", "pick-place", "--accel-g", "2.5", "--speed", "1.5",
          "--period", "1e-9"], r"'period' = 1e-09.*GiB, over the budget"),
        (["trajectory", "--cycle", "pick-place", "--accel-g", "2.5", "--speed", "1.5",
          "--period", "inf"], r"'period' = inf"),
        (["trajectory", "--gcode", "../../../pyproject.toml"], r"unknown shipped G-code program"),
        (["model-error", "delta", "--accel", "-1"], r"accels_g"),
        (["trajectory", "--gcode", "delta_demo.ngc", "--origin", "nan", "0", "-450"],
         r"parameter 'origin' = \[nan, 0\.0, -0\.45\]"),
        (["trajectory", "--gcode", "{tmp}/bin.ngc"], r"bin\.ngc:2:2: .*0xff|bin\.ngc:2:2: .*UTF-8"),
    ],
)
def test_cli_errors_are_one_line_exit_2(tmp_path, capsys, argv, message):
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "bin.ngc").write_bytes(b"G0 X0\nX\xff1\n")  # outside a comment
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1, err
    assert __import__("re").search(message, err[0]), err[0]


WORDS = ["info", "model-error", "trajectory", "simulate", "replay", "plot", "reproduce", "delta",
         "nosuch", "--robot", "--cycle", "pick-place", "adept", "--gcode", "delta_demo.ngc",
         "--accel-g", "--speed", "--period", "--cycles", "--scenario", "--seed", "--fps",
         "--controller", "pidff", "lqr", "--out", "--html", "--json", "--quick", "-q", "-v",
         "--origin", "--feed-override", "0", "-1", "nan", "inf", "1e309", "1e-12", "3", "abc",
         "", "--", "--help"]


@settings(derandomize=True, deadline=None, max_examples=120,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=st.lists(st.sampled_from(WORDS), max_size=7))
def test_fuzz_cli_argument_vectors(argv, tmp_path, capsys, monkeypatch):
    """Random argument vectors: an exit status 0, 1 or 2, never an exception. The commands that
    would start long runs (simulate, reproduce, a full model-error) are kept out of the
    vocabulary's reach by cutting them to their argument check."""
    monkeypatch.chdir(tmp_path)
    if any(w in argv for w in ("simulate", "reproduce")) and "--help" not in argv:
        argv = [*argv, "--scenario", "nan"]  # argparse refuses: only the parsing is fuzzed
    if "model-error" in argv and "--quick" not in argv:
        argv = [*argv, "--accel", "nan"]
    rc = main(argv)
    assert rc in (0, 1, 2)
    if rc == 2:
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) <= 1 or err[0].startswith("usage"), err
