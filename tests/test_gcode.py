"""G-code: interpretation, errors naming file/line/column/text, feed planning properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from pkm_pin.exceptions import GCodeError, ParameterError, UnknownNameError
from pkm_pin.reference.gcode import (
    MachineLimits,
    check_workspace,
    load_gcode,
    parse_program,
    plan_program,
    program_path,
)
from pkm_pin.reference.motion import G0
from pkm_pin.reference.paths import Arc, Line, Spiral
from pkm_pin.reference.trajectory import Plan
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0)


def _plan(text, limits=LIMITS):
    return plan_program(parse_program(text, "t.ngc"), limits)


def test_lines_arcs_planes_units_and_modes():
    blocks = parse_program("G21 G90 G17\nG0 X0 Y0 Z0\nG1 X10 F600\nG3 X10 Y0 I0 J5\n"
                           "G2 X20 Y0 R5\nG91 G1 Z2\nG20 G90 G1 X1\nG18 G3 X1.2 Z0.0787402 I0.1"
                           " K0\nM2\nG1 X99\n", "t.ngc")
    kinds = [type(b.segment).__name__ for b in blocks]
    # The last arc's end is ~1 µm off its circle (0.0787402 in): within the tolerance, a spiral
    # that ends at the programmed point.
    assert kinds == ["Line", "Arc", "Arc", "Line", "Line", "Spiral"]
    full = blocks[1].segment
    assert isinstance(full, Arc) and full.angle == pytest.approx(2 * np.pi)
    assert full.length == pytest.approx(2 * np.pi * 5e-3, abs=1e-15)
    half = blocks[2].segment
    assert half.angle == pytest.approx(-np.pi) and half.end() == pytest.approx([0.02, 0, 0])
    assert blocks[3].segment.end() == pytest.approx([0.02, 0, 0.002])  # G91 incremental
    assert blocks[4].segment.end() == pytest.approx([0.0254, 0, 0.002])  # G20 inches
    assert blocks[0].feed == pytest.approx(0.01)  # 600 mm/min = 10 mm/s
    # M2 ends the program: the last line is never read.
    assert len(blocks) == 6


def test_r_form_major_and_minor_arcs():
    minor = parse_program("G0 X0 Y0\nG3 X10 Y0 R10 F100\n")[0].segment
    major = parse_program("G0 X0 Y0\nG3 X10 Y0 R-10 F100\n")[0].segment
    assert abs(minor.angle) < np.pi < abs(major.angle)
    assert minor.angle > 0 and major.angle > 0  # both counter-clockwise
    np.testing.assert_allclose(minor.end(), major.end(), atol=1e-15)


@pytest.mark.parametrize(
    ("program", "line", "col", "text", "message"),
    [
        ("G0 X0 Y0\nG1 X1 Q5 F100\n", 2, 7, "Q5", "'Q' is only allowed with G64"),
        ("G0 X0 Y0\nG1 X1 W5 F100\n", 2, 7, "W5", "unknown word"),
        ("G0 X0\nG5.1 X1\n", 2, 1, "G5.1", "unsupported: splines"),
        ("G0 X0\nG12 X1\n", 2, 1, "G12", "unsupported G-code"),
        ("G0 X0\nM200\n", 2, 1, "M200", "unsupported M-code"),  # M100-M199: user events
        # The NGC language (issue 27): its errors are located too.
        ("G0 X0\no100 sub\n", 2, 1, "o100 sub", "subroutine o100 has no 'o100 endsub'"),
        ("G0 X0\nG1 X[1/0] F100\n", 2, 7, "/0] F100", "attempt to divide by zero"),
        ("G0 X0\no<drill> call\n", 2, 1, "o<drill> call", "subroutine o<drill> is not "
         "defined"),
        ("G0 X0\n#0 = 5\n", 2, 1, "#0 = 5", "parameter number out of range: #0"),
        ("G0 X0\nG41 D1\n", 2, 5, "D1", "G41 needs the radius of tool T1: pass a tool table"),
        ("G0 X0\nG85 X1 Z-1 R1\n", 2, 1, "G85", "unsupported: canned cycles"),  # G81: done
        ("G0 X0\nG16\n", 2, 1, "G16", "unsupported: polar coordinates"),
        ("G0 X0\nG1 X1 A90 F100\n", 2, 7, "A90", "unsupported: rotary axis A"),
        ("G0 X0\nG55 G0 X1\n", 2, 1, "G55", "work offset G55 is not given"),
        ("G0 X0\nG43 H1\n", 2, 1, "G43", "unsupported: tool length offset G43 (no tool table"),
        ("G0 X0\nG28\n", 2, 1, "G28", "unsupported: G28 return with no stored position"),
        ("G0 X0\nG4\n", 2, 1, "G4", "G4 needs P"),
        ("G0 X0 Y0\nG2 X10 Y0 F100\n", 2, 4, "X10", "arc with no centre"),
        ("G0 X0 Y0\nG3 X10 Y0 I6 F100\n", 2, 4, "X10", "from the centre"),
        ("G0 X0 Y0\nG3 X10 Y0 R2 F100\n", 2, 11, "R2", "smaller than half the chord"),
        ("G0 X0\nG1 X1 F0\n", 2, 7, "F0", "feed must be > 0"),
        ("G0 X0\nG1 X1 F-5\n", 2, 7, "F-5", "feed must be > 0"),
        ("G0 X0\nG1 X1\n", 2, 4, "X1", "motion with no feed"),
        ("G0 X0\nG1 X1 (oops F100\n", 2, 7, "(oops F100", "unclosed comment"),
        ("G0 X0\nG1 X1 #5\n", 2, 7, "#5", "a parameter setting needs '='"),
        ("G0 X0 Y0\nG3 X0 Y0 R5 F100\n", 2, 10, "R5", "cannot make a full circle"),
    ],
)
def test_errors_name_file_line_column_and_text(program, line, col, text, message):
    with pytest.raises(GCodeError) as err:
        parse_program(program, "prog.ngc")
    e = err.value
    assert (e.file, e.line, e.column, e.text) == ("prog.ngc", line, col, text)
    assert str(e).startswith(f"prog.ngc:{line}:{col}:") and message in str(e)


def test_target_outside_workspace_names_the_line(delta):
    text = "G21 G90\nG0 X0 Y0 Z-460\nG1 X0 Y0 Z-800 F600\n"
    with pytest.raises(GCodeError, match=r"prog\.ngc:3:\d+: target outside the workspace"):
        check_workspace(parse_program(text, "prog.ngc"), delta, "prog.ngc", text)


def test_corner_stops_and_tangent_curvature_join():
    # A line then a tangent arc of different curvature: a stop between (continuous acceleration).
    plan = _plan("G0 X0 Y0\nG1 X10 Y0 F3000\nG3 X10 Y0 I0 J5\n")
    assert len(plan.pieces) == 2
    # Two halves of the same circle: G²-continuous, one chunk, no stop.
    plan = _plan("G0 X0 Y0\nG3 X10 Y0 I5 J0 F3000\nG3 X0 Y0 I-5 J0\n")
    assert len(plan.pieces) == 1
    # Two collinear lines at the same feed: one chunk.
    plan = _plan("G0 X0 Y0\nG1 X10 F3000\nG1 X20\n")
    assert len(plan.pieces) == 1 and plan.length == pytest.approx(0.02, abs=1e-15)


def test_shipped_programs(delta):
    assert delta.setup.programs == ("delta_demo.ngc",)
    plan = load_gcode(program_path("delta_demo.ngc"), MachineLimits.from_setup(delta.setup),
                      robot=delta)
    tr = plan.discretize(1e-3)
    tr.check(delta)  # feasible: reachable, far from singularities, within the motors
    fig7 = load_gcode(program_path("spider4_fig7.ngc"), MachineLimits(2.0, G0, 500.0))
    # P0->P1 200 mm, circles of 100, 200 and 150 mm diameter, P1->P0 200 mm.
    assert fig7.length == pytest.approx(0.4 + np.pi * (0.1 + 0.2 + 0.15), abs=1e-12)
    slow = fig7.discretize(1e-3).peak_speed
    fast = load_gcode(program_path("spider4_fig7.ngc"), MachineLimits(2.0, G0, 500.0),
                      feed_override=6).discretize(1e-3).peak_speed
    assert slow == pytest.approx(2540e-3 / 60) and fast == pytest.approx(15240e-3 / 60)


def test_program_lookup_is_confined_to_the_shipped_folder():
    # Only plain names of the shipped programs/ folder: no path escapes it.
    with pytest.raises(UnknownNameError, match=r"'\.\./\.\./pyproject\.toml'.*delta_demo\.ngc"):
        program_path("../../pyproject.toml")
    with pytest.raises(UnknownNameError, match=r"did you mean 'delta_demo\.ngc'"):
        program_path("delta_dem.ngc")


# -- properties on random valid programs --------------------------------------------------------

@st.composite
def programs(draw):
    """Random G1/G2/G3 programs inside a 60 mm box of the Delta's working plane."""
    rng = np.random.default_rng(draw(st.integers(0, 2**31)))
    pos = np.array([0.0, 0.0, -460.0])
    lines = ["G21 G90 G17", f"G0 X{pos[0]:.3f} Y{pos[1]:.3f} Z{pos[2]:.3f}"]
    for _ in range(draw(st.integers(1, 5))):
        feed = rng.uniform(600, 9000)
        if rng.uniform() < 0.5:
            tgt = np.array([*rng.uniform(-30, 30, 2), rng.uniform(-470, -450)])
            lines.append(f"G1 X{tgt[0]:.3f} Y{tgt[1]:.3f} Z{tgt[2]:.3f} F{feed:.1f}")
            pos = tgt
        else:
            r = rng.uniform(3, 15)
            ang = rng.uniform(0, 2 * np.pi)
            c = pos[:2] + r * np.array([np.cos(ang), np.sin(ang)])
            if np.abs(c).max() > 30:
                continue
            end_ang = ang + np.pi + rng.uniform(-2.5, 2.5)
            end = c + r * np.array([np.cos(end_ang), np.sin(end_ang)])
            off = c - pos[:2]
            g = "G2" if rng.uniform() < 0.5 else "G3"
            lines.append(f"{g} X{end[0]:.6f} Y{end[1]:.6f} I{off[0]:.6f} J{off[1]:.6f} "
                         f"F{feed:.1f}")
            pos = np.array([end[0], end[1], pos[2]])
    lines.append("M2")
    return "\n".join(lines) + "\n"


def _geometric_length(blocks):
    total = 0.0
    for b in blocks:
        seg = b.segment
        if isinstance(seg, Line):
            total += np.linalg.norm(seg.b - seg.a)
        elif isinstance(seg, Spiral):  # ∫ |dp/du| du, r = r0 + (r1 - r0) u, θ = angle u
            dr, A = seg.r1 - seg.r0, seg.angle
            total += quad(lambda u, s=seg, dr=dr, A=A: np.sqrt(((s.r0 + dr * u) * A) ** 2
                                                             + dr**2 + s.rise**2),
                          0.0, 1.0, epsabs=0, epsrel=1e-13)[0]
        else:  # arc: radius x |sweep| (planar here)
            total += seg.radius * abs(seg.angle)
    return total


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=programs())
def test_feed_planning_properties(text):
    blocks = parse_program(text, "rand.ngc")
    if not blocks:
        return
    plan = plan_program(blocks, LIMITS)
    dt = 2e-5
    tr = plan.discretize(dt)
    # Limits respected (sampled; 1e-9 relative for round-off).
    feeds = [b.feed for b in blocks]
    assert tr.peak_speed <= min(LIMITS.speed, max(feeds)) * (1 + 1e-9)
    assert tr.peak_accel <= LIMITS.accel * (1 + 1e-9)
    assert np.linalg.norm(tr.Xddd, axis=1).max() <= LIMITS.jerk * (1 + 1e-9)
    # Continuity of position, velocity and acceleration (increments bounded by the limits).
    assert np.linalg.norm(np.diff(tr.X, axis=0), axis=1).max() <= LIMITS.speed * dt * 1.01
    assert np.linalg.norm(np.diff(tr.Xd, axis=0), axis=1).max() <= LIMITS.accel * dt * 1.01
    assert np.linalg.norm(np.diff(tr.Xdd, axis=0), axis=1).max() <= LIMITS.jerk * dt * 1.01
    # Boundary conditions: start and end at rest, at the programmed points.
    for k in (0, -1):
        assert np.linalg.norm(tr.Xd[k]) < 1e-12 and np.linalg.norm(tr.Xdd[k]) < 1e-9
    np.testing.assert_allclose(tr.X[-1], blocks[-1].segment.end(), atol=1e-9)
    # Planned length = geometric length of the program.
    assert plan.length == pytest.approx(_geometric_length(blocks), rel=1e-12)


def test_cli_gcode_and_its_errors(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["trajectory", "--gcode", "delta_demo.ngc", "--json", str(out)]) == 0
    assert '"feasible": true' in out.read_text()
    bad = tmp_path / "bad.ngc"
    bad.write_text("G0 X0 Y0 Z-460\nG1 X1 F100 W3\n")
    capsys.readouterr()
    assert main(["trajectory", "--gcode", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.ngc:2:12: unknown word 'W'" in err[0]


# -- hostile input: every error is a located GCodeError (or a ParameterError for arguments) -----

NINES = "9" * 400  # overflows a float to inf


def _located(program, line, col, text=None, message="", **kw):
    with pytest.raises(GCodeError) as err:
        _plan_located(program, **kw)
    e = err.value
    assert (e.file, e.line, e.column) == ("prog.ngc", line, col), str(e)
    assert str(e).startswith(f"prog.ngc:{line}:{col}:") and message in str(e)
    if text is not None:
        assert e.text == text
    return e


def _plan_located(program, **kw):
    return plan_program(parse_program(program, "prog.ngc", **kw), LIMITS, file="prog.ngc",
                        text=program)


@pytest.mark.parametrize(
    ("program", "line", "col", "word"),
    [
        (f"G{NINES}\n", 1, 1, f"G{NINES}"),
        (f"G0 X0\nM{NINES}\n", 2, 1, f"M{NINES}"),
        (f"G0 X0\nG1 X{NINES} F100\n", 2, 4, f"X{NINES}"),
        (f"G0 X0\nG1 X1 F{NINES}\n", 2, 7, f"F{NINES}"),
        (f"N{NINES} G0 X0\n", 1, 1, f"N{NINES}"),
        (f"G0 X0 Y0\nG2 X10 Y0 I1{'0' * 400} F100\n", 2, 11, f"I1{'0' * 400}"),
    ],
)
def test_numbers_that_overflow_are_located_errors(program, line, col, word):
    _located(program, line, col, word, "not a finite number")


def test_long_digit_strings_do_not_make_the_lexer_backtrack():
    # Before: '\\d+\\.?\\d*' could split every digit string in n ways, and a line that is not
    # plain words explored all the combinations (exponential). Now one way: an error at once.
    line = " ".join("X" + "9" * 300 for _ in range(8))
    _located(f"G0 X0\nG1 {line} (\n", 2, len(line) + 5, "(", "unclosed comment")


def test_moves_whose_length_overflows_are_located():
    # X = 1e200 mm is finite but its length squared is not: located, not an infinite move.
    big = "1" + "0" * 200
    _located(f"G0 X0\nG1 X{big} F100\n", 2, 4, f"X{big}", "move length out of range")


def test_non_utf8_file_names_the_line_and_column_of_the_bad_byte(tmp_path):
    path = tmp_path / "bin.ngc"
    # In a comment (a latin-1 'é' of a French CAM, say): accepted.
    path.write_bytes(b"G0 X0\n(\xe9bauche \xff)\nG1 X1 F100\n")
    assert load_gcode(path, LIMITS).length == pytest.approx(1e-3, abs=1e-15)
    # Outside a comment: the line and the column of the byte (one byte = one column here).
    path.write_bytes(b"G0 X0\nG1 X1 F100 \xff\n")
    with pytest.raises(GCodeError) as err:
        load_gcode(path, LIMITS)
    e = err.value
    assert (e.file, e.line, e.column, e.text) == (str(path), 2, 12, "ff")
    assert "not UTF-8" in str(e) and "outside a comment" in str(e)


def test_huge_arc_centre_offset_is_located_not_an_infinite_arc():
    # I = 1e200 mm: the radius overflows (before: NaN passed the radius check, infinite length).
    e = _located(f"G0 X0 Y0\nG2 X10 Y0 I1{'0' * 200} F100\n", 2, 4, "X10", "out of range")
    assert "arc" in str(e)
    # 1e150 mm: finite, but round-off (1e131 m) would let any end point pass the radius check.
    _located(f"G0 X0 Y0\nG2 X10 Y0 I1{'0' * 150} F100\n", 2, 4, "X10", "too large")


def test_feeds_too_small_for_the_time_law_are_located():
    # F 1e-321 mm/min is > 0 but 0.0 in m/s (before: parameter 'v_max' = 0.0, no line).
    _located(f"G0 X0\nG1 X1 F0.{'0' * 320}1\n", 2, 7, None, "feed out of range")
    # 1.7e-309 m/s over 1 m: the cruise time overflows (before: an infinite plan).
    _located("G0 X0\nG1 X1000 F0.0001\n", 2, 4, "G1 X1000 F0.0001", "cannot plan the feed",
             feed_override=1e-300)


def test_empty_program_names_the_file(tmp_path):
    path = tmp_path / "empty.ngc"
    path.write_text("")
    with pytest.raises(GCodeError, match=r"empty\.ngc:1:1: the program has no motion"):
        load_gcode(path, LIMITS)
    _located("(only a comment)\nG0 X0\n", 1, 1, "(only a comment)", "no motion")


@pytest.mark.parametrize("name", ["origin", "start"])
@pytest.mark.parametrize("value", [[np.nan, 0, 0], [0, np.inf, 0], [0, 0], "abc"])
def test_origin_and_start_must_be_three_finite_numbers(name, value):
    with pytest.raises(ParameterError) as err:
        parse_program("G0 X0\nG1 X1 F100\n", "prog.ngc", **{name: value})
    assert err.value.key == name


UNICODE_BREAKS = ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"]


@pytest.mark.parametrize("brk", UNICODE_BREAKS)
def test_unicode_line_breaks_are_blanks_and_keep_line_numbers(brk):
    # str.splitlines would make line 2 two lines; a G-code line ends only at \n, \r\n, \r.
    _located(f"G0 X0{brk}\nG1 X1{brk}U5 F100\nG1 X2\n", 2, 7, "U5", "unknown word")
    _located(f"(a{brk}b)\n{brk}G0 X0\nG1 X1 F100\nW1\n", 4, 1, "W1", "unknown word")


def test_cr_and_crlf_end_lines():
    _located("G0 X0\r\nG1 X1 F100\rG1 X2\r\nU5\n", 4, 1, "U5", "unknown word")
    blocks = parse_program("G0 X0\r\nG1 X1 F100\rG1 Y2\r\n")
    assert [b.line for b in blocks] == [2, 3]


def test_plan_errors_are_located_without_source_text():
    with pytest.raises(GCodeError, match=r"^prog\.ngc:1:1: the program has no motion"):
        plan_program([], LIMITS, file="prog.ngc")


# -- the array-based planner and workspace check agree with the object-based ones --------------

def test_lazy_plan_samples_exactly_like_a_plan_of_the_same_pieces():
    text = ("G0 X0 Y0 Z0\nG1 X10 F3000\nG1 X20\nG1 Y5\nG3 X20 Y15 I0 J5\nG3 X20 Y5 I0 J-5\n"
            "G0 X0 Y0\nG2 X10 Y0 R5 F600\nG1 Z3 F1200\n")
    plan = _plan(text)
    ref = Plan.chain([p.chunk for p in plan.pieces], [p.law for p in plan.pieces])
    assert len(plan.pieces) == len(ref.pieces) == 6
    assert plan.pieces[-1].t1 == ref.duration and plan.length == ref.length
    t = np.linspace(-0.05, ref.duration + 0.05, 4001)
    t = np.concatenate([t, [p.t0 for p in ref.pieces], [p.t1 for p in ref.pieces]])
    # Same operations on the same numbers: equal to the last bit, boundaries included.
    for mine, theirs in zip(plan.sample_many(t), ref.sample_many(t), strict=True):
        np.testing.assert_array_equal(mine, theirs)


def _brute_force_check(blocks, robot, text, n=32):
    """The per-point check (one ik per sample): the line of the first unreachable sample."""
    for blk in blocks:
        for s in np.linspace(0.0, blk.segment.length, n):
            try:
                robot.kin.ik(blk.segment.eval(s)[0])
            except Exception:  # any kinematic failure
                return blk.line
    return None


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31), scale=st.floats(0.05, 1.0))
def test_vectorised_workspace_check_finds_the_first_unreachable_line(delta, seed, scale):
    rng = np.random.default_rng(seed)
    pts = np.column_stack([rng.uniform(-400, 400, (12, 2)) * scale,
                           -460 + rng.uniform(-350, 350, 12) * scale])
    text = "G21 G90\n" + "".join(f"G1 X{x:.3f} Y{y:.3f} Z{z:.3f} F3000\n" for x, y, z in pts)
    blocks = parse_program(text, "w.ngc")
    expected = _brute_force_check(blocks, delta, text)
    if expected is None:
        check_workspace(blocks, delta, "w.ngc", text)
    else:
        with pytest.raises(GCodeError) as err:
            check_workspace(blocks, delta, "w.ngc", text)
        assert err.value.line == expected and err.value.column == 4  # the X word
