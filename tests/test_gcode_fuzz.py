"""Fuzzing the G-code reader: hostile input gives a located GCodeError (or a ParameterError for
arguments) or a plan, never another exception. Fixed seed (derandomize) and budgets that keep
the whole file under ~20 s (3,100 examples)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import GCodeError, ParameterError, PkmError
from pkm_pin.reference.gcode import (
    MachineLimits,
    check_workspace,
    load_gcode,
    parse_program,
    plan_program,
    program_path,
)
from pkm_pin.reference.motion import G0

LIMITS = MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0)
SHIPPED = {name: program_path(name).read_bytes() for name in ("delta_demo.ngc",
                                                               "spider4_fig7.ngc")}
#: Every character str.splitlines takes for a line break (only \n, \r\n, \r end G-code lines).
BREAKS = ["\n", "\r", "\r\n", "\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"]
FUZZ = settings(derandomize=True, deadline=None, max_examples=400,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

assert issubclass(GCodeError, PkmError) and issubclass(ParameterError, PkmError)


def _n_lines(text: str) -> int:
    return len(re.split(r"\r\n|\r|\n", text))


def _assert_located(exc: GCodeError, file: str, text: str | None) -> None:
    """A one-line message naming file:line:column, the line inside the program."""
    assert str(exc).startswith(f"{file}:{exc.line}:{exc.column}: ")
    assert exc.line >= 1 and exc.column >= 1 and "\n" not in str(exc)
    if text is not None:
        assert exc.line <= _n_lines(text)


def _parse_and_plan(text: str, robot=None) -> None:
    """Success or a located GCodeError/ParameterError; anything else fails the test."""
    try:
        blocks = parse_program(text, "fuzz.ngc")
        if robot is not None:
            check_workspace(blocks, robot, "fuzz.ngc", text)
        plan = plan_program(blocks, LIMITS, file="fuzz.ngc", text=text)
    except GCodeError as exc:
        _assert_located(exc, "fuzz.ngc", text)
        return
    except ParameterError:
        return
    assert np.isfinite(plan.duration) and plan.duration > 0 and np.isfinite(plan.length)


def _load(data: bytes, directory) -> None:
    path = directory / "fuzz.ngc"
    path.write_bytes(data)
    try:
        plan = load_gcode(path, LIMITS)
    except GCodeError as exc:
        _assert_located(exc, str(path), None)
        return
    except ParameterError:
        return
    assert np.isfinite(plan.duration) and plan.duration > 0


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


# -- inputs ------------------------------------------------------------------------------------

digits = st.integers(1, 500).map(lambda n: "9" * n)  # up to inf
numbers = st.one_of(
    st.floats(allow_nan=False, allow_infinity=False, width=64).map(lambda x: f"{x:.6f}"),
    st.integers(-10**6, 10**6).map(str),
    digits,
    st.integers(0, 400).map(lambda n: "0." + "0" * n + "1"),  # down to 0 (underflow)
    st.integers(0, 400).map(lambda n: "1" + "0" * n),
    st.sampled_from(["", "-", "+", ".", "-.", "1e5", "nan", "inf", "-0", "0"]),
)
words = st.tuples(st.sampled_from([*"GMXYZIJKRFNgxyzQ#%(;", "G2", "G3", "G91", "G20"]),
                  numbers).map("".join)


@st.composite
def text_mutations(draw):
    """A shipped program with random words, numbers and line breaks inserted."""
    text = SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))].decode()
    for _ in range(draw(st.integers(1, 6))):
        pos = draw(st.integers(0, len(text)))
        piece = draw(st.one_of(words, st.sampled_from(BREAKS),
                               st.lists(words, min_size=1, max_size=4).map(" ".join)))
        text = text[:pos] + piece + text[pos:]
    return text


@st.composite
def byte_mutations(draw):
    """A shipped program with flipped bytes, inserted bytes, and/or truncated."""
    data = bytearray(SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))])
    for _ in range(draw(st.integers(0, 8))):
        pos = draw(st.integers(0, len(data) - 1))
        data[pos] ^= draw(st.integers(1, 255))
    for _ in range(draw(st.integers(0, 3))):
        pos = draw(st.integers(0, len(data)))
        data[pos:pos] = draw(st.binary(min_size=1, max_size=8))
    if draw(st.booleans()):
        data = data[:draw(st.integers(0, len(data)))]
    return bytes(data)


@st.composite
def number_programs(draw):
    """Motion lines whose numbers are huge, tiny, overflowing or not numbers."""
    lines = ["G21 G90", "G0 X0 Y0 Z0"]
    for _ in range(draw(st.integers(1, 4))):
        g = draw(st.sampled_from(["G0", "G1", "G2", "G3", "G91 G1", "G20 G2", "G18 G3"]))
        args = draw(st.lists(st.tuples(st.sampled_from(list("XYZIJKRF")), numbers),
                             min_size=1, max_size=5))
        lines.append(g + " " + " ".join(f"{k}{v}" for k, v in args) + " F100")
    brk = draw(st.sampled_from(BREAKS))
    return brk.join(lines) + brk


# -- properties --------------------------------------------------------------------------------

@settings(FUZZ, max_examples=800)
@given(text=text_mutations())
def test_mutated_programs_parse_plan_or_fail_located(text):
    _parse_and_plan(text)


@settings(FUZZ, max_examples=200)
@given(text=text_mutations())
def test_mutated_delta_program_workspace_check_fails_located(delta, text):
    _parse_and_plan(text, robot=delta)


@FUZZ
@given(data=byte_mutations())
def test_byte_mutations_load_or_fail_located(fuzz_dir, data):
    _load(data, fuzz_dir)


@FUZZ
@given(data=st.binary(max_size=300))
def test_random_bytes_load_or_fail_located(fuzz_dir, data):
    _load(data, fuzz_dir)


@settings(FUZZ, max_examples=800)
@given(text=number_programs())
def test_huge_and_non_finite_numbers_fail_located(text):
    _parse_and_plan(text)


@settings(FUZZ, max_examples=400)
@given(text=st.lists(st.sampled_from([*"GXYZIJFR0123456789.- ();%\t", *BREAKS]),
                     max_size=120).map("".join))
def test_random_text_with_every_line_break(text):
    _parse_and_plan(text)


@settings(FUZZ, max_examples=100)
@given(origin=st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=0,
                       max_size=4),
       override=st.floats(allow_nan=True, allow_infinity=True))
def test_bad_arguments_are_parameter_errors(origin, override):
    try:
        parse_program("G0 X0\nG1 X1 F100\n", "a.ngc", origin=origin, feed_override=override)
    except ParameterError as exc:
        assert exc.key in ("origin", "feed_override")


# -- a large program, not timed (speed: tools/bench_gcode.py) ----------------------------------

def test_ten_thousand_line_program_is_parsed_checked_and_planned(delta):
    rng = np.random.default_rng(7)
    n = 10_000
    # A random walk of 0.2-1 mm steps in a 60 mm square of the Delta's working plane (mm).
    steps = rng.uniform(0.2, 1.0, n)[:, None] * np.exp(1j * rng.uniform(0, 2 * np.pi, n)).view(
        float).reshape(-1, 2)
    pts = np.cumsum(steps, axis=0)
    pts = 30.0 * np.tanh(pts / 30.0)
    pts = np.round(pts, 4)
    text = ("G21 G90 G17\nG0 X0 Y0 Z-460\nF3000\n"
            + "".join(f"G1 X{x:.4f} Y{y:.4f}\n" for x, y in pts))
    blocks = parse_program(text, "big.ngc")
    assert len(blocks) == n and blocks[-1].line == n + 3
    check_workspace(blocks, delta, "big.ngc", text)
    plan = plan_program(blocks, LIMITS, file="big.ngc", text=text)
    xy = np.vstack([[0.0, 0.0], pts]) * 1e-3
    # Length: the sum of the segments; 1e-10 relative covers the summation round-off of 1e4
    # terms (~1e4 eps = 2e-12) and the mm -> m conversion of the printed coordinates.
    assert plan.length == pytest.approx(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum(),
                                        rel=1e-10)
    # Every junction of the walk is a corner: one rest-to-rest piece per line, in order.
    assert len(plan.pieces) == n
    assert plan.pieces[-1].t1 == plan.duration
    end = plan.sample(plan.duration)[0]
    np.testing.assert_allclose(end, [*xy[-1], -0.46], atol=1e-12)  # 1e-12 m: round-off
    t0 = np.array([plan.pieces[k].t0 for k in (0, 1, n // 2, n - 1)])
    assert t0[0] == 0.0 and np.all(np.diff(t0) > 0)


# -- the CAM subset: events, offsets, dwells, G64 blends -----------------------------------------

CAM_WORDS = ["G0", "G1", "G2", "G3", "G4 P0.1", "G64", "G64 P0.05", "G61", "G92 X0", "G92.1",
             "G53 G0", "G28", "G30", "G43 H1", "G49", "G55", "G54", "G20", "G21", "G91",
             "G90", "M3", "M5", "M8", "M9", "T1 M6", "S1000", "M0", "G40", "G80", "G18",
             "G17", "%", "(c)", "#1", "o1", "G81", "A1", "[1]"]


@st.composite
def cam_programs(draw):
    lines = ["G21 G90 G64", "G0 X0 Y0 Z0", "F3000"]
    for _ in range(draw(st.integers(1, 12))):
        head = draw(st.sampled_from(CAM_WORDS))
        args = draw(st.lists(st.tuples(st.sampled_from(list("XYZIJR")),
                                       st.floats(-20, 20, allow_nan=False).map(
                                           lambda v: f"{v:.3f}")), max_size=3))
        lines.append(head + " " + " ".join(f"{k}{v}" for k, v in args))
    return "\n".join(lines) + "\n"


@settings(FUZZ, max_examples=300)
@given(text=cam_programs())
def test_cam_programs_plan_or_fail_located(text):
    from pkm_pin.reference.gcode import plan_text

    try:
        plan = plan_text(text, LIMITS, "fuzz.ngc", work_offsets={"G55": [0.01, 0, 0]},
                         g28_position=[0, 0, 0.01], g30_position=[0.01, 0, 0],
                         tool_lengths={1: 0.005})
    except GCodeError as exc:
        _assert_located(exc, "fuzz.ngc", text)
        return
    assert np.isfinite(plan.duration) and plan.duration > 0 and np.isfinite(plan.length)
    t = np.linspace(0.0, plan.duration, 3001)
    X, _, Xdd, _ = plan.sample_many(t)
    assert np.all(np.isfinite(X))
    # Within the limits, to round-off (1e-9 relative).
    assert np.linalg.norm(Xdd, axis=1).max() <= LIMITS.accel * (1 + 1e-9)
    assert all(0.0 <= e["time_s"] <= plan.duration + 1e-12 for e in plan.events)
