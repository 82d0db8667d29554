"""Cutter radius compensation G40/G41/G42/G41.1/G42.1 and LinuxCNC's tool table (issue 27,
item 3), against offset paths computed by hand.

The rules are LinuxCNC's (docs/src/gcode/tool-compensation.adoc, g-code.adoc and
src/emc/rs274ngc/interp_convert.cc): G41 keeps the tool on the left of the path, G42 on the
right; the entry move ends at the programmed end offset by the radius perpendicular to the entry;
a convex corner is rounded by an arc of the tool radius about the programmed corner; a concave
corner trims the previous move to where the two offset paths meet; G40 leaves the tool at the
last offset end and the next move starts there. Expected points are the offset geometry worked
out below each test (r = 1 mm unless said): they are not read back from the code.

Tolerance: 1e-12 m on coordinates of ~1e-2 m; the arithmetic is a few trigonometric calls
(round-off ~1e-17 m), so 1e-12 m is loose for round-off and 1e9 x tighter than the 1 mm radius
whose mistakes it must catch.
"""

from __future__ import annotations

import itertools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import GCodeError, ParameterError, PkmError
from pkm_pin.reference.gcode import (
    INCH,
    MachineLimits,
    parse_program,
    parse_tool_table,
    plan_text,
)
from pkm_pin.reference.gcode.tooltable import MAX_BYTES
from pkm_pin.reference.paths import Arc, Line, Spiral
from pkm_pin.ui.cli import main

TOL = 1e-12  # [m], see the module docstring
MM = 1e-3
TABLE = "T1 P1 D2 Z0 ;r = 1 mm\nT2 P2 D4 Z+20 ;r = 2 mm, 20 mm long\n"
S2 = math.sqrt(2.0)


def _blocks(text, table=TABLE, **kw):
    tt = None if table is None else parse_tool_table(table, "t.tbl")
    return parse_program(text, "c.ngc", tool_table=tt, **kw)


def _check(blocks, expected, plane=(0, 1)):
    """``expected``: ("L", end) or ("A", end, centre, sweep [deg]) in mm, in the plane's
    coordinates (u, v); each block starts where the previous ends."""
    assert len(blocks) == len(expected), [(type(b.segment).__name__,
                                           (b.segment.end() / MM).round(4).tolist())
                                          for b in blocks]
    i1, i2 = plane
    prev = None
    for blk, exp in zip(blocks, expected, strict=True):
        seg = blk.segment
        if prev is not None:
            np.testing.assert_allclose(seg.start(), prev, atol=TOL)
        end = seg.end()
        np.testing.assert_allclose([end[i1], end[i2]], np.array(exp[1]) * MM, atol=TOL)
        if exp[0] == "L":
            assert isinstance(seg, Line), seg
        else:
            assert isinstance(seg, Arc), seg
            c = seg.center
            np.testing.assert_allclose([c[i1], c[i2]], np.array(exp[2]) * MM, atol=TOL)
            assert math.degrees(seg.angle) == pytest.approx(exp[3], abs=1e-9)
        prev = end


SQUARE = """G21 G17 G90 F600
G0 X-5 Y-5
T1 M6
{comp} G1 X0 Y0
X10
Y10
X0
Y0
G40 G0 X-5 Y-5
M2
"""


def test_g42_square_outside_corners_are_arcs_the_entry_is_trimmed():
    """The 10 mm square traversed counter-clockwise with the tool on the right: outside it.
    Entry (-5,-5)->(0,0) at 45 deg: its end is offset to the right, (1/sqrt2, -1/sqrt2); the
    first side turns left by 45 deg, a concave corner for a tool on the right, so the entry is
    trimmed back along itself (LinuxCNC: retreat r/tan(67.5 deg) = r (sqrt2 - 1)) to
    (sqrt2 - 1, -1), on the first side's offset line y = -1. The three other corners are convex:
    quarter arcs of radius r about the programmed corners. G40 leaves the tool at (-1, 0), the
    last side's offset end, and the exit goes straight to (-5, -5)."""
    blocks = _blocks(SQUARE.format(comp="G42"))
    _check(blocks, [("L", (S2 - 1, -1)), ("L", (10, -1)), ("A", (11, 0), (10, 0), 90),
                    ("L", (11, 10)), ("A", (10, 11), (10, 10), 90), ("L", (0, 11)),
                    ("A", (-1, 10), (0, 10), 90), ("L", (-1, 0)), ("L", (-5, -5))])
    np.testing.assert_allclose(blocks[0].segment.start(), [-5 * MM, -5 * MM, 0], atol=TOL)
    assert blocks[-1].rapid and not blocks[1].rapid
    length = (math.hypot(S2 - 1 + 5, 4) + (10 - (S2 - 1)) + 3 * 10 + 3 * math.pi / 2
              + math.hypot(4, 5))
    plan = plan_text(SQUARE.format(comp="G42"), MachineLimits(1.0, 20.0, 2000.0),
                     tool_table=parse_tool_table(TABLE))
    assert plan.length == pytest.approx(length * MM, rel=1e-12)


def test_g41_square_inside_corners_are_trimmed():
    """Same square, tool on the left: inside it. Entry ends offset to the left of the 45 deg
    entry, (-1/sqrt2, 1/sqrt2); the first side turns left, convex for a tool on the left: an arc
    of r about (0, 0) from 135 to 90 deg (clockwise, -45 deg) to (0, 1). The inside corners are
    where the offset sides meet: (9, 1), (9, 9), (1, 9); the last side ends at (1, 0) (G40)."""
    blocks = _blocks(SQUARE.format(comp="G41"))
    _check(blocks, [("L", (-1 / S2, 1 / S2)), ("A", (0, 1), (0, 0), -45), ("L", (9, 1)),
                    ("L", (9, 9)), ("L", (1, 9)), ("L", (1, 0)), ("L", (-5, -5))])


def test_the_square_in_the_xz_plane_as_linuxcnc_g18():
    """G18 (LinuxCNC's XZ compensation): the plane's axes are (Z, X), so the G42 square in
    (Z, X) gives the XY square's points with (u, v) = (z, x)."""
    text = SQUARE.format(comp="G42").replace("G17", "G18").replace("X", "Q").replace(
        "Y", "X").replace("Q", "Z")
    _check(_blocks(text), [("L", (S2 - 1, -1)), ("L", (10, -1)), ("A", (11, 0), (10, 0), 90),
                           ("L", (11, 10)), ("A", (10, 11), (10, 10), 90), ("L", (0, 11)),
                           ("A", (-1, 10), (0, 10), 90), ("L", (-1, 0)), ("L", (-5, -5))],
           plane=(2, 0))


ARCS = """G21 F600
G0 X-10 Y0
T1 M6
{comp} G1 X0 Y0
G2 X20 Y0 I10 J0
G1 X30
G3 X40 Y10 R10
G40 G1 X50
"""


def test_arc_offsets_are_the_radius_minus_or_plus_r():
    """G42 on a clockwise arc puts the tool inside it (radius R - r = 9), on a
    counter-clockwise one outside (R + r = 11). Entry (-10,0)->(0,0) along +x ends at (0, -1);
    the G2 leaves (0, 0) along +y, a left turn, convex for a tool on the right: a quarter arc
    about (0, 0) to (1, 0). The G2 ends at (19, 0) leaving along -y; the line along +x is again
    a left turn: a quarter arc about (20, 0) to (20, -1). The G3 from (30, 0) is tangent to
    the line (no corner) and ends at (41, 10); G40's move starts there."""
    _check(_blocks(ARCS.format(comp="G42")), [
        ("L", (0, -1)), ("A", (1, 0), (0, 0), 90), ("A", (19, 0), (10, 0), -180),
        ("A", (20, -1), (20, 0), 90), ("L", (30, -1)), ("A", (41, 10), (30, 10), 90),
        ("L", (50, 10))])


def test_line_to_arc_concave_corner_meets_the_offset_circle():
    """G41 on the same G2: the tool is outside the arc (R + r = 11). The entry along +x ends
    offset to the left, on y = 1; the arc leaves (0, 0) along +y, a left turn, concave for a
    tool on the left: the entry is trimmed to where y = 1 meets the circle of radius 11 about
    (10, 0), x = 10 - sqrt(120), and the arc sweeps clockwise from there to (21, 0):
    -(pi - asin(1/11))."""
    blocks = _blocks("G21 F600\nG0 X-10 Y0\nT1 M6\nG41 G1 X0 Y0\nG2 X20 Y0 I10 J0\n")
    _check(blocks, [("L", (10 - math.sqrt(120), 1)),
                    ("A", (21, 0), (10, 0), -math.degrees(math.pi - math.asin(1 / 11)))])
    assert blocks[1].segment.radius == pytest.approx(11 * MM, abs=TOL)


# -- entry and exit ------------------------------------------------------------------------


def _refused(text, line, col, phrase, table=TABLE, **kw):
    with pytest.raises(GCodeError) as err:
        _blocks(text, table, **kw)
    e = err.value
    assert (e.file, e.line, e.column) == ("c.ngc", line, col), str(e)
    assert phrase in str(e), str(e)
    assert "\n" not in str(e)
    return e


def test_an_entry_move_not_longer_than_the_radius_is_refused():
    """LinuxCNC: "Length of cutter compensation entry move is not greater than the tool
    radius" (1.5 mm in the plane against r = 2 mm); a Z-only first move has length 0 there."""
    _refused("G21 F600\nG0 X0 Y0\nG41.1 D4 G1 X1.5\n", 3, 13, "entry move (1.5 mm in the plane)"
             " is not greater than the tool radius")
    _refused("G21 F600\nG0 X0 Y0 Z5\nG41.1 D4\nG1 Z0\n", 4, 4, "is not greater than the tool "
             "radius")
    _refused("G21 F600\nG0 X0 Y0\nG41.1 D4\nG2 X1 Y1 I1 J0\n", 4, 4, "radius of cutter "
             "compensation entry arc is not greater than the tool radius")


def test_g40_exit_starts_at_the_offset_end_and_must_be_straight():
    blocks = _blocks("G21 F600\nG0 X0 Y0\nG41.1 D2 G1 X10 Y0\nG40\nG1 X20 Y5\n")
    # entry along +x: (10, 1); the exit goes from there to the programmed (20, 5)
    _check(blocks, [("L", (10, 1)), ("L", (20, 5))])
    _refused("G21 F600\nG0 X0 Y0\nG41.1 D2 G1 X10 Y0\nG40\nG2 X12 Y0 I1 J0\n", 5, 4,
             "the move just after exiting cutter compensation mode must be straight")
    # incremental moves after G40 count from the programmed point (10, 0), not (10, 1)
    blocks = _blocks("G21 F600\nG0 X0 Y0\nG41.1 D2 G1 X10 Y0\nG40 G91\nG1 X5\n")
    _check(blocks, [("L", (10, 1)), ("L", (15, 0))])


def test_z_moves_keep_the_offset_and_are_moved_with_the_corner():
    """A Z-only move under compensation waits with the last move (LinuxCNC's queue): the
    concave corner after it moves its XY too. Entry along +x to (10, 1), Z down, then +y: the
    corner at (10, 0) is concave (tool on the left), so both end at x = 9."""
    blocks = _blocks("G21 F600\nG0 X0 Y0 Z5\nG41.1 D2 G1 X10 Y0\nZ0\nY10\n")
    ends = [(b.segment.end() / MM).round(9).tolist() for b in blocks]
    assert ends == [[9.0, 1.0, 5.0], [9.0, 1.0, 0.0], [9.0, 10.0, 0.0]]


# -- gouging -------------------------------------------------------------------------------


def test_a_step_narrower_than_the_tool_is_gouging_refused_at_its_line():
    """Tool on the left (r = 1) along +x, then up 0.5, then back along -x: the offset of the
    0.5 mm step, trimmed at both ends, would run backwards (from y = 1 down to y = -0.5)."""
    _refused("G21 F600\nG0 X-5 Y0\nG41.1 D2 G1 X0 Y0\nX10\nY0.5\nX0\n", 6, 1,
             "straight feed in concave corner cannot be reached by the tool without gouging "
             "(the move of line 5); tool radius 1 mm")


def test_a_step_wider_than_the_tool_is_trimmed_at_both_ends():
    """Step 2.5 mm, tool 2 mm wide (r = 1): the step's offset x = 9 runs from the first side's
    offset y = 1 to the return side's y = 2.5 - 1 = 1.5, and the return runs along y = 1.5."""
    blocks = _blocks("G21 F600\nG0 X-5 Y0\nG41.1 D2 G1 X0 Y0\nX10\nY2.5\nX0\n")
    _check(blocks, [("L", (0, 1)), ("L", (9, 1)), ("L", (9, 1.5)), ("L", (0, 1.5))])


def test_a_move_trimmed_to_nothing_is_dropped_with_its_boundaries():
    """_Program.drop_block (a trim to no length): the later blocks, events, stops and dwells
    move down by one, so an event after the dropped block stays after the block before it."""
    from pkm_pin.reference.gcode.program import _Program

    prog = _Program()
    for k in range(3):
        prog.add([k, 0, 0], [k + 1, 0, 0], 0.01, k + 1, 1, False)
    prog.event("coolant_flood", 2)  # boundary 3: after block 2
    prog.dwell[2] = 1.5  # boundary 2: after block 1
    prog.drop_block(1)
    prog.freeze()
    assert prog.n == 2 and prog.line.tolist() == [1, 3]
    assert prog.events[0][2] == 2 and prog.breaks == {2} and prog.dwell == {1: 1.5}


def test_an_arc_smaller_than_the_tool_on_its_inside_is_refused():
    _refused("G21 F600\nG0 X-5 Y0\nG41.1 D4 G1 X0 Y0\nG3 X2 Y0 I1 J0\n", 4, 4,
             "tool radius not less than arc radius with comp")


# -- the radius: tool table, D word, G41.1 -----------------------------------------------------


def test_the_radius_is_the_d_tools_else_the_loaded_tools():
    """Entry along +x from (0, 0) to (10, 0) on the left: it ends at (10, r)."""
    def entry_y(lines):
        return _blocks("G21 F600\nG0 X0 Y0\n" + lines + "G1 X10 Y0\n")[0].segment.end()[1] / MM

    assert entry_y("T2 M6\nG41 D1\n") == pytest.approx(1.0, abs=1e-9)  # D1: T1's D2
    assert entry_y("T2 M6\nG41\n") == pytest.approx(2.0, abs=1e-9)  # the loaded T2: D4
    assert entry_y("T2 M6\nG41 D0\n") == pytest.approx(2.0, abs=1e-9)  # D0: the loaded tool
    assert entry_y("T2\nG41\n") == pytest.approx(0.0, abs=1e-12)  # selected, not loaded: none
    assert entry_y("G41.1 D3\n") == pytest.approx(1.5, abs=1e-9)  # G41.1: a diameter
    assert entry_y("G42.1 D3\n") == pytest.approx(-1.5, abs=1e-9)
    assert entry_y("G41.1 D-3\n") == pytest.approx(-1.5, abs=1e-9)  # negative: the other side
    assert entry_y("G20\nG41.1 D0.1\n") == pytest.approx(0.05 * 25.4, abs=1e-9)  # in inches
    prog = "G21 F600\nG0 X0 Y0\nG41\nG1 X10 Y0\n"
    from pkm_pin.reference.gcode.interpreter import _parse

    assert any("tool radius 0" in w["message"] for w in _parse(
        prog, "c.ngc", None, None, 1.0, tool_table=parse_tool_table(TABLE)).warnings)


@pytest.mark.parametrize(("text", "line", "col", "phrase"), [
    ("G41 D7\n", 2, 5, "requested tool T7 not found in the tool table t.tbl"),
    ("G41 D1.5\n", 2, 5, "G41 requires D word to be a whole number"),
    ("G41 D-1\n", 2, 5, "negative D word tool radius index used"),
    ("G41.1\n", 2, 1, "G41.1 with no D word"),
    ("G41.1 D2 L3\n", 2, 10, "G41.1 with L word, but plane is not G18"),
    ("G18\nG42.1 D2 L3\n", 3, 10, "unsupported: lathe tool orientation L"),
    ("G19\nG41.1 D2\n", 3, 1, "allowed only in XY, XZ planes"),
    ("G41.1 D2\nG42.1 D2\n", 3, 1, "cannot turn cutter radius comp on when on"),
    ("G41.1 D2\nG55\n", 3, 1, "cannot change coordinate systems with cutter radius comp"),
    ("G41.1 D2\nG92 X0\n", 3, 1, "cannot change axis offsets"),
    ("G41.1 D2\nG64 P0.1\n", 3, 1, "cannot change control mode"),
    ("G41.1 D2\nG20\n", 3, 1, "cannot change units"),
    ("G41.1 D2\nG18\n", 3, 1, "cannot change planes"),
    ("G41.1 D2\nG28\n", 3, 1, "cannot use G28"),
    ("G41.1 D2\nM62 P1\n", 3, 1, "cannot use M62 (motion I/O)"),
    ("G41.1 D2\nG1 X3 Y0\nG81 X5 Y5 Z-1 R1\n", 4, 1, "cannot use canned cycles"),
    ("G41.1 D2\nG1 X3 Y0\nG53 G1 X0\n", 4, 1, "cannot use G53"),
    ("G1 X1 D2\n", 2, 7, "'D' is only allowed with G73 or G83"),
])
def test_what_linuxcnc_refuses_around_compensation(text, line, col, phrase):
    _refused("G21 F600\nG0 X0 Y0\n" + text, line + 1, col, phrase)


def test_g41_without_a_tool_table_is_refused_unless_fresh():
    text = "G21 F600\nG0 X0 Y0\nT1 M6\nG41\nG1 X10\n"
    _refused(text, 4, 1, "G41 needs the radius of tool T1: pass a tool table", table=None)
    from pkm_pin.reference.gcode.interpreter import _parse

    prog = _parse(text, "c.ngc", None, None, 1.0, machine="fresh")
    assert any("tool radius 0 (a fresh tool table)" in w["message"] for w in prog.warnings)
    np.testing.assert_allclose(prog.ab[-1, 1], [10 * MM, 0, 0], atol=TOL)  # not offset


def test_the_tool_tables_z_is_the_g43_length():
    blocks = _blocks("G21 F600\nG0 X0 Y0 Z0\nG43 H2\nG1 Z0\n")
    assert blocks[-1].segment.end()[2] == pytest.approx(20 * MM, abs=TOL)
    with pytest.raises(ParameterError, match="give the tool lengths once"):
        _blocks("G0 X0\n", tool_lengths={1: 0.0})


# -- the tool table --------------------------------------------------------------------------


def test_tool_table_good_lines():
    tt = parse_tool_table("; LinuxCNC's sim_mm.tbl lines\n\nT1 P1 Z0.511 D3 ;3mm end mill\n"
                          "t4 p2 z10 d16\r\nT10 P10 D-0.02 Z+1e1 I0 J0 Q0 X0 ;nominal path\n",
                          "s.tbl")
    assert sorted(tt.tools) == [1, 4, 10]
    t1 = tt.tools[1]
    assert (t1.pocket, t1.line, t1.remark) == (1, 3, "3mm end mill")
    assert t1.diameter == pytest.approx(3 * MM) and t1.z == pytest.approx(0.511 * MM)
    assert tt.tools[4].diameter == pytest.approx(16 * MM) and tt.tools[4].line == 4
    assert tt.tools[10].diameter == pytest.approx(-0.02 * MM)
    assert tt.lengths()[10] == pytest.approx(10 * MM)
    assert parse_tool_table("T1 P1 D0.25", units=25.4e-3).tools[1].diameter == \
        pytest.approx(0.25 * 25.4e-3)


@pytest.mark.parametrize(("text", "line", "col", "phrase"), [
    ("T1 P1 D6 K3\n", 1, 10, "unknown tool-table word 'K'"),
    ("T1 P1 Dx\n", 1, 7, "D needs a number right after it: 'Dx'"),
    ("T1 P1 D 6\n", 1, 7, "D needs a number"),
    ("T1.5 P1\n", 1, 1, "T needs an integer"),
    ("P1 D6\n", 1, 1, "a tool line needs T"),
    ("T1 D6 ;no pocket\n", 1, 1, "a tool line needs P"),
    ("T1 P1\nT1 P2\n", 2, 1, "tool T1 is already in the table (line 1)"),
    ("T1 P1\n\nT2 P1\n", 3, 4, "pocket P1 is already used (line 1)"),
    ("T1 P1 X0.5\n", 1, 7, "unsupported: a tool offset along X"),
    ("T1 P1 Q12\n", 1, 7, "tool orientation Q must be 0 to 9"),
    ("T1 P-1\n", 1, 4, "pocket number must be 0 to 2147483647"),
    ("T1 P1 D1 D2\n", 1, 10, "multiple D words on one line (the first at column 7)"),
    ("T1 P1 D1e999\n", 1, 7, "number out of range"),
    ("T1 P1 D\u0661\n", 1, 7, "D needs a number"),  # an Arabic-Indic digit: not ASCII
])
def test_tool_table_bad_lines_are_located(text, line, col, phrase):
    with pytest.raises(GCodeError) as err:
        parse_tool_table(text, "bad.tbl")
    e = err.value
    assert (e.file, e.line, e.column) == ("bad.tbl", line, col), str(e)
    assert phrase in str(e) and "\n" not in str(e)


def test_tool_table_size_budget():
    with pytest.raises(PkmError, match="over the budget"):
        parse_tool_table(";" * (MAX_BYTES + 1))
    many = "".join(f"T{t} P{t}\n" for t in range(1002))
    with pytest.raises(GCodeError, match="more than 1001 tools"):
        parse_tool_table(many)
    # LinuxCNC's sim.tbl has a pocket past 1000 (its non-random changer reads it)
    assert parse_tool_table("T99999 P99999 Z0.1 ;big tool number").tools[99999].pocket == 99999


# -- the command line ------------------------------------------------------------------------


def test_cli_tool_table_gives_the_offset_path(tmp_path, capsys):
    prog, table, out = tmp_path / "sq.ngc", tmp_path / "tool.tbl", tmp_path / "g.json"
    prog.write_text(SQUARE.format(comp="G42"))
    table.write_text(TABLE)
    assert main(["gcode", str(prog), "--tool-table", str(table), "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    length = (math.hypot(S2 + 4, 4) + (11 - S2) + 30 + 1.5 * math.pi + math.hypot(4, 5))
    assert report["path_length_m"] == pytest.approx(length * MM, rel=1e-12)
    lo, hi = np.array(report["bbox_m"]) / MM
    np.testing.assert_allclose([lo[0], lo[1], hi[0], hi[1]], [-5, -5, 11, 11], atol=1e-9)
    capsys.readouterr()
    # in inches, T1's D2 is a 25.4 mm radius: longer than the 7.07 mm entry move
    assert main(["gcode", str(prog), "--tool-table", str(table), "--tool-table-units",
                 "inch"]) == 2
    assert "sq.ngc:4:8: length of cutter compensation entry move (7.071 mm in the plane) is " \
        "not greater than the tool radius; tool radius 25.4 mm" in capsys.readouterr().err
    assert main(["gcode", str(prog)]) == 2  # no table: G42 T1 has no radius
    assert "sq.ngc:4:1: G42 needs the radius of tool T1" in capsys.readouterr().err
    table.write_text("T1 P1 D2\nT2 P2 Zq\n")
    assert main(["gcode", str(prog), "--tool-table", str(table)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tool.tbl:2:7: Z needs a number right after it: 'Zq'" in err[0]
    assert main(["gcode", str(prog), "--tool-table", str(tmp_path / "none.tbl")]) == 2
    assert "none.tbl: cannot be read" in capsys.readouterr().err
    assert main(["trajectory", "--cycle", "adept", "--tool-table", str(table)]) == 2
    assert "--tool-table goes with --gcode" in capsys.readouterr().err


# -- against LinuxCNC's own output ---------------------------------------------------------------

LINUXCNC = Path(__file__).resolve().parent / "data" / "linuxcnc" / "tests" / "interp"


def _expand_calls(text: str, arg: str) -> str:
    """The subroutine calls of LinuxCNC's tests inside-corners and crazy-paths written out by
    hand (their only NGC: ``oN sub``/``endsub`` around plain G-code, ``oN call [v]`` or
    ``#100=v`` before ``oN call``, and ``oM if [#1 NE 0]``/``endif`` around the G41.1 line):
    each call becomes the sub's lines with ``D<arg>`` the value. The NGC language itself is the
    other branch's; this is only the substitution of one number."""
    subs: dict[str, list[str]] = {}
    out: list[str] = []
    cur, value = None, "0"
    for line in text.splitlines():
        if m := re.match(r"\s*[oO](\d+)\s+sub", line):
            cur = m.group(1)
            subs[cur] = []
        elif re.match(r"\s*[oO]\d+\s+endsub", line):
            cur = None
        elif cur is not None:
            subs[cur].append(line)
        elif m := re.match(r"\s*#100\s*=\s*([-+.\d]+)", line):
            value = m.group(1)
        elif m := re.match(r"\s*[oO](\d+)\s+call\s*(?:\[([-+.\d]+)\])?", line):
            v = m.group(2) or value
            keep = [True]
            for s in subs[m.group(1)]:
                if re.match(r"\s*[oO]\d+\s+if\s*\[#1 NE 0\]", s):
                    keep.append(float(v) != 0)
                elif re.match(r"\s*[oO]\d+\s+endif", s):
                    keep.pop()
                elif all(keep):
                    out.append(re.sub(r"D#(1|100)\b", f"D{v}", s))
        else:
            out.append(line)
    assert not any("#" in x.split("(")[0] for x in out), "an NGC word left"
    return "\n".join(out) + "\n"


def _canon_moves(expected: str) -> list[tuple]:
    """LinuxCNC's moves (``rs274 -g`` output): ("L", end xyz) or ("A", end xyz, centre in the
    plane's (first, second) axes, turn sign); moves of no length dropped."""
    moves, prev, plane = [], np.zeros(3), "XY"
    for line in expected.splitlines():
        if "SELECT_PLANE(CANON_PLANE_XZ)" in line:
            plane = "XZ"
        elif "SELECT_PLANE(CANON_PLANE_XY)" in line:
            plane = "XY"
        m = re.search(r"(STRAIGHT_FEED|STRAIGHT_TRAVERSE|ARC_FEED)\(([^)]*)\)", line)
        if not m:
            continue
        v = [float(x) for x in m.group(2).split(",")]
        if m.group(1) == "ARC_FEED":  # first end, second end, first centre, second, turn, axis
            end = [v[0], v[1], v[5]] if plane == "XY" else [v[1], v[5], v[0]]
            moves.append(("A", np.array(end), np.array(v[2:4]), int(np.sign(v[4])), plane))
        else:
            end = np.array(v[:3])
            if np.max(np.abs(end - prev)) < 1e-9:
                continue
            moves.append(("L", end))
        prev = moves[-1][1]
    return moves


def _compare_with_canon(blocks, expected: str, unit: float) -> None:
    theirs = _canon_moves(expected)
    assert len(blocks) == len(theirs) > 250
    for k, (blk, exp) in enumerate(zip(blocks, theirs, strict=True)):
        seg = blk.segment
        np.testing.assert_allclose(seg.end() / unit, exp[1], atol=5.01e-5, err_msg=f"move {k}")
        assert isinstance(seg, Arc | Spiral) == (exp[0] == "A"), k  # a spiral: 4-decimal ends
        if exp[0] == "A":
            c = seg.center / unit
            c2 = c[[0, 1]] if exp[4] == "XY" else c[[2, 0]]
            np.testing.assert_allclose(c2, exp[2], atol=5.01e-5, err_msg=f"centre {k}")
            assert np.sign(seg.angle) == exp[3], k


@pytest.mark.parametrize(("test", "program", "unit", "calls"), [
    ("inside-corners", "test.ngc", 25.4e-3, 6),  # G20; G17 and G18; D0, D-0.15, D0.15 each
    ("crazy-paths", "test.ngc", 1e-3, 48),  # G21; 16 paths, radius 0, -0.5, 0.5 each
])
def test_the_offset_paths_are_linuxcncs_own(test, program, unit, calls):
    """LinuxCNC's regression tests of cutter compensation (tests/interp/<test>: the program and
    the canonical commands its interpreter gives, 4 decimals): the same program (its calls
    written out) planned here gives every move of LinuxCNC's output, corner arcs and trims
    included, in order, within the 5e-5 units of its 4-decimal rounding."""
    folder = LINUXCNC / test
    text = _expand_calls((folder / program).read_text(), "")
    assert text.count("G40") + text.count("g40") >= calls // 2
    _compare_with_canon(parse_program(text, test, start=np.zeros(3)),
                        (folder / "expected").read_text(), unit)


@pytest.mark.parametrize(("test", "program", "unit", "table"), [
    ("inside-corners", "test.ngc", 25.4e-3, None),
    ("crazy-paths", "test.ngc", 1e-3, None),
    # G42 D#1113: tool 1's diameter, 0.0625 in (the table is in inches: rs274 without an INI
    # file takes inches as its machine units, src/emc/sai/driver.cc), so the entry move ends
    # at x = -1.6 + 0.79375 mm, as LinuxCNC's output (-0.8063).
    ("cam-nisley", "cam.ngc", 1e-3, "test.tbl"),
])
def test_linuxcncs_compensation_tests_as_written(test, program, unit, table):
    """The same tests as LinuxCNC runs them (``rs274 [-t test.tbl] -g``), O-words and
    parameters included: they need the NGC language (another branch), so until it is merged
    this is skipped at its first NGC word; then the plan must be LinuxCNC's output."""
    folder = LINUXCNC / test
    tt = None if table is None else parse_tool_table((folder / table).read_text(), table, INCH)
    try:
        blocks = parse_program((folder / program).read_text(), test, start=np.zeros(3),
                               tool_table=tt)
    except GCodeError as exc:
        if "unsupported" in str(exc):  # e.g. the NGC macro language, not on this branch
            pytest.skip(f"refused here: {exc}")
        raise
    _compare_with_canon(blocks, (folder / "expected").read_text(), unit)


# -- hostile programs: no traceback, a continuous path ------------------------------------------

@st.composite
def comp_programs(draw):
    """Moves on a 1 mm grid (collinear runs, reversals, repeated points, arcs through them)
    with compensation switched on and off at random sides and radii."""
    coord = st.integers(-20, 20)
    lines = ["G21 G90 G64 F3000", "G0 X0 Y0 Z0"]
    for _ in range(draw(st.integers(1, 16))):
        kind = draw(st.sampled_from(["on", "off", "G1", "G1", "G0", "G2", "G3", "Z", "other"]))
        if kind == "on":
            code = draw(st.sampled_from(["G41.1", "G42.1"]))
            lines.append(f"G40\n{code} D{draw(st.sampled_from([0.5, 2, 5, 12, -3]))}")
        elif kind == "off":
            lines.append("G40")
        elif kind in ("G0", "G1"):
            lines.append(f"{kind} X{draw(coord)} Y{draw(coord)}")
        elif kind in ("G2", "G3"):
            r = draw(st.sampled_from([1, 3, 10, 25, -10]))
            lines.append(f"{kind} X{draw(coord)} Y{draw(coord)} R{r}")
        elif kind == "Z":
            lines.append(f"G1 Z{draw(st.integers(-3, 3))}")
        else:
            lines.append(draw(st.sampled_from(["M0", "G4 P0.1", "M8", "G91 G1 X1", "G90"])))
    return "\n".join(lines) + "\n"


@settings(derandomize=True, deadline=None, max_examples=400,
          suppress_health_check=[HealthCheck.too_slow])
@given(text=comp_programs())
def test_compensated_programs_plan_or_fail_located(text):
    """Random moves with compensation on and off: a located GCodeError (one line, in the
    program) or a plan whose blocks join end to start (1e-12 m: round-off) and are finite."""
    tt = parse_tool_table(TABLE)
    try:
        blocks = parse_program(text, "f.ngc", tool_table=tt, start=np.zeros(3))
        plan = plan_text(text, MachineLimits(1.0, 20.0, 2000.0), "f.ngc", tool_table=tt,
                         start=np.zeros(3))
    except GCodeError as exc:
        assert str(exc).startswith(f"f.ngc:{exc.line}:{exc.column}: ") and "\n" not in str(exc)
        assert 1 <= exc.line <= text.count("\n")
        return
    for a, b in itertools.pairwise(blocks):
        np.testing.assert_allclose(b.segment.start(), a.segment.end(), atol=1e-12)
    assert all(b.segment.length > 0 and np.isfinite(b.segment.length) for b in blocks)
    assert np.isfinite(plan.duration) and np.isfinite(plan.length)


@settings(derandomize=True, deadline=None, max_examples=300)
@given(text=st.lists(st.one_of(
    st.text(alphabet="TPDZXQIJ;0123456789.+-eE \t", max_size=30),
    st.text(max_size=20)), max_size=8).map("\n".join))
def test_a_hostile_tool_table_is_read_or_refused_at_a_line(text):
    """Random tables (table words and any characters): read, or one located error whose line
    is in the table (never a traceback)."""
    try:
        table = parse_tool_table(text, "h.tbl")
    except GCodeError as exc:
        assert str(exc).startswith(f"h.tbl:{exc.line}:{exc.column}: ") and "\n" not in str(exc)
        assert 1 <= exc.line <= text.count("\n") + text.count("\r") + 1
        return
    for t, tool in table.tools.items():
        assert t == tool.number >= 0 and math.isfinite(tool.diameter) and math.isfinite(tool.z)
