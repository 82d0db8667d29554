"""Fuzzing the NGC language (issue 27): deep nesting of brackets, signs, '#' and O-blocks, huge
loop counts, endless loops and recursion give a plan or a located one-line GCodeError, never
another exception, and stop within the caps. Fixed seed (derandomize); the loop cap is lowered
to keep each example short (its own value is checked in test_gcode_ngc.py)."""

from __future__ import annotations

import contextlib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import GCodeError, ParameterError
from pkm_pin.reference.gcode import control, parse_program

FUZZ = settings(derandomize=True, deadline=None, max_examples=120,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SMALL_CAP = 1000


@contextlib.contextmanager
def small_cap():
    old = control.MAX_JUMPED_LINES
    control.MAX_JUMPED_LINES = SMALL_CAP
    try:
        yield
    finally:
        control.MAX_JUMPED_LINES = old


def _run(text: str) -> None:
    """A plan or a located one-line error; anything else fails the test."""
    with small_cap():
        try:
            parse_program(text, "fuzz.ngc")
        except GCodeError as exc:
            msg = str(exc)
            assert msg.startswith(f"fuzz.ngc:{exc.line}:{exc.column}: "), msg
            assert exc.line >= 1 and exc.column >= 1 and "\n" not in msg
            assert exc.line <= text.count("\n") + 1
        except ParameterError:
            pass


_ATOMS = st.sampled_from(["1", "2.5", "-3", "0", ".5", "#1", "#<a>", "#<_g>", "##2", "#31",
                          "#5420", "#<_x>", "#<_value>", "1e3", "7.", "9" * 400])
_BIN = st.sampled_from(["+", "-", "*", "/", "**", "MOD", "EQ", "NE", "GT", "GE", "LT", "LE",
                        "AND", "OR", "XOR", "^"])
_FN = st.sampled_from(["ABS", "ACOS", "ASIN", "COS", "EXP", "FIX", "FUP", "LN", "ROUND",
                       "SIN", "SQRT", "TAN", "FOO"])


def _expr():
    return st.recursive(
        _ATOMS,
        lambda inner: st.one_of(
            st.tuples(inner, _BIN, inner).map(lambda t: f"[{t[0]} {t[1]} {t[2]}]"),
            st.tuples(_FN, inner).map(lambda t: f"{t[0]}[{t[1]}]"),
            st.tuples(inner, inner).map(lambda t: f"ATAN[{t[0]}]/[{t[1]}]"),
            inner.map(lambda e: f"-{e}"),
            inner.map(lambda e: f"#[{e}]"),
            inner.map(lambda e: f"EXISTS[#{e}]"),  # a numbered parameter's number, or a name
        ),
        max_leaves=12)


_LINES = st.one_of(
    _expr().map(lambda e: f"#1 = {e}"),
    _expr().map(lambda e: f"#<a> = {e}"),
    _expr().map(lambda e: f"G1 X{e} F100"),
    _expr().map(lambda e: f"(debug, v=#1 %d#<a> #<nope>) #2 = {e}"),
    st.sampled_from(["G0 X0 Y0 Z0", "#<_g> = 1", "#2 = 3", "o1 if [#1 GT 0]", "o1 else",
                     "o1 endif", "o2 while [#2 GT 0]", "#2 = [#2 - 1]", "o2 endwhile",
                     "o2 break", "o2 continue", "o3 repeat [1000000000]", "o3 endrepeat",
                     "o4 do", "o4 while [1]", "o<s> sub", "o<s> endsub", "o<s> call [#1]",
                     "o<s> return [#1]", "o[#2] call", "M2", "G91", "G90", "o5 sub",
                     "o5 call", "o5 endsub", "T#2", "G4 P[#2]", "o<s> call [1] [2] [3]",
                     "o" + "9" * 400 + " call"]),
)


@FUZZ
@given(st.lists(_LINES, min_size=1, max_size=25))
def test_random_ngc_programs_plan_or_fail_located(lines):
    _run("\n".join(lines) + "\n")


_EDGE = ["0", "-0", "1", "-1", "-0.5", "2.5", "99999999999999999999", "#<_x>"]


def test_every_operator_and_function_on_edge_values():
    """Exhaustive on the values where arithmetic breaks (0, negatives, huge, non-integers)."""
    ops = ["+", "-", "*", "/", "**", "MOD", "EQ", "NE", "GT", "GE", "LT", "LE", "AND", "OR",
           "XOR"]
    pre = "G0 X0 Y0 Z0\nF100\n"
    for a in _EDGE:
        for b in _EDGE:
            for op in ops:
                _run(f"{pre}G1 X[{a} {op} {b}]\n")
            _run(f"{pre}G1 X[ATAN[{a}]/[{b}]]\n")
        for fn in ["ABS", "ACOS", "ASIN", "COS", "EXP", "FIX", "FUP", "LN", "ROUND", "SIN",
                   "SQRT", "TAN"]:
            for arg in (a, f"{a}*{'9' * 300}", f"[{a}]**99"):
                _run(f"{pre}G1 X{fn}[{arg}]\n")


@FUZZ
@given(st.text(alphabet="#[]<>()oO0123456789.+-*/=;, \nxXgG1EQmodsubcallwhileifend", max_size=80))
def test_ngc_character_soup_never_escapes(text):
    _run(text)


@settings(derandomize=True, deadline=None, max_examples=30)
@given(st.integers(1, 3000), st.sampled_from(["[", "-", "#", "ABS[", "+"]))
def test_deep_nesting_is_refused_or_read_without_recursion_error(depth, opener):
    closer = "]" if opener.endswith("[") else ""
    _run(f"G0 X0 Y0 Z0\nG1 X{opener * depth}1{closer * depth} F100\n")


@settings(derandomize=True, deadline=None, max_examples=20)
@given(st.integers(1, 400))
def test_deeply_nested_o_blocks_run(depth):
    opens = "".join(f"o{k} if [1]\no{k + 10_000} repeat [1]\n" for k in range(depth))
    closes = "".join(f"o{k + 10_000} endrepeat\no{k} endif\n" for k in reversed(range(depth)))
    blocks = parse_program(f"G0 X0 Y0 Z0\nF100\n{opens}G1 X1\n{closes}", "n.ngc")
    assert len(blocks) == 1


@settings(derandomize=True, deadline=None, max_examples=10)
@given(st.sampled_from([
    "o1 while [1]\no1 endwhile\n",  # endless
    "o1 do\nG0 X0 Y0 Z0\no1 while [1]\n",
    "G0 X0 Y0 Z0\nF100\no1 repeat [1e9]\no1 endrepeat\n",  # a refused number
    "G0 X0 Y0 Z0\nF100\no1 repeat [1000000000]\nG1 X1\nG1 X0\no1 endrepeat\n",  # huge count
    "o<r> sub\no<r> call\no<r> endsub\no<r> call\n",  # endless recursion
    "o<a> sub\no<b> call\no<a> endsub\no<b> sub\no<a> call\no<b> endsub\no<a> call\n",
    "o<r> sub\no1 while [1]\no<r> call\no1 endwhile\no<r> endsub\no<r> call\n",
]))
def test_endless_programs_stop_at_a_cap(text):
    with small_cap():
        try:
            parse_program(text, "e.ngc")
        except GCodeError as exc:
            assert "\n" not in str(exc)
            assert (f"{SMALL_CAP:,}" in str(exc) or "subroutine" in str(exc)
                    or "unknown word" in str(exc)), str(exc)
        else:  # pragma: no cover - an endless program must be refused
            raise AssertionError("an endless program ran to its end")
