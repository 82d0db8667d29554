"""Plant the issue-15 audit's twelve realistic one-line bugs, one at a time, in a scratch copy of
the project, and run the behaviour tests named for each (docs/mutation.md): every bug must make
them fail. The README-number tests (tests/test_readme.py) are never run: the point is that a
named behaviour test catches each bug, not the regression numbers.

    python tools/planted_bugs.py [--keep DIR]

Prints one line per bug (caught / MISSED, the seconds it took) and exits 1 if any was missed.
Nothing in the repository is modified.

Issue 26's reviewer-written bugs (:data:`REVIEW_BUGS`, written from the code and docs only,
without reading the tests) are measured differently: each is planted alone and a pytest
selection runs on it (``-x``; default: the test files that import the touched module, or use
the touched function, :data:`REVIEW_TESTS`), and the first failing test is reported::

    python tools/planted_bugs.py --review [--only TEXT] [--files tests/a.py ...] [--json OUT]
    python tools/planted_bugs.py --verify [--only TEXT]   # each bug changes what a user sees

``--verify`` runs each bug's probe (:data:`PROBES`: a short script printing what a user sees)
on a clean and a planted copy and requires different output (the bug is not equivalent).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: (bug, file under src/pkm_pin, the line's text, the planted text, the tests that must fail).
BUGS = [
    ("the feed ignores G20 (inches)", "reference/gcode/interpreter.py",
     "feed = feed_override * fw.value * st.units / 60.0",
     "feed = feed_override * fw.value * 1e-3 / 60.0",
     ["tests/test_behaviour.py::test_g20_feed_is_inches_per_minute"]),
    ("SimplifiedModel's default split 2/3", "models/simplified.py",
     "kinematics: DeltaKinematics, split: float = 0.5,",
     "kinematics: DeltaKinematics, split: float = 2.0 / 3.0,",
     ["tests/test_behaviour.py::test_simplified_model_default_split_is_half"]),
    ("friction sign flipped in the plant's inverse dynamics", "dynamics/plant.py",
     "extra[self._iv] = -self.friction.torque(qd)",
     "extra[self._iv] = self.friction.torque(qd)",
     ["tests/test_behaviour.py::test_inverse_dynamics_friction_is_viscous_plus_smoothed_coulomb"]),
    ("CT-ST-SMC drops its Coriolis term", "control/laws.py",
     "out = M @ (rdd + u) + C @ qd + G",
     "out = M @ (rdd + u) + G",
     ["tests/test_behaviour.py::test_ct_st_smc_law_eq19_at_nonzero_error"]),
    ("super-twisting with |s| for |s|^1/2", "control/laws.py",
     'self.g["K2"] * np.sqrt(np.abs(s)) * sg',
     'self.g["K2"] * np.abs(s) * sg',
     ["tests/test_behaviour.py::test_ff_st_smc_law_eq20_at_nonzero_error"]),
    ("Baumgarte gains set to 0", "dynamics/plant.py",
     "baumgarte: tuple[float, float] = (400.0, 40.0),",
     "baumgarte: tuple[float, float] = (0.0, 0.0),",
     ["tests/test_behaviour.py::test_baumgarte_alone_holds_the_loops_closed_without_projection"]),
    ("Baumgarte sign flipped", "dynamics/plant.py",
     "cm.m_baumgarte_parameters.Kp = float(baumgarte[0])",
     "cm.m_baumgarte_parameters.Kp = -float(baumgarte[0])",
     ["tests/test_behaviour.py::test_baumgarte_alone_holds_the_loops_closed_without_projection"]),
    ("torque saturation removed", "sim/closed_loop.py",
     "tau = np.minimum(np.maximum(tau, -lim), lim)",
     "tau = tau",
     ["tests/test_behaviour.py::test_saturation_clips_the_controller_output"]),
    ("PIDFF Ki halved", "control/laws.py",
     'out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * self.integral\n        wound',
     'out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + 0.5 * g["Ki"] * self.integral\n        wound',
     ["tests/test_behaviour.py::test_pidff_law_at_nonzero_error"]),
    ("RMSE divided by N - 1", "sim/runs.py",
     "rmse_T_mm=float(np.sqrt(np.mean(np.sum(ex**2, axis=1))) * 1e3),",
     "rmse_T_mm=float(np.sqrt(np.sum(ex**2) / (len(ex) - 1)) * 1e3),",
     ["tests/test_behaviour.py::test_metrics_on_a_hand_built_run"]),
    ("rod inertia m l^2/3 instead of m l^2/12", "description/urdfgen.py",
     "i_rod = m_rod * l_rod**2 / 12.0",
     "i_rod = m_rod * l_rod**2 / 3.0",
     ["tests/test_behaviour.py::test_rod_kinetic_energy_is_that_of_a_uniform_thin_rod",
      "tests/test_behaviour.py::test_urdf_rod_inertias_match_generated"]),
    ("the Coulomb term's smoothing changed", "dynamics/plant.py",
     "self.coulomb * np.tanh(qd_act / self.smoothing)",
     "self.coulomb * np.tanh(qd_act / (2.0 * self.smoothing))",
     ["tests/test_behaviour.py::test_inverse_dynamics_friction_is_viscous_plus_smoothed_coulomb",
      "tests/test_plant.py::test_friction_energy_balance"]),
]


#: Issue 26, item 3: realistic one-line bugs written by a reviewer who read only the code and the
#: docs of each feature (src/, docs/, README.md, urdf/), never its tests.
#: (feature, bug, file under src/pkm_pin, the exact old text (once in the file), the new text).
REVIEW_BUGS = [
    # -- 1. study designs and the robustness summary -------------------------------------------
    ("studies", "full factorial ignores [baseline]: unvaried fields take the default reading",
     "studies/study.py",
     "        base = baseline.to_dict()\n",
     "        base = Reading().to_dict()\n"),
    ("studies", "one-at-a-time skips the level equal to the default reading, not the baseline",
     "studies/study.py",
     "            if r != baseline:",
     "            if r != Reading():"),
    ("studies", "sweep case label prints the payload in kg as grams",
     "studies/study.py",
     'f"{p * 1e3:.0f} g)", c, r.to_dict(),',
     'f"{p:.0f} g)", c, r.to_dict(),'),
    ("studies", "improvement relative to the proposed controller's RMSE (b), not the other's (a)",
     "studies/robustness.py",
     "return 100.0 * (a - b) / a if a > 0 else math.nan",
     "return 100.0 * (a - b) / b if b > 0 else math.nan"),
    ("studies", "robustness 'median' improvement is the mean",
     "studies/robustness.py",
     "median=float(np.median(vals)) if len(vals) else math.nan,",
     "median=float(np.mean(vals)) if len(vals) else math.nan,"),
    ("studies", "key factor chosen by the signed shift, not |shift| (a factor that lowers it "
     "most is missed)",
     "studies/robustness.py",
     "(best is None or abs(v - base) > best[2])",
     "(best is None or v - base > best[2])"),
    # -- 2. the readings -----------------------------------------------------------------------
    ("readings", "delay = 1: zero torque on [t_0, t_1) instead of Γ_0",
     "sim/closed_loop.py",
     "tau, tau_prev = (tau if tau_prev is None else tau_prev), tau",
     "tau, tau_prev = (np.zeros_like(tau) if tau_prev is None else tau_prev), tau"),
    ("readings", "payload_known inverted: the model carries the payload when it is not known",
     "studies/scenarios.py",
     "payload=sc.payload if reading.payload_known else setup.model_payload)",
     "payload=setup.model_payload if reading.payload_known else sc.payload)"),
    ("readings", "encoder_noise counts -> rad without 2π (counts per revolution read as rad)",
     "studies/scenarios.py",
     "reading.encoder_noise * 2 * np.pi / counts,",
     "reading.encoder_noise / counts,"),
    ("readings", "feedforward 'hold-mid' taken at t_k + T instead of t_k + T/2",
     "studies/scenarios.py",
     'nodes = ((0.5, 1.0),) if timing == "hold-mid" else _GAUSS3',
     'nodes = ((1.0, 1.0),) if timing == "hold-mid" else _GAUSS3'),
    ("readings", "low-pass velocity filter: cut-off in Hz used as rad/s (2π dropped)",
     "control/sensors.py",
     "1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt)",
     "1.0 - np.exp(-cutoff_hz * dt)"),
    ("readings", "alpha-beta velocity correction without the 1/dt (β r added in rad)",
     "control/sensors.py",
     "self.qd = self.qd + (self.beta / self.dt) * r",
     "self.qd = self.qd + self.beta * r"),
    # -- 3. retiming ---------------------------------------------------------------------------
    ("retiming", "torque coefficient b drops the path curvature q'' (b from q' alone)",
     "reference/retiming.py",
     "b = np.array([inv_dyn(q[k], qs[k], qss[k]) for k in range(len(q))]) - c",
     "b = np.array([inv_dyn(q[k], qs[k], z) for k in range(len(q))]) - c"),
    ("retiming", "Cartesian speed cap on ṡ² not squared",
     "reference/retiming.py",
     "x_max = np.minimum((lim.joint_speed / qs_max) ** 2, lim.speed**2)",
     "x_max = np.minimum((lim.joint_speed / qs_max) ** 2, lim.speed)"),
    ("retiming", "time between grid nodes without the trapezoid's factor 2",
     "reference/retiming.py",
     "dt_nodes = 2.0 * np.diff(s) / np.maximum(sd[:-1] + sd[1:], 1e-300)",
     "dt_nodes = np.diff(s) / np.maximum(sd[:-1] + sd[1:], 1e-300)"),
    ("retiming", "default Cartesian acceleration cap 100 m/s² instead of 100 G",
     "reference/retiming.py",
     "accel: float = 100 * 9.81,",
     "accel: float = 100.0,"),
    ("retiming", "dwell measured start to start (the move's duration counted as dwell)",
     "reference/retiming.py",
     "dwells = [b.t0 - a.t1 for a, b in zip(plan.pieces, plan.pieces[1:], strict=False)]",
     "dwells = [b.t0 - a.t0 for a, b in zip(plan.pieces, plan.pieces[1:], strict=False)]"),
    # -- 4. the CAM G-code words and blending --------------------------------------------------
    ("gcode", "G92 ignores the active G43 tool length",
     "reference/gcode.py",
     "g[k] = st.pos[k] - st.work[k] - (st.tlo if k == 2 else 0.0) - aw.value * st.units",
     "g[k] = st.pos[k] - st.work[k] - aw.value * st.units"),
    ("gcode", "G64 P read in mm under G20",
     "reference/gcode.py",
     "st.blend = pw.value * st.units",
     "st.blend = pw.value * 1e-3"),
    ("gcode", "blend between blocks of different G64 P uses the larger tolerance",
     "reference/gcode.py",
     "P = np.fmin(tol[i0], tol[i1])",
     "P = np.fmax(tol[i0], tol[i1])"),
    ("gcode", "G43 tool length subtracted along Z instead of added",
     "reference/gcode.py",
     "self.off = [w[0] + g[0], w[1] + g[1], w[2] + g[2] + self.tlo]",
     "self.off = [w[0] + g[0], w[1] + g[1], w[2] + g[2] - self.tlo]"),
    ("gcode", "G53 target taken in the work coordinates (offsets added)",
     "reference/gcode.py",
     "                target[k] = aw.value * st.units\n",
     "                target[k] = st.off[k] + aw.value * st.units\n"),
    ("gcode", "G30 returns to the G28 position",
     "reference/gcode.py",
     "for c, pos in ((280, cfg.g28), (300, cfg.g30)):",
     "for c, pos in ((280, cfg.g28), (300, cfg.g28)):"),
    ("gcode", "two G4 dwells at one stop: the last replaces the first instead of adding",
     "reference/gcode.py",
     "prog.dwell[prog.n] = prog.dwell.get(prog.n, 0.0) + pw.value",
     "prog.dwell[prog.n] = pw.value"),
    ("gcode", "R-form arc ignores the sign of R (R < 0: the major arc)",
     "reference/gcode.py",
     "sgn = (1.0 if ccw else -1.0) * (1.0 if R > 0 else -1.0)",
     "sgn = 1.0 if ccw else -1.0"),
    ("gcode", "blend admission: centripetal κ v instead of κ v² against a/2",
     "reference/gcode.py",
     "cand &= (kap * v * v <= 0.5 * limits.accel * (1 - 1e-9)) & \\",
     "cand &= (kap * v <= 0.5 * limits.accel * (1 - 1e-9)) & \\"),
    ("gcode", "clothoid blend length drops cos(δ/2): the corner deviates more than P",
     "reference/gcode.py",
     "ell = np.minimum(P * np.cos(half) / yh,",
     "ell = np.minimum(P / yh,"),
    # -- 5. compliance -------------------------------------------------------------------------
    ("compliance", "hinge stiffness EI/h without the (4N²−1)/(4N²) correction",
     "models/beam.py",
     "return arm.EI / h * (4.0 * n * n - 1.0) / (4.0 * n * n)",
     "return arm.EI / h"),
    ("compliance", "hinge damping with ω₁ in Hz (2π dropped)",
     "models/beam.py",
     "hinge_stiffness(arm, n) / (2.0 * np.pi * beam_frequency(arm, tip_mass))",
     "hinge_stiffness(arm, n) / beam_frequency(arm, tip_mass)"),
    ("compliance", "second moment of the tube π(D⁴−d⁴)/32 (polar) instead of /64",
     "models/beam.py",
     "return math.pi * (D**4 - d**4) / 64.0",
     "return math.pi * (D**4 - d**4) / 32.0"),
    ("compliance", "chain mass per length from the bare tube's mass, not the arm's",
     "models/beam.py",
     "L, mu = arm.length, arm.mass / arm.length",
     "L, mu = arm.length, arm.tube_mass / arm.length"),
    ("compliance", "arm tip mass carries the whole plate, not a leg's share",
     "robot.py",
     "return 0.5 * params.forearm_mass + params.plate_mass / params.n_legs",
     "return 0.5 * params.forearm_mass + params.plate_mass"),
    ("compliance", "load_robot's hinges get stiffness and damping swapped",
     "robot.py",
     "return Springs(idx_q, idx_v, np.full(len(idx_v), k), np.full(len(idx_v), c))",
     "return Springs(idx_q, idx_v, np.full(len(idx_v), c), np.full(len(idx_v), k))"),
    # -- 6. workspace --------------------------------------------------------------------------
    ("workspace", "default grid is the setup box itself, not twice it about its centre",
     "studies/workspace.py",
     "half = setup.workspace_high - setup.workspace_low",
     "half = 0.5 * (setup.workspace_high - setup.workspace_low)"),
    ("workspace", "cond(A) inverted (σ_min/σ_max): every reachable point passes the bound",
     "studies/workspace.py",
     "cond[i, j, k] = sv[0] / sv[-1]",
     "cond[i, j, k] = sv[-1] / sv[0]"),
    ("workspace", "path bounding box over the wrong axis (per point, not per coordinate)",
     "studies/workspace.py",
     "rep.path_low, rep.path_high = P.min(axis=0), P.max(axis=0)",
     "rep.path_low, rep.path_high = P.min(axis=1), P.max(axis=1)"),
    ("workspace", "offset range with the path's low and high swapped",
     "studies/workspace.py",
     "lo_shift, hi_shift = box_low - rep.path_low, box_high - rep.path_high",
     "lo_shift, hi_shift = box_low - rep.path_high, box_high - rep.path_low"),
    # -- 7. SPIDER4 internal forces and eq. 52 -------------------------------------------------
    ("internal forces", "rod force sign flipped (compression reported > 0)",
     "robot.py",
     "return -self.plant.closure_forces(q_tree, v_tree, tau)[:, 2]",
     "return self.plant.closure_forces(q_tree, v_tree, tau)[:, 2]"),
    ("internal forces", "eq. 52 applied at the desired pose, not the measured one",
     "sim/closed_loop.py",
     "Jinv = robot.kin.inverse_jacobian(q_m, X_m)",
     "Jinv = robot.kin.inverse_jacobian(traj.q[k], traj.X[k])"),
    ("internal forces", "eq. 52 returns the null-space projector I − (J_mᵀ)⁺J_mᵀ",
     "control/redundancy.py",
     "return np.linalg.pinv(JT) @ JT",
     "return np.eye(JT.shape[1]) - np.linalg.pinv(JT) @ JT"),
    ("internal forces", "internal rod forces as the forces under N c alone (gravity and "
     "inertia counted as internal)",
     "sim/closed_loop.py",
     'rec["rod_force_internal"][k] = rod - robot.rod_forces(plant.q, plant.v, tau - N @ c)',
     'rec["rod_force_internal"][k] = robot.rod_forces(plant.q, plant.v, N @ c)'),
    ("internal forces", "internal_rod_force_rms computed on the total rod force",
     "sim/runs.py",
     "internal_rod_force_rms=float(np.sqrt(np.mean(self.rod_force_internal**2))),",
     "internal_rod_force_rms=float(np.sqrt(np.mean(self.rod_force**2))),"),
    # -- 8. the model error report and the metrics ---------------------------------------------
    ("model error + metrics", "model-error grid acceleration in G not converted to m/s²",
     "studies/model_error.py",
     "samples = [(X, name, a_g * G0 * d) for X in grid",
     "samples = [(X, name, a_g * d) for X in grid"),
    ("model error + metrics", "model-error direction '-z' is +z (copy-paste)",
     "studies/model_error.py",
     '"-z": np.array([0, 0, -1.0])}',
     '"-z": np.array([0, 0, 1.0])}'),
    ("model error + metrics", "SPIDER4 model torque not projected by eq. 52 (internal part "
     "counted as model error)",
     "studies/model_error.py",
     "ts[k].append(tau if R is None else R @ tau)",
     "ts[k].append(tau)"),
    ("model error + metrics", "relative error over the model's RMS torque, not the plant's",
     "studies/model_error.py",
     "rms_p = np.sqrt(np.mean(tp**2, axis=0))",
     "rms_p = np.sqrt(np.mean(ts**2, axis=0))"),
    ("model error + metrics", "E_tau_per_s divided by the samples, not the duration",
     "sim/runs.py",
     "E_tau_per_s=float(np.sum(np.abs(tau))) / (len(tau) * self.meta.control_period_s),",
     "E_tau_per_s=float(np.sum(np.abs(tau))) / len(tau),"),
    ("model error + metrics", "saturated_fraction counts samples where every joint saturates",
     "sim/runs.py",
     "saturated_fraction=float(np.mean(np.any(np.abs(tau) >= lim * (1 - 1e-12), axis=1))),",
     "saturated_fraction=float(np.mean(np.all(np.abs(tau) >= lim * (1 - 1e-12), axis=1))),"),
    ("model error + metrics", "max_T_mm is the largest error component, not the norm",
     "sim/runs.py",
     "max_T_mm=float(np.max(np.linalg.norm(ex, axis=1)) * 1e3),",
     "max_T_mm=float(np.max(np.abs(ex)) * 1e3),"),
    ("model error + metrics", "joint_speed_max from the estimated velocity, not the true one",
     "sim/runs.py",
     "joint_speed_max=float(np.max(np.abs(self.qd))),",
     "joint_speed_max=float(np.max(np.abs(self.qd_meas))),"),
]

#: The tests run on each review bug, by the touched file (and feature, where one file serves
#: two): the test files that import the module (names found with ``grep -l``), the feature's
#: own first; for robot.py and redundancy.py the files that use the touched function.
#: tests/test_readme.py (README numbers) and tests/test_planted_bugs.py are never run.
REVIEW_TESTS: dict = {
    "studies/study.py": ["tests/test_studies.py"],
    "studies/robustness.py": ["tests/test_studies.py"],
    "studies/scenarios.py": ["tests/test_reading.py", "tests/test_mutation_sim.py",
                             "tests/test_behaviour.py", "tests/test_controllers.py",
                             "tests/test_runs_fuzz.py", "tests/test_spider4.py",
                             "tests/test_robots.py", "tests/test_compliance.py",
                             "tests/test_workspace.py", "tests/test_viz.py",
                             "tests/test_architecture.py"],
    "sim/closed_loop.py": ["tests/test_reading.py", "tests/test_spider4.py",
                           "tests/test_mutation_sim.py", "tests/test_behaviour.py",
                           "tests/test_controllers.py", "tests/test_mutation_dynamics.py",
                           "tests/test_compliance.py", "tests/test_robots.py"],
    "control/sensors.py": ["tests/test_reading.py", "tests/test_mutation_control.py",
                           "tests/test_mutation_sim.py", "tests/test_controllers.py"],
    "reference/retiming.py": ["tests/test_retiming.py", "tests/test_mutation_reference.py"],
    "reference/gcode.py": ["tests/test_gcode_cam.py", "tests/test_gcode.py",
                           "tests/test_mutation_reference.py", "tests/test_gcode_fuzz.py",
                           "tests/test_architecture.py", "tests/test_behaviour.py",
                           "tests/test_spider4.py"],
    "models/beam.py": ["tests/test_compliance.py", "tests/test_mutation_models.py"],
    ("compliance", "robot.py"): ["tests/test_compliance.py", "tests/test_mutation_models.py",
                                 "tests/test_mutation_dynamics.py"],
    ("internal forces", "robot.py"): ["tests/test_spider4.py", "tests/test_mutation_sim.py"],
    "studies/workspace.py": ["tests/test_workspace.py"],
    "control/redundancy.py": ["tests/test_spider4.py", "tests/test_mutation_sim.py",
                              "tests/test_controllers.py", "tests/test_plant.py",
                              "tests/test_mutation_dynamics.py", "tests/test_model_error.py"],
    "studies/model_error.py": ["tests/test_model_error.py", "tests/test_workspace.py",
                               "tests/test_architecture.py"],
    "sim/runs.py": ["tests/test_mutation_sim.py", "tests/test_behaviour.py",
                    "tests/test_runs_fuzz.py", "tests/test_controllers.py", "tests/test_viz.py"],
    ("internal forces", "sim/runs.py"): ["tests/test_spider4.py", "tests/test_mutation_sim.py",
                                         "tests/test_behaviour.py", "tests/test_runs_fuzz.py",
                                         "tests/test_controllers.py", "tests/test_viz.py"],
}
#: Never part of a review selection (README numbers; this tool's own test).
REVIEW_EXCLUDED = ("tests/test_readme.py", "tests/test_planted_bugs.py")

#: What a user sees of each review bug: a short script per probe (run with the copy's src/ on
#: sys.path and tools/robots on the robot search path); ``--verify`` runs each bug's probe on
#: the clean and the planted copy and requires different output (the bug is not equivalent).
_STUDY = '''
import tempfile
from pathlib import Path
from pkm_pin.studies.study import load_study
d = Path(tempfile.mkdtemp())
def study(text):
    p = d / "s.toml"
    p.write_text(text)
    return load_study(p)
s = study('[study]\\nrobot = "delta"\\nscenarios = [1]\\ndesign = "full-factorial"\\n'
          '[baseline]\\ndelay = 1\\n[factors]\\nvelocity = ["exact", "difference"]\\n')
print("factorial delays", [r.delay for r in s.readings])
s = study('[study]\\nrobot = "delta"\\nscenarios = [1]\\ndesign = "one-at-a-time"\\n'
          '[baseline]\\nvelocity = "difference"\\n'
          '[factors]\\nvelocity = ["lowpass-difference", "difference", "exact"]\\n')
print("oat", [r.label() for r in s.readings])
s = study('[study]\\nrobot = "delta"\\nscenarios = ["sweep"]\\ndesign = "list"\\n'
          'sweep_accels_g = [20.0]\\nsweep_payloads_kg = [0.21]\\n[[case]]\\ndelay = 0\\n')
print("sweep labels", sorted({c.label for c in s.cases}))
'''
_ROBUSTNESS = '''
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.robustness import summarize, robustness_table
def rows(rd, a, b):
    base = {f"reading.{k}": v for k, v in rd.to_dict().items()}
    return [{**base, "label": "1", "status": "ok", "controller": c, "rmse_T_mm": x}
            for c, x in (("pidff", a), ("ff-st-smc", b))]
R = (rows(Reading(), 1.0, 0.5) + rows(Reading(delay=1), 1.0, 0.2)
     + rows(Reading(velocity="exact"), 1.0, 0.9) + rows(Reading(anti_windup="clamp"), 1.0, 0.45))
print(robustness_table(summarize(R)))
'''
_LOOP = '''
import numpy as np
from pkm_pin.control.registry import controller_for
from pkm_pin.robot import load_robot, robot_setup
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.scenarios import get_scenario, scenario_reference
np.set_printoptions(precision=12)
for name in ("delta", "spider4"):
    setup, rob = robot_setup(name), load_robot(name)
    traj = scenario_reference(rob, setup, get_scenario(setup, 1), cycles=1).head(25)
    run = simulate(rob, controller_for(rob, "pidff"), traj, reading=Reading(delay=1))
    print(name, "tau", run.tau[[0, 1, -1]])
    print(name, "rod forces", run.rod_force[-1], "internal", run.rod_force_internal[-1])
    m = run.metrics()
    print(name, {k: round(v, 9) for k, v in m.__dict__.items()})
    run.tau[:, 0] = run.meta.torque_limit
    print(name, "saturated", run.metrics().saturated_fraction)
'''
_SCENARIO = '''
import pkm_pin.studies.scenarios as S
from pkm_pin.sim.reading import Reading
def fake(robot, ctl, traj, **kw):
    ff = kw["feedforward"]
    print("model payload", ctl.model.payload, "noise std [rad]", kw["sensors"].noise_std,
          "ff", None if ff is None else round(float(ff[200, 0]), 9))
S.simulate = fake
S.run_scenario("delta", 2, "ff-st-smc", cycles=1,
               reading=Reading(payload_known=True, encoder_noise=1.0, feedforward="hold-mid"))
S.run_scenario("delta", 2, "ff-st-smc", cycles=1, reading=Reading())
'''
_SENSORS = '''
import numpy as np
from pkm_pin.control.sensors import SensorModel, Sensors
for est in ("lowpass-difference", "alpha-beta"):
    s = Sensors(SensorModel(131072, 200.0, est, observer_accel_std=1000.0), 1e-3)
    s.reset(np.zeros(3))
    for k in range(1, 6):
        q, qd = s.measure(np.full(3, 1e-3 * k))
    print(est, np.round(qd, 9).tolist())
'''
_RETIME = '''
from pkm_pin.reference.trajectory import pick_and_place
from pkm_pin.robot import load_robot, robot_setup
rob, setup = load_robot("delta"), robot_setup("delta")
plan = pick_and_place(2.0, 0.5, setup)
plan = type(plan).chain([p.chunk for p in plan.pieces[:2]], [p.law for p in plan.pieces[:2]],
                        0.0, plan.spec)
new, rep = plan.retime_time_optimal(rob, speed=2.0, n_grid=80)
print("duration", round(new.duration, 9), "scales", [round(p.scale, 9) for p in rep.pieces])
print({k: round(v, 6) for k, v in rep.peaks.items() if k != "torque_per_joint_nm"})
'''
_GCODE = '''
import numpy as np
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text
def ends(text, **kw):
    return [np.round(b.segment.eval_many(np.array([0.0, b.segment.length / 2,
            b.segment.length]))[0] * 1e3, 6).tolist() for b in parse_program(text, **kw)]
lim = MachineLimits(speed=1.0, accel=50.0, jerk=5000.0)
print("G92+G43", ends("G0 X0 Y0 Z0\\nG43 H1\\nG92 Z0\\nG1 X1 Z0 F600\\n", tool_lengths={1: 0.01}))
print("G43", ends("G43 H1\\nG0 X0 Y0 Z0\\nG1 X1 F600\\n", tool_lengths={1: 0.01}))
print("G53", ends("G0 X0 Y0 Z0\\nG53 G0 Z5\\n", origin=[0.1, 0.0, 0.02]))
print("G28/G30", ends("G0 X0 Y0 Z0\\nG30\\nG28\\n", g28_position=[0.01, 0, 0],
                      g30_position=[0, 0.02, 0]))
print("G18", ends("G18 G0 X0 Y0 Z0\\nG2 X2 Z0 I1 K0 F60\\n"))
print("R", ends("G0 X0 Y0 Z0\\nG2 X10 Y0 R6 F60\\nG2 X0 Y0 R-6\\n"))
print("G20 G64 P", [b.tolerance for b in parse_program("G20 G64 P0.001\\nG0 X0 Y0 Z0\\n"
                                                       "G1 X1 F10\\nG1 Y1\\n")])
p = plan_text("G0 X0 Y0 Z0\\nG1 X1 F60\\nG4 P0.5\\nG4 P0.25\\nG1 X2\\n", lim)
print("dwells", round(p.duration, 9))
corner = "G21 G90 G64 P{p0}\\nG0 X0 Y0 Z0\\nG1 X10 F{f}\\nG64 P{p1}\\nG1 X10 Y10\\nG1 X0 Y10\\n"
lim = MachineLimits(speed=1.0, accel=50.0, jerk=1e6)
for p0, p1, f in ((0.01, 0.5, 600), (0.5, 0.01, 600), (0.02, 0.02, 1200), (0.05, 0.05, 3000)):
    pl = plan_text(corner.format(p0=p0, p1=p1, f=f), lim)
    X, _, Xdd, _ = pl.sample_many(np.linspace(0.0, pl.duration, 20001))
    print("blend", p0, p1, f, len(pl.pieces), round(pl.length * 1e3, 9),
          round(float(np.min(np.hypot(X[:, 0] - 0.010, X[:, 1]))) * 1e3, 6),
          round(float(np.max(np.linalg.norm(Xdd, axis=1))), 3))
'''
_BEAM = '''
import numpy as np
from pkm_pin.models import beam
from pkm_pin.robot import arm_tip_mass, arm_tube, load_robot
rob = load_robot("delta_flex")
tube, n = arm_tube(rob.params), rob.params.compliance.segments
m = arm_tip_mass(rob.params)
print("EI", tube.EI, "tip mass", m, "k", beam.hinge_stiffness(tube, n))
print("deflection chain/beam", beam.chain_tip_deflection(tube, n, 1.0),
      beam.beam_tip_deflection(tube, 1.0))
print("f chain/beam", beam.chain_frequency(tube, 3, m), beam.beam_frequency(tube, m))
print("plant springs", rob.plant.springs.stiffness.tolist()[:2],
      rob.plant.springs.damping.tolist()[:2])
'''
_WORKSPACE = '''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.studies.workspace import analyse_workspace
rob = load_robot("delta")
rep = analyse_workspace(rob, counts=(5, 5, 4))
print({k: v for k, v in rep.summary().items() if k != "grid"})
print("x axis", rep.axes[0].tolist())
c = 0.5 * (rep.box_low + rep.box_high)
P = c + np.array([[-0.01, -0.01, 0.0], [0.01, 0.005, 0.0], [0.0, 0.0, 0.01], [0.0, 0.0, -0.01]])
rep = analyse_workspace(rob, counts=(5, 5, 4), path_points=P)
print(rep.path_low, rep.path_high, rep.path_fits, rep.offsets)
'''
_RODS = '''
import numpy as np
from pkm_pin.control.redundancy import redundancy_projection
from pkm_pin.robot import load_robot
rob = load_robot("spider4")
q = rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high))
rob.plant.reset_actuated(q)
tau = rob.plant.inverse_dynamics(q, np.zeros(4), np.zeros(4))
print("rod forces at rest", np.round(rob.rod_forces(rob.plant.q, rob.plant.v, tau), 6).tolist())
R = redundancy_projection(rob.kin.inverse_jacobian(q))
print("eq 52", np.round(R @ np.array([1.0, 0.0, 0.0, 0.0]), 9).tolist())
'''
_MODEL_ERROR = '''
import numpy as np
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.robot import load_robot
from pkm_pin.studies import model_error as me
for name in ("delta", "spider4"):
    rob = load_robot(name)
    grid = rob.setup.workspace_grid((2, 2, 2))
    rows = []
    me._grid_rows(rob, [SimplifiedModel(rob.params, rob.kin, split=0.5)], [0.5], grid, 10.0,
                  0.0, rows)
    r = rows[0]
    print(name, np.round(r.rms_err, 9).tolist(), np.round(r.max_err, 9).tolist(),
          np.round(r.rel_rms, 9).tolist(), r.worst)
'''
PROBES = {"study": _STUDY, "robustness": _ROBUSTNESS, "loop": _LOOP, "scenario": _SCENARIO,
          "sensors": _SENSORS, "retime": _RETIME, "gcode": _GCODE, "beam": _BEAM,
          "workspace": _WORKSPACE, "rods": _RODS, "model_error": _MODEL_ERROR}

#: The probe of each review bug, by the touched file (and feature, where one file serves two).
PROBE_OF: dict = {
    "studies/study.py": "study", "studies/robustness.py": "robustness",
    "sim/closed_loop.py": "loop", "studies/scenarios.py": "scenario",
    "control/sensors.py": "sensors", "reference/retiming.py": "retime",
    "reference/gcode.py": "gcode", "models/beam.py": "beam", ("compliance", "robot.py"): "beam",
    ("internal forces", "robot.py"): "rods", "control/redundancy.py": "rods",
    "studies/workspace.py": "workspace", "studies/model_error.py": "model_error",
    "sim/runs.py": "loop",
}


def _by_file(table: dict, feature: str, rel: str):
    return table.get((feature, rel), table.get(rel))


def _target(src: Path, rel: str, old: str) -> tuple[Path | None, str]:
    """The file to plant in: src/pkm_pin/<rel>, or, when a module became a package
    (reference/gcode.py -> reference/gcode/), the one file of the package that holds ``old``
    once. Returns (path or None, why not)."""
    path = src / "pkm_pin" / rel
    if path.is_file():
        n = path.read_text().count(old)
        return (path, "") if n == 1 else (None, f"in src/pkm_pin/{rel} {n} times")
    pkg = path.with_suffix("")
    if pkg.is_dir():
        hits = [(p, p.read_text().count(old)) for p in sorted(pkg.rglob("*.py"))]
        hits = [(p, n) for p, n in hits if n]
        if len(hits) == 1 and hits[0][1] == 1:
            return hits[0][0], ""
        return None, (f"in {len(hits)} files of src/pkm_pin/{rel[:-3]}/ "
                      f"({sum(n for _, n in hits)} times)")
    return None, f"src/pkm_pin/{rel} does not exist"


def _copy(dst: Path) -> None:
    for name in ("src", "tests", "urdf"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tools" / "robots", dst / "tools" / "robots")
    shutil.copy2(ROOT / "pyproject.toml", dst / "pyproject.toml")


def _copy_all(dst: Path) -> None:
    """The whole project but .git (a test may read docs/, tools/ or notebooks/)."""
    shutil.copytree(ROOT, dst, dirs_exist_ok=True, ignore=shutil.ignore_patterns(
        ".git", "__pycache__", "*.egg-info", ".ruff_cache", ".pytest_cache"))


def _env(scratch: Path) -> dict:
    robots = os.pathsep.join(p for p in (str(scratch / "tools" / "robots"),
                                         os.environ.get("PKM_PIN_ROBOT_PATH", "")) if p)
    return {**os.environ, "PYTHONPATH": str(scratch / "src"), "PYTHONDONTWRITEBYTECODE": "1"}, \
        {"PKM_PIN_ROBOT_PATH": robots}


def _first_failure(out: str) -> str:
    for line in out.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            return line.split(" - ")[0]
    for line in out.splitlines():
        if "error" in line.lower() and "collect" in line.lower():
            return line.strip()
    return ""


def _selected(bugs, only: list[str] | None):
    return [b for b in bugs if not only or any(o.lower() in (b[0] + " " + b[1]).lower()
                                                 for o in only)]


def review(scratch: Path, only: list[str] | None, files: list[str] | None, timeout: float,
           json_out: Path | None, plus: list[str] | None = None) -> int:
    """Plant each review bug alone, run its selection with -x, report caught / MISSED.
    ``plus``: test files run first, before each bug's selection (the contract tests written
    after the reviewer's first measurement: the "after" figure)."""
    env, _ = _env(scratch)
    results = []
    for feature, bug, rel, old, new in _selected(REVIEW_BUGS, only):
        path, why = _target(scratch / "src", rel, old)
        if path is None:
            print(f"STALE   [{feature}] {bug}: the text is {why}: update tools/planted_bugs.py")
            results.append({"feature": feature, "bug": bug, "file": rel, "result": "stale"})
            continue
        tests = list(plus or []) + [t for t in (files or _by_file(REVIEW_TESTS, feature, rel))
                                    if t not in REVIEW_EXCLUDED and t not in (plus or [])]
        text = path.read_text()
        path.write_text(text.replace(old, new))
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "pytest", "-x", "-v", "-p", "no:cacheprovider", *tests],
                cwd=scratch, capture_output=True, text=True, env=env, timeout=timeout)
            code, out = proc.returncode, proc.stdout + proc.stderr
        except subprocess.TimeoutExpired as exc:
            code, out = None, (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) \
                else (exc.stdout or "")
        finally:
            path.write_text(text)
        dt = time.perf_counter() - t0
        ran = [ln.split(" ")[0] for ln in out.splitlines()
               if ln.startswith("tests/") and " PASSED" in ln]
        if code is None:
            result = "timeout"
            by = (f"no failure in {len(ran)} tests within {timeout:.0f} s"
                  + (f" (last: {ran[-1]})" if ran else ""))
        elif code == 0:
            result, by = "missed", f"{len(ran)} tests passed"
        elif code in (1, 2):  # 1: a test failed; 2: collection error (an import broke)
            result, by = "caught", _first_failure(out) or f"pytest exit {code}"
        else:
            result, by = "error", f"pytest exit {code}: {out[-300:]}"
        results.append({"feature": feature, "bug": bug, "file": rel, "result": result,
                        "by": by, "seconds": round(dt, 1), "tests": tests, "passed": len(ran)})
        print(f"{'caught' if result == 'caught' else result.upper():8}[{feature}] {bug:<70} "
              f"{dt:6.1f} s  {by}", flush=True)
    tally: dict[str, list[int]] = {}
    for r in results:
        t = tally.setdefault(r["feature"], [0, 0])
        t[0] += r["result"] == "caught"
        t[1] += 1
    print("\nper feature: caught / planted")
    for feature, (c, n) in tally.items():
        print(f"  {feature:<24} {c} / {n}")
    total = sum(c for c, _ in tally.values()), sum(n for _, n in tally.values())
    print(f"  {'all':<24} {total[0]} / {total[1]}")
    if json_out is not None:
        json_out.write_text(json.dumps(results, indent=1) + "\n")
    return 0 if total[0] == total[1] else 1


def verify(scratch: Path, only: list[str] | None, timeout: float) -> int:
    """Each review bug changes its probe's output (a user would see it): 1 if one does not."""
    env, extra = _env(scratch)
    env = {**env, **extra}
    clean: dict[str, str] = {}

    def probe(name: str) -> str:
        proc = subprocess.run([sys.executable, "-c", PROBES[name]], cwd=scratch,
                              capture_output=True, text=True, env=env, timeout=timeout)
        return proc.stdout + (f"\n[exit {proc.returncode}] " + proc.stderr.strip()
                              .splitlines()[-1] if proc.returncode else "")

    same = 0
    for feature, bug, rel, old, new in _selected(REVIEW_BUGS, only):
        name = _by_file(PROBE_OF, feature, rel)
        if name not in clean:
            clean[name] = probe(name)
        path, why = _target(scratch / "src", rel, old)
        if path is None:
            print(f"STALE   [{feature}] {bug}: the text is {why}")
            same += 1
            continue
        text = path.read_text()
        path.write_text(text.replace(old, new))
        try:
            planted = probe(name)
        finally:
            path.write_text(text)
        differs = planted != clean[name]
        same += not differs
        changed = [ln for ln in planted.splitlines() if ln not in clean[name].splitlines()]
        print(f"{'differs' if differs else 'SAME':8}[{feature}] {bug:<70} probe {name}: "
              f"{(changed[0] if changed else '')[:150]}", flush=True)
    return 1 if same else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", type=Path, help="scratch directory to use and keep")
    ap.add_argument("--review", action="store_true", help="run the reviewer-written bugs "
                    "(REVIEW_BUGS) against a pytest selection with -x")
    ap.add_argument("--verify", action="store_true", help="check that each review bug changes "
                    "what its probe prints")
    ap.add_argument("--files", nargs="+", help="with --review: the test files to run (default: "
                    "REVIEW_TESTS of the touched file)")
    ap.add_argument("--only", nargs="+", help="review bugs whose feature or text contains one "
                    "of these")
    ap.add_argument("--plus", nargs="+", help="with --review: test files run first, before each "
                    "bug's own selection")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per pytest run")
    ap.add_argument("--json", type=Path, help="with --review: write the results here")
    args = ap.parse_args(argv)
    if args.review or args.verify:
        scratch = Path(tempfile.mkdtemp(prefix="pkm_pin-review-")) if args.keep is None \
            else args.keep
        if args.keep is not None:
            shutil.rmtree(scratch, ignore_errors=True)
            scratch.mkdir(parents=True)
        _copy_all(scratch)
        try:
            if args.verify:
                return verify(scratch, args.only, args.timeout)
            return review(scratch, args.only, args.files, args.timeout, args.json, args.plus)
        finally:
            if args.keep is None:
                shutil.rmtree(scratch, ignore_errors=True)
    if args.keep is None:
        scratch = Path(tempfile.mkdtemp(prefix="pkm_pin-planted-"))
    else:  # a fresh copy in the directory asked for
        scratch = args.keep
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
    _copy(scratch)
    env_path = str(scratch / "src")
    missed = 0
    try:
        for bug, rel, old, new, tests in BUGS:
            path = scratch / "src" / "pkm_pin" / rel
            text = path.read_text()
            if text.count(old) != 1:
                print(f"STALE   {bug}: the line is no longer in src/pkm_pin/{rel} once "
                      f"({text.count(old)} times): update tools/planted_bugs.py")
                missed += 1
                continue
            path.write_text(text.replace(old, new))
            t0 = time.perf_counter()
            # The copy's src/ first on sys.path, so the planted bug is what the tests import.
            proc = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests],
                cwd=scratch, capture_output=True, text=True,
                env={**os.environ, "PYTHONPATH": env_path})
            path.write_text(text)
            caught = proc.returncode == 1  # 1: tests failed; 0 passed; other: did not run
            if proc.returncode not in (0, 1):
                print(f"ERROR   {bug}: pytest exit {proc.returncode}\n{proc.stdout[-2000:]}")
                missed += 1
                continue
            missed += not caught
            names = ", ".join(t.split("::")[-1] for t in tests)
            print(f"{'caught' if caught else 'MISSED'}  {bug:<55} {time.perf_counter() - t0:5.1f} s"
                  f"  by {names}")
    finally:
        if args.keep is None:
            shutil.rmtree(scratch, ignore_errors=True)
    print(f"{len(BUGS) - missed} of {len(BUGS)} planted bugs caught by their named tests")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
