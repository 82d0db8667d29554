"""Session 8's hardening: the loose ends session 7's closing note listed ("Noticed, no issue asks
for it"), each reproduced first and fixed with a test that failed on it.

1. A payload's plausibility limit, a robot fact (``[limits] payload_max`` of the setup file):
   ``load_robot``, ``pkm-pin simulate --payload``, a study's ``sweep_payloads_kg`` and the setup
   file's own payloads refuse a value above it in one line (the key, the value, the range, the
   unit hint); a setup without it keeps the generic 1e5 kg bound.
2. controller_torque's refusal quotes the torque's value once.
3. The sensitivity line of a constant verdict says so (not ">= 32 samples").
4. The study's last line (and --dry-run's) counts identical cases (one key) once.
5. etd4's ``refresh`` through load_robot and ``[plant] refresh``, checked.
6. ``pkm-pin simulate --gcode --machine fresh``.
7. G43 with no H: the tool loaded by M6 (LinuxCNC), not the one T selects.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from helpers import Returns, copy_robot

import pkm_pin
from pkm_pin.exceptions import ParameterError

URDF = Path(__file__).resolve().parent.parent / "urdf"


# -- 1. payload plausibility ------------------------------------------------------------------

def _delta_with_payload_max(directory: Path, line: str | None) -> Path:
    """The Delta copied into ``directory`` with its ``[limits] payload_max`` line replaced by
    ``line`` (None: removed); returns the setup file."""
    copy_robot("delta", "delta", directory)
    setup = directory / "delta.setup.toml"
    text, n = re.subn(r"^payload_max = .*\n", "" if line is None else line + "\n",
                      setup.read_text(encoding="utf-8"), flags=re.M)
    assert n == 1  # the shipped file has exactly one
    setup.write_text(text, encoding="utf-8")
    return setup


def test_shipped_robots_state_a_payload_limit_above_the_papers_payloads():
    # The paper's heaviest payload (Delta, 210 g, Table VIII) must stay accepted, and 500 (grams
    # meant as kg) refused on every robot: the limits are 2.1 kg (Delta) and 50 kg (SPIDER4).
    for name in ("delta", "delta_carbon", "spider4"):
        setup = pkm_pin.robot.robot_setup(name)
        assert setup.payload_max is not None and 0.21 <= setup.payload_max < 500.0, name


def test_load_robot_refuses_a_payload_above_the_robots_limit_in_one_line():
    with pytest.raises(ParameterError) as err:
        pkm_pin.load_robot("delta", payload=500.0)
    msg = str(err.value)
    assert "\n" not in msg and err.value.key == "payload"
    # the value, the range with its unit, where the limit is, and the grams hint (500 g = 0.5 kg)
    for part in ("= 500.0", "[0, 2.1] kg", "limits.payload_max", "delta.setup.toml",
                 "500 g is 0.5"):
        assert part in msg, (part, msg)
    with pytest.raises(ParameterError, match="simplified_payload"):
        pkm_pin.load_robot("delta", simplified_payload=500.0)


def test_load_robot_takes_the_limit_from_the_robot_file(tmp_path, monkeypatch):
    # The limit is the file's (a fact of the robot, not of the code): at 1000 g (1 kg, above
    # the file's own 0.21 kg scenario), 1.5 is refused and 1.0 (the limit, inclusive) accepted.
    _delta_with_payload_max(tmp_path, 'payload_max = { value = 1000.0, unit = "g", source = "t" }')
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    with pytest.raises(ParameterError, match=r"= 1\.5: must be in \[0, 1\] kg") as err:
        pkm_pin.load_robot("delta", payload=1.5)
    assert "1.5 g is 0.0015" in str(err.value)
    assert pkm_pin.load_robot("delta", payload=1.0).payload == 1.0


def test_a_setup_without_payload_max_keeps_the_generic_bound(tmp_path, monkeypatch):
    # Documented default (docs/input_checks.md): no robot limit, only [0, 1e5] kg, as before.
    _delta_with_payload_max(tmp_path, None)
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    assert pkm_pin.robot.robot_setup("delta").payload_max is None
    assert pkm_pin.load_robot("delta", payload=500.0).payload == 500.0
    with pytest.raises(ParameterError, match="payload"):
        pkm_pin.load_robot("delta", payload=2e5)


def test_the_setup_files_own_payloads_are_checked_against_its_limit(tmp_path):
    # Table VIII's scenario 2 carries 0.21 kg: a 0.2 kg limit refuses the file, naming the key.
    from pkm_pin.description.setup import load_setup

    path = _delta_with_payload_max(tmp_path,
                                   'payload_max = { value = 0.2, unit = "kg", source = "t" }')
    with pytest.raises(ParameterError, match=r"scenario\[1\]\.payload_kg.*0\.21") as err:
        load_setup(path, 3)
    assert str(path) in str(err.value)


def test_cli_simulate_refuses_a_payload_in_grams(tmp_path, capsys):
    from pkm_pin.ui.cli import main

    out = tmp_path / "r.npz"
    rc = main(["simulate", "delta", "--cycle", "pick-place", "--accel-g", "2.5", "--speed",
               "1.0", "--payload", "500", "--controller", "pidff", "--out", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "'--payload'" in err and "500 g is 0.5" in err, err


def test_study_sweep_payloads_above_the_limit_are_refused_when_read(tmp_path):
    from pkm_pin.studies.study import load_study

    f = tmp_path / "s.toml"
    f.write_text('[study]\nname = "s"\nrobot = "delta"\nscenarios = ["sweep"]\n'
                 'design = "list"\nsweep_payloads_kg = [0.0, 210.0]\n[[case]]\n',
                 encoding="utf-8")
    with pytest.raises(ParameterError, match=r"sweep_payloads_kg\[1\].*210 g is 0\.21") as err:
        load_study(f)
    assert str(f) in str(err.value)


# -- 2. the bad-torque message quotes its value once -----------------------------------------



@pytest.mark.parametrize(("value", "shown"), [
    ("abc", "'abc'"),  # a str: its repr, quoted once (was "'abc'" inside double quotes)
    ([None, None, None], "[None, None, None]"),  # a list: its repr, not quoted at all
])
def test_a_bad_torques_value_is_quoted_once(value, shown):
    import numpy as np

    from pkm_pin.control.base import controller_torque

    with pytest.raises(ParameterError) as err:
        controller_torque(Returns(value), 0, np.zeros(3), np.zeros(3), 0.0)
    assert f" = {shown}: must return an array of shape (3,)" in str(err.value), str(err.value)


# -- 3. the sensitivity text says why there are no indices -----------------------------------

def _verdict_rows(n: int, rmse_ff) -> list[dict]:
    """n points of a two-factor design, PIDFF's RMSE_T 1 mm, FF-ST-SMC's ``rmse_ff(i)``."""
    rows = []
    for i in range(n):
        p = {"gains.*": 0.5 + 1.5 * i / n, "setup.friction.coulomb": 0.1 * i / n}
        rows.append({"label": "1", "status": "ok", "controller": "pidff", "rmse_T_mm": 1.0, **p})
        rows.append({"label": "1", "status": "ok", "controller": "ff-st-smc",
                     "rmse_T_mm": rmse_ff(i), **p})
    return rows


def _factors():
    from pkm_pin.studies.designs import Factor

    return [Factor("gains.*", low=0.5, high=2.0),
            Factor("setup.friction.coulomb", low=0.0, high=0.1)]


def test_a_constant_verdict_is_called_constant_not_too_few_samples():
    from pkm_pin.studies.designs import sensitivity, sensitivity_text

    # 40 points (>= 32), FF-ST-SMC 0.5 mm against 1 mm everywhere: +50 % at each point.
    sens = sensitivity(_verdict_rows(40, lambda i: 0.5), _factors(), resamples=2)
    assert sens["1"] == []  # still no indices (what the callers test)
    text = sensitivity_text(sens)
    assert ">= 32" not in text and "samples" not in text, text
    assert "the same at all 40 points (ff-st-smc wins, +50.00 % in RMSE_T at each)" in text, text


def test_too_few_points_still_ask_for_32_samples():
    from pkm_pin.studies.designs import sensitivity, sensitivity_text

    # 31 points, a verdict that varies (wins below gains.* = 1.25, loses above): too few.
    sens = sensitivity(_verdict_rows(31, lambda i: 0.5 if i < 15 else 1.5), _factors(),
                       resamples=2)
    text = sensitivity_text(sens)
    assert "31 points, fewer than the 32" in text and "take samples >= 32" in text, text


# -- 4. the study line counts identical cases as shared, not computed --------------------------

TWIN_STUDY = ('[study]\nname = "twins"\nrobot = "delta"\nscenarios = ["sweep"]\n'
              'controllers = ["pidff"]\ndesign = "list"\ncycles = 1\nsweep_accels_g = [5.0]\n'
              'sweep_payloads_kg = [0.0]\n[[case]]\ndelay = 0\n[[case]]\ndelay = 0\n'
              '[[case]]\ndelay = 1\n')


def test_study_line_counts_identical_cases_as_shared(tmp_path, capsys):
    # 3 cases, two of them identical (one key): 2 distinct computations, 1 shared. (In this
    # process, --workers 0: the executor runs each key once on Dask too.)
    from pkm_pin.ui.cli import main

    (tmp_path / "s.toml").write_text(TWIN_STUDY, encoding="utf-8")
    argv = ["study", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"), "--workers", "0"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "twins: 3 cases (2 computed, 1 identical to a computed one, 0 from the cache)" in out
    assert len(list((tmp_path / "out" / "cases").glob("*.json"))) == 2  # two runs were cached
    assert main(argv) == 0  # the rerun: every case from the cache, none shared or computed
    assert "twins: 3 cases (0 computed, 3 from the cache)" in capsys.readouterr().out


# -- 5. etd4's linearisation interval is settable, checked --------------------------------------

ETD4 = '[plant]\nintegrator = "etd4"\n'


def test_load_robot_sets_etd4s_refresh():
    # 2 ms (the default is 5 ms: the two tell apart); the integrator keeps it as given [s].
    robot = pkm_pin.load_robot("delta", integrator="etd4", refresh=2e-3)
    assert robot.plant._step.refresh == 2e-3
    assert pkm_pin.load_robot("delta", integrator="etd4").plant._step.refresh == 5e-3


@pytest.mark.parametrize(("kwargs", "allowed"), [
    ({"integrator": "etd4", "refresh": 0.0}, "in (0, 10000] [s]"),
    ({"integrator": "etd4", "refresh": -1.0}, "in (0, 10000] [s]"),
    ({"integrator": "etd4", "refresh": "5 ms"}, "in (0, 10000] [s]"),
    ({"integrator": "etd4", "refresh": float("nan")}, "in (0, 10000] [s]"),
    ({"refresh": 2e-3}, "linearisation interval of etd4"),  # rk4 keeps no linearisation
    ({"integrator": "rk2", "refresh": 2e-3}, "(it is 'rk2')"),
])
def test_load_robot_refuses_a_bad_refresh_in_one_line(kwargs, allowed):
    with pytest.raises(ParameterError) as err:
        pkm_pin.load_robot("delta", **kwargs)
    assert err.value.key == "refresh" and allowed in str(err.value), str(err.value)
    assert "\n" not in str(err.value)


def test_plant_refresh_of_a_setup_file_reaches_the_plant(tmp_path):
    # [plant] refresh = 2 ms with etd4 is 2e-3 s on the plant a scenario run builds
    # (plant_options: the keywords studies.scenarios and the explorers hand to load_robot).
    from helpers import delta_with_setup_section

    from pkm_pin.description.setup import load_setup
    from pkm_pin.studies.scenarios import plant_options

    path = delta_with_setup_section(
        tmp_path, ETD4 + 'refresh = { value = 2.0, unit = "ms", source = "t" }')
    opts = plant_options(load_setup(path, 3))
    assert opts == {"integrator": "etd4", "refresh": pytest.approx(2e-3, rel=1e-12)}
    assert pkm_pin.load_robot("delta", **opts).plant._step.refresh == pytest.approx(2e-3,
                                                                                     rel=1e-12)


@pytest.mark.parametrize(("section", "allowed"), [
    ('[plant]\nrefresh = { value = 2.0, unit = "ms", source = "t" }',
     "linearisation interval of etd4: set plant.integrator to it (it is 'rk4')"),
    (ETD4 + 'refresh = { value = -2.0, unit = "ms", source = "t" }', "must be > 0"),
    (ETD4 + 'refresh = 2.0', "must be a table {value = ..., unit = ..."),  # a time has a unit
])
def test_a_bad_plant_refresh_names_the_file_the_key_and_what_is_allowed(tmp_path, section,
                                                                        allowed):
    from helpers import delta_with_setup_section

    from pkm_pin.description.setup import load_setup
    from pkm_pin.studies.scenarios import plant_options

    path = delta_with_setup_section(tmp_path, section)
    with pytest.raises(ParameterError) as err:
        plant_options(load_setup(path, 3))
    msg = str(err.value)
    assert err.value.key == "plant.refresh" and str(path) in msg and allowed in msg, msg


# -- 6. simulate --gcode takes --machine fresh, as pkm-pin gcode and trajectory do -------------

G55_PROGRAM = "G21 G90 G17 G94\nG55\nG0 X-20 Y0 Z-460\nG1 X20 F3000\nM2\n"


def test_simulate_gcode_takes_machine_fresh_and_records_it(tmp_path, capsys):
    # G55 with no work offset given: refused by default (strict), run under --machine fresh with
    # the fresh configuration's offset 0 and its warning, printed and kept in the run file.
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    prog = tmp_path / "g55.ngc"
    prog.write_text(G55_PROGRAM, encoding="utf-8")
    out = tmp_path / "r.npz"
    base = ["simulate", "delta", "--gcode", str(prog), "--controller", "pidff", "--out", str(out)]
    assert main(base) == 2
    assert "work offset G55 is not given" in capsys.readouterr().err
    assert main([*base, "--machine", "fresh"]) == 0
    printed = capsys.readouterr().out
    assert f"warning: {prog}:2: G55: work offset 0 (a fresh configuration's)" in printed
    meta = Run.load(out).meta
    assert meta.scenario["machine"] == "fresh"
    assert meta.trajectory["warnings"] == [
        {"line": 2, "message": "G55: work offset 0 (a fresh configuration's)"}]


def test_simulate_machine_goes_with_gcode(capsys):
    from pkm_pin.ui.cli import main

    assert main(["simulate", "delta", "--machine", "fresh", "--out", "unused.npz"]) == 2
    assert "--machine go with --gcode" in capsys.readouterr().err


# -- 7. G43 with no H takes the tool in the spindle (loaded by M6), not the one T selects -------
#
# LinuxCNC, src/emc/rs274ngc/interp_convert.cc, convert_tool_length_offset: with no H word (and
# no tool change in progress) the offset is tool_table[0]'s, the spindle's: the tool the last
# M6 loaded. T alone only selects (prepares) a tool. M6 runs before G43 in one block (the order
# of execution), so "T1 M6 G43" takes T1.

#: tool lengths [m] told apart: T1 3 mm, T2 7 mm
LENGTHS = {1: 0.003, 2: 0.007}


def _z_after(text: str, **kw) -> float:
    from pkm_pin.reference.gcode import parse_program

    return float(parse_program(text, "t.ngc", **kw)[-1].segment.end()[2])


def test_g43_without_h_uses_the_loaded_tool_not_the_selected_one():
    # T1 loaded by M6, then T2 selected (not loaded): G43 takes T1's 3 mm, not T2's 7 mm.
    # Exact to round-off (lengths added to a 0 m target).
    z = _z_after("G0 X0 Y0 Z0\nT1 M6\nT2\nG43\nG1 Z0 F100\n", tool_lengths=LENGTHS)
    assert z == pytest.approx(0.003, abs=1e-15)
    # M6 before G43 in one block: "T2 M6 G43" takes T2.
    z = _z_after("G0 X0 Y0 Z0\nT1 M6\nT2 M6 G43\nG1 Z0 F100\n", tool_lengths=LENGTHS)
    assert z == pytest.approx(0.007, abs=1e-15)
    # G43 H2 still names its tool whatever is loaded.
    z = _z_after("G0 X0 Y0 Z0\nT1 M6\nG43 H2\nG1 Z0 F100\n", tool_lengths=LENGTHS)
    assert z == pytest.approx(0.007, abs=1e-15)


def test_g43_without_h_and_an_empty_spindle_is_length_0_with_a_warning():
    # T2 selected, never loaded: the spindle is empty, its length 0 (LinuxCNC's), said once.
    from pkm_pin.reference.gcode import MachineLimits, plan_text
    from pkm_pin.reference.motion import G0

    plan = plan_text("G0 X0 Y0 Z0\nT2\nG43\nG1 X0.01 Z0 F100\n",
                     MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0), "t.ngc",
                     tool_lengths=LENGTHS)
    assert plan.warnings == [{"line": 3, "message": "G43 with no H and no tool loaded (no T.. "
                              "M6): tool length 0, the empty spindle's (LinuxCNC's)"}]
    assert _z_after("G0 X0 Y0 Z0\nT2\nG43\nG1 X0.01 Z0 F100\n", tool_lengths=LENGTHS) == 0.0


def test_g43_without_h_names_the_loaded_tool_when_its_length_is_missing():
    from pkm_pin.exceptions import GCodeError

    with pytest.raises(GCodeError, match=r"t\.ngc:3:1: no tool length for T3, the tool loaded"):
        _z_after("G0 X0 Y0 Z0\nT3 M6\nG43\nG1 Z0 F100\n", tool_lengths=LENGTHS)


def test_study_dry_run_counts_identical_cases_once(tmp_path, capsys):
    # --dry-run: 3 cases, 2 keys to run (the estimate is for those two), 1 more shares a key.
    from pkm_pin.ui.cli import main

    (tmp_path / "s.toml").write_text(TWIN_STUDY, encoding="utf-8")
    assert main(["study", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"),
                 "--dry-run", "--workers", "0"]) == 0
    out = capsys.readouterr().out
    assert "0 cached, 2 to run (1 more identical to one of them); estimate" in out, out


@pytest.mark.parametrize(("value", "shown"), [
    (list(range(100)), "= [0, 1, 2, 3"),  # a long list: its repr cut at 200 characters
    (np.zeros(50), "= <array of shape (50,)>"),  # a large array: its shape
])
def test_a_long_value_is_shown_cut_and_quoted_not_at_all(value, shown):
    """A value whose repr is over 200 characters (or an array over 12 elements) is shown as its
    cut repr, as a short one is shown as its repr: not quoted a second time ('[0, 1, ...' was
    "'[0, 1, ...'")."""
    from pkm_pin.checks import real_array

    with pytest.raises(ParameterError) as err:
        real_array(value, "q", (3,))
    assert shown in str(err.value), str(err.value)
    assert str(err.value).count("'") == 2, str(err.value)  # only the name's: 'q'


@pytest.mark.parametrize("friction", [False, True])
def test_plant_calls_refuse_torques_of_the_wrong_size_in_one_line(friction):
    """Plant.acceleration, Plant.closure_forces and Robot.rod_forces (its internal part too)
    refuse a torque vector that is not one real number per actuator with a ParameterError naming
    it, as Plant.step does; they raised zip()'s ValueError (with friction) or numpy's shape
    mismatch (without) (the session-8 speed reviewer's finding)."""
    from pkm_pin.robot import robot_setup, setup_friction

    robot = pkm_pin.load_robot("delta", friction=setup_friction(robot_setup("delta"))
                               if friction else None)
    p = robot.plant
    calls = [("tau_act", lambda: p.acceleration(p.q, p.v, [1.0, 2.0])),
             ("tau_act", lambda: p.closure_forces(p.q, p.v, np.zeros(2))),
             ("tau_act", lambda: robot.rod_forces(p.q, p.v, "abc")),
             ("dtau_act", lambda: robot.rod_forces(p.q, p.v, np.zeros(3), np.zeros(4)))]
    for name, call in calls:
        with pytest.raises(ParameterError, match=f"'{name}' = .*: needs 3 torques"):
            call()
    # a list of the right size is taken, as the float64 array of the same numbers
    a = p.acceleration(p.q, p.v, [1.0, 2.0, 3.0]).copy()
    assert np.array_equal(a, p.acceleration(p.q, p.v, np.array([1.0, 2.0, 3.0])))


def test_a_registration_can_be_undone_and_an_unknown_name_is_refused():
    """Registry.unregister removes a name and returns its entry, so an experiment's integrator
    (or controller) does not stay in the process's registry for every later run; the wave-3
    test that registers one leaked it into test_plant's list of integrators under xdist."""
    from pkm_pin.exceptions import UnknownNameError
    from pkm_pin.registry import Registry

    reg = Registry("thing", "add one with REG.register(name, entry)")
    reg.register("a", 1)
    reg.register("b", 2)
    assert reg.unregister("a") == 1
    assert reg.names() == ["b"] and "a" not in reg
    reg.register("a", 3)  # the name is free again
    assert reg.names() == ["b", "a"]
    with pytest.raises(UnknownNameError, match="'c'"):
        reg.unregister("c")
    assert reg.names() == ["b", "a"]
