# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``s8harden``: realistic one-line bugs in session 8's hardening
(the robot's ``[limits] payload_max``, controller_torque's refusal quoting once, the sensitivity
line of a constant verdict or too few points, the study's count line with identical cases, etd4's
``refresh``, ``pkm-pin simulate --gcode --machine fresh``, G43 without H taking the loaded tool),
written by a reviewer who read only their code and docs (src/pkm_pin, docs/, ``--help``,
docstrings, the commit messages), never the tests. Loaded by :func:`tools.planted_bugs.wave3`::

    F='"payload limit" "torque refusal message" "sensitivity verdict line" "study count line" "etd4 refresh" "simulate --machine" "G43 loaded tool"'
    python tools/planted_bugs.py --verify --wave 3 --only $F
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --features $F --json docs/planted_wave3_s8harden.json
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --features $F --plus tests/test_contracts_wave3_s8harden.py --json docs/planted_wave3_s8harden_after.json

(The before and after figures were each run as two --features halves side by side, their JSON
rows merged in BUGS order.)
"""

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- [limits] payload_max: check_payload, load_robot, simulate --payload, a study's sweep, the setup's own --
    ("payload limit", "a payload exactly at payload_max is refused (< instead of <=)",
     "description/setup.py",
     "if limit is None or 0.0 <= value <= limit:",
     "if limit is None or 0.0 <= value < limit:"),
    ("payload limit", "the grams hint multiplies by 1000 (500 g shown as 500000 kg)",
     "description/setup.py",
     "f\"robot {robot!r} ({where}); in kg: {value:g} g is {value / 1e3:g}\",",
     "f\"robot {robot!r} ({where}); in kg: {value:g} g is {value * 1e3:g}\","),
    ("payload limit", "the setup's own sweep payloads are not checked against payload_max",
     "description/setup.py",
     'own += [] if sweep is None else [("sweep.payloads_kg", p) for p in sweep.payloads]',
     "own += []"),
    ("payload limit", "load_robot's simplified_payload refusal names the key 'payload'",
     "robot.py",
     'setup.check_payload(simplified_payload, "simplified_payload")',
     'setup.check_payload(simplified_payload, "payload")'),
    ("payload limit", "simulate checks --payload against the limit only with --cycle (--gcode --payload 500 runs the program first)",
     "ui/cli.py",
     "if args.payload is not None:  # the robot's limits.payload_max, named as the option",
     "if args.payload is not None and args.cycle is not None:"),
    ("payload limit", "a study's sweep_payloads_kg refusal does not name the study file",
     "studies/study.py",
     'setup.check_payload(float(p), f"study.sweep_payloads_kg[{k}]", source)',
     'setup.check_payload(float(p), f"study.sweep_payloads_kg[{k}]")'),
    # -- controller_torque's refusal of a torque that is not numbers: the value quoted once --
    ("torque refusal message", "the torque's repr is quoted a second time ('abc' shown as \"'abc'\")",
     "control/base.py",
     "Shown(repr(out)[:80]) if tau is None else tau.shape,",
     "repr(out)[:80] if tau is None else tau.shape,"),
    ("torque refusal message", "the refused torque is shown by str, not repr (a string torque loses its quotes)",
     "control/base.py",
     "Shown(repr(out)[:80]) if tau is None else tau.shape,",
     "Shown(str(out)[:80]) if tau is None else tau.shape,"),
    ("torque refusal message", "the refused torque's repr truncated at the wrong end (a long one shown by its last 80 characters)",
     "control/base.py",
     "Shown(repr(out)[:80]) if tau is None else tau.shape,",
     "Shown(repr(out)[-80:]) if tau is None else tau.shape,"),
    # -- the sensitivity line: constant verdict vs fewer than 32 points --
    ("sensitivity verdict line", "exactly 32 points of a constant verdict reported as fewer than 32 (> instead of >=)",
     "studies/designs.py",
     "out[label] = NoIndices(len(pts), float(y[0]) if len(pts) >= MIN_POINTS else None)",
     "out[label] = NoIndices(len(pts), float(y[0]) if len(pts) > MIN_POINTS else None)"),
    ("sensitivity verdict line", "a constant verdict of 0 % (a tie) is taken for too few points (truthiness)",
     "studies/designs.py",
     "if isinstance(idx, NoIndices) and idx.improvement is not None:",
     "if isinstance(idx, NoIndices) and idx.improvement:"),
    ("sensitivity verdict line", "the constant verdict printed x100 (already a percentage)",
     "studies/designs.py",
     'f"points ({proposed} {who}, {d:+.2f} % in RMSE_T at each): no factor "',
     'f"points ({proposed} {who}, {100 * d:+.2f} % in RMSE_T at each): no factor "'),
    ("sensitivity verdict line", "the too-few line counts the (empty) indices, not the points: '0 points'",
     "studies/designs.py",
     'lines.append(f"  scenario {label}: {idx.points} points, fewer than the {MIN_POINTS} "',
     'lines.append(f"  scenario {label}: {len(idx)} points, fewer than the {MIN_POINTS} "'),
    ("sensitivity verdict line", "a tie (0 %) reported as a win (>= 0 instead of > 0)",
     "studies/designs.py",
     'who = "wins" if d > 0 else "loses" if d < 0 else "ties"',
     'who = "wins" if d >= 0 else "loses" if d < 0 else "ties"'),
    # -- the study's last line: computed / identical to a computed one / from the cache --
    ("study count line", "the distinct keys counted as a list (identical cases counted as computed)",
     "ui/cli.py",
     "n_distinct = len({k for c, k in zip(st.cases, keys, strict=True) if cache.get(k, c) is None})",
     "n_distinct = len([k for c, k in zip(st.cases, keys, strict=True) if cache.get(k, c) is None])"),
    ("study count line", "the identical count leaves out the cached cases (a rerun reports its cached cases as identical)",
     "ui/cli.py",
     "n_shared = len(rows) - n_cached - n_distinct",
     "n_shared = len(rows) - n_distinct"),
    ("study count line", "the usual line gains ', 0 identical to a computed one' (shown when there are none)",
     "ui/cli.py",
     'shared = f", {n_shared} identical to a computed one" if n_shared else ""',
     'shared = f", {n_shared} identical to a computed one" if n_shared >= 0 else ""'),
    ("study count line", "--dry-run counts every missing case as to run (identical ones too)",
     "ui/cli.py",
     'f"{len(st.cases) - len(missing)} cached, {len(distinct)} to run{shared}; estimate "',
     'f"{len(st.cases) - len(missing)} cached, {len(missing)} to run{shared}; estimate "'),
    # -- etd4's refresh: load_robot(refresh=), [plant] refresh --
    ("etd4 refresh", "a refresh of 0 s is accepted (the low end closed)",
     "robot.py",
     'value = real_number(refresh, key, unit="s", low=0.0, low_open=True, high=MAGNITUDE["time"],',
     'value = real_number(refresh, key, unit="s", low=0.0, low_open=False, high=MAGNITUDE["time"],'),
    ("etd4 refresh", "every integrator is taken to keep a linearisation (refresh accepted with rk4)",
     "robot.py",
     'if getattr(INTEGRATORS.get(n), "needs_linearisation", False)]',
     'if getattr(INTEGRATORS.get(n), "needs_linearisation", True)]'),
    ("etd4 refresh", "[plant] refresh without integrator is checked as if etd4 (passes the file, refused later by load_robot without the file)",
     "studies/scenarios.py",
     'plant["refresh"] = check_refresh(setup.plant_refresh, plant.get("integrator", "rk4"),',
     'plant["refresh"] = check_refresh(setup.plant_refresh, plant.get("integrator", "etd4"),'),
    ("etd4 refresh", "the refresh has no upper bound (1e5 s accepted)",
     "robot.py",
     'value = real_number(refresh, key, unit="s", low=0.0, low_open=True, high=MAGNITUDE["time"],',
     'value = real_number(refresh, key, unit="s", low=0.0, low_open=True,'),
    # -- pkm-pin simulate --gcode --machine fresh --
    ("simulate --machine", "simulate's load_gcode ignores --machine (a program using data not given refused)",
     "ui/cli.py",
     "work_offsets=_parse_work_offsets(args.work_offset),\n"
     "                          feed_override=args.feed_override, machine=args.machine,",
     "work_offsets=_parse_work_offsets(args.work_offset),\n"
     "                          feed_override=args.feed_override, machine=None,"),
    ("simulate --machine", "simulate prints the assumption warnings only with --quiet",
     "ui/cli.py",
     "        if not args.quiet:\n"
     "            for w in plan.warnings:  # what --machine fresh assumed\n"
     "                print(f\"warning: {path}:{w['line']}: {w['message']}\")\n"
     "        traj = plan.discretize(",
     "        if args.quiet:\n"
     "            for w in plan.warnings:  # what --machine fresh assumed\n"
     "                print(f\"warning: {path}:{w['line']}: {w['message']}\")\n"
     "        traj = plan.discretize("),
    ("simulate --machine", "the run file's scenario does not record the machine",
     "ui/cli.py",
     '"machine": args.machine, "payload_kg": args.payload or 0.0,',
     '"payload_kg": args.payload or 0.0,'),
    ("simulate --machine", "--machine without --gcode is accepted (left out of the --gcode-only options)",
     "ui/cli.py",
     "                               or args.feed_override != 1.0 or args.tool_table is not None\n"
     "                               or args.machine is not None):",
     "                               or args.feed_override != 1.0 or args.tool_table is not None):"),
    # -- G43 without H: the tool loaded by M6 --
    ("G43 loaded tool", "G43 without H takes the tool T selected, not the one M6 loaded",
     "reference/gcode/interpreter.py",
     "        h = st.loaded\n",
     "        h = st.tool\n"),
    ("G43 loaded tool", "G43 H0 is taken for the empty spindle (length 0 and a warning instead of the tool table's H0 or a refusal)",
     "reference/gcode/interpreter.py",
     "empty = hw is None and not h  # the spindle is empty (no T.. M6 yet, or T0 M6)",
     "empty = not h  # the spindle is empty (no T.. M6 yet, or T0 M6)"),
    ("G43 loaded tool", "T0 M6 (the empty spindle) is not empty for G43: 'no tool length for T0' instead of the warning",
     "reference/gcode/interpreter.py",
     "empty = hw is None and not h  # the spindle is empty (no T.. M6 yet, or T0 M6)",
     "empty = hw is None and h is None  # the spindle is empty (no T.. M6 yet, or T0 M6)"),
    ("G43 loaded tool", "a loaded tool without a length is refused as 'H<n>' (the refusal's branch tests h, not the H word)",
     "reference/gcode/interpreter.py",
     'f"(tool_lengths has {sorted(tools)})" if hw is not None else',
     'f"(tool_lengths has {sorted(tools)})" if h is not None else'),
]

#: The test files run on a feature's bugs, chosen by file NAME only (the reviewer had not read them).
TESTS = {
    "payload limit": ["tests/test_hardening_s8.py", "tests/test_hardening_api.py", "tests/test_robots.py"],
    "torque refusal message": ["tests/test_hardening_s8.py", "tests/test_own_controller.py", "tests/test_contracts_wave3_lead.py"],
    "sensitivity verdict line": ["tests/test_hardening_s8.py", "tests/test_contracts_studies.py", "tests/test_hardening_studies.py"],
    "study count line": ["tests/test_hardening_s8.py", "tests/test_contracts_studies.py", "tests/test_hardening_studies.py"],
    "etd4 refresh": ["tests/test_hardening_s8.py", "tests/test_integrators_etd.py", "tests/test_hardening_api.py"],
    "simulate --machine": ["tests/test_hardening_s8.py", "tests/test_gcode.py", "tests/test_contracts_wiring.py"],
    "G43 loaded tool": ["tests/test_hardening_s8.py", "tests/test_gcode_words.py", "tests/test_gcode_linuxcnc.py"],
}

_PAYLOAD = r'''
import contextlib
import copy
import io
import os
import tempfile
from pkm_pin.description.quantities import read_toml
from pkm_pin.description.resources import robot_file
from pkm_pin.description.setup import parse_setup
from pkm_pin.exceptions import PkmError
from pkm_pin.robot import load_robot
from pkm_pin.studies.study import load_study
from pkm_pin.ui.cli import main
path = str(robot_file("delta", "setup"))
d = tempfile.mkdtemp()


def show(label, f):
    try:
        print(label, "ok", f())
    except PkmError as exc:
        print(label, type(exc).__name__, str(exc).replace(path, "<FILE>").replace(d, "<D>"))
    except Exception as exc:
        print(label, "TRACEBACK", type(exc).__name__, exc)


show("at the limit", lambda: load_robot("delta", 2.1).payload)
show("500", lambda: load_robot("delta", 500.0).payload)
show("simplified", lambda: load_robot("delta", 0.21, simplified_payload=3.0).payload)
base = read_toml(path)
for sec, key, val in (("sweep", "payloads_kg", [0.0, 2.5]), ("scenarios", "model_payload_kg", 2.2)):
    data = copy.deepcopy(base)
    data[sec][key] = val
    show(f"setup {sec}.{key}", lambda: parse_setup(data, 3, source=path).payload_max)
st = os.path.join(d, "s.toml")
with open(st, "w") as f:
    f.write('[study]\nname = "s"\nrobot = "delta"\nscenarios = ["sweep"]\ncontrollers = ["pidff"]\n'
            'design = "list"\nsweep_payloads_kg = [0.0, 0.21, 3.0]\n\n[[case]]\ndelay = 0\n')
show("study", lambda: load_study(st).name)
prog = os.path.join(d, "p.ngc")
with open(prog, "w") as f:
    f.write("G21 G90\nG0 X0 Y0 Z-460\nG1 X1 F600\nM2\n")
buf = io.StringIO()
with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
    try:
        code = main(["simulate", "delta", "--gcode", prog, "--payload", "500", "--out", os.path.join(d, "r.npz")])
    except SystemExit as exc:
        code = exc.code
print("cli", code, buf.getvalue().replace(d, "<D>").replace(path, "<FILE>").strip()[-400:])
'''

_TORQUE = r'''
import numpy as np
from pkm_pin.control.base import controller_torque
from pkm_pin.exceptions import PkmError


class Mine:
    name = "mine"

    def __init__(self, out):
        self.out = out

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return self.out


q = np.zeros(3)
for out in ("abc", [None, None, None], [1.0, "x", 2.0], {"a": 1}, "y" * 200, [1.0, 2.0]):
    try:
        print("ok", controller_torque(Mine(out), 7, q, q, 0.007).tolist())
    except PkmError as exc:
        print(type(exc).__name__, exc)
'''

_SENSITIVITY = r'''
import numpy as np
from pkm_pin.studies.designs import Factor, sensitivity, sensitivity_text
fs = [Factor("delay", low=0.0, high=2.0)]


def rows(n, label, ff, pidff=1.0):
    out = []
    for i in range(n):
        base = {"label": label, "status": "ok", "reading.delay": 2.0 * i / n}
        out.append({**base, "controller": "pidff", "rmse_T_mm": pidff})
        out.append({**base, "controller": "ff-st-smc", "rmse_T_mm": ff})
    return out


for n, label, ff in ((32, "a", 0.5), (40, "b", 1.0), (40, "c", 1.25), (10, "d", 0.5), (31, "e", 0.5)):
    s = sensitivity(rows(n, label, ff), fs, resamples=10)
    print(s == {label: []}, sensitivity_text(s))
'''

_STUDY_LINE = r'''
import contextlib
import io
import tempfile
from pathlib import Path
from pkm_pin.ui import cli
d = Path(tempfile.mkdtemp())
(d / "s.toml").write_text('[study]\nname = "w3s8"\nrobot = "delta"\nscenarios = ["sweep"]\n'
                          'controllers = ["pidff"]\ndesign = "list"\ncycles = 1\n'
                          'sweep_accels_g = [5.0]\nsweep_payloads_kg = [0.0]\n'
                          '[[case]]\ndelay = 0\n[[case]]\ndelay = 0\n[[case]]\ndelay = 1\n')


def study(label, *extra):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = cli.main(["study", str(d / "s.toml"), "--out", str(d / "out"), "--workers", "0", *extra])
    line = out.getvalue().strip().splitlines()[-1].split("; estimate")[0].split(" in ")[0]
    print(label, "exit", code, line)


study("dry run", "--dry-run")
study("first")
study("rerun")
files = sorted((d / "out" / "cases").glob("*.json"))
print("stored", len(files))
for f in files:
    if '"reading.delay": 0,' in f.read_text():
        f.unlink()
study("dry run after delay=0 deleted", "--dry-run")
study("after delay=0 deleted")
'''

_REFRESH = r'''
import copy
from pkm_pin.description.quantities import read_toml
from pkm_pin.description.resources import robot_file
from pkm_pin.description.setup import parse_setup
from pkm_pin.exceptions import PkmError
from pkm_pin.robot import check_refresh, load_robot
from pkm_pin.studies.scenarios import plant_options
path = str(robot_file("delta", "setup"))


def show(label, f):
    try:
        print(label, "ok", f())
    except PkmError as exc:
        print(label, type(exc).__name__, str(exc).replace(path, "<FILE>"))
    except Exception as exc:
        print(label, "TRACEBACK", type(exc).__name__, exc)


for r, integ in ((2e-3, "etd4"), (0.0, "etd4"), (-1e-3, "etd4"), (1e4, "etd4"), (1e5, "etd4"), (1e-3, "rk4"), (1e-3, "rk2")):
    show(f"check {r} {integ}", lambda: check_refresh(r, integ, "refresh", "integrator"))
show("load_robot etd4", lambda: load_robot("delta", integrator="etd4", refresh=2e-3).plant._step.refresh)
show("load_robot no integrator", lambda: load_robot("delta", refresh=2e-3).plant._step.refresh)
base = read_toml(path)
for plant in ({"integrator": "etd4", "refresh": {"value": 4.0, "unit": "ms", "source": "p"}},
              {"refresh": {"value": 4.0, "unit": "ms", "source": "p"}},
              {"integrator": "etd4", "refresh": {"value": 0.0, "unit": "ms", "source": "p"}}):
    data = copy.deepcopy(base)
    data["plant"] = plant
    show(f"setup {plant}", lambda: plant_options(parse_setup(data, 3, source=path)))
'''

_MACHINE = r'''
import contextlib
import io
import os
import tempfile
from pkm_pin.sim.runs import Run
from pkm_pin.ui.cli import main
d = tempfile.mkdtemp()
prog = os.path.join(d, "p.ngc")
with open(prog, "w") as f:
    f.write("G21 G90\nG0 X0 Y0 Z-460\nG55 G1 X2 F600\nG1 X4\nM2\n")


def cli(label, *argv):
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        try:
            code = main(list(argv))
        except SystemExit as exc:
            code = exc.code
    lines = [ln for ln in buf.getvalue().replace(d, "<D>").splitlines() if "warning" in ln or "error" in ln or "--" in ln]
    print(label, code, lines[:4])


out = os.path.join(d, "r.npz")
cli("fresh", "simulate", "delta", "--gcode", prog, "--machine", "fresh", "--out", out)
run = Run.load(out)
print("scenario", {k: str(run.meta.scenario.get(k)).replace(d, "<D>") for k in ("machine", "gcode")} if run.meta.scenario else None)
print("trajectory warnings", (run.meta.trajectory or {}).get("warnings"))
cli("fresh quiet", "simulate", "delta", "--gcode", prog, "--machine", "fresh", "--quiet", "--out", os.path.join(d, "q.npz"))
cli("not fresh", "simulate", "delta", "--gcode", prog, "--out", os.path.join(d, "n.npz"))
cli("no gcode", "simulate", "delta", "--scenario", "1", "--cycles", "1", "--machine", "fresh", "--out", os.path.join(d, "s.npz"))
'''

_G43 = r'''
import os
import tempfile
from pkm_pin.exceptions import PkmError
from pkm_pin.reference.gcode import MachineLimits, load_gcode
lim = MachineLimits(speed=1.0, accel=10.0, jerk=1000.0)
d = tempfile.mkdtemp()


def plan(label, text, **kw):
    path = os.path.join(d, "p.ngc")
    with open(path, "w") as f:
        f.write(text)
    try:
        p = load_gcode(path, lim, start=[0.0, 0.0, -0.46], **kw)
        print(label, "end", [round(float(x), 6) for x in p.discretize(1e-3).X[-1]], "warnings", [w["message"] for w in p.warnings])
    except PkmError as exc:
        print(label, type(exc).__name__, str(exc).replace(d, "<D>"))


lengths = {1: 0.010, 2: 0.020, 0: 0.005}
plan("T1 M6 / T2 / G43", "G21 G90\nT1 M6\nT2\nG43\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths=lengths)
plan("T1 M6 T2 G43 one line", "G21 G90\nT1 M6\nT2 G43\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths=lengths)
plan("no M6 / G43", "G21 G90\nT2\nG43\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths=lengths)
plan("T0 M6 / G43", "G21 G90\nT0 M6\nG43\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths={1: 0.01})
plan("G43 H0 given", "G21 G90\nG43 H0\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths=lengths)
plan("G43 H0 not given", "G21 G90\nG43 H0\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths={1: 0.01})
plan("T3 M6 / G43 no length", "G21 G90\nT3 M6\nG43\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths={1: 0.01})
plan("H3 no length", "G21 G90\nT1 M6\nG43 H3\nG1 X0 Y0 Z-400 F600\nM2\n", tool_lengths={1: 0.01})
'''

PROBES = {"payload limit": _PAYLOAD, "torque refusal message": _TORQUE,
          "sensitivity verdict line": _SENSITIVITY, "study count line": _STUDY_LINE,
          "etd4 refresh": _REFRESH, "simulate --machine": _MACHINE, "G43 loaded tool": _G43}

_NEW = "tests/test_contracts_wave3_s8harden.py"
_S8 = "tests/test_hardening_s8.py"
#: For every bug, the one test that catches it: (written after the first measurement?, file, test).
CATCHERS = {
    "a payload exactly at payload_max is refused (< instead of <=)":
        (False, _S8, "test_load_robot_takes_the_limit_from_the_robot_file"),
    "the grams hint multiplies by 1000 (500 g shown as 500000 kg)":
        (False, _S8, "test_load_robot_refuses_a_payload_above_the_robots_limit_in_one_line"),
    "the setup's own sweep payloads are not checked against payload_max":
        (True, _NEW, "test_the_setup_files_sweep_payloads_are_checked_against_its_limit"),
    "load_robot's simplified_payload refusal names the key 'payload'":
        (False, _S8, "test_load_robot_refuses_a_payload_above_the_robots_limit_in_one_line"),
    "simulate checks --payload against the limit only with --cycle (--gcode --payload 500 runs the program first)":
        (True, _NEW, "test_simulate_gcode_names_the_payload_option_it_refuses"),
    "a study's sweep_payloads_kg refusal does not name the study file":
        (False, _S8, "test_study_sweep_payloads_above_the_limit_are_refused_when_read"),
    "the torque's repr is quoted a second time ('abc' shown as \"'abc'\")":
        (False, _S8, "test_a_bad_torques_value_is_quoted_once"),
    "the refused torque is shown by str, not repr (a string torque loses its quotes)":
        (False, _S8, "test_a_bad_torques_value_is_quoted_once"),
    "the refused torque's repr truncated at the wrong end (a long one shown by its last 80 characters)":
        (True, _NEW, "test_a_long_refused_torque_shows_the_start_of_its_repr"),
    "exactly 32 points of a constant verdict reported as fewer than 32 (> instead of >=)":
        (True, _NEW, "test_a_constant_verdict_at_exactly_32_points_is_called_constant"),
    "a constant verdict of 0 % (a tie) is taken for too few points (truthiness)":
        (True, _NEW, "test_a_constant_tie_is_called_a_tie"),
    "the constant verdict printed x100 (already a percentage)":
        (False, _S8, "test_a_constant_verdict_is_called_constant_not_too_few_samples"),
    "the too-few line counts the (empty) indices, not the points: '0 points'":
        (False, _S8, "test_too_few_points_still_ask_for_32_samples"),
    "a tie (0 %) reported as a win (>= 0 instead of > 0)":
        (True, _NEW, "test_a_constant_tie_is_called_a_tie"),
    "the distinct keys counted as a list (identical cases counted as computed)":
        (False, _S8, "test_study_line_counts_identical_cases_as_shared"),
    "the identical count leaves out the cached cases (a rerun reports its cached cases as identical)":
        (False, _S8, "test_study_line_counts_identical_cases_as_shared"),
    "the usual line gains ', 0 identical to a computed one' (shown when there are none)":
        (False, _S8, "test_study_line_counts_identical_cases_as_shared"),
    "--dry-run counts every missing case as to run (identical ones too)":
        (False, _S8, "test_study_dry_run_counts_identical_cases_once"),
    "a refresh of 0 s is accepted (the low end closed)":
        (False, _S8, "test_load_robot_refuses_a_bad_refresh_in_one_line"),
    "every integrator is taken to keep a linearisation (refresh accepted with rk4)":
        (False, _S8, "test_load_robot_refuses_a_bad_refresh_in_one_line"),
    "[plant] refresh without integrator is checked as if etd4 (passes the file, refused later by load_robot without the file)":
        (False, _S8, "test_a_bad_plant_refresh_names_the_file_the_key_and_what_is_allowed"),
    "the refresh has no upper bound (1e5 s accepted)":
        (False, _S8, "test_load_robot_refuses_a_bad_refresh_in_one_line"),
    "simulate's load_gcode ignores --machine (a program using data not given refused)":
        (False, _S8, "test_simulate_gcode_takes_machine_fresh_and_records_it"),
    "simulate prints the assumption warnings only with --quiet":
        (False, _S8, "test_simulate_gcode_takes_machine_fresh_and_records_it"),
    "the run file's scenario does not record the machine":
        (False, _S8, "test_simulate_gcode_takes_machine_fresh_and_records_it"),
    "--machine without --gcode is accepted (left out of the --gcode-only options)":
        (False, _S8, "test_simulate_machine_goes_with_gcode"),
    "G43 without H takes the tool T selected, not the one M6 loaded":
        (False, _S8, "test_g43_without_h_uses_the_loaded_tool_not_the_selected_one"),
    "G43 H0 is taken for the empty spindle (length 0 and a warning instead of the tool table's H0 or a refusal)":
        (True, _NEW, "test_g43_h0_reads_register_0_of_the_tool_lengths"),
    "T0 M6 (the empty spindle) is not empty for G43: 'no tool length for T0' instead of the warning":
        (True, _NEW, "test_t0_m6_empties_the_spindle_for_g43_without_h"),
    "a loaded tool without a length is refused as 'H<n>' (the refusal's branch tests h, not the H word)":
        (False, _S8, "test_g43_without_h_names_the_loaded_tool_when_its_length_is_missing"),
}
