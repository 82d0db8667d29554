# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``core``: realistic one-line bugs in session 6's core features
(issues 21 and 23: ControllerError, joint-side gains, the ``gains.*`` factor, SALib's indices,
the study's report line, the reference cache, the plant's fast paths), written by a reviewer who
read only their code and docs (src/pkm_pin, docs/, ``--help``), never the tests. Loaded by
:func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_core.json
"""

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- ControllerError: an exception of a user's controller as one line, exit 2 ---------------
    ("controller errors", "a torque error's time printed in ms but labelled s",
     "control/base.py",
     'f"torque({k}, q, qd) at t = {t:.6f} s", exc) from None',
     'f"torque({k}, q, qd) at t = {t * 1e3:.6f} s", exc) from None'),
    ("controller errors", "a user's controller named by its class alone (module left out)",
     "control/base.py",
     'return f"{name} ({cls.__module__}:{cls.__qualname__})"',
     'return f"{name} ({cls.__qualname__})"'),
    ("controller errors", "a shipped controller's error names its module:Class too",
     "control/base.py",
     'if cls.__module__.split(".", 1)[0] == "pkm_pin":',
     'if cls.__module__ == "pkm_pin":'),
    ("controller errors", "reset() errors other than ValueError/TypeError escape as tracebacks",
     "control/base.py",
     'except Exception as exc:\n        raise ControllerError(controller_label(controller), "reset(ctx)"',
     'except (ValueError, TypeError) as exc:\n        raise ControllerError(controller_label(controller), "reset(ctx)"'),
    ("controller errors", "the CLI exits 1, not 2, on a pkm_pin error",
     "ui/cli.py",
     'print(f"pkm-pin {args.command}: error: {_cli_message(exc, args)}", file=sys.stderr)\n        return 2',
     'print(f"pkm-pin {args.command}: error: {_cli_message(exc, args)}", file=sys.stderr)\n        return 1'),
    ("controller errors", "the file-path hint keeps the folder ('give ctls/my_ctl:PD')",
     "control/imported.py",
     # (the line as fixed after the before measurement: a Windows path's folders and drive)
     r'mod = re.split(r"[\\/]", spec.rsplit(":", 1)[0])[-1].removesuffix(".py")',
     'mod = spec.rsplit(":", 1)[0].removesuffix(".py")'),
    ("controller errors", "a 'my_ctl.py:Class' path (no folder) gets no hint (whole spec tested)",
     "control/imported.py",
     'if isinstance(spec, str) and ":" in spec and (spec.split(":")[0].endswith(".py")',
     'if isinstance(spec, str) and ":" in spec and (spec.endswith(".py")'),
    # -- joint-side gains: motor-side gains converted by the law's exponents ------------------
    ("joint-side gains", "motor-side gains converted by N x p, not N**p",
     "control/gains.py",
     "f = float(ratio) ** motor_to_joint[k]",
     "f = float(ratio) * motor_to_joint[k]"),
    ("joint-side gains", "CT-ST-SMC's K2 converted x sqrt(N), not / sqrt(N) (exponent sign)",
     "control/laws.py",
     '{"Lambda": 0.0, "K1": 0.0, "K2": -0.5, "K3": -1.0}',
     '{"Lambda": 0.0, "K1": 0.0, "K2": 0.5, "K3": -1.0}'),
    ("joint-side gains", "FF-ST-SMC's K2 converted x N**0.5, not x N**1.5",
     "control/laws.py",
     '{"Lambda": 0.0, "K1": 2.0, "K2": 1.5, "K3": 1.0}',
     '{"Lambda": 0.0, "K1": 2.0, "K2": 0.5, "K3": 1.0}'),
    ("joint-side gains", "an override writes into the setup's own gain table (no copy)",
     "control/registry.py",
     "values = dict(setup.gain_table(name).values)",
     "values = setup.gain_table(name).values"),
    ("joint-side gains", "joint-side gains converted whenever a gear ratio is given",
     "control/registry.py",
     'if setup.gains_side == "motor":  # the file\'s gains act at the motor',
     'if setup.gear_ratio is not None:  # the file\'s gains act at the motor'),
    # -- the gains.* factor ------------------------------------------------------------------
    ("gains factor", "gains.* replaces a controller's own gains.<ctl>.* (not their product)",
     "studies/factors.py",
     'scale = f.scales["*"] * (1.0 if scale is None else scale)',
     'scale = f.scales["*"]'),
    ("gains factor", "gains.* alone leaves the case's gains unscaled",
     "studies/scenarios.py",
     'if f.gains.get(controller) or controller in f.scales or "*" in f.scales:',
     "if f.gains.get(controller) or controller in f.scales:"),
    ("gains factor", "a study's gain replacement loses against the setup file's gain",
     "studies/scenarios.py",
     "base = {**base, **(gains or {})}",
     "base = {**(gains or {}), **base}"),
    ("gains factor", "log-uniform levels drawn as 10**(natural log) (wrong base)",
     "studies/designs.py",
     "return float(math.exp(math.log(self.low) + u * (math.log(self.high)",
     "return float(10 ** (math.log(self.low) + u * (math.log(self.high)"),
    ("gains factor", "study gains checked against the class's signature, not __init__'s",
     "studies/designs.py",
     "sig = inspect.signature(load_controller_class(ctl).__init__)",
     "sig = inspect.signature(load_controller_class(ctl))"),
    ("gains factor", "a required gain left out of the study passes (default None tested)",
     "studies/designs.py",
     "missing = [p.name for p in params if p.default is p.empty and p.name not in values]",
     "missing = [p.name for p in params if p.default is None and p.name not in values]"),
    # -- SALib's delta / S1 of the verdict ------------------------------------------------------
    ("sensitivity indices", "the wins count counts the losses",
     "studies/designs.py",
     "wins = int(np.sum(y > 0))",
     "wins = int(np.sum(y < 0))"),
    ("sensitivity indices", "exactly MIN_POINTS (32) points get no indices",
     "studies/designs.py",
     "if len(pts) < MIN_POINTS or np.ptp(y) == 0:",
     "if len(pts) <= MIN_POINTS or np.ptp(y) == 0:"),
    ("sensitivity indices", "the improvement divided by the proposed controller's RMSE",
     "studies/designs.py",
     "out.setdefault(label, []).append((dict(point), 100.0 * (a - b) / a))",
     "out.setdefault(label, []).append((dict(point), 100.0 * (a - b) / b))"),
    ("sensitivity indices", "an incomplete run's RMSE enters the verdict (only lost dropped)",
     "studies/designs.py",
     'if r.get("status") == "ok":',
     'if r.get("status") != "lost":'),
    ("sensitivity indices", "delta's confidence half-width is S1's",
     "studies/designs.py",
     '"delta_conf": float(res[f"{d}_conf"][i])',
     '"delta_conf": float(res["S1_conf"][i])'),
    # -- the study's last line and the cache accounting ------------------------------------------
    ("study report line", "the line swaps computed and from-the-cache",
     "ui/cli.py",
     'f"{st.name}: {len(rows)} cases ({n_distinct} computed{shared}, {n_cached} from "',
     'f"{st.name}: {len(rows)} cases ({n_cached} computed{shared}, {n_distinct} from "'),
    ("study report line", "a cache entry not of its case counted as from the cache",
     "ui/cli.py",
     "n_cached = sum(cache.get(k, c) is not None",
     "n_cached = sum(cache.get(k) is not None"),
    ("study report line", "error rows are not cached (a rerun recomputes them)",
     "studies/executor.py",
     'if row["status"] != "lost":',
     'if row["status"] not in ("lost", "error"):'),
    ("study report line", "a row marked uncached (worker mismatch) is cached all the same",
     "studies/executor.py",
     "if cache is not None and not uncached:",
     "if cache is not None:"),
    # -- the in-process reference cache ------------------------------------------------------
    ("reference cache", "the cycles count left out of the reference's key",
     "studies/scenarios.py",
     "for part in (robot_name, robot.params, robot.payload, setup, sc, cycles, cycle):",
     "for part in (robot_name, robot.params, robot.payload, setup, sc, cycle):"),
    ("reference cache", "the budget compares the number of references with the bytes",
     "studies/scenarios.py",
     "while sum(n for _, n in _REFERENCES.values()) > REFERENCE_CACHE_BYTES:",
     "while len(_REFERENCES) > REFERENCE_CACHE_BYTES:"),
    ("reference cache", "over budget the newest reference is evicted, not the oldest",
     "studies/scenarios.py",
     "_REFERENCES.popitem(last=False)",
     "_REFERENCES.popitem()"),
    ("reference cache", "a hit is moved to the eviction end (most recent evicted first)",
     "studies/scenarios.py",
     "_REFERENCES.move_to_end(key)",
     "_REFERENCES.move_to_end(key, last=False)"),
    ("reference cache", "the cache keeps the planned object the first caller gets (no copy)",
     "studies/scenarios.py",
     "_REFERENCES[key] = (_traj_copy(traj), size)",
     "_REFERENCES[key] = (traj, size)"),
    # -- the plant's fast paths ------------------------------------------------------------------
    ("plant fast paths", "the stages' friction added to the torque (sign)",
     "dynamics/plant.py",
     "buf[i] = t - (b * x + c * th(x / s))",
     "buf[i] = t + (b * x + c * th(x / s))"),
    ("plant fast paths", "the stages' viscous and Coulomb coefficients swapped",
     "dynamics/plant.py",
     "held = list(zip(self._iv_list, np.asarray(tau_act, dtype=float).tolist(), visc, coul,",
     "held = list(zip(self._iv_list, np.asarray(tau_act, dtype=float).tolist(), coul, visc,"),
    ("plant fast paths", "a divergence reports the non-finite state, not the last finite one",
     "dynamics/plant.py",
     "raise DivergenceError(t_ok, q, v, self.mech.residual_norm(q),",
     "raise DivergenceError(t_ok, qn, vn, self.mech.residual_norm(qn),"),
    ("plant fast paths", "a divergence's time one substep late",
     "dynamics/plant.py",
     "t_ok = self.t + k * h",
     "t_ok = self.t + (k + 1) * h"),
    ("plant fast paths", "the finiteness test misses NaN (isinf of the sum)",
     "dynamics/plant.py",
     "if not math.isfinite(total) and not (",
     "if math.isinf(total) and not ("),
    ("plant fast paths", "the residual is the sum over closures, not the largest",
     "dynamics/mechanism.py",
     "            if out is None or x > out:\n                out = x",
     "            out = x if out is None else out + x"),
    ("plant fast paths", "the residual reads the frames without updating the kinematics at q",
     "dynamics/mechanism.py",
     "pin.forwardKinematics(m, d, q)\n        frame = pin.updateFramePlacement",
     "frame = pin.updateFramePlacement"),
    ("plant fast paths", "plate_pose reads the frame without the kinematics at q_tree",
     "robot.py",
     "pin.forwardKinematics(m, d, q_tree)  # then the plate's frame only (once a period)",
     "# the kinematics at q_tree are current (the step computed them): the plate's frame only"),
    ("plant fast paths", "the rod forces solve with the full settings, not the stages'",
     "dynamics/plant.py",
     "a = self._stage_acceleration(q, v, tau_act)",
     "a = self.acceleration(q, v, tau_act)"),
]

#: The test files run on a feature's bugs, chosen by file name only (not read before the
#: "before" measurement).
TESTS = {
    "controller errors": ["tests/test_own_controller.py", "tests/test_controllers.py",
                          "tests/test_contracts_wave2.py"],
    "joint-side gains": ["tests/test_gearbox.py", "tests/test_controllers.py",
                         "tests/test_own_controller.py"],
    "gains factor": ["tests/test_study_factors.py", "tests/test_contracts_studies.py",
                     "tests/test_contracts_wave2.py"],
    "sensitivity indices": ["tests/test_spider4_sensitivity_tool.py",
                            "tests/test_study_factors.py", "tests/test_contracts_studies.py"],
    "study report line": ["tests/test_contracts_studies.py", "tests/test_hardening_studies.py",
                          "tests/test_progress.py"],
    "reference cache": ["tests/test_speed.py", "tests/test_contracts_studies.py"],
    "plant fast paths": ["tests/test_plant.py", "tests/test_speed.py",
                         "tests/test_contracts_physics.py", "tests/test_mutation_dynamics.py"],
}

#: What a user sees of each feature: a short script printing it (``--verify``).
_CONTROLLER_ERRORS = r'''
import contextlib
import io
import sys
import tempfile
from pathlib import Path
import numpy as np
from pkm_pin.control import imported as I
from pkm_pin.control.base import controller_label, controller_torque, reset_controller
from pkm_pin.control.laws import PIDFF
from pkm_pin.exceptions import ParameterError
from pkm_pin.ui import cli
d = Path(tempfile.mkdtemp())
sys.path.insert(0, str(d))
(d / "w3ctl.py").write_text(
    "class Bad:\n"
    "    def reset(self, ctx):\n"
    "        raise KeyError('Kp')\n"
    "    def torque(self, k, q, qd):\n"
    "        return [1.0, 2.0][k]\n"
    "class BadTorque(Bad):\n"
    "    def reset(self, ctx):\n"
    "        pass\n"
    "    def torque(self, k, q, qd):\n"
    "        return [0.0] * len(q) if k < 3 else 1.0 / 0.0\n")
bad = I.load_controller_class("w3ctl:Bad")()
print("label", controller_label(bad), "|", controller_label(object.__new__(PIDFF)))
for label, call in (("reset", lambda: reset_controller(bad, None)),
                    ("torque", lambda: controller_torque(bad, 7, np.zeros(3), np.zeros(3),
                                                         0.0125))):
    try:
        call()
        print(label, "no error")
    except Exception as exc:
        print(label, type(exc).__name__, exc)
for spec in ("my_ctl.py:PDGravity", "ctls/my_ctl.py:PDGravity", "ctls/my_ctl:PDGravity"):
    try:
        I.load_controller_class(spec)
        print(spec, "loaded")
    except ParameterError as exc:
        print(spec, exc)
for ctl in ("w3ctl:Bad", "w3ctl:BadTorque"):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = cli.main(["simulate", "delta", "--controller", ctl, "--cycles", "1",
                         "--out", str(d / "r.npz")])
    print("cli", ctl, "exit", code, err.getvalue().strip().replace(str(d), "D"))
'''
_JOINT_GAINS = r'''
from dataclasses import replace
from pkm_pin.control.gains import joint_side_gains
from pkm_pin.control.laws import CTSTSMC, FFSTSMC, PIDFF
from pkm_pin.control.registry import file_gains_at_joint, setup_gains
from pkm_pin.robot import robot_setup
one = {"Lambda": 1.0, "K1": 1.0, "K2": 1.0, "K3": 1.0}
print("pidff N=4", joint_side_gains(PIDFF.MOTOR_TO_JOINT, {"Kp": 2.0, "Kd": [1.0, 3.0], "Ki": 1.0}, 4.0))
for cls in (FFSTSMC, CTSTSMC):
    print(cls.name, "N=4", joint_side_gains(cls.MOTOR_TO_JOINT, one, 4.0))
base = robot_setup("delta")
print("file side", base.gains_side, "ratio", base.gear_ratio)
class R:
    n = 3
    def __init__(self, setup):
        self.setup = setup
    def require_setup(self, what):
        return self.setup
for side, ratio in (("joint", None), ("joint", 9.0), ("motor", 9.0)):
    s = replace(base, gains_side=side, gear_ratio=ratio)
    for name in ("pidff", "ff-st-smc", "ct-st-smc"):
        print(side, ratio, name, "file", {k: v for k, v in sorted(file_gains_at_joint(s, name).items())})
    print(side, ratio, "setup_gains Kp=5", setup_gains(R(s), "pidff", {"Kp": 5.0}).to_dict())
    print(side, ratio, "setup_gains after", setup_gains(R(s), "pidff").to_dict())
'''
_GAINS_FACTOR = r'''
import sys
import tempfile
from pathlib import Path
from pkm_pin.studies import factors as F
from pkm_pin.studies.designs import Factor
from pkm_pin.studies.scenarios import _case_files
from pkm_pin.studies.study import load_study
f = F.facts("delta", {"gains.*": 2.0, "gains.pidff.*": 3.0, "gains.pidff.Kp": 10.0})
print("pidff", F.case_gains("pidff", {"Kp": 1.0, "Kd": [1.0, 2.0]}, f))
print("ff-st-smc", F.case_gains("ff-st-smc", {"K1": 1.0, "K2": [2.0]}, f))
print("none", F.case_gains("pidff", {"Kp": 1.0}, F.facts("delta", {})))
for ctl, gains, ov in (("pidff", None, {"gains.*": 2.0}), ("pidff", {"Kp": 7.0}, {"gains.*": 2.0}),
                       ("ff-st-smc", {"K1": 0.5}, {"gains.*": 0.5, "gains.ff-st-smc.*": 4.0}),
                       ("pidff", None, {"gains.pidff.Kd": 3.0})):
    print("case files", ctl, gains, ov, _case_files("delta", ctl, gains, ov)[2])
lv = Factor("gains.*", low=0.5, high=2.0, log=True)
print("log levels", [round(lv.at(u), 9) for u in (0.0, 0.25, 0.5, 0.75)])
for v in (0.0, -1.0, 0.5, True):
    try:
        print("level", v, F.check_level("gains.*", v))
    except Exception as exc:
        print("level", v, type(exc).__name__, exc)
d = Path(tempfile.mkdtemp())
sys.path.insert(0, str(d))
(d / "w3pd.py").write_text(
    "class PD:\n    def __init__(self, Kp, Kd=1.0):\n        self.Kp, self.Kd = Kp, Kd\n"
    "    def reset(self, ctx):\n        pass\n    def torque(self, k, q, qd):\n        return -self.Kp * q\n"
    "class Any:\n    def __init__(self, **kw):\n        self.kw = kw\n"
    "    def reset(self, ctx):\n        pass\n    def torque(self, k, q, qd):\n        return q\n")
def study(ctl, gains, factors='"gains.*" = [0.5, 2.0]'):
    p = d / "s.toml"
    p.write_text('[study]\nrobot = "delta"\nscenarios = [1]\ndesign = "full-factorial"\n'
                 f'controllers = ["{ctl}"]\n[factors]\n{factors}\n[gains."{ctl}"]\n{gains}\n')
    try:
        st = load_study(p, allow_imports=True)
        print("study", ctl, gains, len(st.cases), "cases", [(c.gains, c.overrides) for c in st.cases])
    except Exception as exc:
        print("study", ctl, gains, type(exc).__name__, str(exc).replace(str(d), "D"))
study("w3pd:PD", "Kp = 2.0")
study("w3pd:PD", "Kp = 2.0\nKi = 1.0")
study("w3pd:PD", "Kd = 2.0")
study("w3pd:Any", "Ki = 1.0")
print("case files import", _case_files("delta", "w3pd:PD", {"Kp": 2.0}, {"gains.*": 3.0})[2])
'''
_SENSITIVITY = r'''
import numpy as np
from pkm_pin.studies.designs import Factor, delta_indices, sensitivity, sensitivity_text, verdicts
fs = [Factor("gains.*", low=0.5, high=2.0, log=True), Factor("setup.friction.coulomb", low=0.0, high=0.1)]
rng = np.random.default_rng(5)
def rows(n, label="1"):
    out = []
    for i in range(n):
        g, c = float(np.exp(rng.uniform(np.log(0.5), np.log(2.0)))), float(rng.uniform(0, 0.1))
        base = {"label": label, "status": "ok", "gains.*": g, "setup.friction.coulomb": c}
        out.append({**base, "controller": "pidff", "rmse_T_mm": 1.0})
        out.append({**base, "controller": "ff-st-smc", "rmse_T_mm": 0.4 + 0.6 * g + 0.01 * c})
    return out
r40 = rows(40)
v = verdicts(r40[:6], [f.name for f in fs])
print("verdicts", {k: [(p["gains.*"] > 1, round(y, 6)) for p, y in pts] for k, pts in v.items()})
print("verdict incomplete", verdicts([{"label": "x", "status": "ok", "controller": "pidff", "rmse_T_mm": 2.0},
                                      {"label": "x", "status": "incomplete", "controller": "ff-st-smc", "rmse_T_mm": 0.1}], []))
print("verdict 2 vs 1", verdicts([{"label": "x", "status": "ok", "controller": "pidff", "rmse_T_mm": 2.0},
                                   {"label": "x", "status": "ok", "controller": "ff-st-smc", "rmse_T_mm": 1.0}], []))
s = sensitivity(r40, fs, resamples=10)
print({k: [(e["factor"], round(e["delta"], 4), round(e["delta_conf"], 4), round(e["S1"], 4), e["wins"], e["points"]) for e in idx] for k, idx in s.items()})
print(sensitivity_text(s))
print(sensitivity_text(sensitivity(rows(32, "32"), fs, resamples=10)))
print(sensitivity_text(sensitivity(rows(31, "31"), fs, resamples=10)))
pts = [{"gains.*": float(g), "setup.friction.coulomb": float(0.1 * ((7 * i) % 40) / 40)} for i, g in enumerate(np.geomspace(0.5, 2, 40))]
print([(e["factor"], round(e["delta"], 4), round(e["S1"], 4)) for e in delta_indices(fs, pts, [np.log(p["gains.*"]) for p in pts], resamples=10)])
'''
_REPORT_LINE = r'''
import contextlib
import io
import json
import tempfile
from pathlib import Path
from pkm_pin.studies.executor import CaseCache, run_cases
from pkm_pin.studies.study import CaseSpec, _row
from pkm_pin.ui import cli
d = Path(tempfile.mkdtemp())
(d / "s.toml").write_text('[study]\nname = "w3"\nrobot = "delta"\nscenarios = ["sweep"]\n'
                          'controllers = ["pidff"]\ndesign = "list"\ncycles = 1\n'
                          'sweep_accels_g = [5.0]\nsweep_payloads_kg = [0.0, 0.1]\n'
                          '[[case]]\ndelay = 0\n[[case]]\ndelay = 1\n')
def study(label):
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = cli.main(["study", str(d / "s.toml"), "--out", str(d / "out"), "--workers", "0"])
    line = out.getvalue().strip().splitlines()[-1].split(" in ")[0]
    print(label, "exit", code, line)
study("first")
study("rerun")
files = sorted((d / "out" / "cases").glob("*.json"))
files[0].unlink()
study("one deleted")
row = json.loads(files[1].read_text())
row["controller"] = "ff-st-smc"
files[1].write_text(json.dumps(row))
study("one not its case")
calls = []
def fn(spec, key, keep):
    calls.append(spec.reading["delay"])
    r = _row(spec, key)
    r.update(status="error", error="ValueError: boom")
    if spec.reading["delay"] == 2:
        r["_uncached"] = True
    if spec.reading["delay"] == 3:
        r.update(status="ok", error="", n_cycles=1, rmse_T_mm=0.1)
    return r
cache = CaseCache(d / "c2")
specs = [CaseSpec("delta", 1, "1", "pidff", {"delay": k}) for k in (0, 2, 3, 3)]
for label in ("run", "rerun"):
    rows = run_cases(specs, cache=cache, workers=0, fn=fn, progress=None)
    print(label, "computed", calls, [r["status"] for r in rows], "stored", len(list(cache.cases.glob("*.json"))))
    calls.clear()
lost = _row(specs[0], "lostkey")
lost["status"] = "lost"
cache.put(lost)
print("lost stored", cache.get("lostkey") is not None)
'''
_REFERENCE_CACHE = r'''
from dataclasses import replace
import numpy as np
import pkm_pin.studies.scenarios as S
from pkm_pin.robot import load_robot, robot_setup
setup = robot_setup("delta")
robot = load_robot("delta")
longer = load_robot("delta", params=replace(robot.params, arm_length=robot.params.arm_length * 1.02), setup=setup)
planned = []
plan = S.scenario_reference
def counted(rb, st, sc, cycles=None, cycle="widened"):
    planned.append((sc.payload, cycles, cycle))
    return plan(rb, st, sc, cycles, cycle)
S.scenario_reference = counted
sc = S.get_scenario(setup, 1)
def ref(label, rb=robot, payload=sc.payload, cycles=1, cycle="widened"):
    n = len(planned)
    tr = S._cached_reference("delta", rb, setup, replace(sc, payload=payload), cycles, cycle)
    print(f"{label:<18} planned {len(planned) - n} samples {len(tr.t)} q[40] {tr.q[40].round(9).tolist()} X[40] {tr.X[40].round(9).tolist()}")
    return tr
a = ref("first")
a.q[:] = 0.0
a.X[:] = 0.0
ref("again (mutated)")
ref("2 cycles", cycles=2)
ref("fig8", cycle="fig8")
ref("payload 0.1", payload=0.1)
ref("longer arm", rb=longer)
print("cached", len(S._REFERENCES))
size = next(iter(S._REFERENCES.values()))[1]
S._REFERENCES.clear()
S.REFERENCE_CACHE_BYTES = int(2.5 * size)
ref("budget A")
ref("budget B", payload=0.01)
ref("budget A again")
ref("budget C", payload=0.02)
print("cached under 2.5 refs", len(S._REFERENCES))
ref("budget A third")
ref("budget B again", payload=0.01)
S._REFERENCES.clear()
S.REFERENCE_CACHE_BYTES = size // 2
ref("over budget", payload=0.03)
ref("over budget again", payload=0.03)
print("cached over budget", len(S._REFERENCES))
'''
_PLANT = r'''
import numpy as np
from pkm_pin.dynamics.plant import Friction
from pkm_pin.exceptions import DivergenceError
from pkm_pin.robot import load_robot
np.set_printoptions(precision=17)
fr = Friction(viscous=np.array([0.02, 0.05, 0.1]), coulomb=np.array([0.3, 0.1, 0.2]), smoothing=0.05)
for label, f in (("no friction", None), ("friction", fr)):
    r = load_robot("delta", friction=f)
    p = r.plant
    p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.1]))
    for _ in range(5):
        rep = p.step(np.array([1.0, -2.0, 0.5]), 2e-3)
    print(label, "q_act", repr(p.q_act), "qd_act", repr(p.qd_act), "residual", rep.residual)
    print(label, "rod forces", repr(r.rod_forces(p.q, p.v, np.array([1.0, -2.0, 0.5]))))
r = load_robot("delta")
p = r.plant
q0 = r.assemble_from_q(np.array([0.5, 0.6, 0.7]))
print("residual assembled", p.mech.residual_norm(q0) < 1e-12)
for i, dq in ((6, 1e-3), (9, -2e-3)):
    qb = q0.copy()
    qb[i] += dq
    qc = q0.copy()
    qc[i] += dq
    qc[(i + 5) % len(qc)] += 0.5e-3
    print("residual bent", i, "%.9e" % p.mech.residual_norm(qb), "two", "%.9e" % p.mech.residual_norm(qc))
p.reset_actuated(np.array([0.5, 0.6, 0.7]))
print("plate at q0", r.plate_pose(q0).translation.round(12).tolist())
q1 = r.assemble_from_q(np.array([0.4, 0.4, 0.4]))
r.mechanism.residual_norm(q0)
print("plate at q1", r.plate_pose(q1).translation.round(12).tolist(), "fk", r.kin.fk(np.array([0.4, 0.4, 0.4])).round(12).tolist())
p.reset_actuated(np.array([0.5, 0.6, 0.7]))
t0 = p.t
for k in range(3):
    p.step(np.array([1.0, 1.0, 1.0]), 1e-3)
try:
    for k in range(50):
        p.step(np.array([1e200, -1e200, 1e200]), 1e-3)
        print("stepped", k)
except DivergenceError as exc:
    print("diverged t", exc.t, "finite q", bool(np.isfinite(exc.q).all()), "q", exc.q[:3].round(9).tolist(), str(exc)[:90])
s4 = load_robot("spider4")
ps = s4.plant
ps.reset_actuated(s4.kin.ik(np.array([0.03, -0.02, -0.75])))
tau = np.array([2.0, -1.0, 0.5, 1.0])
print("spider4 rod forces", repr(s4.rod_forces(ps.q, ps.v, tau)))
ps.step(tau, 4e-4)
print("spider4 q_act after a step", repr(ps.q_act))
'''
PROBES = {
    'controller errors': _CONTROLLER_ERRORS,
    'joint-side gains': _JOINT_GAINS,
    'gains factor': _GAINS_FACTOR,
    'sensitivity indices': _SENSITIVITY,
    'study report line': _REPORT_LINE,
    'reference cache': _REFERENCE_CACHE,
    'plant fast paths': _PLANT,
}


#: The one test that catches each bug: ``True``: a test of tests/test_contracts_wave3_core.py,
#: written after the before measurement (docs/planted_wave3_core.json) for a missed bug;
#: ``False``: the existing test that caught it first in that measurement.
CATCHERS: dict[str, tuple[bool, str, str]] = {
    "a torque error's time printed in ms but labelled s":
        (True, 'tests/test_contracts_wave3_core.py', 'test_controller_error_line_names_module_class_the_call_and_the_time_in_seconds'),
    "a user's controller named by its class alone (module left out)":
        (False, 'tests/test_own_controller.py', 'test_a_controller_that_raises_is_one_line_naming_its_class'),
    "a shipped controller's error names its module:Class too":
        (True, 'tests/test_contracts_wave3_core.py', 'test_controller_label_module_class_only_for_a_users_class'),
    'reset() errors other than ValueError/TypeError escape as tracebacks':
        (True, 'tests/test_contracts_wave3_core.py', 'test_controller_error_line_names_module_class_the_call_and_the_time_in_seconds'),
    'the CLI exits 1, not 2, on a pkm_pin error':
        (False, 'tests/test_own_controller.py', 'test_docs_controller_runs_in_a_study_on_two_workers'),
    "the file-path hint keeps the folder ('give ctls/my_ctl:PD')":
        (True, 'tests/test_contracts_wave3_core.py', 'test_a_file_path_controller_is_told_the_bare_module_name'),
    "a 'my_ctl.py:Class' path (no folder) gets no hint (whole spec tested)":
        (False, 'tests/test_own_controller.py', 'test_a_file_path_controller_says_the_module_name_to_give'),
    'motor-side gains converted by N x p, not N**p':
        (False, 'tests/test_gearbox.py', 'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    "CT-ST-SMC's K2 converted x sqrt(N), not / sqrt(N) (exponent sign)":
        (False, 'tests/test_gearbox.py', 'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    "FF-ST-SMC's K2 converted x N**0.5, not x N**1.5":
        (False, 'tests/test_gearbox.py', 'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    "an override writes into the setup's own gain table (no copy)":
        (True, 'tests/test_contracts_wave3_core.py', 'test_setup_gains_overrides_do_not_change_the_setup_files_gains'),
    'joint-side gains converted whenever a gear ratio is given':
        (False, 'tests/test_gearbox.py', 'test_the_setup_file_says_the_side_and_motor_side_gains_are_converted'),
    "gains.* replaces a controller's own gains.<ctl>.* (not their product)":
        (False, 'tests/test_study_factors.py', 'test_a_scale_of_every_controllers_gains_multiplies_each_gain'),
    "gains.* alone leaves the case's gains unscaled":
        (False, 'tests/test_study_factors.py', 'test_a_scale_of_every_controllers_gains_multiplies_each_gain'),
    "a study's gain replacement loses against the setup file's gain":
        (True, 'tests/test_contracts_wave3_core.py', 'test_a_study_gain_replacement_is_scaled_by_gains_star_not_replaced_by_the_file'),
    'log-uniform levels drawn as 10**(natural log) (wrong base)':
        (False, 'tests/test_study_factors.py', 'test_sampled_designs_are_seeded_and_in_range'),
    "study gains checked against the class's signature, not __init__'s":
        (True, 'tests/test_contracts_wave3_core.py', 'test_an_imported_controllers_study_gains_are_checked_against_its_init'),
    'a required gain left out of the study passes (default None tested)':
        (True, 'tests/test_contracts_wave3_core.py', 'test_an_imported_controllers_study_gains_are_checked_against_its_init'),
    'the wins count counts the losses':
        (True, 'tests/test_contracts_wave3_core.py', 'test_sensitivity_counts_the_wins_and_takes_32_points'),
    'exactly MIN_POINTS (32) points get no indices':
        (True, 'tests/test_contracts_wave3_core.py', 'test_sensitivity_counts_the_wins_and_takes_32_points'),
    "the improvement divided by the proposed controller's RMSE":
        (True, 'tests/test_contracts_wave3_core.py', 'test_verdict_is_the_improvement_on_the_others_rmse_of_completed_runs'),
    "an incomplete run's RMSE enters the verdict (only lost dropped)":
        (True, 'tests/test_contracts_wave3_core.py', 'test_verdict_is_the_improvement_on_the_others_rmse_of_completed_runs'),
    "delta's confidence half-width is S1's":
        (True, 'tests/test_contracts_wave3_core.py', 'test_delta_indices_are_salibs_delta_raw_and_its_own_confidence'),
    'the line swaps computed and from-the-cache':
        (True, 'tests/test_contracts_wave3_core.py', 'test_study_last_line_counts_computed_and_cached_cases'),
    'a cache entry not of its case counted as from the cache':
        (True, 'tests/test_contracts_wave3_core.py', 'test_study_last_line_counts_computed_and_cached_cases'),
    'error rows are not cached (a rerun recomputes them)':
        (True, 'tests/test_contracts_wave3_core.py', 'test_error_rows_are_cached_and_uncached_rows_are_not'),
    'a row marked uncached (worker mismatch) is cached all the same':
        (False, 'tests/test_hardening_studies.py', 'test_a_row_the_case_function_returns_is_checked_too'),
    "the cycles count left out of the reference's key":
        (True, 'tests/test_contracts_wave3_core.py', 'test_reference_cache_plans_once_per_input_and_hands_out_copies'),
    'the budget compares the number of references with the bytes':
        (True, 'tests/test_contracts_wave3_core.py', 'test_reference_cache_budget_is_in_bytes_and_evicts_the_least_recently_used'),
    'over budget the newest reference is evicted, not the oldest':
        (True, 'tests/test_contracts_wave3_core.py', 'test_reference_cache_budget_is_in_bytes_and_evicts_the_least_recently_used'),
    'a hit is moved to the eviction end (most recent evicted first)':
        (True, 'tests/test_contracts_wave3_core.py', 'test_reference_cache_budget_is_in_bytes_and_evicts_the_least_recently_used'),
    'the cache keeps the planned object the first caller gets (no copy)':
        (False, 'tests/test_speed.py', 'test_cached_reference_is_the_planned_one_and_keyed_by_every_input'),
    "the stages' friction added to the torque (sign)":
        (False, 'tests/test_plant.py', 'test_friction_energy_balance'),
    "the stages' viscous and Coulomb coefficients swapped":
        (False, 'tests/test_plant.py', 'test_friction_energy_balance'),
    'a divergence reports the non-finite state, not the last finite one':
        (True, 'tests/test_contracts_wave3_core.py', 'test_divergence_reports_the_time_and_the_last_finite_state'),
    "a divergence's time one substep late":
        (True, 'tests/test_contracts_wave3_core.py', 'test_divergence_reports_the_time_and_the_last_finite_state'),
    'the finiteness test misses NaN (isinf of the sum)':
        (False, 'tests/test_plant.py', 'test_divergence_raises_with_time_and_state'),
    'the residual is the sum over closures, not the largest':
        (False, 'tests/test_plant.py', 'test_closure_residual_below_1um_on_a_30g_cycle'),
    'the residual reads the frames without updating the kinematics at q':
        (False, 'tests/test_plant.py', 'test_closure_residual_below_1um_on_a_30g_cycle'),
    'plate_pose reads the frame without the kinematics at q_tree':
        (True, 'tests/test_contracts_wave3_core.py', 'test_plate_pose_is_the_forward_kinematics_of_the_given_tree_configuration'),
    "the rod forces solve with the full settings, not the stages'":
        (True, 'tests/test_contracts_wave3_core.py', 'test_spider4_step_after_its_rod_forces_is_the_step_alone_to_the_bit'),
}

#: Bugs no test can catch (equivalent for every user): none.
UNCAUGHT: dict[str, str] = {}
