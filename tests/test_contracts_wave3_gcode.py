"""Contract tests for session 6's G-code work (issue 26, item 3, wave 3, area gcode): the NGC
parameters, expressions and O-words, cutter compensation and motionless programs. Each states
what a user sees, with the expected value worked out by hand from LinuxCNC's source or manual
or the documented rule (docs/gcode.md, docs/gcode_cutter_comp.md), never read back from the
code. Written for the reviewer bugs the suite missed (tools/planted_wave3_gcode.py,
docs/planted_wave3_gcode.json); each was seen failing on its planted bug
(``tools/planted_bugs.py --review --wave 3 --plus tests/test_contracts_wave3_gcode.py``) and
passing on the clean code.

Printed values go through ``(PRINT, ...)``, LinuxCNC's ``%lf`` (six decimals): a value is
compared as the text LinuxCNC prints, exact, as long as it is a decimal with at most six
places (all of those below)."""

from __future__ import annotations

import json

import pytest

from pkm_pin.exceptions import GCodeError, NoMotionError
from pkm_pin.reference.gcode import MachineLimits, parse_program, parse_tool_table, plan_text
from pkm_pin.ui.cli import main

LIMITS = MachineLimits(1.0, 20.0, 2000.0)


def printed(text: str, **settings) -> list[str]:
    """The (PRINT,...)/(DEBUG,...) messages of a program, through the planner a user calls
    (a motionless program's come with its NoMotionError)."""
    try:
        events = plan_text(text, LIMITS, "c.ngc", **settings).events
    except NoMotionError as exc:
        events = exc.events
    return [e["message"].strip() for e in events if e["kind"] in ("print", "debug")]


def refused(text: str, **settings) -> GCodeError:
    with pytest.raises(GCodeError) as err:
        plan_text(text, LIMITS, "c.ngc", **settings)
    e = err.value
    assert str(e).startswith(f"c.ngc:{e.line}:{e.column}: ") and "\n" not in str(e)
    return e


def _cli(capsys, *argv) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


# -- NGC parameters ------------------------------------------------------------------------------

def test_5400_and_5403_are_the_loaded_tool_not_the_selected_one():
    # LinuxCNC: #5400 is the tool in the spindle (set by M6), #5403 its Z length; "T2" alone
    # only selects. Tool 1 (5 mm) loaded, tool 2 (7 mm) selected: 1 and 5.
    assert printed("T1 M6\nT2\n(PRINT,#5400 #5403)\nM2\n",
                   tool_lengths={1: 0.005, 2: 0.007}) == ["1.000000 5.000000"]
    # after "M6" the selected tool 2 is loaded: 2 and 7
    assert printed("T1 M6\nT2\nM6\n(PRINT,#5400 #5403)\nM2\n",
                   tool_lengths={1: 0.005, 2: 0.007}) == ["2.000000 7.000000"]


def test_pkm_pin_gcode_reads_5403_from_the_tool_tables_z(tmp_path, capsys):
    # The wiring: --tool-table's Z (mm) is what #5403 reads, for the loaded tool only.
    (tmp_path / "t.tbl").write_text("T1 P1 D2 Z5\nT2 P2 D4 Z7.5\n")
    (tmp_path / "p.ngc").write_text("T2 M6\nT1\n(PRINT,#5400 #5403)\nM2\n")
    code, _out, _ = _cli(capsys, "gcode", str(tmp_path / "p.ngc"), "--tool-table",
                        str(tmp_path / "t.tbl"), "--json", str(tmp_path / "r.json"))
    assert code == 0
    report = json.loads((tmp_path / "r.json").read_text())
    assert [e["message"].strip() for e in report["events"] if e["kind"] == "print"] == \
        ["2.000000 7.500000"]


def test_retract_named_parameters_as_linuxcncs_source():
    # interp_namedparams.cc: _retract_r_plane = (retract_mode == R_PLANE), G99;
    # _retract_old_z = (retract_mode == OLD_Z), G98: exactly one of them is 1.
    assert printed("G99\n(PRINT,#<_retract_r_plane> #<_retract_old_z>)\nG98\n"
                   "(PRINT,#<_retract_r_plane> #<_retract_old_z>)\nM2\n") == \
        ["1.000000 0.000000", "0.000000 1.000000"]


def test_ccomp_named_parameter_is_the_compensation_in_force():
    # interp_namedparams.cc: _ccomp is G40 400, G41 410, G42 420 (a negative diameter swaps
    # the side, as convert_cutter_compensation_on does: G41.1 D-2 is G42's 420).
    text = ("G0 X0 Y0 Z0\n(PRINT,#<_ccomp>)\nG41.1 D2\n(PRINT,#<_ccomp>)\nG1 X5 F100\nG40\n"
            "(PRINT,#<_ccomp>)\nG42.1 D2\n(PRINT,#<_ccomp>)\nG1 Y5\nG40\nG41.1 D-2\n"
            "(PRINT,#<_ccomp>)\nG1 X0\nG40\nM2\n")
    assert printed(text) == ["400.000000", "410.000000", "400.000000", "420.000000",
                             "420.000000"]



def test_feed_named_parameter_is_the_programmed_f_whatever_the_override():
    # interp_namedparams.cc: _feed is settings->feed_rate, the F word in the program's units
    # (a feed override acts in LinuxCNC's motion controller, not on it). G21 F100 reads 100 at
    # any override; after G20 the same feed reads 100 / 25.4 = 3.937008 in/min.
    text = "G21 G0 X0 Y0 Z0\nG1 X1 F100\n(PRINT,#<_feed>)\nG20\n(PRINT,#<_feed>)\nM2\n"
    for override in (1.0, 0.5, 2.0):
        assert printed(text, feed_override=override) == ["100.000000", "3.937008"], override

# -- NGC expressions ---------------------------------------------------------------------------

def test_expressions_nest_64_levels_and_no_deeper():
    # docs/gcode.md: "Expressions nest at most 64 levels deep (brackets, signs, #)". 64
    # brackets round 1 are 64 levels: read; 65 are refused, naming the cap, at the value.
    deep = "[" * 64 + "1" + "]" * 64
    assert printed(f"#1={deep}\n(PRINT,#1)\nM2\n") == ["1.000000"]
    e = refused("#1=[" + deep + "]\n(PRINT,#1)\nM2\n")
    assert e.line == 1 and "nested deeper than 64 levels" in str(e)
    # the same in a word of a move, through pkm-pin gcode's reading (X is 1 mm either way)
    assert printed(f"G0 X0 Y0 Z0\nG1 X{deep} F100\n(PRINT,#<_x>)\nM2\n") == ["1.000000"]


# -- NGC O-words --------------------------------------------------------------------------------

_RECURSE = ("#<_d>=0\no<r> sub\n#<_d>=[#<_d>+1]\no10 if [#<_d> LT #<_max>]\no<r> call\n"
            "o10 endif\no<r> endsub\no<r> call\n(PRINT,#<_d>)\nM2\n")


def test_nine_nested_calls_run_and_the_tenth_is_refused():
    # LinuxCNC's INTERP_SUB_ROUTINE_LEVELS is 10 with the main program's level 0: calls at
    # levels 1..9 run (9 nested calls, #<_d> counts 9), the call that would be level 10 is
    # refused at its line (line 6 of the program: o<r> call inside the subroutine).
    assert printed("#<_max>=9\n" + _RECURSE) == ["9.000000"]
    e = refused("#<_max>=10\n" + _RECURSE)
    assert (e.line, e.column) == (6, 1) and "too many subroutine levels" in str(e)


def test_a_call_takes_thirty_arguments_and_not_thirty_one():
    # o-code.adoc: a call passes up to 30 arguments in #1-#30 (INTERP_SUB_PARAMS 30)
    call = "o1 call " + "".join(f"[{i}]" for i in range(1, 31))
    assert printed(f"o1 sub\n(PRINT,#1 #29 #30)\no1 endsub\n{call}\nM2\n") == \
        ["1.000000 29.000000 30.000000"]
    e = refused(f"o1 sub\no1 endsub\n{call}[31]\nM2\n")
    assert e.line == 3 and "too many subroutine arguments: 31" in str(e)


@pytest.mark.parametrize("count, runs", [("2.6", 3), ("2.4", 2), ("2.5", 3), ("0.4", 0)])
def test_repeat_count_is_rounded_to_the_nearest_integer(count, runs):
    # LinuxCNC's repeat takes round_to_int of its value ((int)(x + 0.5) for x >= 0):
    # 2.6 -> 3, 2.4 -> 2, 2.5 -> 3, 0.4 -> 0 passes.
    text = (f"#<_c>=0\no1 repeat [{count}]\n#<_c>=[#<_c>+1]\no1 endrepeat\n(PRINT,#<_c>)\n"
            "M2\n")
    assert printed(text) == [f"{runs}.000000"]


def test_a_negative_condition_is_true_in_while_and_if():
    # o-code.adoc / LinuxCNC: a condition is true when it is not 0 (any sign). From -3, the
    # loop adds 1 until 0: it runs 3 times; "if [-1]" takes its branch.
    text = ("#<_i>=-3\n#<_n>=0\no1 while [#<_i>]\n#<_i>=[#<_i>+1]\n#<_n>=[#<_n>+1]\n"
            "o1 endwhile\n(PRINT,#<_n>)\no2 if [-1]\n(PRINT,taken)\no2 endif\nM2\n")
    assert printed(text) == ["3.000000", "taken"]


# -- cutter compensation ----------------------------------------------------------------------

def test_an_entry_move_as_long_as_the_radius_is_refused():
    # docs: "The first move after G41/G42 must be longer than the radius in the plane".
    # G41.1 D2 (radius 1 mm), entry of exactly 1 mm: refused at the move's line.
    e = refused("G0 X0 Y0 Z0\nG41.1 D2\nG1 X1 F100\nX5\nG40\nG0 X10\nM2\n")
    assert e.line == 3 and "not greater than the tool radius" in str(e)
    # radius 0.99 mm: longer, accepted; the entry ends 0.99 mm left (+Y) of X1 (LinuxCNC's
    # comp1: the end offset by the radius perpendicular to the entry's direction +X)
    blocks = parse_program("G0 X0 Y0 Z0\nG41.1 D1.98\nG1 X1 F100\nX5\nG40\nG0 X10\nM2\n",
                           "c.ngc")
    end = blocks[0].segment.end() * 1e3
    assert abs(end[0] - 1.0) < 1e-9 and abs(end[1] - 0.99) < 1e-9  # mm; float round trip


@pytest.mark.parametrize("units", ["G20", "G21"])
def test_a_units_change_is_refused_with_compensation_on(units):
    # docs/gcode_cutter_comp.md: "With compensation on, as in LinuxCNC, these are refused
    # (cannot ... with cutter radius compensation on (G40 first)): G20/G21, ..." -- either
    # code, even the one already in force.
    e = refused(f"G21 G0 X0 Y-5 Z0\nG41.1 D2\nG1 X0 Y0 F100\n{units}\nX10\nG40\nM2\n")
    assert (e.line, e.column) == (4, 1) and "cannot change units with cutter radius " \
        "compensation on (G40 first)" in str(e)


def test_pkm_pin_gcode_refuses_g21_under_compensation_in_one_line(tmp_path, capsys):
    (tmp_path / "p.ngc").write_text("G21 G0 X0 Y-5 Z0\nG41.1 D2\nG1 X0 Y0 F100\nG21\nX10\n"
                                    "G40\nM2\n")
    code, _out, err = _cli(capsys, "gcode", str(tmp_path / "p.ngc"))
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and f"{tmp_path / 'p.ngc'}:4:1: cannot change " \
        "units" in lines[0], err


def test_the_tool_tables_diameter_is_the_offset_of_twice_the_radius():
    # a table's D6 is a 3 mm radius: G42 (right) of +X along Y0 is Y-3 (hand: the right of +X
    # is -Y), with T1 loaded by M6 and no D word
    tbl = parse_tool_table("T1 P1 D6\n")
    blocks = parse_program("T1 M6\nG0 X0 Y0 Z0\nG42\nG1 X10 F100\nX20\nG40\nG0 X30\nM2\n",
                           "c.ngc", tool_table=tbl)
    end = blocks[0].segment.end() * 1e3
    assert abs(end[0] - 10.0) < 1e-9 and abs(end[1] + 3.0) < 1e-9  # mm; float round trip


# -- motionless programs ----------------------------------------------------------------------

MOTIONLESS = "(PRINT, one)\no1 if [0]\nG10 L2 P1 X0\no1 endif\n(PRINT, two)\nM2\n"


def test_pkm_pin_gcode_lists_a_motionless_programs_events_and_unsupported_features(
        tmp_path, capsys):
    # docs/gcode.md: pkm-pin gcode runs a program without motion and reports what it did
    # (events) and "each unsupported feature with its first location". Here: 3 events (two
    # prints, the end at M2, line 6) and G10 on line 3, column 1 (in a branch not taken: the
    # program runs, the checker still lists it).
    path = tmp_path / "m.ngc"
    path.write_text(MOTIONLESS)
    code, out, _ = _cli(capsys, "gcode", str(path))
    lines = out.splitlines()
    assert code == 0
    assert lines[0].endswith("; 3 events"), lines[0]
    assert [ln.split(": ", 1)[1] for ln in lines if "event line" in ln] == \
        ["print {'message': ' one'}", "print {'message': ' two'}", "end"]
    unsupported = [ln.strip() for ln in lines if "unsupported:" in ln]
    assert len(unsupported) == 1 and unsupported[0].startswith(f"{path}:3:1: unsupported: G10")


def test_the_motionless_summary_counts_events_not_warnings(tmp_path, capsys):
    # one warning (G55 under --machine fresh: its offset 0) and 2 events (a print, the end)
    path = tmp_path / "m.ngc"
    path.write_text("G55\n(PRINT, x)\nM2\n")
    code, out, _ = _cli(capsys, "gcode", str(path), "--machine", "fresh")
    lines = out.splitlines()
    assert code == 0 and lines[0].endswith("; 2 events"), lines[0]
    assert sum("warning:" in ln for ln in lines) == 1
