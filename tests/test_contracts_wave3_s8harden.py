"""Issue 26, wave 3, area ``s8harden``: the contracts of session 8's hardening that the first
measurement of tools/planted_wave3_s8harden.py found unasserted (docs/planted_wave3_s8harden.json).

- ``[limits] payload_max`` also bounds the setup file's own ``[sweep] payloads_kg`` (the file is
  refused, naming the key and the file; at the limit is accepted), and ``pkm-pin simulate
  --gcode --payload`` names the option, as with ``--cycle`` (docs/guide/robots.md,
  docs/input_checks.md).
- controller_torque's refusal shows the first 80 characters of the torque's repr (truncated at
  its end, not its start), directly and through ``pkm_pin.simulate``.
- The sensitivity line of a constant verdict at exactly 32 points (SALib's minimum, inclusive)
  and of a constant tie (0 %: "ties", not a win and not "too few points"), directly and as
  ``pkm-pin study`` prints it.
- G43 with ``H0`` reads register 0 of ``tool_lengths`` (docs/gcode.md: "tool n's Z"), and a
  ``T0 M6`` (the empty spindle) makes a later G43 without H length 0 with the empty spindle's
  warning, not a refusal; through ``load_gcode`` and ``pkm-pin gcode``.
"""

from __future__ import annotations

import re
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import Returns, copy_robot

import pkm_pin
from pkm_pin.exceptions import ParameterError

# -- [limits] payload_max: the setup's own sweep, and simulate --gcode --payload -------------------


def _delta_with_sweep_payloads(directory, payloads: str):
    """The shipped Delta copied into ``directory`` with ``[sweep] payloads_kg = <payloads>``."""
    copy_robot("delta", "delta", directory)
    setup = directory / "delta.setup.toml"
    text, n = re.subn(r"^payloads_kg = .*$", f"payloads_kg = {payloads}",
                      setup.read_text(encoding="utf-8"), flags=re.M)
    assert n == 1  # the shipped file has one [sweep] payloads_kg
    setup.write_text(text, encoding="utf-8")
    return setup


def test_the_setup_files_sweep_payloads_are_checked_against_its_limit(tmp_path):
    # The shipped Delta's limit is 2.1 kg (urdf/delta.setup.toml, 10 x the paper's 210 g): a
    # sweep point of 2.5 kg is refused when the file is read, naming the key, the value, the
    # range and the file; 2.1 kg itself (the limit, inclusive) is accepted.
    from pkm_pin.description.setup import load_setup

    path = _delta_with_sweep_payloads(tmp_path, "[0.0, 2.5]")
    with pytest.raises(ParameterError) as err:
        load_setup(path, 3)
    msg = str(err.value)
    assert err.value.key == "sweep.payloads_kg" and err.value.value == 2.5, msg
    assert "[0, 2.1] kg" in msg and str(path) in msg and "\n" not in msg, msg
    path = _delta_with_sweep_payloads(tmp_path, "[0.0, 2.1]")
    assert load_setup(path, 3).sweep.payloads == (0.0, 2.1)


def test_load_robot_refuses_a_robot_whose_sweep_payload_is_above_its_limit(tmp_path,
                                                                           monkeypatch):
    # Wiring: the robot's files on the robot path are what load_robot reads; the sweep every
    # study's "sweep" scenario runs may not carry more than the robot takes.
    _delta_with_sweep_payloads(tmp_path, "[0.0, 0.21, 2.5]")
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    with pytest.raises(ParameterError, match=r"sweep\.payloads_kg.*= 2\.5: must be in \[0, 2\.1\]"):
        pkm_pin.load_robot("delta")


def test_simulate_gcode_names_the_payload_option_it_refuses(tmp_path, capsys):
    # "--payload 500" (grams meant) with --gcode, as with --cycle: exit 2, one line naming the
    # option '--payload', the range and the hint 500 g = 0.5 kg (hand: 500 / 1000); no run file.
    from pkm_pin.ui.cli import main

    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-460\nG1 X2 F600\nM2\n", encoding="utf-8")
    out = tmp_path / "r.npz"
    rc = main(["simulate", "delta", "--gcode", str(prog), "--payload", "500", "--controller",
               "pidff", "--out", str(out), "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists(), err
    assert len(err.splitlines()) == 1 and "parameter '--payload' = 500.0" in err, err
    assert "[0, 2.1] kg" in err and "500 g is 0.5" in err, err


# -- controller_torque: the first 80 characters of a refused torque's repr ----------------------



#: A torque a user's bug really returns: a long string (a formatted message instead of numbers).
LONG = "abc" + "x" * 200


def _shown_prefix() -> str:
    # repr(LONG) is "'abc" + 200 x + "'" (205 characters); its first 80 are "'abc" + 76 x.
    return "'abc" + "x" * 76


def test_a_long_refused_torque_shows_the_start_of_its_repr():
    from pkm_pin.control.base import controller_torque

    with pytest.raises(ParameterError) as err:
        controller_torque(Returns(LONG), 0, np.zeros(3), np.zeros(3), 0.0)
    msg = str(err.value)
    assert f" = {_shown_prefix()}: must return an array of shape (3,)" in msg, msg


def test_simulate_shows_the_start_of_a_long_refused_torque(delta):
    # Wiring: pkm_pin.simulate (the paper's loop) refuses it through controller_torque, the
    # same 80 characters.
    from pkm_pin.studies.scenarios import scenario_plan

    setup = delta.setup
    tr = scenario_plan(delta, setup, setup.scenarios[1]).discretize(
        setup.control_period).head(5).to_joint_space(delta)
    with pytest.raises(ParameterError) as err:
        pkm_pin.simulate(delta, Returns(LONG), tr)
    assert f" = {_shown_prefix()}: must return" in str(err.value), str(err.value)


# -- the sensitivity line: a constant verdict at exactly 32 points, and a constant tie -----------

def _rows(n: int, rmse_ff: float, label: str = "1") -> list[dict]:
    """n points of one factor (delay 0..n-1 samples), PIDFF's RMSE_T 1 mm, FF-ST-SMC's rmse_ff."""
    rows = []
    for i in range(n):
        p = {"label": label, "status": "ok", "reading.delay": float(i)}
        rows.append({**p, "controller": "pidff", "rmse_T_mm": 1.0})
        rows.append({**p, "controller": "ff-st-smc", "rmse_T_mm": rmse_ff})
    return rows


def _factors():
    from pkm_pin.studies.designs import Factor

    return [Factor("delay", low=0.0, high=40.0)]


def test_a_constant_verdict_at_exactly_32_points_is_called_constant():
    # 32 points is SALib's minimum (MIN_POINTS, "fewer than 32" gets no indices): 32 is enough,
    # so the line gives the verdict, +50 % at each (hand: 100 (1 - 0.5) / 1).
    from pkm_pin.studies.designs import sensitivity, sensitivity_text

    text = sensitivity_text(sensitivity(_rows(32, 0.5), _factors(), resamples=2))
    assert "the same at all 32 points (ff-st-smc wins, +50.00 % in RMSE_T at each)" in text, text
    assert "fewer than" not in text, text


def test_a_constant_tie_is_called_a_tie():
    # Equal RMSE_T everywhere: 0 % at each of 40 points, "ties" (not a win, and not "too few").
    from pkm_pin.studies.designs import sensitivity, sensitivity_text

    text = sensitivity_text(sensitivity(_rows(40, 1.0), _factors(), resamples=2))
    assert "the same at all 40 points (ff-st-smc ties, +0.00 % in RMSE_T at each)" in text, text


def test_pkm_pin_study_prints_the_constant_verdict_lines(capsys):
    # Wiring: the sampled-design summary pkm-pin study prints after the table
    # (cli._print_sensitivity: sensitivity() then sensitivity_text()), on two scenarios.
    from pkm_pin.ui import cli

    rows = _rows(32, 0.5, label="1") + _rows(40, 1.0, label="2")
    cli._print_sensitivity(SimpleNamespace(design="latin-hypercube", design_factors=_factors()),
                           rows)
    out = capsys.readouterr().out
    assert "scenario 1: the verdict is the same at all 32 points (ff-st-smc wins, +50.00 %" in out
    assert "scenario 2: the verdict is the same at all 40 points (ff-st-smc ties, +0.00 %" in out


# -- G43: H0 is register 0; T0 M6 empties the spindle ---------------------------------------------

def _z_after(text: str, **kw) -> float:
    from pkm_pin.reference.gcode import parse_program

    return float(parse_program(text, "t.ngc", **kw)[-1].segment.end()[2])


def _plan(text: str, **kw):
    from pkm_pin.reference.gcode import MachineLimits, plan_text
    from pkm_pin.reference.motion import G0

    return plan_text(text, MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0), "t.ngc", **kw)


def test_g43_h0_reads_register_0_of_the_tool_lengths():
    # docs/gcode.md: "G43 H<n>: tool n's Z from ... tool_lengths ({H: length [m]})". H0 given
    # as 5 mm, T1 (3 mm) loaded: H names its register, 5 mm added to the 0 m target (exact to
    # round-off), and no empty-spindle warning (an H was given). (As test_mutation_reference's
    # H0 test. LinuxCNC's own tool table differs: find_tool_pocket gives tool 0 of a non-random
    # changer the spindle's entry, so there "G43 H0" is "G43"; docs/planted_wave3.md, noticed.)
    from pkm_pin.exceptions import GCodeError

    text = "G0 X0 Y0 Z0\nT1 M6\nG43 H0\nG1 X0.01 Z0 F100\n"
    lengths = {0: 0.005, 1: 0.003}
    assert _z_after(text, tool_lengths=lengths) == pytest.approx(0.005, abs=1e-15)
    assert _plan(text, tool_lengths=lengths).warnings == []
    # H0 not given (strict): refused naming H0 and its column, not taken as length 0.
    with pytest.raises(GCodeError, match=r"t\.ngc:3:5: no tool length for H0 \(tool_lengths "
                                         r"has \[1\]\)"):
        _z_after(text, tool_lengths={1: 0.003})


def test_t0_m6_empties_the_spindle_for_g43_without_h():
    # T1 M6 / G43: T1's 3 mm; then T0 M6 (tool 0: the empty spindle, LinuxCNC's "no tool") and
    # G43 again: length 0 (the target Z 0 m itself), with the empty spindle's warning on line 6,
    # not "no tool length for T0".
    text = "G0 X0 Y0 Z0\nT1 M6\nG43\nG1 Z0 F100\nT0 M6\nG43\nG1 X0.01 Z0\n"
    lengths = {1: 0.003}
    from pkm_pin.reference.gcode import parse_program

    z = {b.line: float(b.segment.end()[2]) for b in parse_program(text, "t.ngc",
                                                                   tool_lengths=lengths)}
    assert z[4] == pytest.approx(0.003, abs=1e-15) and z[7] == 0.0
    assert _plan(text, tool_lengths=lengths).warnings == [
        {"line": 6, "message": "G43 with no H and no tool loaded (no T.. M6): tool length 0, "
                               "the empty spindle's (LinuxCNC's)"}]


def test_pkm_pin_gcode_prints_the_empty_spindle_warning_after_t0_m6(tmp_path, capsys):
    # Wiring: pkm-pin gcode FILE --tool-length 1=3 (mm) plans it and prints the warning with the
    # file and line.
    from pkm_pin.ui.cli import main

    prog = tmp_path / "t0.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-460\nT1 M6\nG43\nG1 Z-450 F600\nT0 M6\nG43\n"
                    "G1 X5 Z-450\nM2\n", encoding="utf-8")
    assert main(["gcode", str(prog), "--tool-length", "1=3"]) == 0
    out = capsys.readouterr().out
    assert f"warning: {prog}:7: G43 with no H and no tool loaded" in out, out
