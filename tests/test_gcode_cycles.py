"""Canned drilling cycles G73, G81, G82, G83 with G98/G99 and the R plane (issue 27, item 2),
against motions computed by hand from LinuxCNC's documentation (docs/src/gcode/g-code.adoc,
"G80-G89 Canned Cycles", "G81", "G82", "G83", "G73", "G98, G99") and its interpreter where the
documentation is silent (interp_cycles.cc: the peck loop ``for (d = r - delta; d > bottom; d -=
delta)``; a fresh configuration's peck clearance 1 mm, rs274ngc_pre.cc; G99 the default,
interp_setup.cc)."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text

LIMITS = MachineLimits(speed=1.0, accel=20.0, jerk=2000.0)
R, F = "rapid", "feed"


def _moves(text: str) -> list[tuple[str, list[float]]]:
    """(kind, end point [mm]) of each block."""
    return [(R if b.rapid else F, np.round(b.segment.end() * 1e3, 9).tolist())
            for b in parse_program(text, "c.ngc")]


def _located(text: str, line: int, col: int, phrase: str) -> None:
    with pytest.raises(GCodeError) as err:
        parse_program(text, "c.ngc")
    e = err.value
    assert (e.line, e.column) == (line, col), str(e)
    assert phrase in str(e), str(e)


START = "G21 G90 G17\nG0 X0 Y0 Z10\n"


def test_g81_g99_drills_to_z_and_returns_to_r_then_repeats_with_sticky_words():
    # G99 (the default): each hole ends at R = 2; "X10" is a second hole with the same R, Z.
    moves = _moves(START + "G99 G81 X5 Y5 Z-3 R2 F120\nX10\nG80\n")
    assert moves == [(R, [5, 5, 10]), (R, [5, 5, 2]), (F, [5, 5, -3]), (R, [5, 5, 2]),
                     (R, [10, 5, 2]), (F, [10, 5, -3]), (R, [10, 5, 2])]


def test_g98_returns_to_the_initial_level():
    # G98: the Z before the cycles (10, above R) is the clear level; the next hole is reached at
    # that level, then the tool goes down to R before feeding.
    moves = _moves(START + "G98 G81 X5 Y5 Z-3 R2 F120\nX10\n")
    assert moves == [(R, [5, 5, 10]), (R, [5, 5, 2]), (F, [5, 5, -3]), (R, [5, 5, 10]),
                     (R, [10, 5, 10]), (R, [10, 5, 2]), (F, [10, 5, -3]), (R, [10, 5, 10])]


def test_g98_initial_level_is_forgotten_after_another_motion():
    # "The initial (G98) plane is reset any time cycle motion mode is abandoned": after G0 Z5
    # the next series returns to 5.
    moves = _moves(START + "G98 G81 X5 Y5 Z-3 R2 F120\nG0 Z5\nG81 X10 Y5 Z-3 R2\n")
    assert moves[-1] == (R, [10, 5, 5])


def test_preliminary_motion_rises_to_r_when_below_it():
    # Z0 is below R2: a rapid up to R first, then across at R.
    moves = _moves("G21 G90\nG0 X0 Y0 Z0\nG81 X5 Y0 Z-3 R2 F120\n")
    assert moves == [(R, [0, 0, 2]), (R, [5, 0, 2]), (F, [5, 0, -3]), (R, [5, 0, 2])]


def test_g91_repeats_l_times_at_increments_with_r_and_z_relative():
    # G91: R-8 from the initial Z 10 is R = 2, Z-5 from R is the bottom -3; X10 L3: three holes
    # 10 mm apart (docs: "the first cycle will be distance X,Y from the original location").
    moves = _moves(START + "G91 G81 X10 Y0 Z-5 R-8 L3 F120\n")
    assert moves == [(R, [10, 0, 10]), (R, [10, 0, 2]), (F, [10, 0, -3]), (R, [10, 0, 2]),
                     (R, [20, 0, 2]), (F, [20, 0, -3]), (R, [20, 0, 2]),
                     (R, [30, 0, 2]), (F, [30, 0, -3]), (R, [30, 0, 2])]


def test_g83_pecks_retract_to_r_and_come_back_to_the_clearance():
    # R1, Z-10, Q4, clearance 1 mm: pecks to -3, -7, then the bottom; after each peck a rapid
    # to R and back down to 1 mm above the last depth.
    moves = _moves(START + "G83 X0 Y0 Z-10 R1 Q4 F120\n")
    assert moves == [(R, [0, 0, 1]), (F, [0, 0, -3]), (R, [0, 0, 1]), (R, [0, 0, -2]),
                     (F, [0, 0, -7]), (R, [0, 0, 1]), (R, [0, 0, -6]), (F, [0, 0, -10]),
                     (R, [0, 0, 1])]


def test_g73_breaks_chips_by_rising_the_clearance_only():
    moves = _moves(START + "G73 X0 Y0 Z-10 R1 Q4 F120\n")
    assert moves == [(R, [0, 0, 1]), (F, [0, 0, -3]), (R, [0, 0, -2]), (F, [0, 0, -7]),
                     (R, [0, 0, -6]), (F, [0, 0, -10]), (R, [0, 0, 1])]
    # D sets the clearance: D0.5 comes back to 0.5 mm above each depth.
    moves = _moves(START + "G73 X0 Y0 Z-10 R1 Q4 D0.5 F120\n")
    assert [m[1][2] for m in moves] == [1, -3, -2.5, -7, -6.5, -10, 1]


def test_g82_dwells_at_the_bottom():
    plan = plan_text(START + "G82 X0 Y0 Z-3 R2 P0.5 F120\n", LIMITS, "c.ngc")
    assert _moves(START + "G82 X0 Y0 Z-3 R2 P0.5 F120\n") == [
        (R, [0, 0, 2]), (F, [0, 0, -3]), (R, [0, 0, 2])]
    moving = sum(p.law.duration for p in plan.pieces)
    assert plan.duration == pytest.approx(moving + 0.5, abs=1e-12)
    dwell = [e for e in plan.events if e["kind"] == "dwell"]
    # The dwell starts when the 5 mm feed down ends (the second piece).
    assert dwell == [{"kind": "dwell", "line": 3, "seconds": 0.5,
                      "time_s": plan.pieces[1].t0 + plan.pieces[1].law.duration}]


def test_the_drilling_axis_follows_the_plane():
    # G18 (ZX plane): the cycle drills along Y.
    moves = _moves("G21 G90\nG0 X0 Y10 Z0\nG18 G81 X5 Z5 Y-3 R2 F120\n")
    assert moves == [(R, [5, 10, 5]), (R, [5, 2, 5]), (F, [5, -3, 5]), (R, [5, 2, 5])]


def test_cycles_run_in_the_work_offset():
    blocks = parse_program(START + "G81 X5 Y5 Z-3 R2 F120\n", "c.ngc",
                           origin=np.array([0.1, 0.0, -0.45]))
    np.testing.assert_allclose(blocks[2].segment.end(), [0.105, 0.005, -0.453], atol=1e-15)


@pytest.mark.parametrize(("line", "col", "phrase"), [
    ("G81 X0 Y0 Z5 R2 F120", 14, "the R plane (2) is below the bottom Z (5)"),
    ("G81 X0 Y0 Z-3 R2 L0 F120", 18, "L must be an integer >= 1"),
    ("G81 X0 Y0 Z-3 F120", 1, "G81 needs R"),
    ("G81 X0 Y0 R2 F120", 1, "G81 needs Z"),
    ("G83 X0 Y0 Z-3 R2 F120", 1, "G83 needs Q"),
    ("G83 X0 Y0 Z-3 R2 Q0 F120", 18, "G83 Q must be > 0"),
    ("G82 X0 Y0 Z-3 R2 F120", 1, "G82 needs P"),
    ("G81 X0 Y0 Z-3 R2 I1 F120", 18, "'I' is not allowed with G81"),
    ("G81 R2 F120", 1, "G81 needs an axis word"),
    ("G81 X0 Y0 Z-3 R2 Q1 F120", 18, "'Q' is only allowed with G64, G73, G83"),
    ("G81 X0 Y0 Z-3 R2 D1 F120", 18, "'D' is only allowed with G73 or G83"),
    # 1e6 mm in 1e-4 mm pecks: 3e10 moves, counted, not expanded.
    ("G83 X0 Y0 Z-1000000 R0 Q0.0001 F120", 24, "about 3e+10 moves, over the budget of 1e+06"),
    ("G81 X0 Y0 Z-3 R2 L99999999 F120", 18, "over the budget"),
    ("G81 G1 X0 Y0 Z-3 R2 F120", 5, "two G-codes of one modal group"),
])
def test_cycle_refusals_are_located(line, col, phrase):
    _located(START + line + "\n", 3, col, phrase)


def test_sticky_words_need_the_same_cycle():
    # Switching G81 -> G83 needs Z again ("the Z number is missing and the same canned cycle
    # was not already active"); G80 cancels: an axis word after it has no motion mode.
    _located(START + "G81 X5 Y5 Z-3 R2 F120\nG83 X6 Q1\n", 4, 1, "G83 needs R")
    _located(START + "G81 X5 Y5 Z-3 R2 F120\nG83 X6 R2 Q1\n", 4, 1, "G83 needs Z")
    _located(START + "G81 X5 Y5 Z-3 R2 F120\nG80\nX6\n", 5, 1, "no motion mode")


def test_a_cycle_with_no_feed_or_start_is_refused():
    _located("G21\nG0 X0 Y0 Z10\nG81 X0 Y0 Z-3 R2\n", 3, 1, "motion with no feed")
    _located("G21 F100\nG81 X0 Y0 Z-3 R2\n", 2, 1, "the position is unknown")
