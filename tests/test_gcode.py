"""G-code: interpretation, errors naming file/line/column/text, feed planning properties."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import GCodeError, UnknownNameError
from pkm_pin.reference.gcode import (
    MachineLimits,
    check_workspace,
    load_gcode,
    parse_program,
    plan_program,
    program_path,
)
from pkm_pin.reference.motion import G0
from pkm_pin.reference.paths import Arc, Line
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0)


def _plan(text, limits=LIMITS):
    return plan_program(parse_program(text, "t.ngc"), limits)


def test_lines_arcs_planes_units_and_modes():
    blocks = parse_program("G21 G90 G17\nG0 X0 Y0 Z0\nG1 X10 F600\nG3 X10 Y0 I0 J5\n"
                           "G2 X20 Y0 R5\nG91 G1 Z2\nG20 G90 G1 X1\nG18 G3 X1.2 Z0.0787402 I0.1"
                           " K0\nM2\nG1 X99\n", "t.ngc")
    kinds = [type(b.segment).__name__ for b in blocks]
    assert kinds == ["Line", "Arc", "Arc", "Line", "Line", "Arc"]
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
        ("G0 X0 Y0\nG1 X1 Q5 F100\n", 2, 7, "Q5", "unknown word"),
        ("G0 X0\nG4 P1\n", 2, 1, "G4", "unsupported G-code"),
        ("G0 X0\nM3\n", 2, 1, "M3", "unsupported M-code"),
        ("G0 X0 Y0\nG2 X10 Y0 F100\n", 2, 4, "X10", "arc with no centre"),
        ("G0 X0 Y0\nG3 X10 Y0 I6 F100\n", 2, 4, "X10", "from the centre"),
        ("G0 X0 Y0\nG3 X10 Y0 R2 F100\n", 2, 11, "R2", "smaller than half the chord"),
        ("G0 X0\nG1 X1 F0\n", 2, 7, "F0", "feed must be > 0"),
        ("G0 X0\nG1 X1 F-5\n", 2, 7, "F-5", "feed must be > 0"),
        ("G0 X0\nG1 X1\n", 2, 4, "X1", "motion with no feed"),
        ("G0 X0\nG1 X1 (oops F100\n", 2, 7, "(oops F100", "unclosed comment"),
        ("G0 X0\nG1 X1 #5\n", 2, 7, "#5", "not a G-code word"),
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
