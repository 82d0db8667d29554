"""Contracts of the G-code CAM words and of G64 blending (issue 26), against RS274NGC's
arithmetic worked out by hand from each program's numbers, and how the words reach the commands
that read programs (`pkm-pin gcode`, `pkm-pin trajectory --gcode`, a G-code scenario).

The expected positions and deviations are written out in each test; none is read back from the
interpreter."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text
from pkm_pin.reference.motion import G0
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0)
MM = 1e-3
IN = 25.4e-3


def _ends(text, **kw):
    return np.array([b.segment.end() for b in parse_program(text, "t.ngc", **kw)])


def _deviation(plan, corner, n=400_001):
    """Distance from a programmed corner to the planned path [m]: the path sampled along its arc
    length (spacing <= 1.3e-7 m here: at the closest point the path is perpendicular to the
    corner's direction, so the sampling errs by ~(spacing/2)² κ/2 < 1e-10 m)."""
    best = np.inf
    for p in plan.pieces:
        s = np.linspace(0.0, p.chunk.length, n)
        X = p.chunk.eval_many(s)[0]
        best = min(best, float(np.min(np.linalg.norm(X - corner, axis=1))))
    return best


# -- G92 with an active G43 ------------------------------------------------------------------

def test_g92_with_an_active_tool_length_makes_here_read_the_given_coordinate():
    """RS274NGC: program Z = machine Z - work - G92 - tool length. G43 H1 (10 mm): Z5 is
    machine 15 mm. G92 Z0 there: G92 = 15 - 0 - 10 - 0 = 5 mm, so Z-2 is machine 13 mm and X3
    keeps it (G92 set Z only). G49 removes the tool length, the G92 offset stays: Z0 is machine
    5 mm. G92.1 clears it: Z0 is machine 0. A G92 that forgets the tool length puts Z-2 at
    23 mm."""
    text = ("G21 G90\nG0 X0 Y0 Z0\nG43 H1\nG1 Z5 F100\nG92 Z0\nG1 Z-2\nG1 X3\nG49\nG1 Z0\n"
            "G92.1\nG1 Z1\nG1 Z0\n")
    ends = _ends(text, tool_lengths={1: 10 * MM})
    expect = np.array([[0, 0, 15], [0, 0, 13], [3, 0, 13], [3, 0, 5], [3, 0, 1], [3, 0, 0]]) * MM
    np.testing.assert_allclose(ends, expect, atol=1e-15)


def test_g92_with_a_tool_length_and_a_work_offset_in_inches():
    """The same arithmetic with G55 (offset (100, 0, -400) mm) and G20: G43 H2 (1 in); Z1 is
    machine -400 + 25.4 + 25.4 mm; G92 X0 Z0 there, at X = 2 in; then X1 Z-1 is one inch further
    in X and one inch lower in Z than that point."""
    offs = {"G55": [0.1, 0.0, -0.4]}
    text = "G20 G55 G90\nG0 X0 Y0 Z0\nG43 H2\nG1 X2 Z1 F10\nG92 X0 Z0\nG1 X1 Z-1\n"
    ends = _ends(text, work_offsets=offs, tool_lengths={2: IN})
    here = np.array([0.1 + 2 * IN, 0.0, -0.4 + IN + IN])
    np.testing.assert_allclose(ends[-2], here, atol=1e-15)
    np.testing.assert_allclose(ends[-1], here + np.array([IN, 0.0, -IN]), atol=1e-15)


def test_g43_with_no_h_takes_the_selected_tools_length():
    """Documented: G43 with no H uses the tool loaded by T.. M6 (here T2: 7 mm; a T selected
    after the M6 is not it: tests/test_hardening_s8.py)."""
    ends = _ends("G0 X0 Y0 Z0\nT2 M6\nG43\nG1 Z0 F100\n", tool_lengths={1: 0.003, 2: 0.007})
    np.testing.assert_allclose(ends[-1], [0, 0, 0.007], atol=1e-15)


# -- G64 P: units, tolerance per block, default ---------------------------------------------------

def test_g64_p_under_g20_is_read_in_inches():
    """G20: P0.001 is 0.001 in = 25.4 µm. On a 90° corner of 1-inch lines at 10 in/min the blend
    is tolerance-limited (its size ~0.3 mm, far below 49 % of a line; κ v² = 0.1 m/s² and
    |p'''| v³ ~ 4 m/s³ within a/2 and j/3), so the path passes the corner at exactly P: 25.4 µm
    (1e-5 relative: the arc-length sampling). Read in mm it would be 1 µm (or no blend)."""
    plan = plan_text("G20 G90\nG0 X0 Y0 Z0\nG64 P0.001\nG1 X1 F10\nG1 Y1\n", LIMITS)
    assert len(plan.pieces) == 1  # blended: one law through the corner
    assert _deviation(plan, np.array([IN, 0.0, 0.0])) == pytest.approx(0.001 * IN, rel=1e-5)
    # The same corner in mm with P0.0254: the same path.
    mm = plan_text("G21 G90\nG0 X0 Y0 Z0\nG64 P0.0254\nG1 X25.4 F254\nG1 Y25.4\n", LIMITS)
    assert _deviation(mm, np.array([IN, 0.0, 0.0])) == pytest.approx(0.001 * IN, rel=1e-5)


def test_a_corner_between_blocks_of_different_p_stays_within_the_smaller():
    """Blocks of P 1, 0.1 and 1 mm at 10 mm/s: each of the two corners joins a 0.1 mm block, so
    the path passes each at 0.1 mm (tolerance-limited, as the uniform-1 program shows: there the
    corners are cut by 1 mm). Whichever block's P a planner took alone, one corner would be cut
    by 1 mm."""
    mixed = ("G21 G90\nG0 X0 Y0 Z0\nF600\nG64 P1\nG1 X10\nG64 P0.1\nG1 Y10\nG64 P1\n"
             "G1 X0\n")
    corners = [np.array([10.0, 0, 0]) * MM, np.array([10.0, 10.0, 0]) * MM]
    plan = plan_text(mixed, LIMITS)
    assert len(plan.pieces) == 1
    for c in corners:
        assert _deviation(plan, c) == pytest.approx(0.1 * MM, rel=1e-5)
    wide = plan_text(mixed.replace("P0.1", "P1"), LIMITS)
    assert len(wide.pieces) == 1
    for c in corners:
        assert _deviation(wide, c) == pytest.approx(1.0 * MM, rel=1e-5)


def test_g64_without_p_uses_the_blend_tolerance_and_g61_stops_again():
    """G64 with no P: the `blend_tolerance` argument (here 0.05 mm) is the corner's deviation;
    after G61 the next corner is passed exactly (the tool stops on it)."""
    text = "G21 G90\nG0 X0 Y0 Z0\nF600\nG64\nG1 X10\nG1 Y10\nG61\nG1 X0\n"
    plan = plan_text(text, LIMITS, blend_tolerance=0.05 * MM)
    assert _deviation(plan, np.array([10.0, 0, 0]) * MM) == pytest.approx(0.05 * MM, rel=1e-5)
    assert _deviation(plan, np.array([10.0, 10.0, 0]) * MM) < 1e-12
    assert len(plan.pieces) == 2  # one stop, at the G61 corner


def test_g4_dwell_adds_exactly_its_seconds_and_g91_moves_relative():
    """G4 P0.75 between two moves lengthens the plan by 0.75 s exactly (the same two laws);
    G91: X5 then X5 again end 5 and 10 mm from the start."""
    a = plan_text("G21\nG0 X0 Y0 Z0\nG1 X10 F600\nG1 Y10\n", LIMITS)
    b = plan_text("G21\nG0 X0 Y0 Z0\nG1 X10 F600\nG4 P0.75\nG1 Y10\n", LIMITS)
    assert b.duration == pytest.approx(a.duration + 0.75, abs=1e-12)
    ends = _ends("G21 G90\nG0 X1 Y2 Z3\nG91\nG1 X5 F100\nG1 X5\n")
    np.testing.assert_allclose(ends, np.array([[6, 2, 3], [11, 2, 3]]) * MM, atol=1e-15)


# -- wiring: the commands that read programs -------------------------------------------------------

def test_cli_gcode_passes_tool_lengths_start_and_offsets_to_the_interpreter(tmp_path):
    """`pkm-pin gcode --start --tool-length --work-offset` (mm on the command line): the
    program's bounding box is where the hand arithmetic puts it: start (0, 0, -450), G55
    (10, 0, -450), G43 H1 of 25 mm: X5 Z0 is (15, 0, -425) mm."""
    prog = tmp_path / "t.ngc"
    prog.write_text("G21 G90\nG55\nG43 H1\nG1 X5 Z0 F600\nG1 X6\n")
    out = tmp_path / "r.json"
    assert main(["-q", "gcode", str(prog), "--json", str(out), "--start", "0", "0", "-450",
                 "--tool-length", "1=25", "--work-offset", "G55=10,0,-450"]) == 0
    rep = json.loads(out.read_text())
    assert rep["plans"] and rep["blocks"] == 2
    np.testing.assert_allclose(rep["bbox_m"], [[0.0, 0.0, -0.450], [0.016, 0.0, -0.425]],
                               atol=1e-12)
    # Without the tool length the same program is refused, naming the feature.
    assert main(["-q", "gcode", str(prog), "--work-offset", "G55=10,0,-450"]) == 2


def test_cli_trajectory_gcode_uses_the_origin_and_the_feed_override(tmp_path):
    """`pkm-pin trajectory --gcode FILE --origin X Y Z --feed-override K`: a 20 mm line at F600
    (10 mm/s) placed at the origin (0, 0, -450 mm): its length is 20 mm and, at override 2, the
    move cruises at 20 mm/s (peak speed, hand: the feed times the override)."""
    prog = tmp_path / "line.ngc"
    prog.write_text("G21 G90\nG0 X-10 Y0 Z0\nG1 X10 F600\n")
    out = tmp_path / "t.json"
    rc = main(["-q", "trajectory", "--robot", "delta", "--gcode", str(prog), "--origin", "0",
               "0", "-450", "--feed-override", "2", "--json", str(out)])
    data = json.loads(out.read_text())
    assert rc == 0 and data["feasibility"]["feasible"]
    assert data["spec"]["path_length_m"] == pytest.approx(0.020, abs=1e-12)
    assert data["peak_speed_m_s"] == pytest.approx(0.020, rel=1e-9)


def test_spider4_scenarios_run_fig7_at_their_origin_and_feed_override():
    """The G-code scenarios (SPIDER4 1 and 2: spider4_fig7.ngc) are planned at the setup's work
    offset and feed override. Fig. 7 by hand: a 200 mm line, circles of diameters 100 and 200
    mm through P1 = (200, 0) and 150 mm through P0, centres on +Y: x from -75 to 300, y from 0
    to 200 mm; length 400 + 450π mm. Placed at the origin (-112.5, -100, -750) mm: x ±187.5,
    y ±100, z -750 mm. F2540 = 42.33 mm/s is the cruise speed of scenario 1 and six times it
    that of scenario 2 (the arcs' centripetal a = v²/r = 1.3 m/s² at most, within the limits)."""
    import pkm_pin
    from pkm_pin.studies.scenarios import scenario_plan

    sp = pkm_pin.load_robot("spider4")
    for sc, override in ((1, 1.0), (2, 6.0)):
        plan = scenario_plan(sp, sp.setup, sp.setup.scenarios[sc])
        assert plan.length == pytest.approx((400 + 450 * np.pi) * MM, rel=1e-9)
        X, Xd, _, _ = plan.sample_many(np.linspace(0.0, plan.duration, 200_001))
        np.testing.assert_allclose(X.min(axis=0), np.array([-187.5, -100.0, -750.0]) * MM,
                                   atol=1e-6)
        np.testing.assert_allclose(X.max(axis=0), np.array([187.5, 100.0, -750.0]) * MM,
                                   atol=1e-6)
        speed = np.linalg.norm(Xd, axis=1).max()
        assert speed == pytest.approx(override * 2540 * MM / 60, rel=1e-6)
