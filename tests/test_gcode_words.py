"""The words of a block under hostile input (issue 22, items 3, 4, 15, 16): repeated words and
codes of one modal group refused as LinuxCNC's interpreter refuses them, only ASCII digits,
integers read exactly, and a feed too small to mean anything refused at its word.

LinuxCNC's rules (src/emc/rs274ngc/interp_read.cc, interp_array.cc): every letter other than G
and M may appear once on a line ("Multiple x words on one line"); G-codes are grouped in modal
groups and two of one group on a line are "Two g codes used from same modal group" (G80 with
another motion code is ignored); M-codes likewise ("Two m codes used from same modal group"),
with at most four M-codes on a line ("Too many m codes on line", MAX_EMS = 4)."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text

LIMITS = MachineLimits(speed=1.0, accel=20.0, jerk=2000.0)


def _located(text: str, line: int, col: int, snippet: str | None, *phrases: str) -> GCodeError:
    with pytest.raises(GCodeError) as err:
        parse_program(text, "w.ngc")
    e = err.value
    assert (e.file, e.line, e.column) == ("w.ngc", line, col), str(e)
    if snippet is not None:
        assert e.text == snippet, str(e)
    for p in phrases:
        assert p in str(e), str(e)
    assert "\n" not in str(e)
    return e


# -- item 3: repeated words ------------------------------------------------------------------


@pytest.mark.parametrize(("line", "col", "snippet", "letter"), [
    ("G1 X0 X10", 7, "X10", "X"),  # before: X10 won silently
    ("G1 X1 F3000 F1", 13, "F1", "F"),  # before: F1 won (1 mm/min)
    ("G4 P1 P1000", 7, "P1000", "P"),  # before: a 1000 s dwell
    ("G2 X2 Y0 I1 I1", 13, "I1", "I"),
    ("G2 X2 Y0 R1 R2", 13, "R2", "R"),
    ("S100 G1 X1 S2000", 12, "S2000", "S"),
    ("T1 T2 M6", 4, "T2", "T"),
    ("N10 N20 G1 X1", 5, "N20", "N"),
])
def test_a_repeated_word_is_refused_at_its_second_occurrence(line, col, snippet, letter):
    e = _located(f"G21 G0 X0 Y0 Z0 F600\n{line}\n", 2, col, snippet,
                 f"multiple {letter} words on one line")
    assert f"the first at column {line.index(letter) + 1}" in str(e)


@pytest.mark.parametrize(("line", "col", "snippet", "group"), [
    ("G0 G1 X1", 4, "G1", "motion"),
    ("G20 G21 X1", 5, "G21", "units"),
    ("G90 G91 X1", 5, "G91", "distance mode"),
    ("G17 G18 X1", 5, "G18", "plane"),
    ("G61 G64 X1", 5, "G64", "path control"),
    ("G54 G54 X1", 5, "G54", "work coordinate system"),
    ("G4 P1 G53 G0 X0", 7, "G53", "non-modal"),  # G4, G28, G30, G53, G92 are one group
    ("G1 G1 X1", 4, "G1", "motion"),
])
def test_two_g_codes_of_one_modal_group_are_refused(line, col, snippet, group):
    _located(f"G21 G0 X0 Y0 Z0 F600\n{line}\n", 2, col, snippet,
             "two G-codes of one modal group", group)


def test_g_codes_of_different_groups_share_a_line():
    blocks = parse_program("G21 G90 G17 G61 G94 G0 X0 Y0 Z0\nG91 G1 X1 F600\n", "w.ngc")
    np.testing.assert_allclose(blocks[0].segment.end(), [1e-3, 0.0, 0.0], atol=1e-15)


def test_g80_beside_a_motion_code_is_ignored_as_linuxcnc_does():
    # read_g: "G80 on the same line as one other g_code with the same mode ... is simply ignored"
    # (either order): the line is a G1 move of 1 mm.
    for line in ("G80 G1 X1 F600", "G1 G80 X1 F600"):
        blocks = parse_program(f"G21 G0 X0 Y0 Z0\n{line}\n", "w.ngc")
        assert len(blocks) == 1 and not blocks[0].rapid
        np.testing.assert_allclose(blocks[0].segment.end(), [1e-3, 0.0, 0.0], atol=1e-15)


@pytest.mark.parametrize(("line", "col", "snippet"), [
    ("M3 M4", 4, "M4"),  # spindle group (7)
    ("M7 M9", 4, "M9"),  # coolant group (8)
    ("M0 M30", 4, "M30"),  # stopping group (4)
])
def test_two_m_codes_of_one_modal_group_are_refused(line, col, snippet):
    _located(f"G21 G0 X0 Y0 Z0\n{line}\n", 2, col, snippet, "two M-codes of one modal group")


def test_m_codes_of_different_groups_share_a_line():
    p = plan_text("G21 G0 X0 Y0 Z0\nM3 M8 M6 T1 G1 X1 F600\nM2\n", LIMITS, "w.ngc")
    kinds = [e["kind"] for e in p.events]
    assert kinds == ["tool_select", "tool_change", "spindle_cw", "coolant_flood", "end"]


# -- item 4: ASCII digits only ---------------------------------------------------------------


@pytest.mark.parametrize(("line", "col", "bad"), [
    ("G1 X\u0661\u0662", 5, "\u0661"),  # Arabic-Indic 12: before, a 12 mm move
    ("G1 X1\u0662", 6, "\u0662"),  # an ASCII digit, then a non-ASCII one
    ("G1 X\uff11", 5, "\uff11"),  # full-width 1
    ("G1 X\u0967.5", 5, "\u0967"),  # Devanagari 1
])
def test_non_ascii_digits_are_refused_naming_the_character(line, col, bad):
    e = _located(f"G21 G0 X0 Y0 Z0 F600\n{line}\n", 2, col, None, "only ASCII digits",
                 f"U+{ord(bad):04X}")
    assert e.column == line.index(bad) + 1


def test_non_ascii_digits_in_a_comment_are_text():
    blocks = parse_program("G21 G0 X0 Y0 Z0\nG1 X1 F600 (\u0661\u0662)\n", "w.ngc")
    np.testing.assert_allclose(blocks[0].segment.end(), [1e-3, 0.0, 0.0], atol=1e-15)


# -- item 15: integers read exactly ----------------------------------------------------------


def test_a_huge_tool_number_is_refused_not_rounded():
    # float("99999999999999999999999") is 99999999999999991611392: before, that tool was used.
    _located("G21 G0 X0 Y0 Z0\nT99999999999999999999999 M6\n", 2, 1,
             "T99999999999999999999999", "tool number out of range", "2147483647")


def test_the_largest_tool_number_is_read_exactly():
    # 2**31 - 1 (LinuxCNC reads T into a C int); 2**53 + 1 would round in a float.
    p = plan_text("G21 G0 X0 Y0 Z0\nT2147483647 M6\nG1 X1 F600\n", LIMITS, "w.ngc")
    assert p.events[0] == {"kind": "tool_select", "line": 2, "time_s": 0.0, "tool": 2147483647}
    _located(f"G21 G0 X0 Y0 Z0\nT{2**53 + 1} M6\n", 2, 1, None, "tool number out of range")
    p = plan_text("G21 G0 X0 Y0 Z0\nT007.000 M6\nG1 X1 F600\n", LIMITS, "w.ngc")
    assert p.events[0]["tool"] == 7  # an integer written with zeros is that integer
    _located("G21 G0 X0 Y0 Z0\nT7.5 M6\n", 2, 1, "T7.5", "integer")


def test_a_huge_h_number_is_named_as_written():
    text = "G21 G0 X0 Y0 Z0\nG43 H99999999999999999999999\n"
    with pytest.raises(GCodeError) as err:
        parse_program(text, "w.ngc", tool_lengths={1: 0.0})
    e = err.value
    assert (e.line, e.column) == (2, 5) and "out of range" in str(e)
    assert "99999999999999991611392" not in str(e)  # the float's rounding is never shown


# -- item 16: a feed too small to mean anything ----------------------------------------------


@pytest.mark.parametrize("zeros", [30, 200, 300, 310])
def test_a_vanishing_feed_is_one_located_line(zeros):
    # F0.000...01 mm/min: 1e-31 mm/min and below. Before: planned, and ``trajectory`` then said
    # "need inf GiB" (or 1e+29 GiB) when sampling it.
    e = _located(f"G21 G0 X0 Y0 Z0\nG1 X1 F0.{'0' * zeros}1\n", 2, 7, None, "feed")
    assert "GiB" not in str(e) and "inf" not in str(e)
    assert "smallest feed" in str(e) or "out of range" in str(e)


def test_the_smallest_feeds_a_cam_post_writes_still_plan():
    # F0.0001 mm/min (4 decimals) is 1.7e-9 m/s: above the floor (1e-10 m/s); 1 µm takes 600 s.
    p = plan_text("G21 G0 X0 Y0 Z0\nG1 X0.001 F0.0001\n", LIMITS, "w.ngc")
    assert p.duration == pytest.approx(600.0, rel=1e-6)  # L/v, the ramps are negligible


def test_sampling_a_plan_too_long_for_a_float_count_says_so_without_inf():
    # A feed the override brings to 1.7e-295 m/s: a 1 mm move of 6e291 s, sampled every 1e-20 s,
    # is 6e311 samples, beyond a float (before: "need inf GiB").
    from pkm_pin.exceptions import ParameterError

    p = plan_text("G21 G0 X0 Y0 Z0\nG1 X1 F1\n", LIMITS, "w.ngc", feed_override=1e-290)
    assert p.duration == pytest.approx(6e291, rel=1e-6)  # 1e-3 m / (1e-290 * 1e-3 / 60 m/s)
    with pytest.raises(ParameterError) as err:
        p.discretize(1e-20)
    msg = str(err.value)
    assert "inf" not in msg and "over the budget" in msg and "6e+291 s" in msg
