"""The NGC language (issue 27 item 1) against LinuxCNC's documented results (overview.adoc,
o-code.adoc) and its interpreter's source (interp_read.cc, interp_execute.cc, interp_o_word.cc),
with hand-computed motion. Values are read back from the moves they program (mm: the end of a
G1 block, so ``1e-12`` relative is a float round trip through the SI metre, nothing else)."""

from __future__ import annotations

import math

import pytest

from pkm_pin.exceptions import GCodeError
from pkm_pin.reference.gcode import control, ngc_grammar, parse_program
from pkm_pin.reference.gcode.interpreter import _parse

START = "G21 G90 G0 X-999 Y0 Z0\nF1000\n"


def _prog(text, origin=None, **settings):
    return _parse(text, "t.ngc", None, origin, 1.0, **settings)


def ends(text, **settings):
    """The end points [mm] of the program's blocks."""
    prog = _prog(text, **settings)
    return [tuple(float(v) / 1e-3 for v in prog.ab[k, 1]) for k in range(prog.n)]


def value(expr: str, pre: str = "") -> float:
    """The value of an expression, as the X of a move."""
    (x, _y, _z), = ends(START + pre + f"G1 X[{expr}]\n")
    return x


def events(text, kind=None, **settings):
    prog = _prog(text, **settings)
    return [(k, line, d) for k, line, _n, d in prog.events if kind is None or k == kind]


def messages(text, **settings):
    return [d["message"] for k, _line, d in events(text, **settings) if k in ("debug", "print")]


def error(text, **settings) -> GCodeError:
    with pytest.raises(GCodeError) as err:
        _prog(text, **settings)
    e = err.value
    assert str(e).startswith(f"t.ngc:{e.line}:{e.column}: ") and "\n" not in str(e)
    return e


# -- parameters -----------------------------------------------------------------------------------

def test_a_setting_takes_effect_after_the_line_is_read():
    """overview.adoc: "if parameter 3 has been previously set to 15 and the line '#3=6 G1 X#3'
    is interpreted, a straight move to a point where X equals 15 will occur and the value of
    parameter 3 will be 6"."""
    pts = ends(START + "#3 = 15\n#3=6 G1 X#3\nG1 Y#3\n")
    assert pts == [(15.0, 0.0, 0.0), (15.0, 6.0, 0.0)]


def test_settings_on_one_line_are_parallel_and_the_last_wins():
    """interp_read.cc: "if #1 is 5 before the line '#1=10 #2=#1' is read, then after the line is
    executed, #1 is 10 and #2 is 5"; overview.adoc: '#3=15 #3=6' leaves 6."""
    assert value("#2*100+#1", "#1=5\n#1=10 #2=#1\n") == 510.0
    assert value("#3", "#3=15 #3=6\n") == 6.0
    assert value("#3", "#3=6 #3=15\n") == 15.0


def test_hash_binds_before_the_operators_and_repeats():
    """overview.adoc: '#1+2' is parameter 1 plus 2, '#[1+2]' is parameter 3, '##2' is the
    parameter whose number is in #2."""
    pre = "#1=1\n#2=5\n#3=7\n#5=9\n"
    assert value("#1+2", pre) == 3.0
    assert value("#[1+2]", pre) == 7.0
    assert value("##2", pre) == 9.0


def test_words_take_expressions_and_named_parameters():
    """The issue's example, `G1 X[#1+2] Y#<y>`, and a blank-and-case-free name: overview.adoc's
    '#<param>' and '#<P a R am >' are one parameter."""
    assert ends(START + "#1=3 #<y>=-4\nG1 X[#1+2] Y#<y>\n") == [(5.0, -4.0, 0.0)]
    assert value("#<param>", "#<P a R am > = 12.5\n") == 12.5


def test_unset_numbered_parameters_are_zero_and_unset_named_ones_an_error():
    """overview.adoc: uninitialised global parameters read 0; a named one never assigned is an
    error (located at its '#')."""
    assert value("#4000 + 1") == 1.0
    e = error(START + "G1 X[1 + #<nope>]\n")
    assert (e.line, e.column) == (3, 10) and "named parameter #<nope> not defined" in str(e)


def test_parameter_numbers_are_checked_as_linuxcnc():
    """RS274NGC_MAX_PARAMETERS is 5602: #5601 is the last; an index must be within 0.0001 of an
    integer (read_integer_value)."""
    assert value("#5601", "#5601 = 2\n") == 2.0
    assert value("#[2.00005]", "#2 = 8\n") == 8.0
    e = error(START + "#5602 = 1\n")
    assert e.line == 3 and "out of range: #5602 (1 to 5601)" in str(e)
    e = error(START + "G1 X#[2.5]\n")
    assert "must be an integer" in str(e)


def test_read_only_parameters_are_refused():
    """LinuxCNC's readonly_parameters (#5420-#5428 the position, #5400-#5413 the tool) and, here,
    the machine data (work offsets, G28/G30)."""
    e = error(START + "#5420 = 1\n")
    assert "#5420 is read-only (as LinuxCNC's)" in str(e)
    e = error(START + "#5221 = 1\n")
    assert "#5221 is read-only here" in str(e)
    e = error(START + "#<_x> = 1\n")
    assert "#<_x> is read-only" in str(e)


def test_standard_parameters_read_the_interpreters_state():
    """#5220 the work system (1 = G54 ... 9 = G59.3), #5221.. and #5241.. the G54/G55 offsets and
    #5161.. the G28 position in the machine's unit (mm here), #5420.. and #<_x> the position in
    program units with every offset, #5211.. the G92 offset."""
    wo = {"G55": [0.010, 0.020, 0.030]}
    text = (START + "G1 X#5220\nG55\nG1 X[#5220 * 100 + #5241] Y#5242 Z#5243\n"
            "G1 X#5161 Y#5162 Z#5163\n")
    pts = ends(text, origin=[0.001, 0.002, 0.003], work_offsets=wo,
               g28_position=[0.1, 0.2, 0.3])
    # G54: X1 in program units is 1 + the origin's 1 mm; under G55 the program's zero is G55's.
    assert pts[0] == pytest.approx((2.0, 2.0, 3.0), rel=1e-12)
    assert pts[1] == pytest.approx((210.0 + 10.0, 20.0 + 20.0, 30.0 + 30.0), rel=1e-12)
    assert pts[2] == pytest.approx((110.0, 220.0, 330.0), rel=1e-12)
    # The current position in program units (inches under G20): 25.4 mm is 1 in.
    # With a 1 mm G54 offset, program X50.8 mm is 2 in whatever the offset.
    pts = ends("G21 G0 X25.4 Y0 Z0\nG0 X50.8\nG20\nG1 Y[#5420 + #<_x>] F10\n",
               origin=[0.001, 0.0, 0.0])
    assert pts[-1] == pytest.approx((51.8, 4.0 * 25.4, 0.0), rel=1e-12)
    # G92: the position reads as X0, so the offset is the 2 mm the tool is at.
    assert ends(START + "G1 X2\nG92 X0\nG1 Y#5211\n")[-1] == pytest.approx((2.0, 2.0, 0.0))


def test_machine_data_a_parameter_needs_follows_the_strict_or_fresh_rule():
    e = error(START + "G1 X#5241\n")
    assert "reads the G55 work offset, which is not given (pass work_offsets" in str(e)
    prog = _prog(START + "G1 X[#5241 + 1]\n", machine="fresh")
    assert float(prog.ab[0, 1, 0]) / 1e-3 == pytest.approx(1.0)
    assert any("#5241" in w["message"] for w in prog.warnings)


def test_tool_words_take_parameters():
    """`T#1` is an integer word from a value (read_integer_value), not from its text."""
    ev = events(START + "#1 = 2\nT#1 M6\n", "tool_select")
    assert [d["tool"] for _k, _l, d in ev] == [2]


# -- expressions ----------------------------------------------------------------------------------

def test_precedence_example_of_the_manual():
    """overview.adoc: '[2.0 / 3 * 1.5 - 5.5 / 11.0]' is '[[[2.0 / 3] * 1.5] - [5.5 / 11.0]]',
    that is 0.5; and its first example '[1 + acos[0] - [#3 ** [4.0/2]]]' (#3 = 2): 1 + 90 - 4."""
    assert value("2.0 / 3 * 1.5 - 5.5 / 11.0") == pytest.approx(0.5, rel=1e-15)
    assert value("1 + acos[0] - [#3 ** [4.0/2]]", "#3 = 2\n") == pytest.approx(87.0, rel=1e-15)


@pytest.mark.parametrize(("expr", "expected"), [
    ("2**3**2", 64.0),  # left to right within a level (read_real_expression): (2**3)**2
    ("-2**2", 4.0),  # the sign is the value's (read_real_value): (-2)**2
    ("2*3**2", 18.0),  # ** above * /
    ("7-2-1", 4.0), ("12/3/2", 2.0),  # left to right
    ("1+2 EQ 3", 1.0),  # + - above the comparisons
    ("1 LT 2 AND 3 GT 4", 0.0), ("1 LT 2 OR 3 GT 4", 1.0), ("1 XOR 1", 0.0), ("2 XOR 0", 1.0),
    ("0 OR 0 AND 1", 0.0), ("1 OR 0 AND 0", 0.0),  # AND OR XOR one level, left to right
    ("0.1+0.2 EQ 0.3", 1.0), ("1 EQ 1.0000009", 1.0), ("1 EQ 1.000002", 0.0),  # 1e-6
    ("1 NE 1.0000009", 0.0), ("1.0000009 LE 1", 1.0), ("1 GE 1.0000009", 1.0),
    ("1 LT 1.0000009", 1.0), ("1.0000009 GT 1", 1.0),
    ("-7 MOD 3", 2.0), ("7 MOD -3", 1.0), ("7.5 MOD 2", 1.5),  # fmod, made non-negative
])
def test_binary_operators_as_linuxcnc(expr, expected):
    assert value(expr) == pytest.approx(expected, rel=1e-15, abs=1e-15)


@pytest.mark.parametrize(("expr", "expected"), [
    ("FIX[2.8]", 2.0), ("FIX[-2.8]", -3.0), ("FUP[2.8]", 3.0), ("FUP[-2.8]", -2.0),  # overview
    ("ROUND[2.5]", 3.0), ("ROUND[-2.5]", -3.0), ("ROUND[2.4]", 2.0),  # half away from zero
    ("ABS[-3]", 3.0), ("SQRT[16]", 4.0), ("EXP[0]", 1.0), ("LN[1]", 0.0),
    ("SIN[30]", 0.5), ("COS[60]", 0.5), ("TAN[45]", 1.0),  # degrees
    ("ASIN[1]", 90.0), ("ACOS[0]", 90.0), ("ATAN[1]/[-1]", 135.0), ("ATAN[-1]/[-1]", -135.0),
    ("-SIN[90]", -1.0), ("SQRT[[3]**2+[4]**2]", 5.0),
])
def test_functions_as_linuxcnc(expr, expected):
    assert value(expr) == pytest.approx(expected, rel=1e-14, abs=1e-14)


@pytest.mark.parametrize(("expr", "col", "message"), [
    ("1/0", 7, "attempt to divide by zero"),
    ("1 MOD 0", 8, "not a number"),
    ("SQRT[-1]", 6, "negative argument to SQRT"),
    ("ACOS[2]", 6, "argument to ACOS out of range"),
    ("ASIN[-1.5]", 6, "argument to ASIN out of range"),
    ("LN[0]", 6, "zero or negative argument to LN"),
    ("[-8]**0.5", 10, "negative number to a non-integer power"),
    ("10**400", 8, "infinity"),
    ("EXP[1000]", 6, "infinity"),
    ("2^2", 7, "unknown operation '^'"),  # LinuxCNC has no '^' (read_operation)
    ("FOO[1]", 6, "unknown word or operation 'foo'"),
    ("ATAN[1]", 13, "unexpected ']'"),
    ("EXISTS[#1.5]", 13, "a parameter number must be an integer"),  # read_integer_value
    ("EXISTS[#1+2]", 15, "unexpected '+'"),  # read_bracketed_parameter: ']' after the number
    ("EXISTS[1]", 13, "unexpected '1'"),  # "Expected # reading parameter"
    ("1e3", 7, "unknown word or operation 'e'"),  # no exponents (read_real_number)
])
def test_expression_errors_are_located(expr, col, message):
    e = error(START + f"G1 X[{expr}]\n")
    assert e.line == 3 and message in str(e)
    if "line ends" not in message:
        assert e.column == col, str(e)


def test_an_unclosed_bracket_names_its_line():
    e = error(START + "G1 X[1+2\n")
    assert e.line == 3 and "the line ends inside an expression" in str(e)


def test_exists_of_numbered_parameters_as_linuxcncs_test():
    """LinuxCNC's tests/interp/exists (its expected output: X1 Y0 Z1, then X1 Y0 Z0):
    ``EXISTS[#n]`` is 1 if ``n`` is a parameter number (1 to 5601, read_parameter with
    check_exists), whatever the parameter holds, and ``##1`` reads the number from #1; the
    manual says EXISTS takes a named parameter only, the interpreter takes both. (The test's A
    word is left out: this robot has no A axis.)"""
    text = (START + "#<a>=999\nG0 X EXISTS[#1] Y EXISTS[#99999] Z EXISTS[#<a>]\n"
            "#1=2\n#2=99999\nG0 X EXISTS[##1] Y EXISTS[##2] Z EXISTS[###1]\n"
            "G0 X EXISTS[#5601] Y[2 + EXISTS[#5602]] Z EXISTS[#<b>]\nG0 X EXISTS[#0]\nM2\n")
    assert ends(text) == [(1.0, 0.0, 1.0), (1.0, 0.0, 0.0), (1.0, 2.0, 0.0), (0.0, 2.0, 0.0)]


def test_exists_example_of_the_manual():
    """overview.adoc's EXISTS example: the first call does not see #<_global>, the second sees
    4711 (LinuxCNC's default format %lf: six decimals)."""
    text = ("o<test> sub\no10 if [EXISTS[#<_global>]]\n"
            "    (debug, _global exists and has the value #<_global>)\no10 else\n"
            "    (debug, _global does not exist)\no10 endif\no<test> endsub\n\n"
            "o<test> call\n#<_global> = 4711\no<test> call\nm2\n")
    assert messages(text) == [" _global does not exist",
                              " _global exists and has the value 4711.000000"]


# -- O-words --------------------------------------------------------------------------------------

def test_subroutine_with_arguments_and_return_of_the_manual():
    """o-code.adoc's 'O- Call Example': o100 call [100] [2] [325]; #2 = 2 is not > 5, so the
    debug lines run ('[#1]' keeps its brackets: only '#1' is replaced)."""
    text = ("o100 sub\n  o110 if [#2 GT 5]\n    o100 return\n  o110 endif\n"
            "    (DEBUG, parameter 1 is [#1])\n    (DEBUG, parameter 3 is [#3])\no100 endsub\n"
            "o100 call [100] [2] [325]\no100 call [100] [7] [325]\n")
    assert messages(text) == [" parameter 1 is [100.000000]", " parameter 3 is [325.000000]"]


def test_call_arguments_are_local_and_the_rest_zero():
    """#1-#30 of a call are its arguments, the unused ones 0 (LinuxCNC's read_o fills them with
    0 and execute_call copies all 30), and the caller's come back after it; #31 and above and
    #<_globals> are shared; #<locals> vanish."""
    text = (START + "o1 sub\n  #31 = [#1 + #2 + #3]\n  #<_g> = #1\n  #<loc> = 5\no1 endsub\n"
            "#1 = 10\n#2 = 20\n#3 = 30\no1 call [1] [2]\nG1 X#31 Y[#1 + #2 + #3] Z#<_g>\n"
            "G1 X[EXISTS[#<loc>]]\n")
    assert ends(text) == [(3.0, 60.0, 1.0), (0.0, 60.0, 1.0)]


def test_return_values():
    """#<_value> is the last return/endsub's value, #<_value_returned> whether it had one."""
    text = (START + "o<twice> sub\n  o<twice> return [#1 * 2]\no<twice> endsub\n"
            "o<none> sub\no<none> endsub\n"
            "o<twice> call [21]\nG1 X#<_value> Y#<_value_returned>\n"
            "o<none> call\nG1 X#<_value> Y#<_value_returned>\n")
    assert ends(text) == [(42.0, 1.0, 0.0), (0.0, 0.0, 0.0)]


def test_while_sawtooth_of_the_manual():
    """o-code.adoc's 'While Endwhile Example': a sawtooth of ten teeth (mm here)."""
    text = ("G21 G0 X1 Y0 Z0\n#1 = 0\nF25\no101 while [#1 LT 10]\n  G1 X0\n  G1 Y[#1/10] X1\n"
            "  #1 = [#1+1]\no101 endwhile\nM2\n")
    expected = []
    for k in range(10):  # back along X at the last tooth's Y, then up the tooth to Y = k/10
        expected += [(0.0, max(k - 1, 0) / 10, 0.0), (1.0, k / 10, 0.0)]
    got = ends(text)
    assert len(got) == len(expected)
    for p, q in zip(got, expected, strict=True):
        assert p == pytest.approx(q, abs=1e-12)


def test_do_while_with_continue_of_the_manual():
    """o-code.adoc's 'Do While Example': #1 is 0, 1, 2 at the debug line; at 2 it becomes 3 and
    'continue' goes to the while test, which ends the loop."""
    text = ("#1 = 0\no100 do\n  (debug, parameter 1 = #1)\n  o110 if [#1 EQ 2]\n    #1 = 3\n"
            "    (msg, #1 has been assigned the value of 3)\n    o100 continue\n  o110 endif\n"
            "  #1 = [#1 + 1]\no100 while [#1 LT 3]\n(msg, Loop Done!)\nM2\n")
    assert messages(text) == [" parameter 1 = 0.000000", " parameter 1 = 1.000000",
                              " parameter 1 = 2.000000"]


def test_repeat_of_the_manual():
    """o-code.adoc's 'Example with repeat': five diagonal G91 moves of X1 Y1."""
    text = START + "G0 X0\nG91\no103 repeat [5]\nG1 X1 Y1\no103 endrepeat\nG90\nG1 X0 Y0\n"
    assert ends(text)[1:] == [(k, k, 0.0) for k in (1.0, 2.0, 3.0, 4.0, 5.0)] + [(0, 0, 0)]


@pytest.mark.parametrize(("p2", "feed"), [(7, 100.0), (1, 200.0), (3, 150.0), (5, 150.0)])
def test_if_elseif_else_of_the_manual(p2, feed):
    """o-code.adoc's 'If ElseIf Else EndIf Example': F100 if #2 > 5, F200 if #2 < 2, else F150."""
    text = (START + f"#2 = {p2}\no102 if [#2 GT 5]\n  F100\no102 elseif [#2 LT 2]\n  F200\n"
            "o102 else\n  F150\no102 endif\nG1 X1\n")
    prog = _prog(text)
    assert float(prog.feed[0]) * 60 / 1e-3 == pytest.approx(feed, rel=1e-12)


def test_if_sets_the_spindle_speed_of_the_manual():
    """o-code.adoc's 'If Endif Example': S2000 when #31 is 3."""
    for p31, rpms in ((3, [2000.0]), (4, [])):
        text = f"#31 = {p31}\no101 if [#31 EQ 3]\n  S2000\no101 endif\n"
        assert [d["rpm"] for _k, _l, d in events(text, "spindle_speed")] == rpms


def test_nested_if_inside_a_taken_branch_does_not_run_the_else():
    text = (START + "o1 if [1]\n  o2 if [0]\n    G1 X5\n  o2 else\n    G1 X1\n  o2 endif\n"
            "o1 else\n  G1 X9\no1 endif\nG1 Y1\n")
    assert ends(text) == [(1.0, 0.0, 0.0), (1.0, 1.0, 0.0)]


def test_break_and_continue_in_a_while_loop():
    text = (START + "#1 = 0\no1 while [#1 LT 10]\n  #1 = [#1 + 1]\n  o2 if [#1 EQ 2]\n"
            "    o1 continue\n  o2 endif\n  o3 if [#1 EQ 4]\n    o1 break\n  o3 endif\n"
            "  G1 X#1\no1 endwhile\nG1 Y1\n")
    assert ends(text) == [(1.0, 0.0, 0.0), (3.0, 0.0, 0.0), (3.0, 1.0, 0.0)]


def test_break_in_a_repeat_is_refused_as_linuxcnc():
    """interp_o_word.cc: break/continue need a while or do label."""
    e = error("o1 repeat [3]\no1 break\no1 endrepeat\n")
    assert (e.line, e.column) == (2, 1) and "no matching 'while or do'" in str(e)


def test_indirect_o_numbers_of_the_manual():
    """o-code.adoc's 'Indirection Example': o[#101+2] call."""
    text = START + "o103 sub\nG1 X3\no103 endsub\n#101 = 101\no[#101+2] call\n"
    assert ends(text) == [(3.0, 0.0, 0.0)]


def test_control_labels_are_local_to_their_subroutine():
    """o-code.adoc 'Numbering': o100 if in two subroutines do not conflict."""
    text = (START + "o<a> sub\n  o100 if [#1 GT 5]\n    G1 X#1\n  o100 endif\no<a> endsub\n"
            "o<b> sub\n  o100 if [#1 LT 0]\n    G1 Y#1\n  o100 endif\no<b> endsub\n"
            "o<a> call [6]\no<b> call [-1]\n")
    assert ends(text) == [(6.0, 0.0, 0.0), (6.0, -1.0, 0.0)]


def test_recursion_within_linuxcnc_levels():
    """A recursive countdown of 8 nested calls (LinuxCNC allows 9) moves 8 times."""
    text = (START + "o<down> sub\n  o1 if [#1 GT 0]\n    G1 X#1\n    o<down> call [#1 - 1]\n"
            "  o1 endif\no<down> endsub\no<down> call [8]\n")
    assert [p[0] for p in ends(text)] == [8.0, 7.0, 6.0, 5.0, 4.0, 3.0, 2.0, 1.0]


def test_endless_recursion_stops_at_linuxcncs_call_levels():
    e = error("o1 sub\no1 call\no1 endsub\no1 call\n")
    assert (e.line, e.column) == (2, 1) and "too many subroutine levels" in str(e)
    assert f"limit: {control.MAX_CALL_LEVELS} levels" in str(e) and control.MAX_CALL_LEVELS == 10


def test_endless_loop_stops_at_the_cap_naming_it(monkeypatch):
    monkeypatch.setattr(control, "MAX_JUMPED_LINES", 1000)
    e = error("o1 while [1]\no1 endwhile\n")
    assert e.line == 2 and "more than 1,000 lines read again" in str(e)
    e = error(START + "o2 do\nG1 X1\nG1 X2\no2 while [1]\n")
    assert e.line == 6 and "more than 1,000 lines" in str(e)


@pytest.mark.parametrize(("text", "line", "message"), [
    ("o1 sub\no2 sub\no2 endsub\no1 endsub\n", 2, "nested subroutine definition"),
    ("o1 endsub\n", 1, "not in a subroutine"),
    ("o1 call\n", 1, "subroutine o1 is not defined"),
    ("o2 call\no3 sub\no3 endsub\n", 1, "subroutine o2 is not defined (not found after"),
    ("o1 if [0]\nG1 X1\n", 1, "'o1 if' has no 'o1 endif'"),
    ("o1 endif\n", 1, "no matching 'if'"),
    ("o1 endwhile\n", 1, "no matching 'while'"),
    ("o1 if [1]\no1 endif\no1 if [1]\no1 endif\n", 3, "duplicate O-word label o1"),
    ("o1 if\no1 endif\n", 1, "takes one [condition]"),
    ("o1 if [1] G1 X1\no1 endif\n", 1, "unexpected 'g1' after the O-word's 'if'"),
    # nc_files/nestedcall.ngc: read_o takes 'call', read_items refuses the rest
    ("o<g20sub> callsub\n", 1, "unexpected 'sub' after the O-word's 'call': only [arguments]"),
    ("o1 call [1] (c) x\n", 1, "'Unexpected character after O-word'"),
    ("G1 X1 o1 call\n", 1, "O-word must begin its line"),
    ("o1 call " + "[1] " * 31 + "\n", 1, "too many subroutine arguments: 31"),
    ("o1 foo\n", 1, "unknown word or operation"),
    ("#1 = \n", 1, "the line ends inside"),
    ("O1000 (Fanuc program)\n", 1, "unsupported: Fanuc-style numbered programs"),
])
def test_o_word_errors_are_located(text, line, message):
    e = error(text)
    assert e.line == line and message in str(e), str(e)


def test_skipped_lines_are_not_evaluated():
    """A false if's body and a subroutine's definition are not evaluated (LinuxCNC's
    read_items): an undefined parameter there is no error."""
    text = START + "o1 if [0]\n  G1 X#<undefined>\no1 endif\no2 sub\n  G1 X[1/0]\no2 endsub\n"
    assert ends(text) == []


def test_line_numbers_and_block_structure_around_o_words():
    text = START + "N10 o1 if [1]\nN20 G1 X1\nN30 o1 endif\n"
    assert ends(text) == [(1.0, 0.0, 0.0)]


def test_m2_inside_a_subroutine_ends_the_program():
    text = START + "o1 sub\nG1 X1\nM2\no1 endsub\no1 call\nG1 X5\n"
    assert ends(text) == [(1.0, 0.0, 0.0)]


# -- active comments ------------------------------------------------------------------------------

def test_debug_and_print_format_as_linuxcnc():
    """overview.adoc 'Comment Parameters': %lf by default, %d, %f (4 decimals), %.Nf, kept
    until changed; '######' for a parameter that does not exist."""
    text = ("#1 = 2.5\n#<v> = 3.14159\n(debug,a=#1 b=%d#1 c=%f#<v> d=%.2f#<v> e=#1 f=#<nope>)\n"
            "(print, p #1)\n")
    assert messages(text) == ["a=2.500000 b=2 c=3.1416 d=3.14 e=2.50 f=######", " p 2.500000"]


def test_debug_output_follows_5599_and_only_the_last_comment_counts():
    """#5599 = 0 silences DEBUG (not PRINT); '(debug,#1)(foo)' prints nothing (overview.adoc:
    only the last comment of a line is active)."""
    assert messages("#5599 = 0\n(debug, x)\n(print, y)\n") == [" y"]
    assert messages("#1 = 4\n(foo) (debug,#1)\n(debug,#1)(foo)\n") == ["4.000000"]


def test_debug_sees_the_settings_of_its_line_and_comes_before_its_motion():
    """LinuxCNC's execute: the settings, then execute_block's comment first, then motion."""
    ev = events(START + "#1 = 7 G1 X1 (debug, #1)\n")
    kinds = [(k, d.get("message")) for k, _l, d in ev]
    assert kinds == [("debug", " 7.000000")]
    prog = _prog(START + "#1 = 7 G1 X1 (debug, #1)\n")
    assert prog.events[0][2] == 0  # before the line's move (boundary 0)


# -- the fast path --------------------------------------------------------------------------------

def test_plain_lines_never_reach_the_grammar(monkeypatch):
    """Plain G-code, with comments holding 'o', 'debug'-free text and N numbers, is read by the
    plain lexer: the grammar is not run (planning stays as fast as before)."""
    def refuse(*_args, **_kw):
        raise AssertionError("the NGC grammar ran on a plain line")

    monkeypatch.setattr(control, "parse_line", refuse)
    monkeypatch.setattr(ngc_grammar, "parse_line", refuse)
    text = "(Roughing operation: tool 1)\nN10 G21 G90 G0 X0 Y0 Z0\nG1 X1 F100 (go on)\n"
    blocks = parse_program(text, "p.ngc")
    assert len(blocks) == 1 and math.isclose(blocks[0].segment.end()[0], 1e-3)


def test_a_parametric_polygon_through_a_subroutine_and_a_loop():
    """A hand-written LinuxCNC program: a 12-gon of radius 10 mm from a while loop calling a
    subroutine with COS/SIN in degrees. Its length is the 10 mm approach plus 12 chords of
    2 r sin(15 deg); the last point is back at (10, 0) (#<_x>, #<_y> in the PRINT)."""
    text = ("G21 G90\nG0 X0 Y0 Z0\nF600\n#<r> = 10\no100 sub\n  G1 X[#1*COS[#2]] Y[#1*SIN[#2]]\n"
            "o100 endsub\n#2 = 0\no1 while [#2 LE 360]\n  o100 call [#<r>] [#2]\n"
            "  #2 = [#2 + 30]\no1 endwhile\n(print, done at #<_x> #<_y>)\nM2\n")
    blocks = parse_program(text, "c.ngc")
    length = sum(b.segment.length for b in blocks)
    assert len(blocks) == 13
    assert length == pytest.approx((10.0 + 12 * 2 * 10.0 * math.sin(math.radians(15))) * 1e-3,
                                   rel=1e-12)
    assert messages(text) == [" done at 10.000000 0.000000"]


def test_a_call_reads_ahead_to_a_subroutine_defined_after_it():
    """LinuxCNC's control_back_to: a subroutine not in its offset table (and no file) is read
    ahead to in the program; the other definitions on the way are skipped; the program goes on
    after the call, and the definition, met again, is skipped."""
    text = (START + "o<late> call [4]\nG1 Y1\nM2\no<other> sub\nG1 Z9\no<other> endsub\n"
            "o<late> sub\nG1 X#1\no<late> endsub\n")
    assert ends(text) == [(4.0, 0.0, 0.0), (4.0, 1.0, 0.0)]
    text = START + "o<late> call\no<late> call\nM2\no<late> sub\nG91 G1 X1\no<late> endsub\n"
    assert ends(text) == [(-998.0, 0.0, 0.0), (-997.0, 0.0, 0.0)]


# -- a program without motion: its events, no plan -------------------------------------------------

#: LinuxCNC's output for tests/interp/return-value (its ``expected``: the MESSAGE lines ``rs274``
#: gives for the program's DEBUG comments), copied from the LinuxCNC sources.
RETURN_VALUE_MESSAGES = [
    "line 6.000000: _value: - expected 0.000000, got 0.000000",
    "line 28.000000: call with arg1=2.000000 expect 246.000000, got 246.000000",
    "line 37.000000: call with arg1=-1.000000 expect 0.000000, got 0.000000",
    "line 47.000000: call with arg1=0.000000 expect 4712.000000, got 4712.000000",
    "line 53.000000: _value=4712.000000 - expected 4712.000000",
]


def test_a_motionless_program_reports_its_events_and_plans_nothing(tmp_path, capsys):
    """LinuxCNC's return-value test only computes and prints (DEBUG): ``pkm-pin gcode`` reports
    what it printed, LinuxCNC's messages, with ``plans: false, motion: false`` and exit 0;
    trajectory and simulate refuse it (an empty path is no trajectory) with the one-line
    error; and the planner raises a NoMotionError that keeps the events."""
    import json
    from pathlib import Path

    from pkm_pin.exceptions import NoMotionError
    from pkm_pin.reference.gcode import MachineLimits, plan_text
    from pkm_pin.ui.cli import main

    prog = (Path(__file__).parent / "data/linuxcnc/tests/interp/return-value/test.ngc")
    out = tmp_path / "r.json"
    assert main(["gcode", str(prog), "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert (report["plans"], report["motion"]) == (False, False)
    assert [e["message"] for e in report["events"] if e["kind"] == "debug"] == \
        RETURN_VALUE_MESSAGES
    assert [e["line"] for e in report["events"] if e["kind"] == "debug"] == [6, 28, 37, 47, 53]
    assert "no motion" in capsys.readouterr().out
    assert main(["gcode", str(prog), "--plot", str(tmp_path / "p.png")]) == 2  # nothing to plot
    assert not (tmp_path / "p.png").exists()
    for cmd in (["trajectory", "--gcode", str(prog)],
                ["simulate", "delta", "--gcode", str(prog), "--out", str(tmp_path / "s")]):
        capsys.readouterr()
        assert main(cmd) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{prog}:1:1: the program has no motion" in err[0], err
    with pytest.raises(NoMotionError) as exc:
        plan_text("(print, hello)\nG4 P2\n(print, after)\nM2\n", MachineLimits(1, 20, 2000))
    # the dwell has no move to follow; the print after it comes when it ends (2 s)
    assert [(e["kind"], e["time_s"]) for e in exc.value.events][:3] == \
        [("print", 0.0), ("dwell", 0.0), ("print", 2.0)]
