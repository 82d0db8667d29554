"""G-code, the common CAM subset: events, dwells, offsets, start state, word order, arcs whose
end is off their circle (spirals), G64 blending, the ``pkm-pin gcode`` checker.

Expected lengths and positions are computed here from the programs' numbers, independently of
the interpreter."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError, ParameterError
from pkm_pin.reference.gcode import (
    ARC_TOLERANCE,
    ARC_TOLERANCE_INCH,
    ARC_TOLERANCE_MM,
    MachineLimits,
    load_gcode,
    parse_program,
    plan_text,
    program_path,
    scan_unsupported,
)
from pkm_pin.reference.motion import G0
from pkm_pin.reference.paths import Arc, Spiral
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0)
MM = 1e-3


def _ends(text, **kw):
    return [(b.segment.start(), b.segment.end()) for b in parse_program(text, "t.ngc", **kw)]


def _check_motion(plan, n=400_001):
    """The sampled motion is continuous in X, Ẋ, Ẍ and within the limits.

    Over a step h, |ΔX/h - mean(Ẋ)| <= a_max h / 2 and |ΔẊ/h - mean(Ẍ)| <= j_max h / 2 (Taylor
    with |Ẍ| <= a_max, and Ẍ Lipschitz with constant j_max); a jump in X or Ẋ would break
    these by orders of magnitude. The limits hold to 1e-9 relative (round-off), jerk to 1e-6
    (the jerk of a blend is evaluated from Fresnel integrals: ~1e-10 relative)."""
    t = np.linspace(0.0, plan.duration, n)
    h = t[1] - t[0]
    X, Xd, Xdd, Xddd = plan.sample_many(t)
    acc = np.linalg.norm(Xdd, axis=1).max()
    jerk = np.linalg.norm(Xddd, axis=1).max()
    assert acc <= LIMITS.accel * (1 + 1e-9), acc
    assert jerk <= LIMITS.jerk * (1 + 1e-6), jerk
    dX = np.abs(np.diff(X, axis=0) / h - 0.5 * (Xd[1:] + Xd[:-1])).max()
    dV = np.abs(np.diff(Xd, axis=0) / h - 0.5 * (Xdd[1:] + Xdd[:-1])).max()
    assert dX <= 0.5 * LIMITS.accel * h + 1e-12, dX
    assert dV <= 0.5 * LIMITS.jerk * h + 1e-9, dV
    return t, X, Xd, Xdd


# -- 1. the common subset ----------------------------------------------------------------------

def test_events_are_recorded_with_line_and_time_and_dwell_is_a_stop():
    text = ("\ufeff% vfd enable\nG21 G90 G17 G94 G40 G49 G80\nT2 M6\nS8000 M3 M8\n"
            "G0 X0 Y0 Z0\nG1 X10 F600\nG4 P0.5\nG1 Y10\nM1\nM9 M5\nM0\nG1 X0\nM30\n")
    plan = plan_text(text, LIMITS, "t.ngc")
    # In RS274NGC's order on a line: tool, spindle, coolant, dwell, motion, stop.
    kinds = [(e["kind"], e["line"]) for e in plan.events]
    assert kinds == [("tool_select", 3), ("tool_change", 3), ("spindle_speed", 4),
                     ("spindle_cw", 4), ("coolant_flood", 4), ("dwell", 7),
                     ("optional_pause", 9), ("spindle_off", 10), ("coolant_off", 10),
                     ("pause", 11), ("end", 13)]
    assert plan.spec["events"] == plan.events
    # Three rest-to-rest 10 mm moves at 10 mm/s (events stop the tool), a 0.5 s dwell after
    # the first: the dwell starts when the first move ends.
    p = plan.pieces
    assert len(p) == 3
    dwell = next(e for e in plan.events if e["kind"] == "dwell")
    assert dwell["time_s"] == pytest.approx(p[0].t1, abs=1e-12) and dwell["seconds"] == 0.5
    assert p[1].t0 == pytest.approx(p[0].t1 + 0.5, abs=1e-12)
    assert plan.duration == pytest.approx(sum(x.law.duration for x in p) + 0.5, abs=1e-12)
    # At rest at the first move's end during the dwell.
    X, Xd, _, _ = plan.sample_many(np.linspace(p[0].t1, p[1].t0, 50))
    np.testing.assert_allclose(X, np.tile([0.01, 0, 0], (50, 1)), atol=1e-15)
    assert np.abs(Xd).max() == 0.0
    pause = next(e for e in plan.events if e["kind"] == "pause")
    assert pause["time_s"] == pytest.approx(p[1].t1, abs=1e-12)
    assert plan.events[-1]["time_s"] == pytest.approx(plan.duration, abs=1e-12)
    # 30 mm in all: 10 + 10 + 10.
    assert plan.length == pytest.approx(0.03, abs=1e-15)


def test_units_apply_before_the_feed_whatever_the_word_order():
    # F10 on a G20 line: 10 in/min = 10 x 25.4 mm / 60 s.
    blocks = parse_program("G21 G0 X0 Y0 Z0\nG1 X1 F10 G20\n")
    assert blocks[0].feed == pytest.approx(10 * 25.4e-3 / 60, rel=1e-15)
    assert blocks[0].segment.end() == pytest.approx([25.4e-3, 0, 0], abs=1e-15)


def test_start_state_makes_the_first_move_a_move():
    start = np.array([0.01, 0.02, -0.45])
    # With a start: a leading G1 Z1 moves 1 mm - 0.45 m... from the start to z = 1 mm.
    blocks = parse_program("G1 Z1 F100\nG1 X5\n", start=start)
    (a0, b0), (_, b1) = [(b.segment.start(), b.segment.end()) for b in blocks]
    np.testing.assert_allclose(a0, start, atol=1e-15)
    np.testing.assert_allclose(b0, [0.01, 0.02, 0.001], atol=1e-15)  # X, Y kept
    np.testing.assert_allclose(b1, [0.005, 0.02, 0.001], atol=1e-15)
    assert blocks[0].segment.length == pytest.approx(0.451, abs=1e-15)
    # Without: today's behaviour, the first move only sets the start (the paper relies on it).
    blocks = parse_program("G1 Z1 F100\nG1 X5\n")
    assert len(blocks) == 1
    np.testing.assert_allclose(blocks[0].segment.start(), [0, 0, 0.001], atol=1e-15)


def test_work_offsets_g92_g53_g28_g30_and_tool_length():
    offs = {"G55": [0.1, 0.0, -0.4], 59.1: [0.0, 0.2, 0.0]}
    text = ("G0 X0 Y0 Z0\nG55 G0 X1 Y0 Z0\nG59.1 G0 X0 Y0\nG54 G0 X0 Y0 Z0\n"  # 1-4
            "G92 X10\nG0 X11\nG92.1\nG0 X0\n"  # 5-8: G92: here reads X10
            "G53 G0 X7 Y8 Z9\nG0 X0 Y0 Z0\n"  # 9-10: G53 one block, machine coordinates
            "G28 X5\nG30\nG43 H3\nG1 Z0 F100\nG49\nG1 Z1\n")  # 11-16
    ends = [b for _, b in _ends(text, origin=None, work_offsets=offs,
                                g28_position=[0.0, 0.0, 0.05], g30_position=[0.0, 0.03, 0.0],
                                tool_lengths={3: 0.025})]
    expect = [
        [0.101, 0.0, -0.4],  # G55: offset + 1 mm
        [0.0, 0.2, -0.4],  # G59.1 X0 Y0: x, y from its offset; z stays (not programmed)
        [0.0, 0.0, 0.0],  # G54 = origin 0
        # G92 X10 at x = 0: X11 is 1 mm further
        [0.001, 0.0, 0.0],
        [0.0, 0.0, 0.0],  # after G92.1: X0 is the G54 zero
        [0.007, 0.008, 0.009],  # G53
        [0.0, 0.0, 0.0],  # back in G54
        [0.005, 0.0, 0.0], [0.0, 0.0, 0.05],  # G28 X5: via X5, then to the G28 position
        [0.0, 0.03, 0.0],  # G30 with no axes: straight there
        [0.0, 0.03, 0.025],  # G43 H3: Z0 is 25 mm up the tool axis
        [0.0, 0.03, 0.001],  # G49: Z1 is 1 mm
    ]
    np.testing.assert_allclose(np.array(ends), np.array(expect), atol=1e-15)


@pytest.mark.parametrize(("text", "kw", "col", "message"), [
    ("G0 X0\nG56 G0 X1\n", {}, 1, "work offset G56 is not given (pass work_offsets)"),
    ("G0 X0\nG43 H1\n", {}, 1, "no tool table: pass tool_lengths"),
    ("G0 X0\nG43 H1\n", {"tool_lengths": {2: 0.01}}, 5, "no tool length for H1"),
    ("G0 X0\nG30\n", {}, 1, "G30 return with no stored position (pass g30_position)"),
    ("G0 X0\nG91 G53 G0 X1\n", {}, 5, "G53 needs G0 or G1 in G90"),
    ("G92 X0\n", {}, 1, "G92 before the first move"),
    ("G0 X0\nG1 X1 P3 F100\n", {}, 7, "'P' is only allowed with G4 or G64"),
])
def test_refusals_name_the_missing_data(text, kw, col, message):
    with pytest.raises(GCodeError) as err:
        parse_program(text, "p.ngc", **kw)
    e = err.value
    assert e.line == text.count("\n") and e.column == col and message in str(e), str(e)


def test_bad_settings_are_parameter_errors():
    with pytest.raises(ParameterError, match="work_offsets"):
        parse_program("G0 X0\n", work_offsets={"G60": [0, 0, 0]})
    with pytest.raises(ParameterError, match="give it once"):
        parse_program("G0 X0\n", origin=[0, 0, 0], work_offsets={54: [0, 0, 0]})
    with pytest.raises(ParameterError, match="blend_tolerance"):
        parse_program("G0 X0\n", blend_tolerance=0.0)
    with pytest.raises(ParameterError, match="arc_tolerance"):
        parse_program("G0 X0\n", arc_tolerance=(-1, 0))


def test_shipped_cam_features_program_plans_and_is_feasible(delta):
    plan = load_gcode(program_path("cam_features.ngc"), MachineLimits.from_setup(delta.setup),
                      robot=delta)
    kinds = {e["kind"] for e in plan.events}
    assert {"tool_change", "spindle_cw", "coolant_flood", "dwell", "coolant_off",
            "spindle_off", "end"} <= kinds
    # Programmed length, from the program's numbers (mm): 40 + 20, then the G64 polyline
    # (20, 0) -> (0, 10) -> (-20, 0) -> (-20, -20), the G92 move (-20, -20) -> (-15, -15) and
    # the G53 rapid (-20, -20 + 5 + 5 = -15, -15, -450) -> (0, 0, -440).
    mm = 40 + 20 + 2 * np.hypot(20, 10) + 20 + np.hypot(5, 5) + np.sqrt(15**2 + 15**2 + 10**2)
    assert plan.program_stats()["path_length_m"] == pytest.approx(mm * MM, abs=1e-12)
    plan.discretize(1e-3).check(delta)


def test_latin1_comments_are_accepted_and_bytes_outside_are_located(tmp_path):
    path = tmp_path / "l.ngc"
    path.write_bytes(b"%\n(\xc9bauche)\nG0 X0\nG1 X2 F100 ; fin \xe9\n%\n")
    assert load_gcode(path, LIMITS).length == pytest.approx(2e-3, abs=1e-15)
    path.write_bytes(b"(ok \xe9)\nG0 X0\nG1 X\xb52 F100\n")
    with pytest.raises(GCodeError) as err:
        load_gcode(path, LIMITS)
    assert (err.value.line, err.value.column, err.value.text) == (3, 5, "b5")


# -- 2. arcs whose end is off the circle -------------------------------------------------------

def test_arc_tolerance_is_linuxcncs_and_a_mismatched_arc_ends_at_the_programmed_point():
    # LinuxCNC's interp: 2 * 0.01 * sqrt 2 mm (mm programs), 2 * 0.001 * sqrt 2 in (inch
    # programs) absolute, 0.1 % relative; the default (None) picks by the program's units.
    assert ARC_TOLERANCE is None
    assert ARC_TOLERANCE_MM == pytest.approx((0.02828427e-3, 1e-3), rel=1e-6)
    assert ARC_TOLERANCE_INCH == pytest.approx((0.002828427 * 25.4e-3, 1e-3), rel=1e-6)
    # An inch program's end radius 0.05 mm off: within its 0.072 mm; the same in mm is not
    # (0.05 mm > 0.028 mm and 0.25 % > 0.1 % of a 20 mm radius).
    parse_program("G20 G0 X0 Y0\nG3 X1.5767716 Y0 I0.7874016 F10\n")
    with pytest.raises(GCodeError, match="tolerance"):
        parse_program("G21 G0 X0 Y0\nG3 X40.05 Y0 I20 F600\n")
    # Start radius 10 mm (centre at I10), end at 10.01 mm: 0.01 mm off, within 0.028 mm.
    blocks = parse_program("G0 X0 Y0 Z0\nG3 X20.01 Y0 I10 J0 F600\nG1 X30\n")
    sp = blocks[0].segment
    assert isinstance(sp, Spiral) and sp.r0 == pytest.approx(0.01) and \
        sp.r1 == pytest.approx(0.01001)
    np.testing.assert_allclose(sp.end(), [0.02001, 0, 0], atol=1e-15)  # the programmed point
    np.testing.assert_allclose(blocks[1].segment.start(), sp.end(), atol=1e-15)
    # Its length: ∫ sqrt(r² θ'² + r'²) over a half turn, r linear: here by the trapezoid rule.
    u = np.linspace(0, 1, 200_001)
    r = 0.01 + 1e-5 * u
    g = np.sqrt((r * np.pi) ** 2 + 1e-10)
    ref = float(np.sum(0.5 * (g[1:] + g[:-1]) * np.diff(u)))
    assert sp.length == pytest.approx(ref, rel=1e-9)  # trapezoid error ~1e-12 relative
    # Relative rule: 0.5 mm on a 1 m arc (0.05 %) passes; on a 100 mm arc (0.5 %) it does not.
    parse_program("G0 X0 Y0\nG3 X2000.5 Y0 I1000 F600\n")
    with pytest.raises(GCodeError, match="tolerance"):
        parse_program("G0 X0 Y0\nG3 X200.5 Y0 I100 F600\n")
    # Exact circles stay circles.
    assert isinstance(parse_program("G0 X0 Y0\nG3 X20 Y0 I10 F600\n")[0].segment, Arc)


def test_spiral_path_and_its_plan_are_continuous():
    text = "G0 X0 Y0 Z0\nG1 X1 F3000\nG2 X21.01 Y0 I10 J0\nG3 X41 Y0 R9.995\nG1 X50\n"
    blocks = parse_program(text)
    for b0, b1 in itertools.pairwise(blocks):  # continuity of the path
        assert np.linalg.norm(b0.segment.end() - b1.segment.start()) < 1e-15
    plan = plan_text(text, LIMITS)
    _check_motion(plan, n=200_001)
    assert plan.length == pytest.approx(sum(b.segment.length for b in blocks), rel=1e-12)


# -- 3. unsupported features, named -------------------------------------------------------------

def test_scan_lists_each_unsupported_feature_at_its_first_location():
    text = ("G0 X0\nG85 X1 Z-1 R1\n#1 = 2\no100 sub\nG86 X1\nG1 B4 F100\nG41 D1\nG16\n"
            "G1 X[1+#1]\n")
    found = [(u["feature"].split(" ")[0], u["line"], u["column"])
             for u in scan_unsupported(text, "s.ngc")]
    # The NGC language's lines (#1 = 2, o100 sub, X[1+#1]) are supported since issue 27: the
    # scan leaves them to the interpreter; G41 (line 7) is supported too.
    assert found == [("canned", 2, 1), ("rotary", 6, 4), ("polar", 8, 1)]


# -- 4. G64 blending -----------------------------------------------------------------------------

def _circle_polyline(radius_mm=20.0, seg_mm=1.3, mode="G64 P0.01", feed=6000):
    n = int(round(2 * np.pi * radius_mm / seg_mm))
    th = np.linspace(0, 2 * np.pi, n + 1)
    pts = np.column_stack([radius_mm * np.cos(th), radius_mm * np.sin(th)])
    body = "".join(f"G1 X{x:.4f} Y{y:.4f}\n" for x, y in pts[1:])
    text = f"G21 G90 {mode}\nG0 X{pts[0, 0]:.4f} Y{pts[0, 1]:.4f} Z0\nF{feed}\n" + body
    poly = np.round(pts, 4) * MM
    return text, poly


def test_g64_blends_a_cam_polyline_within_tolerance_and_limits():
    text, poly = _circle_polyline()
    length = float(np.sum(np.linalg.norm(np.diff(poly, axis=0), axis=1)))
    nominal = length / 0.1  # F6000 = 100 mm/s
    g61 = plan_text(text.replace("G64 P0.01", "G61"), LIMITS)
    g64 = plan_text(text, LIMITS)
    # G61 stops at each of the ~97 corners; G64 runs one law at the feed.
    assert len(g61.pieces) == len(poly) - 1 and len(g64.pieces) == 1
    assert g61.duration / nominal > 1.8
    # G64: length/feed plus one acceleration and one deceleration (< 3 % here).
    assert g64.duration / nominal < 1.03
    _, X, Xd, _ = _check_motion(g64)
    assert np.linalg.norm(Xd, axis=1).max() <= 0.1 * (1 + 1e-9)
    # The tool stays within P = 0.01 mm of the programmed polyline (distance to the nearest
    # segment, computed here); the blends cut the corners by at most P.
    a, b = poly[:-1], poly[1:]
    d = b - a
    worst = 0.0
    for lo in range(0, len(X), 20_000):
        x = X[lo:lo + 20_000, :2]
        w = np.clip(np.einsum("nkj,kj->nk", x[:, None, :] - a[None], d)
                    / np.einsum("kj,kj->k", d, d), 0, 1)
        near = a[None] + w[..., None] * d[None]
        worst = max(worst, float(np.min(np.linalg.norm(x[:, None, :] - near, axis=2),
                                        axis=1).max()))
    assert worst <= 0.01 * MM * (1 + 1e-6)
    # ... and the planned length is shorter than the polyline, by less than the corners' cut.
    assert length - 0.01 * MM * len(poly) < g64.length < length


def test_g64_stops_at_a_corner_too_sharp_for_the_tolerance_and_feed():
    # 90° corner, P = 0.001 mm at 100 mm/s: the blend's curvature would need > a/2: a stop.
    plan = plan_text("G0 X0 Y0 Z0\nG64 P0.001\nG1 X10 F6000\nG1 Y10\n", LIMITS)
    assert len(plan.pieces) == 2
    X = plan.sample(plan.pieces[0].t1)
    np.testing.assert_allclose(X[0], [0.01, 0, 0], atol=1e-15)  # exactly at the corner
    # With P = 1 mm at 10 mm/s it blends, and the motion stays within the limits.
    plan = plan_text("G0 X0 Y0 Z0\nG64 P1\nG1 X10 F600\nG1 Y10\nG1 X0 Z3\n", LIMITS)
    assert len(plan.pieces) == 1
    _check_motion(plan, n=100_001)


def test_g61_and_default_keep_the_shipped_programs_identical():
    for name in ("spider4_fig7.ngc", "delta_demo.ngc"):
        text = program_path(name).read_text()
        a = load_gcode(program_path(name), LIMITS)
        b = plan_text(text.replace("G17 G94", "G17 G94 G61"), LIMITS)
        t = np.linspace(0, a.duration, 2000)
        assert a.duration == b.duration
        for x, y in zip(a.sample_many(t), b.sample_many(t), strict=True):
            np.testing.assert_array_equal(x, y)


def test_ten_thousand_line_g64_program_plans():
    rng = np.random.default_rng(1)
    ang = np.cumsum(rng.uniform(-0.2, 0.2, 10_000))
    pts = np.cumsum(np.column_stack([np.cos(ang), np.sin(ang)]) * 1.3, axis=0)
    # Q0: blending only (LinuxCNC merges nearly collinear points within Q = P otherwise).
    text = "G64 P0.01 Q0\nG0 X0 Y0 Z0\nF6000\n" + "".join(f"G1 X{x:.4f} Y{y:.4f}\n"
                                                         for x, y in pts)
    plan = plan_text(text, LIMITS)
    stats = plan.program_stats()
    assert stats["blocks"] == 10_000
    g61 = plan_text(text.replace("G64 P0.01 Q0", "G61"), LIMITS).program_stats()
    # Most corners blended (the sharpest stop): well under the stop-at-every-corner time.
    assert stats["duration_s"] < 0.8 * g61["duration_s"]
    assert stats["pieces"] < 0.5 * g61["pieces"]
    _, _, Xdd, _ = plan.sample_many(np.linspace(0, plan.duration, 20_001))
    assert np.linalg.norm(Xdd, axis=1).max() <= LIMITS.accel * (1 + 1e-9)


# -- 5. the checker ------------------------------------------------------------------------------

def test_cli_gcode_reports_and_exits_2_on_errors(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["gcode", "cam_features.ngc", "--json", str(out), "--plot",
                 str(tmp_path / "p.png")]) == 0
    rep = json.loads(out.read_text())
    assert rep["plans"] and rep["blocks"] == 7 and rep["unsupported"] == []
    assert rep["duration_s"] >= rep["length_over_feed_s"]
    assert (tmp_path / "p.png").stat().st_size > 1000
    bad = tmp_path / "bad.ngc"
    bad.write_text("G0 X0\nG85 X1 Z-1\nG55 G0 X1\n")  # G85: a cycle still refused
    capsys.readouterr()
    assert main(["gcode", str(bad), "--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2:1: unsupported: canned cycles" in err
    assert not json.loads(out.read_text())["plans"]
    good = tmp_path / "g55.ngc"
    good.write_text("G0 X0\nG55 G0 X1\n")
    assert main(["gcode", str(good), "--work-offset", "G55=0,0,-450"]) == 0
    assert "2 blocks" not in capsys.readouterr().out  # 1 block: the first G0 sets the start
