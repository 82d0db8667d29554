"""Issue 26, item 3, wave 3, area ``gcode``: realistic one-line bugs in session 6's G-code work
(issue 27: the NGC parameters, expressions and O-words, cutter compensation, the tool table,
motionless programs), written by a reviewer who read only the code and the docs
(``src/pkm_pin/reference/gcode/``, ``docs/gcode*.md``, ``pkm-pin gcode --help``), never the
tests. Loaded by :func:`planted_bugs.wave3`; measured with::

    python tools/planted_bugs.py --verify --wave 3
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_gcode.json

``BUGS``: (feature, bug, file under src/pkm_pin, the text (once in that file), the planted text).
``TESTS``: the test files run on a feature's bugs, chosen by their names only.
``PROBES``: feature -> a short script printing what a user sees of it (``--verify``: every bug
changes its output).
"""

_PAR = "reference/gcode/parameters.py"
_EXP = "reference/gcode/expressions.py"
_GRM = "reference/gcode/ngc_grammar.py"
_CTL = "reference/gcode/control.py"
_CMP = "reference/gcode/compensation.py"
_TBL = "reference/gcode/tooltable.py"
_CLI = "ui/cli.py"
_FEED = "reference/gcode/feed.py"

BUGS = [
    # -- NGC parameters ---------------------------------------------------------------------
    ("ngc parameters", "a numbered setting takes effect at once for the later settings of its "
     "line (#1=10 #2=#1 sets #2 to 10)", _CTL,
     "sets.append((index, None, ev.value(tree, col)))",
     "p.set_numbered(index, ev.value(tree, col))"),
    ("ngc parameters", "#5220 (the work system) counts from 0 (G54 reads 0, not 1)", _PAR,
     "return float(_WORK_SYSTEMS.index(st.system) + 1)",
     "return float(_WORK_SYSTEMS.index(st.system))"),
    ("ngc parameters", "#5221... work offsets read one axis off (stride counted from #5220)",
     _PAR,
     "k, axis = divmod(index - 5221, 20)",
     "k, axis = divmod(index - 5220, 20)"),
    ("ngc parameters", "#5420 (current position) in mm under G20, not in program units", _PAR,
     "return (self._position(col)[k] - st.off[k]) / st.units",
     "return (self._position(col)[k] - st.off[k]) / MM"),
    ("ngc parameters", "#5403 reads the selected tool's length (T), not the loaded one (M6)",
     _PAR,
     "return (cfg.tools or {}).get(self._loaded_tool(), 0.0) / MM",
     "return (cfg.tools or {}).get(st.tool or 0, 0.0) / MM"),
    ("ngc parameters", "the caller's #1-#30 are not restored after a call", _PAR,
     "self.num[1:SUB_PARAMS + 1] = self.saved.pop()",
     "self.saved.pop()"),
    ("ngc parameters", "a call's unused #n (after its arguments) keep the caller's values "
     "(the manual's wording, not LinuxCNC's source)", _PAR,
     "self.num[1:SUB_PARAMS + 1] = list(args) + [0.0] * (SUB_PARAMS - len(args))",
     "self.num[1:len(args) + 1] = list(args)"),
    # -- NGC expressions --------------------------------------------------------------------
    ("ngc expressions", "** is right-associative (2**3**2 is 512, LinuxCNC's is 64)", _GRM,
     "?pow: pow POW value | value",
     "?pow: value POW pow | value"),
    ("ngc expressions", "MOD keeps C's sign ([-7 MOD 3] is -1, not 2)", _EXP,
     "return r + abs(b) if r < 0.0 else r",
     "return r"),
    ("ngc expressions", "EQ compares exactly ([0.1+0.2 EQ 0.3] is 0: the 1e-6 tolerance lost)",
     _EXP,
     "return 1.0 if d < TOLERANCE_EQUAL else 0.0",
     "return 1.0 if a == b else 0.0"),
    ("ngc expressions", "ATAN[y]/[x] takes its arguments as atan2(x, y)", _EXP,
     "v = math.atan2(self.value(t[1], t[3]), self.value(t[2], t[3])) * _DEG",
     "v = math.atan2(self.value(t[2], t[3]), self.value(t[1], t[3])) * _DEG"),
    ("ngc expressions", "ROUND is Python's round (half to even: ROUND[2.5] is 2)", _EXP,
     "return float(math.trunc(x + (-0.5 if x < 0.0 else 0.5)))",
     "return float(round(x))"),
    ("ngc expressions", "FIX truncates toward zero (FIX[-2.5] is -2, not -3)", _EXP,
     "return float(math.floor(x))",
     "return float(int(x))"),
    ("ngc expressions", "the nesting cap refuses 64 levels (>= instead of >)", _GRM,
     "if depth > MAX_NESTING:",
     "if depth >= MAX_NESTING:"),
    # -- NGC O-words ------------------------------------------------------------------------
    ("ngc o-words", "10 nested calls accepted (the cap of 10 levels counts the main program)",
     _CTL,
     "if len(self.frames) + 1 >= MAX_CALL_LEVELS:",
     "if len(self.frames) + 1 > MAX_CALL_LEVELS:"),
    ("ngc o-words", "a call with 30 arguments is refused (>= instead of >)", _CTL,
     "if nargs > SUB_PARAMS:",
     "if nargs >= SUB_PARAMS:"),
    ("ngc o-words", "repeat [n] runs n - 1 times", _CTL,
     "if left > 0:",
     "if left > 1:"),
    ("ngc o-words", "repeat's count truncated, not rounded (repeat [2.6] runs twice)", _CTL,
     "left = int(v + 0.5) if v >= 0 else -int(-v + 0.5)  # LinuxCNC's round_to_int",
     "left = int(v)"),
    ("ngc o-words", "while [c] with a negative c is false (only > 0 taken as true)", _CTL,
     "if ev.value(line.args[0], line.column) == 0.0:",
     "if ev.value(line.args[0], line.column) <= 0.0:"),
    ("ngc o-words", "control-flow labels are global (the same o100 if in two subroutines "
     "clash)", _CTL,
     'key = name if glob else f"{self._scope()}#{name}"',
     "key = name"),
    ("ngc o-words", "(PRINT,%f#1) gives six decimals, not four", _CTL,
     'fmt, i = "%.4f", i + 2',
     'fmt, i = "%f", i + 2'),
    # -- cutter compensation ----------------------------------------------------------------
    ("cutter compensation", "G41.1 puts the tool on the right (only G41 is left)", _CMP,
     "side = LEFT if code10 in (410, 411) else RIGHT",
     "side = LEFT if code10 == 410 else RIGHT"),
    ("cutter compensation", "G41.1/G42.1 D taken as the radius, not the diameter", _CMP,
     "radius = dw.value * st.units / 2.0",
     "radius = dw.value * st.units"),
    ("cutter compensation", "an entry move exactly as long as the radius is accepted", _CMP,
     "if distance <= self.radius:",
     "if distance < self.radius:"),
    ("cutter compensation", "a concave line-line corner trimmed by r*tan(half corner), not "
     "r/tan", _CMP,
     "retreat = r / math.tan(halfcorner)",
     "retreat = r * math.tan(halfcorner)"),
    ("cutter compensation", "a negative radius is made positive without swapping the side",
     _CMP,
     "radius, side = -radius, -side",
     "radius = -radius"),
    ("cutter compensation", "G18 compensation offsets in XY (the plane's axes not taken)", _CMP,
     "self.idx = _PLANES[st.plane][0]",
     "self.idx = _PLANES[17][0]"),
    ("cutter compensation", "G21/G20 accepted with compensation on (only G20 refused)", _CMP,
     "for c in (200, 210):",
     "for c in (200,):"),
    # -- tool table -------------------------------------------------------------------------
    ("tool table", "G41/G42 take the table's D as the radius (not halved)", _CMP,
     "return entry.diameter / 2.0",
     "return entry.diameter"),
    ("tool table", "the table's D always read in mm (--tool-table-units ignored for D)", _TBL,
     'tools[t] = Tool(t, p, words.get("D", (0.0, 0))[0] * units,',
     'tools[t] = Tool(t, p, words.get("D", (0.0, 0))[0] * 1e-3,'),
    ("tool table", "--tool-table-units inch compared with 'in' (inch tables read as mm)", _CLI,
     'units = INCH if getattr(args, "tool_table_units", "mm") == "inch" else 1e-3',
     'units = INCH if getattr(args, "tool_table_units", "mm") == "in" else 1e-3'),
    ("tool table", "1002 tools accepted (the 1001-tool budget checked with >)", _TBL,
     "if len(tools) == MAX_TOOLS:",
     "if len(tools) > MAX_TOOLS:"),
    ("tool table", "parse_tool_table's size budget counts lines, not characters", _TBL,
     "if len(text) > MAX_BYTES:",
     "if len(text.splitlines()) > MAX_BYTES:"),
    ("tool table", "a tool offset along X accepted (X left out of the checked letters)", _TBL,
     'for letter in "XYABCUVW":',
     'for letter in "YABCUVW":'),
    # -- motionless programs ----------------------------------------------------------------
    ("motionless programs", "pkm-pin gcode exits 1 on a motionless program (not 0)", _CLI,
     "        _print_program_notes(path, exc.events, unsupported, exc.warnings)\n    return 0",
     "        _print_program_notes(path, exc.events, unsupported, exc.warnings)\n    return 1"),
    ("motionless programs", "NoMotionError carries no events (what the program did is lost)",
     _FEED,
     "_event_times(prog, np.zeros(0, dtype=int), np.zeros(0)),",
     "[],"),
    ("motionless programs", "(DEBUG,...) and (PRINT,...) in capitals are plain comments (the "
     "active-comment match is case-sensitive)", _CTL,
     '_ACTIVE = re.compile(r"\\s*(debug|print),", re.IGNORECASE)',
     '_ACTIVE = re.compile(r"\\s*(debug|print),")'),
    ("motionless programs", "an active comment's kind kept as written ((DEBUG,) is never "
     "silenced by #5599=0)", _CTL,
     "kind = m.group(1).lower()",
     "kind = m.group(1)"),
    ("motionless programs", "a motionless program's unsupported features are not printed",
     _CLI,
     "_print_program_notes(path, exc.events, unsupported, exc.warnings)",
     "_print_program_notes(path, exc.events, [], exc.warnings)"),
    ("motionless programs", "the motionless summary line counts the warnings as events", _CLI,
     'print(f"{path}: {note}; {len(exc.events)} events")',
     'print(f"{path}: {note}; {len(exc.warnings)} events")'),
]

#: By file name only (the reviewer did not read them); never test_readme, test_planted_bugs,
#: test_studies.
TESTS = {
    "ngc parameters": ["tests/test_gcode_ngc.py", "tests/test_gcode_linuxcnc.py",
                       "tests/test_contracts_gcode.py"],
    "ngc expressions": ["tests/test_gcode_ngc.py", "tests/test_gcode_fuzz_ngc.py",
                        "tests/test_contracts_gcode.py"],
    "ngc o-words": ["tests/test_gcode_ngc.py", "tests/test_gcode_fuzz_ngc.py",
                    "tests/test_gcode_corpus.py"],
    "cutter compensation": ["tests/test_gcode_cutter_comp.py", "tests/test_gcode_corpus.py",
                            "tests/test_contracts_gcode.py"],
    "tool table": ["tests/test_gcode_cutter_comp.py", "tests/test_hardening.py",
                   "tests/test_contracts_wiring.py"],
    "motionless programs": ["tests/test_gcode_ngc.py", "tests/test_gcode.py",
                            "tests/test_hardening.py"],
}

_HEAD = '''
import numpy as np
from pkm_pin.reference.gcode.interpreter import _parse
def run(label, text, start=(0.0, 0.0, 0.0), **kw):
    try:
        prog = _parse(text, "<g>", None if start is None else list(start), None, 1.0, **kw)
        print(label, [d.get("message") for k, _l, _n, d in prog.events
                      if k in ("print", "debug")], np.round(prog.ab * 1e3, 6).tolist())
    except Exception as exc:
        print(label, type(exc).__name__, exc)
'''

_P_PARAMS = _HEAD + '''
run("line order", "#1=10\\n#1=20 #2=#1\\n#3=15\\n#3=6 G1 X#3 F100\\n(PRINT,#1 #2 #3)\\n")
W = {"G54": [0.001, 0.002, 0.003], "G55": [0.011, 0.012, 0.013]}
run("work", "(PRINT,#5220 #5221 #5222 #5223 #5241 #5242 #5243)\\nG55\\n(PRINT,#5220)\\n",
    work_offsets=W)
run("G20 position", "G20\\n(PRINT,#5420 #5421 #<_x> #5021)\\nG21\\n(PRINT,#5420)\\n",
    start=(0.0254, 0.0508, 0.0))
run("tool", "T1 M6\\nT2\\n(PRINT,#5400 #5403)\\n", tool_lengths={1: 0.005, 2: 0.007})
run("locals", "o1 sub\\n#1=99\\n(PRINT,#1 #2 #3)\\no1 endsub\\n#1=5\\n#2=6\\n#3=8\\n"
    "o1 call [7] [9]\\n(PRINT,#1 #2 #3)\\n")
'''

_P_EXPR = _HEAD + '''
for e in ("2**3**2", "-7 MOD 3", "7 MOD -3", "0.1+0.2 EQ 0.3", "0.1+0.2 NE 0.3",
          "ATAN[1]/[2]", "ATAN[-1]/[-1]", "ROUND[2.5]", "ROUND[-2.5]", "ROUND[3.5]",
          "FIX[-2.5]", "FIX[2.5]", "FUP[-2.5]", "SIN[30]", "2+3*4**2", "1 OR 0 AND 0"):
    run(e, f"#1=[{e}]\\n(PRINT,#1)\\n")
for k in (62, 63, 64, 65, 66):
    run(f"nest {k}", "#1=" + "[" * k + "1" + "]" * k + "\\n(PRINT,#1)\\n")
run("div0", "#1=[1/[2-2]]\\n")
'''

_P_OWORDS = _HEAD + '''
REC = ("#<_d>=0\\no<r> sub\\n#<_d>=[#<_d>+1]\\no10 if [#<_d> LT #<_max>]\\no<r> call\\n"
       "o10 endif\\no<r> endsub\\no<r> call\\n(PRINT,#<_d>)\\n")
for n in (8, 9, 10, 11):
    run(f"depth {n}", f"#<_max>={n}\\n" + REC)
for n in (29, 30, 31):
    run(f"args {n}", "o1 sub\\n(PRINT,#1 #29 #30)\\no1 endsub\\no1 call "
        + "".join(f"[{i + 1}]" for i in range(n)) + "\\n")
for c in ("3", "1", "0", "2.6", "2.4"):
    run(f"repeat {c}", f"#<_c>=0\\no1 repeat [{c}]\\n#<_c>=[#<_c>+1]\\no1 endrepeat\\n"
        "(PRINT,#<_c>)\\n")
for c in ("-2", "2"):
    run(f"while {c}", f"#<_c>=0\\n#<_i>={c}\\no1 while [#<_i>]\\n#<_c>=[#<_c>+1]\\n#<_i>=0\\n"
        "o1 endwhile\\n(PRINT,#<_c>)\\n")
run("labels", "o<a> sub\\no100 if [1]\\n(PRINT,a)\\no100 endif\\no<a> endsub\\n"
    "o<b> sub\\no100 if [1]\\n(PRINT,b)\\no100 endif\\no<b> endsub\\no<a> call\\no<b> call\\n")
run("formats", "#1=3.14159265\\n(PRINT,%f#1 %d#1 %.2f#1 #1)\\n(PRINT,#1)\\n")
run("value", "o1 sub\\no1 return [5]\\no1 endsub\\no1 call\\n(PRINT,#<_value>)\\n")
'''

_P_COMP = _HEAD + '''
from pkm_pin.reference.gcode import parse_tool_table
SQ = "G1 X0 Y0 F100\\nX10\\nY10\\nX0\\nY0\\nG40\\nG0 X0 Y-5\\n"
run("G41.1 D2", "G0 X0 Y-5 Z0\\nG41.1 D2\\n" + SQ)
run("G42.1 D2", "G0 X0 Y-5 Z0\\nG42.1 D2\\n" + SQ)
run("G41.1 D-2", "G0 X0 Y-5 Z0\\nG41.1 D-2\\n" + SQ)
for d in ("2", "1.98", "2.02"):
    run(f"entry D{d}", f"G0 X0 Y0 Z0\\nG41.1 D{d}\\nG1 X1 F100\\nX5\\nG40\\nG0 X10\\n")
run("concave 135", "G0 X-5 Y-5 Z0\\nG41.1 D2\\nG1 X0 Y0 F100\\nX10\\nX0 Y10\\nG40\\nG0 X-5 Y10\\n")
run("concave 60", "G0 X-5 Y-5 Z0\\nG41.1 D2\\nG1 X0 Y0 F100\\nX10\\nX5 Y10\\nG40\\nG0 X0 Y10\\n")
run("G18", "G18\\nG0 X0 Y0 Z-5\\nG41.1 D2\\nG1 X0 Z0 F100\\nX10\\nZ10\\nX0\\nG40\\nG0 X-5\\n")
run("G21 on", "G0 X0 Y-5 Z0\\nG41.1 D2\\nG1 X0 Y0 F100\\nG21\\nX10\\nG40\\n")
run("G20 on", "G0 X0 Y-5 Z0\\nG41.1 D2\\nG1 X0 Y0 F100\\nG20\\nX10\\nG40\\n")
tbl = parse_tool_table("T1 P1 D2\\n")
run("G41 T1 M6", "T1 M6\\nG0 X0 Y-5 Z0\\nG41\\n" + SQ, tool_table=tbl)
'''

_P_TABLE = _HEAD + '''
import contextlib
import io
import json
import tempfile
from pathlib import Path
from pkm_pin.reference.gcode import INCH, parse_tool_table
from pkm_pin.reference.gcode.tooltable import MAX_BYTES
from pkm_pin.ui import cli
def table(label, text, units=1e-3):
    try:
        t = parse_tool_table(text, "<t>", units)
        print(label, len(t.tools), [(k, round(v.diameter * 1e3, 6), round(v.z * 1e3, 6))
                                    for k, v in sorted(t.tools.items())[:3]])
    except Exception as exc:
        print(label, type(exc).__name__, str(exc)[:120])
table("mm", "T1 P1 D6 Z20\\n")
table("inch", "T1 P1 D0.25 Z1\\n", INCH)
table("X offset", "T1 P1 X1 D6\\n")
table("Y offset", "T1 P1 Y1 D6\\n")
table("1001 tools", "".join(f"T{i} P{i} D1\\n" for i in range(1001)))
table("1002 tools", "".join(f"T{i} P{i} D1\\n" for i in range(1002)))
table("over budget", ";" + "x" * MAX_BYTES + "\\n")
tbl = parse_tool_table("T1 P1 D2\\n")
SQ = "T1 M6\\nG0 X0 Y-5 Z0\\nG41 D1\\nG1 X0 Y0 F100\\nX10\\nY10\\nX0\\nY0\\nG40\\nG0 X0 Y-5\\n"
run("G41 D1", SQ, tool_table=tbl)
d = Path(tempfile.mkdtemp())
(d / "p.ngc").write_text(SQ + "M2\\n")
(d / "t.tbl").write_text("T1 P1 D0.08 ;inch\\n")
for units in ("mm", "inch"):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = cli.main(["gcode", str(d / "p.ngc"), "--tool-table", str(d / "t.tbl"),
                         "--tool-table-units", units, "--json", str(d / "g.json")])
    rep = json.loads((d / "g.json").read_text())
    print("cli", units, code, round(rep.get("path_length_m", 0) * 1e3, 6), rep.get("error"))
'''

_P_MOTIONLESS = '''
import contextlib
import io
import json
import tempfile
from pathlib import Path
from pkm_pin.exceptions import NoMotionError
from pkm_pin.reference.gcode import MachineLimits, load_gcode
from pkm_pin.ui import cli
d = Path(tempfile.mkdtemp())
prog = ("#1=2.5\\n(DEBUG, one #1)\\n(PRINT, two)\\n(debug, three)\\n#5599=0\\n(DEBUG, hidden)\\n"
        "(debug, hidden too)\\n(PRINT, four)\\no1 if [0]\\nG10 L2 P1 X0\\no1 endif\\nG55\\nM2\\n")
(d / "m.ngc").write_text(prog)
(d / "n.ngc").write_text(prog.replace("G55\\n", ""))
def cmd(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    print(argv[0], "exit", code)
    print(out.getvalue().replace(str(d), "D"))
    print(err.getvalue().replace(str(d), "D"))
cmd("gcode", str(d / "m.ngc"), "--machine", "fresh", "--json", str(d / "m.json"))
rep = json.loads((d / "m.json").read_text())
print(str({k: rep[k] for k in ("plans", "motion", "events", "warnings", "unsupported")})
      .replace(str(d), "D"))
cmd("trajectory", "--robot", "delta", "--gcode", str(d / "n.ngc"))
try:
    load_gcode(d / "m.ngc", MachineLimits(1.0, 10.0, 1000.0), machine="fresh")
except NoMotionError as exc:
    print("NoMotionError", str(exc).replace(str(d), "D"), exc.events, exc.warnings)
'''

PROBES = {"ngc parameters": _P_PARAMS, "ngc expressions": _P_EXPR, "ngc o-words": _P_OWORDS,
          "cutter compensation": _P_COMP, "tool table": _P_TABLE,
          "motionless programs": _P_MOTIONLESS}

_NEW = "tests/test_contracts_wave3_gcode.py"
_NGC = "tests/test_gcode_ngc.py"
_COMP = "tests/test_gcode_cutter_comp.py"

#: Issue 26, item 3, "run them in the suite": each bug -> the test that catches it. ``True``: a
#: contract test written after the before measurement (tests/test_contracts_wave3_gcode.py, for
#: the 10 it missed); ``False``: the existing test that caught it first (its "by" in
#: docs/planted_wave3_gcode.json, without parameters).
CATCHERS: dict[str, tuple[bool, str, str]] = {
    'a numbered setting takes effect at once for the later settings of its line (#1=10 #2=#1 sets #2 to 10)':
        (False, _NGC, 'test_settings_on_one_line_are_parallel_and_the_last_wins'),
    '#5220 (the work system) counts from 0 (G54 reads 0, not 1)':
        (False, _NGC, 'test_standard_parameters_read_the_interpreters_state'),
    '#5221... work offsets read one axis off (stride counted from #5220)':
        (False, _NGC, 'test_standard_parameters_read_the_interpreters_state'),
    '#5420 (current position) in mm under G20, not in program units':
        (False, _NGC, 'test_standard_parameters_read_the_interpreters_state'),
    "#5403 reads the selected tool's length (T), not the loaded one (M6)":
        (True, _NEW, 'test_5400_and_5403_are_the_loaded_tool_not_the_selected_one'),
    "the caller's #1-#30 are not restored after a call":
        (False, _NGC, 'test_call_arguments_are_local_and_the_rest_zero'),
    "a call's unused #n (after its arguments) keep the caller's values (the manual's wording, not "
    "LinuxCNC's source)":
        (False, _NGC, 'test_call_arguments_are_local_and_the_rest_zero'),
    "** is right-associative (2**3**2 is 512, LinuxCNC's is 64)":
        (False, _NGC, 'test_binary_operators_as_linuxcnc'),
    "MOD keeps C's sign ([-7 MOD 3] is -1, not 2)":
        (False, _NGC, 'test_binary_operators_as_linuxcnc'),
    'EQ compares exactly ([0.1+0.2 EQ 0.3] is 0: the 1e-6 tolerance lost)':
        (False, _NGC, 'test_binary_operators_as_linuxcnc'),
    'ATAN[y]/[x] takes its arguments as atan2(x, y)':
        (False, _NGC, 'test_functions_as_linuxcnc'),
    "ROUND is Python's round (half to even: ROUND[2.5] is 2)":
        (False, _NGC, 'test_functions_as_linuxcnc'),
    'FIX truncates toward zero (FIX[-2.5] is -2, not -3)':
        (False, _NGC, 'test_functions_as_linuxcnc'),
    'the nesting cap refuses 64 levels (>= instead of >)':
        (True, _NEW, 'test_expressions_nest_64_levels_and_no_deeper'),
    '10 nested calls accepted (the cap of 10 levels counts the main program)':
        (True, _NEW, 'test_nine_nested_calls_run_and_the_tenth_is_refused'),
    'a call with 30 arguments is refused (>= instead of >)':
        (True, _NEW, 'test_a_call_takes_thirty_arguments_and_not_thirty_one'),
    'repeat [n] runs n - 1 times':
        (False, _NGC, 'test_repeat_of_the_manual'),
    "repeat's count truncated, not rounded (repeat [2.6] runs twice)":
        (True, _NEW, 'test_repeat_count_is_rounded_to_the_nearest_integer'),
    'while [c] with a negative c is false (only > 0 taken as true)':
        (True, _NEW, 'test_a_negative_condition_is_true_in_while_and_if'),
    'control-flow labels are global (the same o100 if in two subroutines clash)':
        (False, _NGC, 'test_control_labels_are_local_to_their_subroutine'),
    '(PRINT,%f#1) gives six decimals, not four':
        (False, _NGC, 'test_debug_and_print_format_as_linuxcnc'),
    'G41.1 puts the tool on the right (only G41 is left)':
        (False, _COMP, 'test_g40_exit_starts_at_the_offset_end_and_must_be_straight'),
    'G41.1/G42.1 D taken as the radius, not the diameter':
        (False, _COMP, 'test_g40_exit_starts_at_the_offset_end_and_must_be_straight'),
    'an entry move exactly as long as the radius is accepted':
        (True, _NEW, 'test_an_entry_move_as_long_as_the_radius_is_refused'),
    'a concave line-line corner trimmed by r*tan(half corner), not r/tan':
        (False, _COMP, 'test_g42_square_outside_corners_are_arcs_the_entry_is_trimmed'),
    'a negative radius is made positive without swapping the side':
        (False, _COMP, 'test_the_radius_is_the_d_tools_else_the_loaded_tools'),
    "G18 compensation offsets in XY (the plane's axes not taken)":
        (False, _COMP, 'test_the_square_in_the_xz_plane_as_linuxcnc_g18'),
    'G21/G20 accepted with compensation on (only G20 refused)':
        (True, _NEW, 'test_a_units_change_is_refused_with_compensation_on'),
    "G41/G42 take the table's D as the radius (not halved)":
        (False, _COMP, 'test_g42_square_outside_corners_are_arcs_the_entry_is_trimmed'),
    "the table's D always read in mm (--tool-table-units ignored for D)":
        (False, _COMP, 'test_tool_table_good_lines'),
    "--tool-table-units inch compared with 'in' (inch tables read as mm)":
        (False, _COMP, 'test_cli_tool_table_gives_the_offset_path'),
    '1002 tools accepted (the 1001-tool budget checked with >)':
        (False, _COMP, 'test_tool_table_size_budget'),
    "parse_tool_table's size budget counts lines, not characters":
        (False, _COMP, 'test_tool_table_size_budget'),
    'a tool offset along X accepted (X left out of the checked letters)':
        (False, _COMP, 'test_tool_table_bad_lines_are_located'),
    'pkm-pin gcode exits 1 on a motionless program (not 0)':
        (False, _NGC, 'test_a_motionless_program_reports_its_events_and_plans_nothing'),
    'NoMotionError carries no events (what the program did is lost)':
        (False, _NGC, 'test_a_motionless_program_reports_its_events_and_plans_nothing'),
    '(DEBUG,...) and (PRINT,...) in capitals are plain comments (the active-comment match is case-sensitive)':
        (False, _NGC, 'test_subroutine_with_arguments_and_return_of_the_manual'),
    "an active comment's kind kept as written ((DEBUG,) is never silenced by #5599=0)":
        (False, _NGC, 'test_subroutine_with_arguments_and_return_of_the_manual'),
    "a motionless program's unsupported features are not printed":
        (True, _NEW, 'test_pkm_pin_gcode_lists_a_motionless_programs_events_and_unsupported_features'),
    'the motionless summary line counts the warnings as events':
        (True, _NEW, 'test_the_motionless_summary_counts_events_not_warnings'),
}

#: The bugs no test catches, and why (none here: each of the 40 has its catcher).
UNCAUGHT: dict[str, str] = {}
