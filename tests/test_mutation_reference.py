"""Behaviour tests of pkm_pin.reference written against the survivors of a mutation run
(tools/mutation.sh reference, docs/mutation.md): each asserts a property of the motion or the
path that a one-line bug would break."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError, KinematicsError, ParameterError
from pkm_pin.models.kinematics import SINGULAR_TOL
from pkm_pin.reference.gcode import (
    _LAW_FIELDS,
    MachineLimits,
    _double_s_many,
    _reach_failures,
    check_workspace,
    load_gcode,
    parse_program,
    plan_chunk,
    plan_text,
    program_path,
    scan_unsupported,
)
from pkm_pin.reference.motion import S_ACC_PEAK, S_VEL_PEAK, PointToPointCycle, _s
from pkm_pin.reference.paths import ClothoidBlend

#: The feed planner's limits most tests plan with: 1 m/s, 2 G, 2000 m/s³; and 20 m/s² (the figures
#: quoted by the session-4 tests are for this one).
LIMITS_2G = MachineLimits(1.0, 19.62, 2000.0)
LIMITS = MachineLimits(1.0, 20.0, 2000.0)

POINTS = np.array([[0.0, 0.0, -0.40], [0.10, 0.0, -0.40], [0.10, 0.05, -0.45]])


def test_rest_to_rest_polynomial_and_its_peaks():
    """s(τ) = 35τ⁴ - 84τ⁵ + 70τ⁶ - 20τ⁷: 0 → 1 with s', s'' zero at both ends, s' and s''
    the derivatives of s, and the module's peaks where the calculus puts them."""
    tau = np.linspace(0.0, 1.0, 2001)
    s, sd, sdd = _s(tau)
    assert s[0] == 0.0 and s[-1] == pytest.approx(1.0, abs=1e-15)
    assert sd[0] == sd[-1] == 0.0 and sdd[0] == 0.0 and abs(sdd[-1]) < 1e-12
    h = tau[1] - tau[0]
    # Central differences of a degree-7 polynomial at h = 5e-4: truncation ~ h² |s'''| ~ 1e-5.
    np.testing.assert_allclose(np.gradient(s, h)[1:-1], sd[1:-1], atol=1e-5)
    np.testing.assert_allclose(np.gradient(sd, h)[1:-1], sdd[1:-1], atol=1e-4)
    # Peaks: s'(1/2) = 140/64 and s''(1/2 - √5/10) = 420·0.04·√5/5 (exact, round-off only).
    assert _s(np.array(0.5))[1] == pytest.approx(S_VEL_PEAK, rel=1e-15)
    assert _s(np.array(0.5 - np.sqrt(5.0) / 10.0))[2] == pytest.approx(S_ACC_PEAK, rel=1e-14)
    assert sd.max() == pytest.approx(S_VEL_PEAK, rel=1e-9)
    assert sdd.max() == pytest.approx(S_ACC_PEAK, rel=1e-5)  # grid maximum, 5e-4 from the peak
    assert sdd.min() == pytest.approx(-S_ACC_PEAK, rel=1e-5)  # odd about τ = 1/2


def test_point_to_point_cycle_timing_rest_and_peaks():
    accel, dwell = 20.0, 0.05
    cyc = PointToPointCycle(POINTS, accel, dwell)
    lengths = np.linalg.norm(np.roll(POINTS, -1, axis=0) - POINTS, axis=1)
    durations = np.sqrt(S_ACC_PEAK * lengths / accel)  # peak |Ẍ| = L s''max / T² = accel
    assert cyc.period == pytest.approx(durations.sum() + 3 * dwell, rel=1e-15)
    assert cyc.peak_speed == pytest.approx(np.max(S_VEL_PEAK * lengths / durations), rel=1e-15)
    t = np.linspace(0.0, cyc.period, 20001, endpoint=False)
    _, Xd, Xdd = (np.array(a) for a in zip(*(cyc.sample(ti) for ti in t), strict=True))
    # Sampled peaks: within the grid's resolution (period / 2e4 ~ 2e-5 s) of the exact ones.
    assert np.linalg.norm(Xdd, axis=1).max() == pytest.approx(accel, rel=1e-4)
    assert np.linalg.norm(Xd, axis=1).max() == pytest.approx(cyc.peak_speed, rel=1e-6)
    # Each move starts at rest on its waypoint and the dwell holds it at the next one.
    t0 = np.concatenate([[0.0], np.cumsum(durations + dwell)[:-1]])
    for k in range(3):
        x, xd, xdd = cyc.sample(t0[k])
        np.testing.assert_allclose(x, POINTS[k], atol=1e-15)
        assert np.abs(xd).max() == 0.0 and np.abs(xdd).max() == 0.0
        x, xd, _ = cyc.sample(t0[k] + durations[k] + 0.5 * dwell)  # in the dwell
        np.testing.assert_allclose(x, POINTS[(k + 1) % 3], atol=1e-15)
        assert np.abs(xd).max() == 0.0
        mid = cyc.sample(t0[k] + 0.5 * durations[k])[0]  # s(1/2) = 1/2: the move's midpoint
        np.testing.assert_allclose(mid, 0.5 * (POINTS[k] + POINTS[(k + 1) % 3]), atol=1e-15)
    # Periodic: one period later, the same state (round-off in t % period only).
    for ti in (0.013, 0.2, 0.31):
        for a, b in zip(cyc.sample(ti), cyc.sample(ti + 3 * cyc.period), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-9)
    # Straight moves: the velocity stays along the chord.
    k = 1
    chord = (POINTS[2] - POINTS[1]) / lengths[1]
    xd = cyc.sample(t0[k] + 0.3 * durations[k])[1]
    np.testing.assert_allclose(np.cross(xd, chord), 0.0, atol=1e-15)


def test_point_to_point_cycle_without_dwell_is_back_to_back():
    cyc = PointToPointCycle(POINTS[:2], 10.0)
    T = np.sqrt(S_ACC_PEAK * 0.1 / 10.0)
    assert cyc.period == pytest.approx(2 * T, rel=1e-15)
    np.testing.assert_allclose(cyc.sample(T)[0], POINTS[1], atol=1e-15)  # turned back at once
    assert cyc.sample(1.5 * T)[1][0] < 0  # on the way back


@pytest.mark.parametrize("kwargs, key, allowed", [
    ({"points": POINTS[:1]}, "points", "needs at least 2 waypoints of 3 coords"),
    ({"points": POINTS[:, :2]}, "points", "needs at least 2 waypoints of 3 coords"),
    ({"points": POINTS[0]}, "points", "needs at least 2 waypoints of 3 coords"),
    ({"points": POINTS[[0, 0, 1]]}, "points", "consecutive waypoints must differ"),
    ({"accel": 0.0}, "accel", "must be > 0 [m/s²]"),
    ({"accel": float("nan")}, "accel", "must be > 0 [m/s²]"),
    ({"dwell": -0.1}, "dwell", "must be >= 0 [s]"),
    ({"dwell": float("nan")}, "dwell", "must be >= 0 [s]")])
def test_point_to_point_cycle_refuses_bad_input(kwargs, key, allowed):
    args = {"points": POINTS, "accel": 10.0, "dwell": 0.0, **kwargs}
    with pytest.raises(ParameterError) as err:
        PointToPointCycle(**args)
    assert (err.value.key, err.value.allowed) == (key, allowed)
    value = args[key]
    expected = np.asarray(value, dtype=float).tolist() if key == "points" else value
    assert err.value.value == expected or (value != value and err.value.value != err.value.value)


def test_point_to_point_cycle_takes_lists_and_small_accelerations():
    cyc = PointToPointCycle([[0, 0, -1], [1, 0, -1]], 0.5)  # ints, 0.5 m/s²: both fine
    assert cyc.points.dtype == float
    np.testing.assert_array_equal(cyc.points, [[0.0, 0.0, -1.0], [1.0, 0.0, -1.0]])
    assert cyc.period == pytest.approx(2 * np.sqrt(S_ACC_PEAK * 1.0 / 0.5), rel=1e-15)


def test_clothoid_blend_tangent_curvature_and_deviation():
    """The blend's tangent is the unit derivative of its point, its curvature vector the
    derivative of the tangent, and deviation() the midpoint's distance to the corner."""
    u1 = np.array([1.0, 0.0, 0.0])
    u2 = np.array([np.cos(1.2), np.sin(1.2), 0.0])  # a 1.2 rad corner
    blend = ClothoidBlend(np.array([0.1, 0.2, -0.4]), u1, u2, delta=1.2, ell=0.01)
    h = 1e-6
    for s in (0.002, 0.007, 0.013):
        p = lambda x: blend.eval(x)[0]  # noqa: E731
        t = blend.tangent(s)
        assert np.linalg.norm(t) == pytest.approx(1.0, abs=1e-12)
        # Central differences at h = 1e-6 m: truncation h² |p'''| ~ 1e-8, round-off 1e-16/h.
        np.testing.assert_allclose((p(s + h) - p(s - h)) / (2 * h), t, atol=1e-7)
        np.testing.assert_allclose((blend.tangent(s + h) - blend.tangent(s - h)) / (2 * h),
                                   blend.curvature_vector(s), atol=1e-4)
    mid = blend.eval(blend.length / 2)[0]
    assert np.linalg.norm(mid - blend.corner) == pytest.approx(blend.deviation(), rel=1e-12)
    # G² with the lines: it leaves the first line at corner - T u1 along u1, straight.
    np.testing.assert_allclose(blend.start(), blend.corner - blend.tangent_length() * u1,
                               atol=1e-15)
    np.testing.assert_allclose(blend.end(), blend.corner + blend.tangent_length() * u2,
                               atol=1e-12)
    np.testing.assert_allclose(blend.tangent(0.0), u1, atol=1e-15)
    np.testing.assert_allclose(blend.curvature_vector(0.0), 0.0, atol=1e-12)


# -- G-code: the vectorised workspace pre-check, error locations, the checker ------------------

def _ik_verdict(kin, X):
    """(fails, serial measure) of ik at X: the reference the pre-check must agree with."""
    try:
        q = kin.ik(X)
    except KinematicsError:
        return True, 0.0
    return False, kin.singularity_measures(q, X).serial


def test_reach_precheck_flags_the_points_ik_refuses_and_only_those_near_the_boundary(delta):
    """gcode._reach_failures flags every point where ik fails and, among those ik takes, only
    the ones within twice the serial tolerance (its documented margin). The points straddle
    the reach boundary along rays, from 1e-14 m to 10 mm on both sides, and fill a box that
    holds unreachable points: a wrong closure equation or margin flags reachable points or
    misses unreachable ones."""
    kin = delta.kin
    centre = np.array([0.0, 0.0, -0.45])
    pts = []
    for d in np.array([[0, 0, -1.0], [1.0, 0, 0], [0.3, -0.8, -0.5], [-0.6, 0.2, 0.7]]):
        d = d / np.linalg.norm(d)
        lo, hi = 0.0, 2.0  # centre + t d: reachable at lo, not at hi
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if not _ik_verdict(kin, centre + mid * d)[0] else (lo, mid)
        for off in np.concatenate([-np.logspace(-14, -2, 40), np.logspace(-14, -2, 40)]):
            pts.append(centre + (lo + off) * d)
    rng = np.random.default_rng(5)
    pts += list(rng.uniform([-0.6, -0.6, -1.2], [0.6, 0.6, 0.2], (300, 3)))
    X = np.array(pts)
    flagged = _reach_failures(kin, X)
    verdicts = [_ik_verdict(kin, x) for x in X]
    fails = np.array([v[0] for v in verdicts])
    serial = np.array([v[1] for v in verdicts])
    assert np.all(flagged[fails])  # sound: nothing ik refuses gets through
    # Tight: ik takes it and its serial measure is clear of the 2 x tolerance margin (a 1 %
    # band for the round-off of the two formulas, ~1e-16 K² against a margin of 4e-12 K²).
    clear = ~fails & (serial > 2.0 * SINGULAR_TOL * 1.01)
    assert not np.any(flagged[clear])
    # The test has teeth: reachable points close to the boundary, and unreachable ones.
    assert np.sum(clear & (serial < 1e-2)) >= 20 and np.sum(fails) >= 100


def test_workspace_check_samples_n_points_per_block(delta):
    """A straight move whose ends are reachable but whose middle is not: found with the
    default 32 samples per block, missed with only the two ends (n = 2)."""
    # A chord 200 mm below the base: both ends reachable, its middle too close to the base.
    text = "G21 G90\nG0 X-380 Y0 Z-200\nG1 X380 Y0 Z-200 F600\n"
    blocks = parse_program(text, "w.ngc")
    assert not _ik_verdict(delta.kin, np.array([-0.38, 0.0, -0.2]))[0]
    assert not _ik_verdict(delta.kin, np.array([0.38, 0.0, -0.2]))[0]
    assert _ik_verdict(delta.kin, np.array([0.0, 0.0, -0.2]))[0]
    check_workspace(blocks, delta, "w.ngc", text, n=2)  # the ends alone pass
    with pytest.raises(GCodeError) as err:
        check_workspace(blocks, delta, "w.ngc", text)
    assert (err.value.line, err.value.column) == (3, 4)  # the X word of line 3


def test_workspace_error_is_located_at_the_first_coordinate_word(delta):
    """The error of an unreachable block names its line and the column of its first axis word
    (not of its first word); without the program's text, the block's number, column 1."""
    text = "G21 G90\nG0 X0 Y0 Z-460\nG1 F600 Z-900\n"
    blocks = parse_program(text, "w.ngc")
    with pytest.raises(GCodeError) as err:
        check_workspace(blocks, delta, "w.ngc", text)
    assert (err.value.line, err.value.column, err.value.text) == (3, 9, "G1 F600 Z-900")
    with pytest.raises(GCodeError) as err:
        check_workspace(blocks, delta, "w.ngc", "")
    assert (err.value.line, err.value.column, err.value.text) == (3, 1, f"block {len(blocks)}")


def test_scan_reports_m_codes_o_words_and_rotary_axes_once_each_and_skips_percent_lines():
    """A byte-order mark and '%' tape lines (even indented) are skipped, and the lines after
    them still scanned; an unsupported M-code is named once (M98 then m99: one feature), at its
    first word; a fractional M-code is not an M-code number; an O-word reports its whole
    line; a rotary axis its word."""
    text = "\ufeff%\nG0 X0\n  % a comment line\nM98 P100\nO200 call\nM3.5\nG1 X1 F100\nG1 A3\nm99\n"
    found = [(u["feature"], u["line"], u["column"], u["text"], u["where"])
             for u in scan_unsupported(text, "s.ngc")]
    assert found == [
        ("subprogram calls M98/M99", 4, 1, "M98", "s.ngc:4:1"),
        ("rotary axis A (axes: X, Y, Z only)", 8, 4, "A3", "s.ngc:8:4")]  # O200: NGC (issue 27)
    # The byte-order mark is not a column: M98 right after it is at column 1.
    assert scan_unsupported("\ufeffM98 P1\n", "b.ngc")[0]["where"] == "b.ngc:1:1"
    # An NGC expression, parameter or O-word is supported (issue 27): not reported.
    assert scan_unsupported("G0 X0\nG1 X[1+2]\n#1=2\no1 if [1]\n", "e.ngc") == []


@pytest.mark.parametrize("text, message", [
    ("G59.1\nG1 X1 F100\n", "p.ngc:1:1: work offset G59.1 is not given (pass work_offsets): "
                            "'G59.1'"),
    ("G59\nG1 X1 F100\n", "p.ngc:1:1: work offset G59 is not given (pass work_offsets): 'G59'"),
    ("G30\n", "p.ngc:1:1: unsupported: G30 return with no stored position (pass "
              "g30_position): 'G30'")])
def test_gcode_names_in_messages(text, message):
    """G-codes are named as written: G59, G59.1 (the code x 10 back to its decimal form)."""
    with pytest.raises(GCodeError) as err:
        parse_program(text, "p.ngc")
    assert str(err.value) == message


def test_unknown_shipped_program_lists_the_known_ones():
    from pkm_pin.exceptions import UnknownNameError

    with pytest.raises(UnknownNameError) as err:
        program_path("no-such-program")
    text = str(err.value)
    assert text.startswith("unknown shipped G-code program 'no-such-program'; known: ")
    assert text.endswith("; give a path to use another file")


# -- the jerk-limited time law (timelaw.DoubleS) -----------------------------------------------

#: (length, v_max, a_max, j_max) of each regime of the double-S law.
DOUBLE_S_CASES = {
    "cruise, a_max reached": (0.5, 1.0, 10.0, 200.0),      # v j >= a²
    "cruise, a_max not reached": (0.5, 1.0, 10.0, 50.0),   # v j < a²: T_j = √(v/j)
    "no cruise, a_max reached": (0.05, 2.0, 10.0, 500.0),
    "no cruise, a_max not reached": (0.002, 2.0, 10.0, 500.0),
}


@pytest.mark.parametrize("case", DOUBLE_S_CASES)
def test_double_s_is_rest_to_rest_within_its_limits_and_continuous(case):
    from pkm_pin.reference.timelaw import DoubleS

    L, v, a, j = DOUBLE_S_CASES[case]
    law = DoubleS.plan(L, v, a, j)
    T = law.duration
    assert T == pytest.approx(2 * law.T_a + law.T_v, rel=1e-15)
    t = np.linspace(0.0, T, 200_001)
    s, sd, sdd, sddd = law.sample(t)
    # Rest to rest, from 0 to L.
    assert s[0] == 0.0 and s[-1] == pytest.approx(L, rel=1e-12)
    assert abs(sd[0]) < 1e-15 and abs(sd[-1]) < 1e-12 and abs(sdd[0]) < 1e-15
    # Within the limits (round-off 1e-12 relative), and reaching the peaks it reports.
    assert sd.max() <= v * (1 + 1e-12) and np.abs(sdd).max() <= a * (1 + 1e-12)
    assert np.abs(sddd).max() <= j * (1 + 1e-12) and sd.min() >= -1e-12
    dt = t[1] - t[0]  # a peak may fall between samples: within one step of its derivative
    assert law.v_peak - a * dt <= sd.max() <= law.v_peak * (1 + 1e-12)
    assert law.a_peak - j * dt <= np.abs(sdd).max() <= law.a_peak * (1 + 1e-12)
    assert set(np.unique(np.round(sddd / j, 12))) <= {-1.0, 0.0, 1.0}  # bang-zero-bang jerk
    # Each derivative is the derivative of the one before (central differences on the grid,
    # dt = T/2e5: errors ~dt² |next derivative| and a jump of the jerk across a sample).
    np.testing.assert_allclose(np.gradient(s, dt)[1:-1], sd[1:-1], atol=1e-6 * v)
    np.testing.assert_allclose(np.gradient(sd, dt)[1:-1], sdd[1:-1], atol=1e-3 * a)
    # Continuity of s, ṡ, s̈: no jump larger than one step of the next derivative.
    assert np.abs(np.diff(sdd)).max() <= j * dt * (1 + 1e-9)
    assert np.abs(np.diff(sd)).max() <= a * dt * (1 + 1e-9)
    # Symmetric: the deceleration mirrors the acceleration.
    np.testing.assert_allclose(sd, sd[::-1], atol=1e-9 * v)
    # Outside [0, T] the law holds its ends.
    s_out, sd_out, *_ = law.sample(np.array([-1.0, T + 1.0]))
    assert s_out.tolist() == [0.0, pytest.approx(L, rel=1e-12)] and np.all(sd_out == 0.0)


def test_double_s_durations_are_the_closed_forms():
    """Minimum time: with a cruise, T = L/v + v/a + a/j (when v j >= a²) or L/v + 2√(v/j);
    without one (a_max reached), T_a = T_j/2 + √(T_j²/4 + L/a); with neither, T = 4 (L/(2j))^⅓."""
    from pkm_pin.reference.timelaw import DoubleS

    L, v, a, j = DOUBLE_S_CASES["cruise, a_max reached"]
    assert DoubleS.plan(L, v, a, j).duration == pytest.approx(L / v + v / a + a / j, rel=1e-14)
    L, v, a, j = DOUBLE_S_CASES["cruise, a_max not reached"]
    law = DoubleS.plan(L, v, a, j)
    assert law.duration == pytest.approx(L / v + 2 * np.sqrt(v / j), rel=1e-14)
    assert law.a_peak == pytest.approx(np.sqrt(v * j), rel=1e-14) and law.v_peak == v
    L, v, a, j = DOUBLE_S_CASES["no cruise, a_max reached"]
    law = DoubleS.plan(L, v, a, j)
    Tj = a / j
    assert law.T_v == 0.0 and law.a_peak == pytest.approx(a, rel=1e-14)
    assert law.T_a == pytest.approx(Tj / 2 + np.sqrt(Tj**2 / 4 + L / a), rel=1e-14)
    assert law.v_peak < v
    L, v, a, j = DOUBLE_S_CASES["no cruise, a_max not reached"]
    law = DoubleS.plan(L, v, a, j)
    assert law.duration == pytest.approx(4 * (L / (2 * j)) ** (1 / 3), rel=1e-14)
    assert law.a_peak < a and law.v_peak < v


@pytest.mark.parametrize("name", ["length", "v_max", "a_max", "j_max"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_double_s_refuses_bad_limits(name, bad):
    from pkm_pin.reference.timelaw import DoubleS

    args = {"length": 0.1, "v_max": 1.0, "a_max": 10.0, "j_max": 100.0, name: bad}
    with pytest.raises(ParameterError) as err:
        DoubleS.plan(**args)
    assert err.value.key == name and err.value.allowed == "must be a finite number > 0"


# -- the references' input checks --------------------------------------------------------------

E1, E2, ORIGIN = np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.zeros(3)


@pytest.mark.parametrize("make, key, allowed", [
    (lambda P: P.Line(ORIGIN, ORIGIN), "line", "zero length"),
    (lambda P: P.Arc(ORIGIN, 0.0, E1, E2, 1.0), "arc", "needs radius > 0 and a sweep"),
    (lambda P: P.Arc(ORIGIN, 0.1, E1, E2, 0.0), "arc", "needs radius > 0 and a sweep"),
    (lambda P: P.SemiEllipse(ORIGIN, E1, 0.0, E2), "semi_ellipse", "needs distinct ends and height > 0"),
    (lambda P: P.SemiEllipse(ORIGIN, ORIGIN, 0.1, E2), "semi_ellipse", "needs distinct ends and height > 0"),
    (lambda P: P.Spiral(ORIGIN, 0.0, 0.1, E1, E2, 1.0), "spiral", "needs radii > 0 and a sweep"),
    (lambda P: P.Spiral(ORIGIN, 0.1, -0.1, E1, E2, 1.0), "spiral", "needs radii > 0 and a sweep"),
    (lambda P: P.Spiral(ORIGIN, 0.1, 0.2, E1, E2, 0.0), "spiral", "needs radii > 0 and a sweep"),
    (lambda P: P.ClothoidBlend(ORIGIN, E1, E2, 0.0, 0.01), "clothoid blend",
     "needs 0 < delta < pi and ell > 0"),
    (lambda P: P.ClothoidBlend(ORIGIN, E1, -E1, np.pi, 0.01), "clothoid blend",
     "needs 0 < delta < pi and ell > 0"),
    (lambda P: P.ClothoidBlend(ORIGIN, E1, E2, 1.0, 0.0), "clothoid blend",
     "needs 0 < delta < pi and ell > 0")])
def test_degenerate_segments_are_refused(make, key, allowed):
    from pkm_pin.reference import paths

    with pytest.raises(ParameterError) as err:
        make(paths)
    assert (err.value.key, err.value.allowed) == (key, allowed)


def test_trajectory_inputs_are_checked_with_their_units(delta):
    from pkm_pin.reference.paths import Chunk, Line
    from pkm_pin.reference.trajectory import adept_cycle, pick_and_place, plan_moves

    plan = pick_and_place(2.5, 1.5, delta.setup)
    for period in (0.0, -1e-3, float("nan"), True, "1e-3"):
        with pytest.raises(ParameterError) as err:
            plan.discretize(period)
        assert (err.value.key, err.value.allowed) == ("period", "must be a finite number > 0 [s]")
    for n in (0, 1.0, True):
        with pytest.raises(ParameterError) as err:
            plan.discretize(1e-3, n_cycles=n)
        assert (err.value.key, err.value.allowed) == ("n_cycles", "must be an integer >= 1")
    with pytest.raises(ParameterError) as err:  # 1e9 samples: over the memory budget
        plan.discretize(1e-9)
    assert err.value.key == "period" and "GiB, over the budget" in err.value.allowed
    chunk = [Chunk([Line(ORIGIN, np.array([0.1, 0, 0]))])]
    for kwargs, key, allowed in (({"speed": 0.0}, "speed", "must be a finite number > 0 [m/s]"),
                                 ({"accel": float("inf")}, "accel",
                                  "must be a finite number > 0 [m/s²]"),
                                 ({"dwell": -0.1}, "dwell", "must be >= 0 [s]")):
        with pytest.raises(ParameterError) as err:
            plan_moves(chunk, **{"speed": 1.0, "accel": 10.0, **kwargs})
        assert (err.value.key, err.value.allowed) == (key, allowed)
    import pkm_pin

    spider = pkm_pin.load_robot("spider4").setup  # G-code scenarios only
    with pytest.raises(ParameterError, match=r"robot 'spider4' has no \[pick_and_place\] cycle"):
        pick_and_place(2.5, 1.5, spider)
    with pytest.raises(ParameterError, match=r"robot 'spider4' has no \[adept\] cycle"):
        adept_cycle(2.5, 1.5, spider)


def test_retiming_model_choice_is_checked(delta):
    import pkm_pin
    from pkm_pin.reference.retiming import inverse_dynamics_of
    from pkm_pin.robot import setup_friction

    assert inverse_dynamics_of(delta, "simplified") == delta.simplified.inverse_dynamics
    assert inverse_dynamics_of(delta, "plant") == delta.plant.inverse_dynamics
    with pytest.raises(ParameterError) as err:
        inverse_dynamics_of(delta, "rnea")
    assert (err.value.key, err.value.allowed) == ("model", "allowed: 'simplified', 'plant'")
    rough = pkm_pin.load_robot("delta", friction=setup_friction(delta.setup))
    with pytest.raises(ParameterError, match="without friction") as err:
        inverse_dynamics_of(rough, "plant")
    assert (err.value.key, err.value.value) == ("model", "plant")


def test_trajectory_head_keeps_the_first_samples(delta):
    from pkm_pin.reference.trajectory import pick_and_place

    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3, delta)
    h = tr.head(7)
    for name in ("t", "X", "Xd", "Xdd", "Xddd", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(h, name), getattr(tr, name)[:7])
    assert h.spec == tr.spec and h.spec is not tr.spec and h.plan is tr.plan
    cart = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3)  # no joint space yet
    assert cart.head(3).q is None
    assert len(tr.head(2).t) == 2  # the shortest run
    for n in (1, 2.0, True):
        with pytest.raises(ParameterError) as err:
            tr.head(n)
        assert (err.value.key, err.value.value, err.value.allowed) == (
            "n", n, "must be an integer >= 2 (samples)")


def test_blended_chunk_max_curvature_bounds_the_sampled_curvature():
    """A G64 chunk's max_curvature() is the largest curvature along it: the clothoids' peak
    δ/ℓ, which dense sampling of |p_ss| approaches from below."""
    from pkm_pin.reference.gcode import _BlendedChunk

    th = np.linspace(0, np.pi, 25)
    pts = np.column_stack([20 * np.cos(th), 20 * np.sin(th)])
    # A straight lead-in along +y (a collinear junction at Y-5: no blend there, ell = 0), then
    # the half circle as a polyline. Q0: LinuxCNC's naive-CAM merging (Q = P by default) would
    # make the collinear pair one line.
    text = "G21 G90 G64 P0.01 Q0\nG0 X20 Y-10 Z0\nF6000\nG1 X20 Y-5\n" + "".join(
        f"G1 X{x:.4f} Y{y:.4f}\n" for x, y in pts)
    plan = plan_text(text, LIMITS_2G)
    chunks = [p.chunk for p in plan.pieces if isinstance(p.chunk, _BlendedChunk)]
    assert chunks and any(np.any(c._bl.ell[c._k0 + 1:c._k1] == 0) for c in chunks)
    for chunk in chunks:
        kmax = chunk.max_curvature()
        _, _, pss, _ = chunk.eval_many(np.linspace(0.0, chunk.length, 200_001))
        sampled = np.linalg.norm(pss, axis=1).max()
        # Peak at the clothoids' midpoints: 286.229 1/m, 286.215 sampled (5e-5 relative).
        assert kmax * (1 - 1e-2) <= sampled <= kmax * (1 + 1e-9)
        assert kmax > 1.0 / 0.020  # tighter than the 20 mm circle: the corners are rounded


# -- G-code: settings, feeds, the spiral, summaries --------------------------------------------

@pytest.mark.parametrize("key", ["G60", "53", "inf", "nan", "abc", 54.5])
def test_a_bad_work_offset_key_names_the_allowed_ones(key):
    with pytest.raises(ParameterError) as err:
        parse_program("G0 X0\n", work_offsets={key: [0, 0, 0]})
    assert (err.value.key, err.value.value) == ("work_offsets", key)
    assert err.value.allowed == "keys: G54-G59, G59.1-G59.3 (54, 'G55', ...)"


def test_work_offset_keys_in_every_spelling():
    """54, 'G55', 'g59.2', '  G56 ' name the same systems (their offset moves the program)."""
    for key, code in ((54, "G54"), ("G55", "G55"), ("g59.2", "G59.2"), ("  G56 ", "G56")):
        blocks = parse_program(f"G21 {code}\nG0 X0 Y0 Z0\nG0 X1\n",
                               work_offsets={key: [0.01, 0.0, 0.0]})
        np.testing.assert_allclose(blocks[-1].segment.end(), [0.011, 0.0, 0.0], atol=1e-15)


def test_a_feed_move_before_any_feed_is_located():
    text = "G21 G90\nG0 X0 Y0 Z0\nG1 X10\n"
    with pytest.raises(GCodeError) as err:
        parse_program(text, "nf.ngc")
    e = err.value
    assert (e.file, e.line, e.column, e.text) == ("nf.ngc", 3, 4, "X10")
    assert str(e) == ("nf.ngc:3:4: motion with no feed: program F (units per minute) first: "
                      "'X10'")
    # A rapid needs no feed, and once F is given the modal G1 moves.
    blocks = parse_program("G21 G90\nG0 X0\nG0 X5\nG1 X10 F600\nX20\n", "f.ngc")
    assert [b.rapid for b in blocks] == [True, False, False]
    assert blocks[-1].feed == pytest.approx(600e-3 / 60) and blocks[-1].line == 5


def test_spiral_tangent_curvature_and_clipped_ends():
    from pkm_pin.reference.paths import Spiral

    sp = Spiral(np.array([0.1, 0.0, -0.4]), 0.02, 0.025, E1, E2, 2.5, rise=0.003)
    L = sp.length
    h = 1e-6
    for s in (0.1 * L, 0.5 * L, 0.9 * L):
        p = sp.eval(s)
        assert np.linalg.norm(p[1]) == pytest.approx(1.0, abs=1e-9)  # unit tangent: arc length
        # Central differences at h = 1 µm: truncation ~h²|p'''| ~1e-8, round-off 1e-16/h.
        np.testing.assert_allclose((sp.eval(s + h)[0] - sp.eval(s - h)[0]) / (2 * h), p[1],
                                   atol=1e-7)
        np.testing.assert_allclose((sp.eval(s + h)[1] - sp.eval(s - h)[1]) / (2 * h), p[2],
                                   atol=1e-4)
    # Outside [0, L] the segment holds its ends, which are the programmed points.
    start = np.array([0.12, 0.0, -0.4])
    end = np.array([0.1 + 0.025 * np.cos(2.5), 0.025 * np.sin(2.5), -0.397])
    P = sp.eval_many(np.array([-0.01, 0.0, L, L + 0.01]))[0]
    np.testing.assert_allclose(P[:2], [start, start], atol=1e-15)
    np.testing.assert_allclose(P[2:], [end, end], atol=1e-15)


def test_trajectory_summary_and_its_json(delta, tmp_path):
    import json

    from pkm_pin.reference.motion import G0
    from pkm_pin.reference.trajectory import pick_and_place

    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3)
    s = tr.summary()
    assert s["peak_accel_g"] == pytest.approx(tr.peak_accel / G0, rel=1e-15)
    assert s["peak_accel_g"] == pytest.approx(2.5, rel=1e-3)  # the cycle asked for 2.5 G
    assert s["n_samples"] == len(tr.t) and s["duration_s"] == tr.duration
    path = tr.write_json(tmp_path / "t.json", verdict={"feasible": True})
    text = path.read_text()
    assert text.endswith("}\n") and text.startswith('{\n  "duration_s": ')  # indent 2
    assert json.loads(text) == {**json.loads(json.dumps(s)), "feasibility": {"feasible": True}}


def test_workspace_check_follows_an_arc_not_its_chord(delta):
    """An arc (G3) whose ends and chord are reachable but whose bulge is not: the check samples
    the arc itself (at x = 428 mm the Delta is out of reach at z = -460 mm)."""
    for x in ((380, -100), (380, 0), (380, 100)):  # the chord
        assert not _ik_verdict(delta.kin, np.array([*x, -460]) * 1e-3)[0]
    assert _ik_verdict(delta.kin, np.array([428, 0, -460]) * 1e-3)[0]  # the arc's midpoint
    text = "G21 G90\nG0 X380 Y-100 Z-460\nG3 X380 Y100 I-80 J100 F600\n"
    with pytest.raises(GCodeError) as err:
        check_workspace(parse_program(text, "a.ngc"), delta, "a.ngc", text)
    assert (err.value.line, err.value.column) == (3, 4)
    assert "target outside the workspace at (" in str(err.value)


def test_arc_and_spiral_third_derivative_is_that_of_the_curvature_vector():
    """p_sss = d(p_ss)/ds for the circular arc (r k³ (sin e1 - cos e2)) and the spiral (the
    chain rule through u(s)): against central differences of p_ss."""
    from pkm_pin.reference.paths import Arc, Spiral

    arc = Arc(np.array([0.1, 0.0, -0.4]), 0.02, E1, E2, 2.0, rise=0.004)
    sp = Spiral(np.array([0.1, 0.0, -0.4]), 0.02, 0.025, E1, E2, 2.5, rise=0.003)
    h = 1e-6
    for seg in (arc, sp):
        for f in (0.2, 0.5, 0.8):
            s = f * seg.length
            fd = (seg.eval(s + h)[2] - seg.eval(s - h)[2]) / (2 * h)
            # |p_sss| ~ 1/r² = 2.5e3 1/m²; the difference's round-off ~|p_ss| 1e-16/h ~ 5e-9
            # and truncation h² |p_ssss| ~ 1e-4: 1e-3 absolute is 4e-7 relative.
            np.testing.assert_allclose(fd, seg.eval(s)[3], atol=1e-3)


def test_plans_carry_their_spec(tmp_path):
    """plan_text / load_gcode record what was planned: the file's name (and path), the feed
    override and the machine limits; load_gcode starts from the given start point."""

    lim = LIMITS_2G
    text = "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600\n"
    limits = {"speed_m_s": 1.0, "accel_m_s2": 19.62, "jerk_m_s3": 2000.0}
    plan = plan_text(text, lim, feed_override=0.5)
    assert {k: plan.spec[k] for k in ("name", "feed_override", "limits")} == {
        "name": "<gcode>", "feed_override": 0.5, "limits": limits}
    path = tmp_path / "p.ngc"
    path.write_text(text)
    start = np.array([0.0, 0.0, 0.005])
    plan = load_gcode(path, lim, start=start, feed_override=0.5)
    assert {k: plan.spec[k] for k in ("name", "source", "feed_override", "limits")} == {
        "name": "p.ngc", "source": str(path), "feed_override": 0.5, "limits": limits}
    np.testing.assert_allclose(plan.sample_many(np.array([0.0]))[0][0], start, atol=1e-15)
    with pytest.raises(GCodeError, match=r"^<gcode>:1:1: "):  # the default name in errors
        plan_text("G21\nG1 X1\n", lim)


def test_adept_cycle_has_no_dwell_by_default(delta):
    from pkm_pin.reference.trajectory import adept_cycle

    plan = adept_cycle(2.5, 1.5, delta.setup)
    dwelled = adept_cycle(2.5, 1.5, delta.setup, dwell=0.1)
    # A dwell between consecutive moves: 5 of them in the 6-move cycle.
    assert dwelled.duration == pytest.approx(plan.duration + 5 * 0.1, rel=1e-12)
    assert plan.spec == {"name": "25-305-25", "accel_g": 2.5, "speed_m_s": 1.5}


def test_to_joint_space_names_the_first_unreachable_sample(delta):
    from pkm_pin.exceptions import TrajectoryInfeasible
    from pkm_pin.reference.trajectory import pick_and_place

    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3).head(40)
    tr.X = tr.X.copy()
    tr.X[17] = [0.0, 0.0, -2.0]  # 2 m below the base: out of reach
    tr.X[25] = [0.0, 0.0, -3.0]
    with pytest.raises(TrajectoryInfeasible) as err:
        tr.to_joint_space(delta)
    assert (err.value.t, err.value.quantity) == (pytest.approx(tr.t[17]), "reach")
    assert "leg" in str(err.value)  # the kinematics' own explanation is kept


def test_plan_chain_dwells_and_a_multi_cycle_discretisation(delta):
    """Pieces follow each other a dwell apart (at rest on the waypoint during it), and a
    discretisation over several cycles repeats the first cycle sample for sample."""
    from pkm_pin.reference.trajectory import pick_and_place

    dwell = 0.05
    plan = pick_and_place(2.5, 1.5, delta.setup, dwell=dwell)
    p0, p1 = plan.pieces[0], plan.pieces[1]
    assert p1.t0 == pytest.approx(p0.t0 + p0.law.duration + dwell, rel=1e-15)
    X, Xd, *_ = plan.sample(p0.t0 + p0.law.duration + 0.5 * dwell)
    np.testing.assert_allclose(X, plan.sample(p1.t0)[0], atol=1e-15)
    assert np.abs(Xd).max() == 0.0
    T = plan.pieces[-1].t0 + plan.pieces[-1].law.duration
    one = plan.discretize(1e-3)
    two = plan.discretize(1e-3, n_cycles=2)
    assert two.spec["period_s"] == 1e-3 and two.spec["n_cycles"] == 2
    assert two.spec["cycle_duration_s"] == pytest.approx(T, rel=1e-12)
    k = int(round(T / 1e-3)) + 5  # a sample of the second cycle
    np.testing.assert_allclose(two.X[k], plan.sample(two.t[k] - T)[0], atol=1e-12)
    np.testing.assert_allclose(two.X[: len(one.t) - 1], one.X[:-1], atol=0)


def test_curved_feed_moves_keep_both_the_acceleration_and_the_jerk_limit():
    """On tight arcs the planner's law must satisfy |Ẍ| <= a and |X⃛| <= j together (sampled
    on the plan, 1e-6 relative for the sampling of the peaks)."""

    lim = MachineLimits(speed=1.0, accel=20.0, jerk=400.0)
    text = ("G21 G90 G17\nG0 X0 Y0 Z0\nG1 X5 F30000\nG2 X15 Y0 I5 J0\nG3 X25 Y0 I5 J0\n"
            "G2 X29 Y0 I2 J0\nG1 X40\n")
    plan = plan_text(text, lim)
    t = np.linspace(0.0, plan.duration, 200_001)
    *_, Xdd, Xddd = plan.sample_many(t)
    assert np.linalg.norm(Xdd, axis=1).max() <= lim.accel * (1 + 1e-6)
    assert np.linalg.norm(Xddd, axis=1).max() <= lim.jerk * (1 + 1e-6)
    # And the binding limit is used (a planner that crawls would pass the two above): here the
    # jerk, at 400.0 m/s³ exactly (the acceleration reaches 9.58 of its 20 m/s²).
    assert np.linalg.norm(Xddd, axis=1).max() > 0.99 * lim.jerk


#: (program, the error it must raise, in full): the interpreter's located messages.
GCODE_ERRORS = [
    ("G0 X0\nS-100 M3\n", "e.ngc:2:1: spindle speed must be >= 0: 'S-100'"),
    ("G0 X0\nT1.5 M6\n", "e.ngc:2:1: tool number must be an integer >= 0: 'T1.5'"),
    ("G0 X0\nG64 P0\n", "e.ngc:2:5: G64 P must be > 0: 'P0'"),
    ("G0 X0\nG64 P-1\n", "e.ngc:2:5: G64 P must be > 0: 'P-1'"),
    ("G21\nG0 X0 Y0\nG2 X10 Y0 F100\n",
     "e.ngc:3:4: arc with no centre: G2 in G17 needs I/J or R: 'X10'"),
    ("G21\nG0 X0 Y0\nG2 X10 Y0 I3 J0 F100\n",
     "e.ngc:3:4: arc end is 7.0000 mm from the centre but the start is 3.0000 mm (tolerance "
     "0.0283 mm or 0.1 % up to 2.828 mm): 'X10'"),
    ("G0 X0 (unclosed\n", "e.ngc:1:7: unclosed comment: '(unclosed'"),
    ("G0 X0 ((nested))\n", "e.ngc:1:7: nested comment: '((nested)'"),
    ("G0 X0\n&X1\n", "e.ngc:2:1: not a G-code word: '&X1'"),
]


@pytest.mark.parametrize("text, message", GCODE_ERRORS)
def test_gcode_errors_are_located_and_worded(text, message):
    with pytest.raises(GCodeError) as err:
        parse_program(text, "e.ngc")
    assert str(err.value) == message


@pytest.mark.parametrize("settings, message", [
    ({"tool_lengths": {1: "a"}},
     "parameter 'tool_lengths' = {1: 'a'}: H number (int >= 0) -> length [m] (finite)"),
    ({"tool_lengths": {-1: 0.1}},
     "parameter 'tool_lengths' = {-1: 0.1}: H number (int >= 0) -> length [m] (finite)"),
    ({"blend_tolerance": -1}, "parameter 'blend_tolerance' = -1: must be a finite number > 0 [m]"),
    ({"arc_tolerance": (1,)}, "parameter 'arc_tolerance' = (1,): must be (absolute [m], "
                              "relative) finite numbers >= 0, or None (LinuxCNC's)"),
    ({"g28_position": [0, 0]}, "parameter 'g28_position' = [0, 0]: must be 3 finite numbers [m]"),
])
def test_interpreter_settings_are_checked_with_their_message(settings, message):
    with pytest.raises(ParameterError) as err:
        parse_program("G0 X0\n", "e.ngc", **settings)
    assert str(err.value) == message


def test_arcs_in_the_other_planes_and_with_r():
    """G19 (YZ plane) arcs by J/K, and an R arc, end where programmed at the radius asked."""
    blocks = parse_program("G21\nG0 X0 Y0 Z0\nG19\nG2 Y10 Z0 J5 K0 F100\n", "a.ngc")
    arc = blocks[-1].segment
    np.testing.assert_allclose(arc.end(), [0.0, 0.01, 0.0], atol=1e-15)
    mid = arc.eval(arc.length / 2)[0]
    assert mid[0] == pytest.approx(0.0, abs=1e-15)  # stays in the YZ plane
    assert np.linalg.norm(mid - [0.0, 0.005, 0.0]) == pytest.approx(0.005, rel=1e-12)
    r_arc = parse_program("G21\nG0 X0 Y0\nG2 X10 Y0 R5 F100\n", "r.ngc")[-1].segment
    assert r_arc.length == pytest.approx(np.pi * 0.005, rel=1e-12)  # a half circle


@pytest.mark.parametrize("text, settings, message", [
    ("G21\nG0 X0\nG43 H2\nG0 X1\n", {"tool_lengths": {1: 0.01}},
     "e.ngc:3:5: no tool length for H2 (tool_lengths has [1]): 'H2'"),
    ("G21\nG0 X0 Y0 Z0\nG53 G1 X1\n", {},
     "e.ngc:3:8: motion with no feed: program F (units per minute) first: 'X1'"),
])
def test_rarer_interpreter_errors_are_located_and_worded(text, settings, message):
    with pytest.raises(GCodeError) as err:
        parse_program(text, "e.ngc", **settings)
    assert str(err.value) == message


def test_a_zero_spindle_speed_and_a_word_right_after_a_comment_are_accepted():
    blocks = parse_program("G21\nG0 X0\nS0 M3\nG0 X1\n", "s.ngc")
    np.testing.assert_allclose(blocks[-1].segment.end(), [0.001, 0.0, 0.0], atol=1e-15)
    blocks = parse_program("G21\nG0 X0\n(c)X1\n", "c.ngc")  # no space after the comment
    assert blocks[-1].line == 3
    np.testing.assert_allclose(blocks[-1].segment.end(), [0.001, 0.0, 0.0], atol=1e-15)


def test_a_planned_programs_workspace_error_quotes_its_line(delta):

    text = "G21 G90\nG0 X0 Y0 Z-460\nG1 X0 Y0 Z-900 F600\n"
    with pytest.raises(GCodeError) as err:
        plan_text(text, LIMITS_2G, "w.ngc", robot=delta)
    assert (err.value.line, err.value.column, err.value.text) == (3, 4, "G1 X0 Y0 Z-900 F600")


def test_a_latin1_byte_outside_a_comment_is_located(tmp_path):

    p = tmp_path / "l1.ngc"
    p.write_bytes(b"G21\nG0 X0\n(caf\xe9)\nG0 X\xe91\n")  # the comment's byte is fine
    with pytest.raises(GCodeError) as err:
        load_gcode(p, LIMITS_2G)
    assert str(err.value) == (f"{p}:4:5: not UTF-8 text: byte outside a comment (only comments "
                              "may hold other bytes): 'e9'")


# --- Session 4: the survivors of the reference sample's recheck (docs/mutation.md) ---------


def _line_chunk(length=0.1, z=-0.42):
    from pkm_pin.reference.paths import Chunk, Line

    return Chunk([Line(np.array([-0.5 * length, 0.0, z]), np.array([0.5 * length, 0.0, z]))])


def test_retimed_straight_move_is_the_closed_form_bang_bang_then_smoothed(delta):
    """A 100 mm line under a 1 m/s, 20 m/s² cap with torque and joint speed unbounded: the
    time-optimal profile is the trapezoid, L/v + v/a = 0.15 s. TOPP-RA on the default 200-cell
    grid lands within 1.1e-7 of it (measured; 1.4e-4 on 50 cells), asserted to 2e-7 (1.5x). The
    default smoothing (a box of 0.1 of the move) costs 10.6 % here (measured), asserted < 16 %
    (1.5x); the verification runs on samples spanning the whole move, so the binding limits
    show at the limit (speed 0.9965, accel 0.993 of their caps, measured; > 0.98 asserted)."""
    from pkm_pin.reference.retiming import RetimeLimits, inverse_dynamics_of, retime_chunk

    L, v, a = 0.1, 1.0, 20.0
    law, rep = retime_chunk(delta, _line_chunk(L), RetimeLimits(1e6, 1e6, v, a),
                            inverse_dynamics_of(delta, "simplified"))
    assert rep.topp_duration == pytest.approx(L / v + v / a, rel=2e-7)
    assert rep.duration == law.duration
    assert 1.0 < rep.duration / rep.topp_duration < 1.16
    assert rep.peaks["speed"] > 0.98 and rep.peaks["accel"] > 0.98
    assert max(rep.peaks["speed"], rep.peaks["accel"]) <= 0.997  # VERIFY_TARGET


def test_unreachable_speed_says_how_long_the_move_would_need_to_be():
    """A 10 mm line cannot reach 2 m/s at 5 m/s²: accelerating and braking with jerk phases of
    JERK_RATIO·v/a (0.25) takes v²(1 + 0.25)/a = 1.0 m, which the message says."""
    from pkm_pin.exceptions import TrajectoryError
    from pkm_pin.reference.trajectory import time_piece

    with pytest.raises(TrajectoryError) as err:
        time_piece(_line_chunk(0.01), speed=2.0, accel=5.0)
    assert "~1000 mm of acceleration and deceleration would be needed" in str(err.value)


def test_a_torque_refusal_names_the_joint_and_the_model(delta):
    """The feasibility check's torque verdict comes at the first sample above the limit (a limit
    at 80 % of the cycle's peak |τ|, above the torque at its start: the samples before pass), and
    names the joint with the largest |τ| there and the model it asked (recomputed here)."""
    from pkm_pin.exceptions import TrajectoryInfeasible
    from pkm_pin.reference.trajectory import pick_and_place
    from pkm_pin.robot import robot_setup

    tr = pick_and_place(10.0, 2.0, robot_setup("delta")).discretize(1e-3)
    tr.to_joint_space(delta)
    tau = delta.simplified.inverse_dynamics_many(tr.q, tr.qd, tr.qdd, X=tr.X)
    peak = np.abs(tau).max(axis=1)
    limit = 0.8 * peak.max()
    k = int(np.argmax(peak > limit))
    assert k > 0 and peak[0] < limit
    with pytest.raises(TrajectoryInfeasible) as err:
        tr.check(delta, torque_limit=limit)
    assert err.value.t == tr.t[k] and err.value.value == pytest.approx(peak[k], rel=1e-12)
    assert str(err.value).endswith(f"(joint {int(np.argmax(np.abs(tau[k]))) + 1}, simplified model)")


def test_chunk_evaluates_each_arc_length_on_its_own_segment():
    from pkm_pin.reference.paths import Chunk, Line

    a, b, c = np.zeros(3), np.array([0.1, 0.0, 0.0]), np.array([0.3, 0.0, 0.0])
    ch = Chunk([Line(a, b), Line(b, c)])
    X = ch.eval_many(np.array([0.0, 0.05, 0.1, 0.2, 0.3]))[0]
    np.testing.assert_allclose(X[:, 0], [0.0, 0.05, 0.1, 0.2, 0.3], atol=1e-15)


@pytest.mark.parametrize("name", ["speed", "accel", "jerk"])
@pytest.mark.parametrize("bad", [-1.0, 0.0, float("nan"), "1"])
def test_the_feed_planners_limits_are_checked(name, bad):

    lim = {"speed": 1.0, "accel": 20.0, "jerk": 2000.0, name: bad}
    with pytest.raises(ParameterError) as err:
        plan_text("G21\nG0 X0\nG0 X1\n", MachineLimits(**lim))
    assert str(err.value) == f"parameter 'limits.{name}' = {bad!r}: must be a finite number > 0"


#: More of the interpreter's located messages (the plane named as programmed, R arcs' file).
GCODE_ERRORS_2 = [
    ("G21\nG0 X0\nG1.25 X1\n", "e.ngc:3:1: unsupported G-code: 'G1.25'"),
    ("G21\nG0 X0 Y0\nG18\nG2 X10 Z0 F100\n",
     "e.ngc:4:4: arc with no centre: G2 in G18 needs K/I or R: 'X10'"),
    ("G21\nG0 X0 Y0\nG17 G2 X10 Y0 I5 K1 F100\n", "e.ngc:3:18: 'K' is not in the G17 plane: 'K1'"),
    ("G21\nG0 X0 Y0\nG2 X10 Y0 R1000000000000 F100\n",
     "e.ngc:3:11: arc radius 1e+09 m is too large to check its end point (largest 5.63e+08 m): "
     "'R1000000000000'"),
]


@pytest.mark.parametrize("text, message", GCODE_ERRORS_2)
def test_more_gcode_errors_are_located_and_worded(text, message):
    with pytest.raises(GCodeError) as err:
        parse_program(text, "e.ngc")
    assert str(err.value) == message


def test_tool_events_and_the_time_after_a_dwell():
    """T3 M6 selects and changes tool 3 before the first move; a G4 P0.5 holds the tool at the
    end of the first move and the events after it (M8) come when it ends, as does the next
    move: 0.5 s after the first one stops."""
    p = plan_text("G21\nG0 X0\nT3 M6\nG1 X10 F600\nG4 P0.5\nM8\nG1 X20\n", LIMITS, "ev.ngc")
    t1 = p.pieces[0].t1
    assert p.events == [
        {"kind": "tool_select", "line": 3, "time_s": 0.0, "tool": 3},
        {"kind": "tool_change", "line": 3, "time_s": 0.0, "tool": 3},
        {"kind": "dwell", "line": 5, "time_s": t1, "seconds": 0.5},
        {"kind": "coolant_flood", "line": 6, "time_s": t1 + 0.5}]
    assert p.pieces[1].t0 == pytest.approx(t1 + 0.5, abs=1e-15)


def test_tool_length_h0_and_the_g28_intermediate_point_is_a_rapid():
    """H0 is a tool-length register like any other (H numbers start at 0); G28 with axis words
    goes through the intermediate point at the rapid speed even in G1, then to the stored
    position."""
    blocks = parse_program("G21\nG0 X0 Y0 Z0\nG43 H0\nG0 X1 Z0\n", "h.ngc", tool_lengths={0: 0.01})
    np.testing.assert_allclose(blocks[-1].segment.end(), [0.001, 0.0, 0.01], atol=1e-15)
    blocks = parse_program("G21\nG0 X0 Y0 Z0\nG1 X5 F600\nG28 X10\n", "g.ngc",
                           g28_position=[0.0, 0.0, -0.4])
    assert [(b.line, b.rapid) for b in blocks] == [(3, False), (4, True), (4, True)]
    np.testing.assert_allclose(blocks[1].segment.end(), [0.01, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(blocks[2].segment.end(), [0.0, 0.0, -0.4], atol=1e-15)


def test_g64_refuses_a_blend_too_tight_for_the_feed_even_with_jerk_to_spare():
    """A 90° corner at 1 m/s: a clothoid pair within P (0.5-10 mm) has a peak curvature δ/ℓ
    whose κv² exceeds the a/2 share, so the corner stops exactly (two pieces), though the
    jerk (1e6 m/s³) would allow the blend; and |Ẍ| stays within 20 m/s²."""

    lim = MachineLimits(1.0, 20.0, 1e6)
    for P in (0.5, 2, 10):
        p = plan_text(f"G21 G64 P{P}\nG0 X0 Y0\nG1 X100 F60000\nG1 X100 Y100\n", lim, "b.ngc")
        assert len(p.pieces) == 2
        Xdd = p.sample_many(np.linspace(0.0, p.duration, 100_001))[2]
        assert np.linalg.norm(Xdd, axis=1).max() <= lim.accel * (1 + 1e-9)


def test_g64_blends_two_lines_and_stops_at_an_event_between_them():
    """Two G1 lines under G64 (the program's only blocks) are one blended piece; an M8 between
    two corners stops the tool there (the event splits the run into two pieces)."""

    lim = LIMITS
    p = plan_text("G21 G64 P0.5\nG1 X10 F3000\nG1 X10 Y10\n", lim, "b.ngc", start=np.zeros(3))
    assert len(p.pieces) == 1
    t = np.linspace(0.0, p.duration, 20_001)
    speed = np.linalg.norm(p.sample_many(t)[1], axis=1)
    assert speed[5_000:15_000].min() > 0.99 * 0.05  # through the corner at the feed, 50 mm/s
    text = "G21 G64 P0.5\nG0 X0 Y0\nG1 X10 F3000\n{}G1 X10 Y10\nG1 X20 Y10\n"
    assert len(plan_text(text.format(""), lim, "b.ngc").pieces) == 1
    p = plan_text(text.format("M8\n"), lim, "b.ngc")
    assert len(p.pieces) == 2 and p.events[0]["kind"] == "coolant_flood"
    assert p.events[0]["time_s"] == p.pieces[0].t1 == p.pieces[1].t0


def test_blended_chunks_share_the_budgets_and_straight_ones_keep_them():
    """plan_chunk's shares on a blended run (tangential a_t = min(a/√2, j/(9 κmax v)), jerk
    j/3, with κmax the blend's peak curvature: the budget split that plan_chunk and _blends
    document), while an exact-stop straight move of the same program keeps the full a and j;
    and the program stays within both limits."""

    lim = LIMITS
    p = plan_text("G21 G64 P1\nG0 X0 Y0\nG1 X50 F6000\nG1 X50 Y50\nG61\nG1 X100 Y50\n", lim,
                  "b.ngc")
    assert len(p.pieces) == 2
    blended, straight = p.pieces
    kmax, v = blended.chunk.max_curvature(), 0.1
    assert kmax > 0 and blended.law.v_max == v
    assert blended.law.a_max == pytest.approx(min(lim.accel / np.sqrt(2.0),
                                                  lim.jerk / (9.0 * kmax * v)), rel=1e-12)
    assert blended.law.j_max == pytest.approx(lim.jerk / 3.0, rel=1e-15)
    assert (straight.law.a_max, straight.law.j_max) == (lim.accel, lim.jerk)
    # What the budget split is for: the whole program within a and j, sampled (measured: 0.707 a
    # on the blend, j exactly on the straight move).
    _, _, Xdd, Xddd = p.sample_many(np.linspace(0.0, p.duration, 400_001))
    assert np.linalg.norm(Xdd, axis=1).max() <= lim.accel * (1 + 1e-9)
    assert np.linalg.norm(Xddd, axis=1).max() <= lim.jerk * (1 + 1e-9)


def test_plan_chunk_shrinks_a_law_whose_jerk_the_shares_underestimate(monkeypatch):
    """Line, clothoid, line with δ = 0.05 rad and ℓ = 2 mm: the curvature's rate δ/ℓ² puts the
    first law tried at 1.58 j (v³ dκ/ds is outside the shares); the planner must shrink it
    until both limits hold on the sampled motion, without raising its budgets above the
    shares (a_t <= a/√2, j_t <= j/3). A rapid (no feed) runs at the top speed."""
    import pkm_pin.reference.gcode.feed as gcode  # plan_chunk looks peak_cartesian up there
    from pkm_pin.reference.paths import Chunk, ClothoidBlend, Line
    from pkm_pin.reference.timelaw import DoubleS
    from pkm_pin.reference.trajectory import peak_cartesian

    lim = LIMITS
    delta, ell = 0.05, 0.002
    u1, u2 = np.array([1.0, 0.0, 0.0]), np.array([np.cos(delta), np.sin(delta), 0.0])
    cb = ClothoidBlend(np.zeros(3), u1, u2, delta, ell)
    T = cb.tangent_length()
    ch = Chunk([Line(-(0.05 + T) * u1, -T * u1), cb, Line(T * u2, (T + 0.05) * u2)])
    kappa = ch.max_curvature()
    v0 = min(1.0, np.sqrt(0.5 * lim.accel / kappa), (lim.jerk / (3 * kappa**2)) ** (1 / 3))
    first = DoubleS.plan(ch.length, v0, min(lim.accel / np.sqrt(2), lim.jerk / (9 * kappa * v0)),
                         lim.jerk / 3)
    assert peak_cartesian(ch, first, n=1200)[2] > 1.5 * lim.jerk  # the case needs the loop
    verified = []
    real_peak = gcode.peak_cartesian
    monkeypatch.setattr(gcode, "peak_cartesian",
                        lambda *a, **k: verified.append(1) or real_peak(*a, **k))
    law = plan_chunk(ch, 1.0, lim)
    assert len(verified) >= 2  # the first law was refused
    t = np.linspace(0.0, law.duration, 200_001)
    _, _, Xdd, Xddd = ch.motion(law, t)
    # The planner verifies on 1200 samples; 200k find 0.51 a and 0.9978 j (measured).
    assert np.linalg.norm(Xdd, axis=1).max() <= lim.accel
    assert np.linalg.norm(Xddd, axis=1).max() <= lim.jerk
    assert law.a_max <= lim.accel / np.sqrt(2.0) and law.j_max <= lim.jerk / 3.0
    assert law.v_max < v0
    rapid = plan_chunk(_line_chunk(0.1), None, lim)
    assert (rapid.v_max, rapid.a_max, rapid.j_max) == (lim.speed, lim.accel, lim.jerk)


def test_program_stats_bounding_box_includes_an_arcs_bulge():
    """A CW half circle from (0, 0) to (10, 0) mm about (5, 0) rises to y = 5 mm: the bounding
    box holds its sampled points, not only the programmed end points."""

    p = plan_text("G21 G17\nG0 X0 Y0\nG2 X10 Y0 I5 J0 F600\n", LIMITS)
    lo, hi = p.program_stats()["bbox_m"]
    np.testing.assert_allclose(lo, [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(hi, [0.01, 0.005, 0.0], atol=1e-15)  # the midpoint is a sample


@pytest.mark.parametrize("L", [1e-6, 1e-5, 1e-4, 0.003, 0.02, 0.1])
def test_vectorised_double_s_equals_the_scalar_plan_down_to_tiny_moves(L):
    """_double_s_many (the CAM fast path) against DoubleS.plan, from moves too short to reach
    the acceleration limit (1 µm to 3 mm) through one that reaches it but not the speed (20 mm)
    to one that cruises (100 mm); at 1 m/s, 20 m/s², 2000 m/s³."""
    from pkm_pin.reference.timelaw import DoubleS

    fields = _double_s_many(np.array([L]), np.array([1.0]), 20.0, 2000.0)[0]
    law = DoubleS.plan(L, 1.0, 20.0, 2000.0)
    np.testing.assert_allclose(fields, [getattr(law, f) for f in _LAW_FIELDS], rtol=1e-14)


def test_retiming_on_a_coarse_grid_shrinks_until_the_exact_check_holds(delta, monkeypatch):
    """On 5 grid cells the interpolated torque of a 150 mm vertical move at 23 N m underestimates
    the exact one: the first law passes the grid's check and fails the exact one (0.998 of the
    limit, above the 0.997 target), so the scale is shrunk by the square root of the overshoot
    and the next law holds (0.996, measured). The verification has the last word, and the law
    stays as fast as the limit allows."""
    import pkm_pin.reference.retiming as rt
    from pkm_pin.reference.paths import Chunk, Line

    chunk = Chunk([Line(np.array([0.0, 0.0, -0.35]), np.array([0.0, 0.0, -0.50]))])
    lim = rt.RetimeLimits(23.0, 30.0, 10.0, 981.0)
    checks = []

    def spy(*args):
        peaks = real_check(*args)
        checks.append(max(peaks[k] for k in ("torque", "joint_speed", "speed", "accel")))
        return peaks

    real_check = rt._check
    monkeypatch.setattr(rt, "_check", spy)
    _, rep = rt.retime_chunk(delta, chunk, lim, rt.inverse_dynamics_of(delta, "simplified"),
                             n_grid=5)
    assert len(checks) == 2 and checks[0] > rt.VERIFY_TARGET >= checks[1]
    assert rep.scale < 1.0 and rep.peaks["torque"] == checks[1]
    # The inertial torque scales with k²: one square-root shrink with its 0.999 margin lands
    # just under the target (0.9960, measured); giving away more (0.9855 if the shrink
    # overshoots and the grid's check pulls it back) is a slower law than the limit allows.
    assert rep.peaks["torque"] > 0.993


# -- session 7: the survivors of a fresh seed-7 sample of reference -----------------------------

_NGC_START = "G21 G90 G0 X-999 Y0 Z0\nF1000\n"  # two lines: the tested line is line 3


def _ngc_error(text) -> GCodeError:
    from pkm_pin.reference.gcode.interpreter import _parse

    with pytest.raises(GCodeError) as err:
        _parse(text, "t.ngc", None, None, 1.0)
    return err.value


def test_trajectory_check_names_the_singularity_quantity(delta):
    # σ_min/σ_max <= 1 for any matrix: a bound of 2 fails at the first sample (t = 0).
    from pkm_pin.exceptions import TrajectoryInfeasible
    from pkm_pin.reference.trajectory import pick_and_place

    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3, delta).head(5)
    with pytest.raises(TrajectoryInfeasible) as err:
        tr.check(delta, parallel_min=2.0)
    e = err.value
    assert (e.t, e.quantity, e.limit) == (0.0, "singularity (parallel measure)", 2.0)
    assert 0.0 < e.value <= 1.0


def test_a_g30_parameter_without_the_g30_position_names_it():
    # #5181-#5183 read the G30 position: without g30_position (strict machine) the message says
    # which machine datum is missing and how to give it, at the parameter's column (5).
    e = _ngc_error(_NGC_START + "G1 X#5181\n")
    assert (e.line, e.column, e.text) == (3, 5, "#5181")
    assert "#5181 reads the G30 position, which is not given (pass g30_position" in str(e)


def test_ngc_o_word_errors_say_what_and_where():
    # A non-integer O number names "an O-word number"; a subroutine defined twice is located at
    # its second definition (line 5) and names the first (line 3).
    e = _ngc_error(_NGC_START + "o[1.5] sub\no[1.5] endsub\nM2\n")
    assert e.line == 3 and "an O-word number must be an integer" in str(e)
    e = _ngc_error(_NGC_START + "o100 sub\no100 endsub\no100 sub\no100 endsub\nG1 X1\nM2\n")
    assert (e.line, e.column) == (5, 1)
    assert "subroutine o100 defined twice (first at line 3)" in str(e)


def test_a_tool_table_word_given_twice_is_located_at_the_second():
    # "T1 P1 P2": P1 at column 4, P2 at column 7; the error shows the offending word.
    from pkm_pin.reference.gcode.tooltable import parse_tool_table

    with pytest.raises(GCodeError) as err:
        parse_tool_table("T1 P1 P2\n", "t.tbl")
    e = err.value
    assert (e.file, e.line, e.column, e.text) == ("t.tbl", 1, 7, "P2")
    assert str(e) == "t.tbl:1:7: multiple P words on one line (the first at column 4): 'P2'"


def test_a_ccw_arc_of_less_than_a_radian_is_that_arc():
    # G3 from (10, 0) about the origin to (10 cos 45°, 10 sin 45°) mm: a 45° (0.785 rad) arc,
    # never 45° + 360°. Every sample stays in the first octant (0 <= atan2(y, x) <= 45°, y >= 0)
    # and the plan's end is the programmed point.
    r = 10.0 / 2.0 ** 0.5
    text = f"G21 G90 G17\nG0 X10 Y0 Z0\nG3 X{r:.17g} Y{r:.17g} I-10 J0 F600\n"
    plan = plan_text(text, LIMITS)
    X = plan.sample_many(np.linspace(0.0, plan.duration, 20_001))[0]
    assert X[:, 1].min() >= -1e-12
    assert np.arctan2(X[:, 1], X[:, 0]).max() <= np.pi / 4 + 1e-9
    np.testing.assert_allclose(X[-1], [r * 1e-3, r * 1e-3, 0.0], atol=1e-12)


def test_an_arc_ending_at_its_centre_is_a_located_degenerate_arc():
    # Start 0.01 mm from the centre, end on it: the end radius 0 is within LinuxCNC's 0.0283 mm
    # tolerance, but no spiral has a zero radius: one located GCodeError, not a traceback.
    with pytest.raises(GCodeError) as err:
        plan_text("G21 G90 G17\nG0 X0 Y0 Z0\nG2 X0.01 Y0 I0.01 J0 F100\n", LIMITS)
    e = err.value
    assert (e.line, e.column, e.text) == (3, 4, "X0.01")
    assert "degenerate arc: " in str(e) and "needs radii > 0" in str(e)


def test_an_arc_cruises_at_half_the_acceleration_as_centripetal():
    # plan_chunk's budget split: centripetal v² κ <= a/2. A 10 mm semicircle at 1 m/s feed,
    # a = 20 m/s², a jerk (1e6 m/s³) too large to bind: the cruise is sqrt(a r / 2) =
    # sqrt(0.5 * 20 * 0.01) = 0.31623 m/s (the plateau is exact: 1e-9 relative).
    lim = MachineLimits(1.0, 20.0, 1e6)
    plan = plan_text("G21 G90 G17\nG0 X0 Y0 Z0\nG2 X20 Y0 I10 J0 F60000\n", lim)
    Xd = plan.sample_many(np.linspace(0.0, plan.duration, 200_001))[1]
    assert np.linalg.norm(Xd, axis=1).max() == pytest.approx(np.sqrt(0.5 * 20.0 * 0.01),
                                                              rel=1e-9)
