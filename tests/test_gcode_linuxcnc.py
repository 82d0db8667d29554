"""LinuxCNC words that hand-written programs use (issue 27, items 4-6): G64 Q (the naive-CAM
detector), M62-M68 (digital/analog outputs, wait on input) and M100-M199 (user commands) as
events, and ``machine="fresh"`` (``--machine fresh``): a fresh configuration's zeros.

The expected behaviour is LinuxCNC's documented one (docs/src/gcode/g-code.adoc "G64",
docs/src/gcode/m-code.adoc "M62 - M65" ... "M100-M199") and its source where the documentation
is silent (src/emc/task/emccanon.cc ``linkable``: a point merges when every merged point is
within Q of the segment, at most 101 points; interp_convert.cc ``convert_control_mode``: Q,
else P, else 0; ``convert_m``: the checks of M62-M68 and the order I/O before M6)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError, ParameterError
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(speed=1.0, accel=20.0, jerk=2000.0)
HEAD = "G21 G90 G17\nG0 X0 Y0 Z0\n"


def _ends(text: str, **kw) -> list[list[float]]:
    """End points [mm] of the blocks."""
    return [(b.segment.end() * 1e3).tolist() for b in parse_program(text, "q.ngc", **kw)]


def _located(text: str, line: int, col: int, *phrases: str, **kw) -> GCodeError:
    with pytest.raises(GCodeError) as err:
        plan_text(text, LIMITS, "q.ngc", **kw)
    e = err.value
    assert (e.line, e.column) == (line, col), str(e)
    for p in phrases:
        assert p in str(e), str(e)
    return e


# -- item 4: G64 Q, the naive-CAM detector ---------------------------------------------------

ZIGZAG = "G1 X1 Y0.004 F600\nG1 X2 Y0\n"  # the middle point is 0.004 mm off the chord


def test_g64_q_merges_points_within_q_of_the_chord_into_one_line():
    # (1, 0.004) is 0.004 mm from the segment (0,0)-(2,0): within Q0.005, one line to (2, 0).
    ends = _ends(HEAD + "G64 P0.01 Q0.005\n" + ZIGZAG)
    np.testing.assert_allclose(ends, [[2.0, 0.0, 0.0]], atol=1e-12)
    assert parse_program(HEAD + "G64 P0.01 Q0.005\n" + ZIGZAG, "q.ngc")[0].line == 5  # last
    # Q0.003 < 0.004: two lines, as programmed.
    assert len(_ends(HEAD + "G64 P0.01 Q0.003\n" + ZIGZAG)) == 2
    # Q0 switches the detector off.
    assert len(_ends(HEAD + "G64 P0.01 Q0\n" + ZIGZAG)) == 2


def test_g64_q_defaults_to_p_and_plain_g64_does_not_merge():
    # "If Q is not specified then it will have the same behavior as before and use the value
    # of P-"; plain G64 takes the configuration's default naive-CAM tolerance, 0 when fresh.
    np.testing.assert_allclose(_ends(HEAD + "G64 P0.005\n" + ZIGZAG), [[2.0, 0.0, 0.0]],
                               atol=1e-12)
    assert len(_ends(HEAD + "G64 P0.003\n" + ZIGZAG)) == 2
    assert len(_ends(HEAD + "G64\n" + ZIGZAG)) == 2
    assert len(_ends(HEAD + "G61\n" + ZIGZAG)) == 2  # exact path: no merging
    assert len(_ends(HEAD + "G64 Q0.005\nG61\n" + ZIGZAG)) == 2  # G61 ends it


def test_g64_q_checks_every_merged_point_not_only_the_last():
    # (1, 0.004), (2, 0.008), (3, 0): the chord (0,0)-(2,0.008) keeps (1, 0.004) on it, but
    # (0,0)-(3,0) is 0.008 mm from (2, 0.008): the third point starts a new line.
    text = HEAD + "G64 P0.01 Q0.005\nG1 X1 Y0.004 F600\nG1 X2 Y0.008\nG1 X3 Y0\n"
    np.testing.assert_allclose(_ends(text), [[2.0, 0.008, 0.0], [3.0, 0.0, 0.0]], atol=1e-12)


def test_g64_q_merges_at_most_101_points():
    # 150 collinear points: emccanon.cc refuses a point once 100 are chained (101 merged).
    text = HEAD + "G64 P0.01 Q0.001\nF600\n" + "".join(f"G1 X{0.1 * i:.1f}\n"
                                                        for i in range(1, 151))
    ends = _ends(text)
    assert len(ends) == 2
    assert ends[0] == pytest.approx([10.1, 0.0, 0.0], abs=1e-12)  # point 101
    assert ends[1] == pytest.approx([15.0, 0.0, 0.0], abs=1e-12)


@pytest.mark.parametrize("between", ["F1200\n", "M62 P0\n", "G4 P0.1\n", "G0 X1.5\n",
                                     "G92 X1\n"])
def test_a_feed_change_an_event_a_rapid_or_an_offset_ends_the_chain(between):
    text = HEAD + "G64 P0.01 Q0.005\nG1 X1 Y0.004 F600\n" + between + "G1 X2 Y0\n"
    assert len(_ends(text)) >= 2


def test_g64_q_refusals_are_located():
    _located(HEAD + "G64 P0.01 Q-1\n", 3, 11, "G64 Q must be >= 0")
    _located(HEAD + "G1 X1 Q0.1 F600\n", 3, 7, "'Q' is only allowed with G64")


def test_the_merged_line_is_planned_and_blended_as_one():
    # The merged line (0,0)-(2,0), then (2,2): the planner sees two blocks, and the planned
    # length is the merged polyline's 4 mm (less what a corner blend cuts, if it is blended:
    # within P = 0.01 mm of the corner, so under 0.1 mm).
    text = HEAD + "G64 P0.01 Q0.005\n" + ZIGZAG + "G1 X2 Y2\n"
    plan = plan_text(text, LIMITS, "q.ngc")
    assert plan.program_stats()["blocks"] == 2
    assert plan.program_stats()["path_length_m"] == pytest.approx(4e-3, abs=1e-15)
    assert 4e-3 - 1e-4 < plan.length <= 4e-3 + 1e-15


# -- item 5: M62-M68 and M100-M199 as events -------------------------------------------------

LINE2 = HEAD + "G1 X1 F600\n{m}\nG1 X2\nM2\n"  # two collinear 1 mm lines at 10 mm/s


def _events(text: str, kinds=("digital_output", "analog_output", "wait_input", "user_command")):
    plan = plan_text(text, LIMITS, "q.ngc")
    return plan, [e for e in plan.events if e["kind"] in kinds]


@pytest.mark.parametrize(("m", "on"), [("M62 P3", True), ("M63 P3", False)])
def test_synchronised_digital_outputs_do_not_stop_and_come_as_the_next_move_starts(m, on):
    plan, ev = _events(LINE2.format(m=m))
    # Synchronised with motion: the two lines stay one chunk, and the output changes when
    # the tool passes X1, half-way along a symmetric rest-to-rest law: at half its duration.
    assert len(plan.pieces) == 1
    assert ev == [{"kind": "digital_output", "line": 4, "time_s": pytest.approx(
        plan.duration / 2, abs=1e-12), "output": 3, "on": on, "synchronized": True}]


@pytest.mark.parametrize(("m", "kind", "details"), [
    ("M64 P2", "digital_output", {"output": 2, "on": True, "synchronized": False}),
    ("M65 P2", "digital_output", {"output": 2, "on": False, "synchronized": False}),
    ("M68 E1 Q2.5", "analog_output", {"output": 1, "value": 2.5, "synchronized": False}),
    ("M66 P0 L3 Q5", "wait_input", {"input": 0, "analog": False, "mode": 3, "timeout_s": 5.0}),
    ("M66 E1", "wait_input", {"input": 1, "analog": True, "mode": 0, "timeout_s": 0.0}),
    ("M66 P1 L0 Q9", "wait_input", {"input": 1, "analog": False, "mode": 0, "timeout_s": 0.0}),
    ("M100 P1.5 Q-2", "user_command", {"code": 100, "p": 1.5, "q": -2.0}),
    ("M199", "user_command", {"code": 199, "p": None, "q": None}),
])
def test_immediate_outputs_waits_and_user_commands_stop_the_tool(m, kind, details):
    # "They are not synchronized with movement, and they will break blending"; M66 stops
    # execution; M1nn pauses until the external program exits: the tool rests at X1.
    plan, ev = _events(LINE2.format(m=m))
    assert len(plan.pieces) == 2
    t_stop = plan.pieces[0].t0 + plan.pieces[0].law.duration
    assert ev == [{"kind": kind, "line": 4, "time_s": t_stop, **details}]
    # Each half is a 1 mm rest-to-rest move: the stop is at half the total duration.
    assert t_stop == pytest.approx(plan.duration / 2, abs=1e-12)


def test_synchronised_analog_output():
    plan, ev = _events(LINE2.format(m="M67 E2 Q7.5"))
    assert len(plan.pieces) == 1
    assert ev == [{"kind": "analog_output", "line": 4, "time_s": pytest.approx(
        plan.duration / 2, abs=1e-12), "output": 2, "value": 7.5, "synchronized": True}]


@pytest.mark.parametrize(("m", "col", "phrase"), [
    ("M62", 1, "M62 needs P"),
    ("M64 P-1", 5, "P (digital output) must be an integer"),
    ("M65 P1.5", 5, "must be an integer"),
    ("M66 P0 E0", 8, "not both"),
    ("M66", 1, "M66 needs P (digital input) or E"),
    ("M66 E0 L1 Q1", 8, "analog input (E) only waits in mode L0"),
    ("M66 P0 L1", 8, "needs a timeout Q > 0"),
    ("M66 P0 L5 Q1", 8, "M66 L must be 0"),
    ("M67 E1", 1, "M67 needs Q"),
    ("M68 Q1", 1, "M68 needs E"),
    ("M62 P1 M63 P2", 8, "two M-codes of one modal group"),  # group 5: one per line
    ("M3 E1", 4, "'E' is only allowed with M66-M68"),
    ("M62 P1 L1", 8, "'L' is only allowed with M66"),
    ("M3 M8 M6 M62 P1 M0", 17, "too many M-codes on one line (at most 4"),
    ("M200", 1, "unsupported M-code"),
])
def test_io_and_user_m_code_refusals_are_located(m, col, phrase):
    _located(LINE2.format(m=m), 4, col, phrase)


def test_io_comes_before_the_tool_change_as_in_convert_m():
    plan = plan_text(HEAD + "T1 M6 M62 P0\nG1 X1 F600\n", LIMITS, "q.ngc")
    assert [e["kind"] for e in plan.events] == ["tool_select", "digital_output", "tool_change"]


# -- item 6: machine="fresh" -----------------------------------------------------------------

FRESH = "G21 G90\nG0 X0 Y0 Z-450\nG55 G1 X10 F600\nG43 H3 G1 Z-440\nG28\nM2\n"


def test_strict_by_default_fresh_on_request():
    with pytest.raises(GCodeError, match="work offset G55 is not given"):
        plan_text(FRESH, LIMITS, "f.ngc")
    ends = _ends(FRESH, machine="fresh")
    # G55 is 0 (the same frame as G54 = 0), tool 3 is 0 long, G28 goes to machine zero.
    np.testing.assert_allclose(ends, [[10.0, 0.0, -450.0], [10.0, 0.0, -440.0],
                                      [0.0, 0.0, 0.0]], atol=1e-12)
    plan = plan_text(FRESH, LIMITS, "f.ngc", machine="fresh")
    assert [(w["line"], w["message"].split(":")[0]) for w in plan.warnings] == [
        (3, "G55"), (4, "G43 H3"), (5, "G28")]
    assert plan.spec["warnings"] == plan.warnings


def test_fresh_keeps_what_is_given_and_warns_only_for_what_it_assumed():
    plan = plan_text(FRESH, LIMITS, "f.ngc", machine="fresh", tool_lengths={3: 0.002},
                     work_offsets={"G55": [0.001, 0.0, 0.0]}, g28_position=[0.0, 0.0, -0.4])
    assert plan.warnings == []
    ends = _ends(FRESH, machine="fresh", tool_lengths={3: 0.002},
                 work_offsets={"G55": [0.001, 0.0, 0.0]}, g28_position=[0.0, 0.0, -0.4])
    np.testing.assert_allclose(ends, [[11.0, 0.0, -450.0], [11.0, 0.0, -438.0],
                                      [0.0, 0.0, -400.0]], atol=1e-12)
    # A tool table given but without tool 3: fresh assumes 0 for it, with a warning.
    plan = plan_text(FRESH, LIMITS, "f.ngc", machine="fresh", tool_lengths={1: 0.002})
    assert [w["message"].split(":")[0] for w in plan.warnings] == ["G55", "G43 H3", "G28"]


def test_machine_must_be_none_or_fresh():
    with pytest.raises(ParameterError) as err:
        plan_text(FRESH, LIMITS, "f.ngc", machine="Fresh")
    assert err.value.key == "machine" and "'fresh'" in err.value.allowed


def test_cli_machine_fresh_lists_its_assumptions(tmp_path, capsys):
    prog = tmp_path / "f.ngc"
    prog.write_text(FRESH)
    assert main(["gcode", str(prog)]) == 2
    out = tmp_path / "r.json"
    capsys.readouterr()
    assert main(["gcode", str(prog), "--machine", "fresh", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert f"warning: {prog}:3: G55: work offset 0" in text
    assert f"warning: {prog}:5: G28: to machine zero" in text
    rep = json.loads(out.read_text())
    assert [w["line"] for w in rep["warnings"]] == [3, 4, 5]


def test_cli_trajectory_machine_fresh(tmp_path, capsys):
    prog = tmp_path / "t.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-450\nG55 G1 X10 F600\nM2\n")
    assert main(["trajectory", "--gcode", str(prog)]) == 2  # strict: G55 not given
    capsys.readouterr()
    assert main(["trajectory", "--gcode", str(prog), "--machine", "fresh"]) == 0
    assert f"warning: {prog}:3: G55: work offset 0" in capsys.readouterr().out
