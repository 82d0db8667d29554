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

The second wave's reviewer bugs (:data:`WAVE2_BUGS`: issues 21, 22, 24 and 27; their tests by
feature, :data:`WAVE2_TESTS`, and probes, :data:`WAVE2_PROBES`) run the same way with
``--wave 2`` (docs/planted_wave2.md)::

    python tools/planted_bugs.py --verify --wave 2
    python tools/planted_bugs.py --review --wave 2 --timeout 600 --json docs/planted_wave2.json

The third wave's (session 6's features: the NGC language, cutter compensation, the G-code
corpus, ControllerError, the ``gains.*`` factor, the sensitivity tool, the speed changes) live
in ``tools/planted_wave3_<area>.py`` (:func:`wave3`) and run with ``--wave 3``.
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
    # Planted in PIDFF's Python-float loop: since session 8 the law's one code (every input
    # and anti-windup run it; the array twin session 7 left is gone).
    ("PIDFF Ki halved", "control/laws.py",
     "out.append(f + kp * e + kd * (qdr - xd) + ki * integral[i])",
     "out.append(f + kp * e + kd * (qdr - xd) + 0.5 * ki * integral[i])",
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
     "reference/retiming.py",  # the line as it is since each piece keeps its own dwell
     "gaps = [b.t0 - a.t1 for a, b in itertools.pairwise(old)] + [0.0]",
     "gaps = [b.t0 - a.t0 for a, b in itertools.pairwise(old)] + [0.0]"),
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
     "robot.py",  # session 7: the component read from the solve (closure_force_component)
     "return -plant.closure_force_component(q_tree, v_tree, tau, 2)",
     "return plant.closure_force_component(q_tree, v_tree, tau, 2)"),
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
     "sim/closed_loop.py",  # session 7: the internal part comes from the same solve
     'rec["rod_force"][k], rec["rod_force_internal"][k] = robot.rod_forces(\n'
     '                plant.q, plant.v, tau, N @ c)',
     'rec["rod_force"][k] = robot.rod_forces(plant.q, plant.v, tau)\n'
     '            rec["rod_force_internal"][k] = robot.rod_forces(plant.q, plant.v, N @ c)'),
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


#: Issue 26, item 3, for the features of issues 21, 22, 24 and 27 (the second wave): realistic
#: one-line bugs written by a reviewer who read only the code and the docs (src/pkm_pin, tools/,
#: docs/, ``--help``), never the tests. Same tuples as :data:`REVIEW_BUGS`; measured with
#: ``--wave 2`` (docs/planted_wave2.md).
WAVE2_BUGS = [
    # -- issue 21: the controller protocol and ControlContext ----------------------------------
    ("protocol", "ControlContext accepts a period of 0 s (>= instead of >)",
     "control/base.py",
     "if not (isinstance(period, int | float) and period > 0):",
     "if not (isinstance(period, int | float) and period >= 0):"),
    ("protocol", "ControlContext lets a torque limit of 0 or NaN through (only < 0 refused)",
     "control/base.py",
     "if not torque_limit > 0:",
     "if torque_limit < 0:"),
    ("protocol", "a given feedforward is checked for its shape only (NaN accepted)",
     "control/base.py",
     "if ff.shape != np.shape(self.reference.q) or not np.all(np.isfinite(ff)):",
     "if ff.shape != np.shape(self.reference.q):"),
    ("protocol", "a run records the class name, ignoring the controller's own name",
     "control/base.py",
     "name = name if isinstance(name, str) and name else type(controller).__name__",
     "name = type(controller).__name__"),
    # -- issue 21: controllers by import path and the source hash in the cache key -------------
    ("imported controllers", "an import path may hold a '/' (a file path passes the check)",
     "control/imported.py",
     r'IMPORT_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")',
     r'IMPORT_PATH = re.compile(r"^[A-Za-z_][\w/]*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")'),
    ("imported controllers", "a class without reset(ctx) is accepted as a controller",
     "control/imported.py",
     'missing = [m for m in ("reset", "torque") if not callable(getattr(cls, m, None))]',
     'missing = [m for m in ("torque",) if not callable(getattr(cls, m, None))]'),
    ("imported controllers", "an imported controller's gains accept booleans (True as 1.0)",
     "control/imported.py",
     "if not vals or not all(isinstance(x, int | float) and not isinstance(x, bool)",
     "if not vals or not all(isinstance(x, int | float)"),
    ("imported controllers", "the cache key leaves out the controller's source hash",
     "studies/executor.py",
     "return [case_key(c, hashes[c.robot], ctl[c.controller]) for c in cases]",
     "return [case_key(c, hashes[c.robot]) for c in cases]"),
    ("imported controllers", "an edited controller module is never re-imported (hash not kept)",
     "control/imported.py",
     "if _IMPORTED.setdefault(module_name, digest) != digest:",
     "if _IMPORTED.get(module_name, digest) != digest:"),
    # -- issue 21: simulate --gcode / --cycle / --reading --------------------------------------
    ("simulate", "--reading noise_seed=3 read as the float 3.0",
     "ui/cli.py",
     'given[key] = int(text) if key == "noise_seed" else float(text)',
     "given[key] = float(text)"),
    ("simulate", "simulate --gcode --origin taken in metres (the mm -> m conversion dropped)",
     "ui/cli.py",
     "origin=None if args.origin is None else np.array(args.origin) * 1e-3,",
     "origin=None if args.origin is None else np.array(args.origin),"),
    ("simulate", "simulate --gcode ignores --feed-override",
     "ui/cli.py",
     # (the line gained the tool table after the wave-2 measurement, and --machine in session
     # 8: the same bug on it; the work-offset line before it tells it from trajectory's)
     "work_offsets=_parse_work_offsets(args.work_offset),\n"
     "                          feed_override=args.feed_override, machine=args.machine,",
     "work_offsets=_parse_work_offsets(args.work_offset),\n"
     "                          feed_override=1.0, machine=args.machine,"),
    ("simulate", "simulate --cycle pick-place passes --speed as the acceleration and back",
     "ui/cli.py",
     "run = run_case(args.robot, args.controller, args.accel_g, args.speed, payload,",
     "run = run_case(args.robot, args.controller, args.speed, args.accel_g, payload,"),
    ("simulate", "two of --scenario/--gcode/--cycle accepted (only three refused)",
     "ui/cli.py",
     "if len(kinds) > 1:",
     "if len(kinds) > 2:"),
    # -- issue 21: study factors over robot facts, gains and gain scales -----------------------
    ("factors", "the setup's gains override the case's gain factor (merge order)",
     "studies/factors.py",
     "g = {**(base or {}), **ov}",
     "g = {**ov, **(base or {})}"),
    ("factors", "a robot-fact factor on a per-joint list sets a scalar, not every joint",
     "studies/factors.py",
     "holder[k] = [value] * len(old) if isinstance(old, list) else value",
     "holder[k] = value"),
    ("factors", "a gain scale of 0 accepted (>= 0 instead of > 0)",
     "studies/factors.py",
     'if key.endswith(".*") and not value > 0:',
     'if key.endswith(".*") and not value >= 0:'),
    ("factors", "gains.<controller>.<gain> split at the first dot (pkg.mod:PD.Kp breaks)",
     "studies/factors.py",
     'ctl, sep, gain = body.rpartition(".")',
     'ctl, sep, gain = body.partition(".")'),
    ("factors", "a gain scale alone (gains.<ctl>.*) is not applied to the case",
     "studies/scenarios.py",
     # (the line gained the all-controllers scale gains.* since: the same bug on it)
     'if f.gains.get(controller) or controller in f.scales or "*" in f.scales:',
     'if f.gains.get(controller) or "*" in f.scales:'),
    ("factors", "a robot-fact factor on a text value (a source, a name) is accepted",
     "studies/factors.py",
     "if not _is_number_or_numbers(keys[key]):",
     "if keys[key] is None:"),
    # -- issue 21: sampled designs, SALib sensitivity and the verdict --------------------------
    ("designs", "a factor's level from u rounded, not floored (end levels half as likely)",
     "studies/designs.py",
     "return self.levels[min(int(u * len(self.levels)), len(self.levels) - 1)]",
     "return self.levels[min(round(u * len(self.levels)), len(self.levels) - 1)]"),
    ("designs", "latin-hypercube ignores the study's seed (not reproducible)",
     "studies/designs.py",
     "u = qmc.LatinHypercube(d, seed=seed).random(samples)",
     "u = qmc.LatinHypercube(d).random(samples)"),
    ("designs", "samples has no upper bound (a study file allocates past MAX_SAMPLES)",
     "studies/designs.py",
     "not 1 <= samples <= MAX_SAMPLES:",
     "not 1 <= samples:"),
    ("designs", "the verdict counts incomplete runs (status != error instead of == ok)",
     "studies/designs.py",
     'if r.get("status") == "ok":',
     'if r.get("status") != "error":'),
    ("designs", "the verdict's improvement has its sign flipped",
     "studies/designs.py",
     "out.setdefault(label, []).append((dict(point), 100.0 * (a - b) / a))",
     "out.setdefault(label, []).append((dict(point), 100.0 * (b - a) / a))"),
    ("designs", "sensitivity sorted least influential first",
     "studies/designs.py",
     'return sorted(idx, key=lambda e: -e["delta"])',
     'return sorted(idx, key=lambda e: e["delta"])'),
    # -- issue 21: the gearbox-side gain conversion --------------------------------------------
    ("gearbox", "PIDFF's motor-side Kd converted with N, not N²",
     "control/laws.py",
     'MOTOR_TO_JOINT: ClassVar[dict[str, float]] = {"Kp": 2.0, "Kd": 2.0, "Ki": 2.0}',
     'MOTOR_TO_JOINT: ClassVar[dict[str, float]] = {"Kp": 2.0, "Kd": 1.0, "Ki": 2.0}'),
    ("gearbox", "FF-ST-SMC's K2 converted with N^0.5, not N^1.5",
     "control/laws.py",
     '{"Lambda": 0.0, "K1": 2.0, "K2": 1.5, "K3": 1.0}',
     '{"Lambda": 0.0, "K1": 2.0, "K2": 0.5, "K3": 1.0}'),
    ("gearbox", "CT-ST-SMC's K2 multiplied by √N instead of divided",
     "control/laws.py",
     '"K2": -0.5, "K3": -1.0}',
     '"K2": 0.5, "K3": -1.0}'),
    ("gearbox", "each gain times N·p instead of N**p",
     "control/gains.py",
     "f = float(ratio) ** motor_to_joint[k]",
     "f = float(ratio) * motor_to_joint[k]"),
    # -- issue 21: the small bugs' fixes -------------------------------------------------------
    ("small fixes", "the ik units hint suggests X x 1000 instead of X / 1000",
     "models/kinematics.py",
     "mm = [round(float(x) * 1e-3, 9) for x in err.X]",
     "mm = [round(float(x) * 1e3, 9) for x in err.X]"),
    ("small fixes", "the ik units hint only beyond 1000 x the robot's size (X in mm missed)",
     "models/kinematics.py",
     "if not (dist > 100.0 * size and dist * 1e-3 <= 2.0 * size):",
     "if not (dist > 1000.0 * size and dist * 1e-3 <= 2.0 * size):"),
    ("small fixes", "Run.plot refuses x.PNG (suffix compared case-sensitively)",
     "ui/plots.py",
     'if p.suffix.lower() == ".png":',
     'if p.suffix == ".png":'),
    ("small fixes", "load_robot accepts a negative payload (the low bound dropped)",
     "robot.py",
     'payload = real_number(payload, "payload", unit="kg", low=0.0, high=MAGNITUDE["mass"])',
     'payload = real_number(payload, "payload", unit="kg", high=MAGNITUDE["mass"])'),
    # -- issue 22: study-name checks -----------------------------------------------------------
    ("study names", "a study name may start with '.' or '-'",
     "studies/study.py",
     'NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", re.ASCII)',
     'NAME_PATTERN = re.compile(r"[A-Za-z0-9._-][A-Za-z0-9._-]{0,99}", re.ASCII)'),
    ("study names", "the name checked with match, not fullmatch ('a/../b' passes)",
     "studies/study.py",
     "if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):",
     "if not isinstance(name, str) or not NAME_PATTERN.match(name):"),
    ("study names", "the default name is the file's name with its suffix (s.toml)",
     "studies/study.py",
     'name = st.get("name", Path(source).stem)',
     'name = st.get("name", Path(source).name)'),
    # -- issue 22: the worker check _checked_case ----------------------------------------------
    ("worker check", "the worker does not compare the case key, only the hashes",
     "studies/executor.py",
     'if differ or case_key(spec, here["robot files"], ctl_hash) != key:',
     "if differ:"),
    ("worker check", "a worker's 'cannot import the controller' row is cached",
     "studies/executor.py",
     'row["error"] = " ".join(ctl_hash[len("unimportable:"):].split())\n'
     '        row["_uncached"] = True\n',
     'row["error"] = " ".join(ctl_hash[len("unimportable:"):].split())\n'),
    ("worker check", "a WorkerMismatch row is cached",
     "studies/executor.py",
     'not computed, not cached")\n        row["_uncached"] = True\n',
     'not computed, not cached")\n'),
    # -- issue 22: G-code word checks ----------------------------------------------------------
    ("gcode words", "a repeated F word on a line is accepted (the last wins)",
     "reference/gcode/interpreter.py",
     "            if fw is not None:\n                raise _repeated(file, lineno, w, fw)\n",
     ""),
    ("gcode words", "two G-codes of one modal group refused only when they are the same code",
     "reference/gcode/interpreter.py",
     "if prev[0] != 800:",
     "if prev[0] == code10:"),
    ("gcode words", "numbers matched with \\d (Unicode digits read as numbers)",
     "reference/gcode/lexer.py",
     r'_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+))")',
     r'_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+))")'),
    ("gcode words", "T = INT_MAX refused (>= instead of >)",
     "reference/gcode/interpreter.py",
     "if tool > INT_MAX:",
     "if tool >= INT_MAX:"),
    ("gcode words", "the minimum feed compared in m/min (the /60 dropped)",
     "reference/gcode/interpreter.py",
     "if fw.value * st.units / 60.0 < MIN_FEED:",
     "if fw.value * st.units < MIN_FEED:"),
    ("gcode words", "five M-codes on a line accepted (> instead of ==)",
     "reference/gcode/interpreter.py",
     "if len(ms) == MAX_M_CODES:",
     "if len(ms) > MAX_M_CODES:"),
    # -- issue 22: io.check_outputs ------------------------------------------------------------
    ("check_outputs", "an output is compared with the outputs before the previous one only",
     "io.py",
     "for other_label, other in outs[:k]:",
     "for other_label, other in outs[:k - 1]:"),
    ("check_outputs", "an output under a file (not a directory) passes",
     "io.py",
     "if not parent.is_dir():",
     "if not parent.exists():"),
    ("check_outputs", "an output is compared with the inputs by path text, not as files",
     "io.py",
     "if same_file(out, inp):",
     "if out == inp:"),
    # -- issue 22: MAX_CASES counting ----------------------------------------------------------
    ("MAX_CASES", "a full factorial counted as the sum of the levels, not their product",
     "studies/study.py",
     "return math.prod(len(v) for v in factors.values())",
     "return sum(len(v) for v in factors.values())"),
    ("MAX_CASES", "the bound compares the readings, not readings x runs each",
     "studies/study.py",
     "if n_read * per_reading > MAX_CASES:",
     "if n_read > MAX_CASES:"),
    ("MAX_CASES", "the sweep counted with the setup's payloads, not the study's",
     "studies/study.py",
     "per_reading += (len(sw.payloads if sw_pay is None else sw_pay)",
     "per_reading += (len(sw.payloads)"),
    # -- issue 22: row_problem -----------------------------------------------------------------
    ("row_problem", "the case's fields compared by value only (True == 1, 1.0 == 1)",
     "studies/study.py",
     "if type(got) is not type(v) or got != v:",
     "if got != v:"),
    ("row_problem", "a stored row may have status 'lost'",
     "studies/study.py",
     "if got not in STORED_STATUS or type(got) is not str:",
     "if got not in STATUS or type(got) is not str:"),
    ("row_problem", "a multi-line error passes",
     "studies/study.py",
     'if type(got) is not str or "\\n" in got or len(got) > MAX_ERROR_CHARS:',
     "if type(got) is not str or len(got) > MAX_ERROR_CHARS:"),
    ("row_problem", "a metric may be a bool or an integer past 2**53",
     "studies/study.py",
     "or (type(got) is int and abs(got) <= 2**53)):",
     "or isinstance(got, int)):"),
    # -- issue 22: the scheduler probe ---------------------------------------------------------
    ("scheduler", "port 0 accepted in a scheduler address",
     "studies/executor.py",
     "if m is None or not 1 <= int(m.group(2)) <= 65535:",
     "if m is None or not 0 <= int(m.group(2)) <= 65535:"),
    ("scheduler", "the probe thread is joined without the deadline",
     "studies/executor.py",
     "t.join(max(deadline - time.monotonic(), 0.0))",
     "t.join()"),
    ("scheduler", "any msgpack map passes as a Dask handshake",
     "studies/executor.py",
     'if not isinstance(hello, dict) or "compression" not in hello:',
     "if not isinstance(hello, dict):"),
    # -- issue 24: the explorers ---------------------------------------------------------------
    ("explorers", "the model-error explorer's acceleration in G not converted to m/s²",
     "ui/explorer.py",
     'Xdd[axis] = (1.0 if s["direction"][0] == "+" else -1.0) * s["accel_g"] * G0',
     'Xdd[axis] = (1.0 if s["direction"][0] == "+" else -1.0) * s["accel_g"]'),
    ("explorers", "the Delta explorer's payload_known inverted",
     "ui/explorer.py",
     'payload=s["payload_kg"] if rd.payload_known',
     'payload=s["payload_kg"] if not rd.payload_known'),
    ("explorers", "the Delta explorer's encoder noise without 2π (counts -> rad)",
     "ui/explorer.py",
     "noise = 0.0 if counts is None else rd.encoder_noise * 2 * 3.141592653589793 / counts",
     "noise = 0.0 if counts is None else rd.encoder_noise / counts"),
    ("explorers", "the SPIDER4 explorer's segment length in samples is seconds x period",
     "ui/explorer.py",
     'k = max(2, round(s["seconds"] / self.setup.control_period))',
     'k = max(2, round(s["seconds"] * self.setup.control_period))'),
    ("explorers", "changing the controller replaces gains given in the same update",
     "ui/explorer.py",
     'if "controller" in changes and "gains" not in changes:',
     'if "controller" in changes:'),
    # -- issue 24: progress --------------------------------------------------------------------
    ("progress", "progress=True draws no bar off a terminal",
     "progress.py",
     "return progress_bar(desc, unit) if progress is True or interactive() else None",
     "return progress_bar(desc, unit) if interactive() else None"),
    ("progress", "any IPython shell taken for a Jupyter kernel",
     "progress.py",
     'return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"',
     "return shell is not None"),
    ("progress", "the bar moved by done, not by done - n (it overshoots)",
     "ui/progress.py",
     "bar.update(done - bar.n)",
     "bar.update(done)"),
    ("progress", "the bar is never closed (done > total)",
     "ui/progress.py",
     "if done >= total:",
     "if done > total:"),
    ("progress", "any string is taken for 'auto'",
     "progress.py",
     'if progress is True or (isinstance(progress, str) and progress == "auto"):',
     "if progress is True or isinstance(progress, str):"),
    # -- issue 24: the reproduce summary -------------------------------------------------------
    ("summary", "our improvement in the claims table with its arguments swapped",
     "studies/summary.py",
     "ours = improvement(r.rmse_T_mm, mine.rmse_T_mm) if done else math.nan",
     "ours = improvement(mine.rmse_T_mm, r.rmse_T_mm) if done else math.nan"),
    ("summary", "a claim counts as run when only the proposed controller's run completed",
     "studies/summary.py",
     "done = r.complete and mine.complete",
     "done = mine.complete"),
    ("summary", "the studies' 'holds in' (vs PIDFF) shown for every other controller",
     "studies/summary.py",
     "s = by_point.get(str(sc)) if name == other else None",
     "s = by_point.get(str(sc))"),
    ("summary", "a failed case listed once per row, not once per case",
     "studies/summary.py",
     'if r["status"] == "ok" or r.get("key") in seen:',
     'if r["status"] == "ok":'),
    ("summary", "a cut line is WIDTH + 1 columns",
     "studies/summary.py",
     'return text if len(text) <= width else text[: width - 1] + "…"',
     'return text if len(text) <= width else text[:width] + "…"'),
    # -- issue 27: canned cycles ---------------------------------------------------------------
    ("canned cycles", "G98 and G99 swapped (the retract level)",
     "reference/gcode/cycles.py",
     "clear = r if st.retract_r_plane else old_c",
     "clear = old_c if st.retract_r_plane else r"),
    ("canned cycles", "G91: the bottom Z is an increment from the initial level, not from R",
     "reference/gcode/cycles.py",
     "bottom = r + z_raw",
     "bottom = old_c + z_raw"),
    ("canned cycles", "G73 retracts to R after each peck and G83 does not (swapped)",
     "reference/gcode/cycles.py",
     "if motion == 83:",
     "if motion == 73:"),
    ("canned cycles", "the default peck clearance in G20 is 0.05 mm, not 0.05 in",
     "reference/gcode/cycles.py",
     "(0.05 * INCH if u == INCH else 1e-3)",
     "(0.05e-3 if u == INCH else 1e-3)"),
    ("canned cycles", "L repeats one hole too few",
     "reference/gcode/cycles.py",
     "for rep in range(repeats):",
     "for rep in range(1, repeats):"),
    # -- issue 27: G64 P Q naive CAM -----------------------------------------------------------
    ("naive CAM", "a chain stops at 100 merged points, not 101",
     "reference/gcode/naivecam.py",
     "if len(chain) - 1 >= MAX_CHAIN:",
     "if len(chain) >= MAX_CHAIN:"),
    ("naive CAM", "distance to the line, not the segment (the projection not clamped)",
     "reference/gcode/naivecam.py",
     "        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t\n",
     ""),
    ("naive CAM", "the squared distance compared with Q, not Q²",
     "reference/gcode/naivecam.py",
     "if dx * dx + dy * dy + dz * dz > q2:",
     "if dx * dx + dy * dy + dz * dz > q:"),
    ("naive CAM", "plain G64 merges with the default blend tolerance (Q = P's default)",
     "reference/gcode/interpreter.py",
     "st.naive = st.blend if pw is not None else 0.0",
     "st.naive = st.blend"),
    ("naive CAM", "G64 Q read in mm under G20",
     "reference/gcode/interpreter.py",
     "st.naive = qw.value * st.units",
     "st.naive = qw.value * 1e-3"),
    # -- issue 27: M62-M68 and M100-M199 events ------------------------------------------------
    ("M events", "M64 does not stop the tool (> 64 instead of >= 64)",
     "reference/gcode/interpreter.py",
     "prog.event(\"digital_output\", lineno, stop=code >= 64,",
     "prog.event(\"digital_output\", lineno, stop=code > 64,"),
    ("M events", "M63 switches the output on and M64 off",
     "reference/gcode/interpreter.py",
     "on=code in (62, 64), synchronized=code <= 63)",
     "on=code in (62, 63), synchronized=code <= 63)"),
    ("M events", "M66 L1-L4 accepts a timeout Q0",
     "reference/gcode/interpreter.py",
     "if mode != 0 and not timeout > 0:",
     "if mode != 0 and not timeout >= 0:"),
    ("M events", "M66 P refused ('P' allowed with M62-M65 only)",
     "reference/gcode/interpreter.py",
     "io_p = (io is not None and int(io.value) <= 66) or user is not None or cyc == 82",
     "io_p = (io is not None and int(io.value) <= 65) or user is not None or cyc == 82"),
    ("M events", "M100-M199's Q recorded as its P (copy-paste)",
     "reference/gcode/interpreter.py",
     "p=None if pw is None else pw.value, q=None if qw is None else qw.value)",
     "p=None if pw is None else pw.value, q=None if qw is None else pw.value)"),
    # -- issue 27: --machine fresh -------------------------------------------------------------
    ("machine fresh", "any string accepted as machine (a typo runs strict)",
     "reference/gcode/settings.py",
     "if not (machine is None or (isinstance(machine, str) and machine in MACHINES)):",
     "if not (machine is None or isinstance(machine, str)):"),
    ("machine fresh", "G43 with a fresh tool table warns nothing",
     "reference/gcode/interpreter.py",
     'prog.warn(f"H{h}", lineno, f"G43 H{h}: tool length 0 (a fresh tool table)")',
     "pass"),
    ("machine fresh", "G28 under --machine fresh goes to program zero, not machine zero",
     "reference/gcode/interpreter.py",
     "                pos = [0.0, 0.0, 0.0]\n",
     "                pos = list(st.off)\n"),
    ("machine fresh", "a work system not given falls back to G54's offset, not 0",
     "reference/gcode/interpreter.py",
     "st.system, st.work = c, cfg.work.get(c, [0.0, 0.0, 0.0])",
     "st.system, st.work = c, cfg.work.get(c, cfg.work[540])"),
]

#: The tests run on each wave-2 bug, by feature: the test files whose names say they cover it
#: (chosen by name only: the reviewer did not read them), the feature's own first.
#: tests/test_readme.py and tests/test_planted_bugs.py are never run; nor tests/test_studies.py
#: (several minutes per run on two busy cores; issue 22's checks have
#: tests/test_hardening_studies.py).
WAVE2_TESTS: dict = {
    "protocol": ["tests/test_own_controller.py", "tests/test_controllers.py",
                 "tests/test_contracts_wiring.py"],
    "imported controllers": ["tests/test_own_controller.py", "tests/test_hardening_studies.py"],
    "simulate": ["tests/test_own_controller.py", "tests/test_contracts_wiring.py",
                 "tests/test_hardening.py"],
    "factors": ["tests/test_study_factors.py", "tests/test_contracts_studies.py"],
    "designs": ["tests/test_study_factors.py", "tests/test_contracts_studies.py"],
    "gearbox": ["tests/test_gearbox.py", "tests/test_study_factors.py"],
    "small fixes": ["tests/test_kinematics.py", "tests/test_viz.py", "tests/test_hardening_api.py"],
    "study names": ["tests/test_hardening_studies.py"],
    "worker check": ["tests/test_hardening_studies.py"],
    "gcode words": ["tests/test_gcode_words.py", "tests/test_gcode_linuxcnc.py",
                    "tests/test_contracts_gcode.py"],
    "check_outputs": ["tests/test_hardening.py", "tests/test_hardening_api.py"],
    "MAX_CASES": ["tests/test_hardening_studies.py", "tests/test_studies_fuzz.py"],
    "row_problem": ["tests/test_hardening_studies.py", "tests/test_studies_fuzz.py"],
    "scheduler": ["tests/test_hardening_studies.py"],
    "explorers": ["tests/test_explorer.py"],
    "progress": ["tests/test_progress.py"],
    "summary": ["tests/test_summary.py"],
    "canned cycles": ["tests/test_gcode_cycles.py", "tests/test_gcode_linuxcnc.py",
                      "tests/test_contracts_gcode.py"],
    "naive CAM": ["tests/test_gcode_cam.py", "tests/test_gcode_linuxcnc.py",
                  "tests/test_contracts_gcode.py"],
    "M events": ["tests/test_gcode_words.py", "tests/test_gcode_linuxcnc.py",
                 "tests/test_contracts_gcode.py"],
    "machine fresh": ["tests/test_gcode_linuxcnc.py", "tests/test_gcode_words.py",
                      "tests/test_contracts_gcode.py"],
}

#: What a user sees of each wave-2 bug (probes as :data:`PROBES`), by feature.
_W_PROTOCOL = '''
import numpy as np
from pkm_pin.control.base import ControlContext, JointReference, controller_name
ref = JointReference(np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2)))
for period, lim in ((0.0, 1.0), (1e-3, 0.0), (1e-3, float("nan")), (1e-3, 2.0)):
    try:
        ControlContext(None, None, ref, period, lim)
        print("context", period, lim, "accepted")
    except Exception as exc:
        print("context", period, lim, type(exc).__name__, exc)
for ff in (np.full((3, 2), np.nan), np.ones((3, 2)), np.ones((2, 2))):
    try:
        print("feedforward", ControlContext(None, None, ref, 1e-3, feedforward=ff).feedforward.tolist())
    except Exception as exc:
        print("feedforward", type(exc).__name__, exc)
class Named:
    name = "my ctl/v2"
class Bare:
    pass
print("names", controller_name(Named()), controller_name(Bare()))
'''
_W_IMPORTED = '''
import os
import sys
import tempfile
from pathlib import Path
from pkm_pin.control import imported as I
from pkm_pin.studies.executor import case_keys
from pkm_pin.studies.study import CaseSpec
d = Path(tempfile.mkdtemp())
sys.path.insert(0, str(d))
SRC = ("class PD:\\n    def __init__(self, Kp=1.0):\\n        self.Kp = {f} * Kp\\n"
       "    def reset(self, ctx):\\n        pass\\n    def torque(self, k, q, qd):\\n"
       "        return -self.Kp * q\\nclass NoReset:\\n    def torque(self, k, q, qd):\\n"
       "        return q\\n")
(d / "w2ctl.py").write_text(SRC.format(f=1))
for spec in ("w2ctl:PD", "w2ctl:NoReset", "sub/w2ctl:PD", "w2ctl:Missing"):
    try:
        I.load_controller_class(spec)
        print(spec, "loaded")
    except Exception as exc:
        print(spec, type(exc).__name__, str(exc).replace(str(d), "D"))
for g in ({"Kp": 2.0}, {"Kp": True}, {"Kp": [1, 2]}, {"Kp": float("inf")}, {"Kp": [False]}):
    try:
        print("gains", g, I.check_gains("w2ctl:PD", g))
    except Exception as exc:
        print("gains", g, type(exc).__name__, exc)
spec = CaseSpec("delta", 1, "1", "w2ctl:PD", {})
k1 = case_keys([spec])[0]
print("Kp", I.build_imported("w2ctl:PD", {"Kp": 2.0}).Kp)
(d / "w2ctl.py").write_text(SRC.format(f=3))
os.utime(d / "w2ctl.py", (1, 1))
k2 = case_keys([spec])[0]
print("the key changes when the controller is edited:", k1 != k2)
print("Kp after the edit", I.build_imported("w2ctl:PD", {"Kp": 2.0}).Kp)
'''
_W_SIMULATE = '''
import contextlib
import io
import tempfile
from pathlib import Path
import numpy as np
import pkm_pin.studies.scenarios as S
from pkm_pin.ui import cli
class Stop(Exception):
    pass
def fake(name):
    def f(*a, **kw):
        traj = a[2] if name == "run_reference" else None
        rest = [x for x in a if not hasattr(x, "t")]
        r = kw.get("reading")
        print(name, rest, "payload", kw.get("payload"), "reading", None if r is None else r.label(),
              "noise_seed", None if r is None else r.noise_seed, "gains", kw.get("gains"))
        if traj is not None:
            print("  reference", len(traj.t), "samples, X0 [mm]",
                  np.round(traj.X[0] * 1e3, 6).tolist(), "peak speed [mm/s]",
                  round(float(np.max(np.linalg.norm(traj.Xd, axis=1))) * 1e3, 6))
        raise Stop
    return f
for n in ("run_reference", "run_case", "run_scenario"):
    setattr(S, n, fake(n))
out = str(Path(tempfile.mkdtemp()) / "r.npz")
for argv in (["--gcode", "delta_demo.ngc", "--feed-override", "0.5"],
             ["--gcode", "delta_demo.ngc", "--origin", "10", "0", "0"],
             ["--gcode", "delta_demo.ngc", "--payload", "0.1"],
             ["--cycle", "pick-place", "--accel-g", "5", "--speed", "1.5", "--payload", "0.1"],
             ["--scenario", "1", "--cycle", "pick-place", "--accel-g", "5", "--speed", "1"],
             ["--scenario", "2", "--reading", "noise_seed=3,delay=1"]):
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            code = cli.main(["simulate", "delta", "--controller", "pidff", *argv, "--out", out])
        print(argv, "exit", code, err.getvalue().strip().replace(out, "OUT")[:300])
    except Stop:
        pass
'''
_W_FACTORS = '''
from pkm_pin.studies import factors as F
from pkm_pin.studies.scenarios import _case_files
for key in ("gains.pkg.mod:PD.Kp", "gains.ff-st-smc.K1"):
    print("split", key, F.split_gain_key(key))
for key, v in (("gains.pidff.*", 0.0), ("gains.pidff.*", -1.0), ("gains.pidff.*", 2.0),
               ("gains.pidff.Kp", 5.0)):
    try:
        print("level", key, v, F.check_level(key, v))
    except Exception as exc:
        print("level", key, v, type(exc).__name__, exc)
for key in ("setup.friction.coulomb", "setup.robot.name", "setup.gains.pidff.source"):
    try:
        F.check_fact("delta", key)
        print("fact", key, "accepted")
    except Exception as exc:
        print("fact", key, type(exc).__name__)
f = F.facts("delta", {"setup.friction.coulomb": 0.1})
print("coulomb in the case's setup", f.setup_data["friction"]["coulomb"])
for ov in ({"gains.pidff.*": 2.0}, {"gains.pidff.Kp": 123.0},
           {"gains.pidff.Kp": 100.0, "gains.pidff.*": 0.5}, {"setup.friction.coulomb": 0.1}):
    setup, params, gains = _case_files("delta", "pidff", None, ov)
    print("case", ov, gains, "coulomb", setup.friction.get("coulomb") if isinstance(
        getattr(setup, "friction", None), dict) else getattr(setup, "friction", None))
'''
_W_DESIGNS = '''
import numpy as np
from pkm_pin.studies import designs as D
f = D.Factor("velocity", levels=("exact", "difference", "lowpass-difference"))
print("levels", [f.at(u) for u in (0.0, 0.2, 0.34, 0.5, 0.67, 0.9, 0.999)])
fs = [D.Factor("gains.pidff.Kp", low=1.0, high=100.0, log=True),
      D.Factor("encoder_noise", low=0.0, high=2.0)]
p1 = D.sample(fs, "latin-hypercube", 4, 7, "s")
p2 = D.sample(fs, "latin-hypercube", 4, 7, "s")
print("lhs same twice", p1 == p2, [{k: round(v, 9) for k, v in p.items()} for p in p1])
for n in (4096, 5000):
    try:
        print("samples", n, len(D.sample(fs, "latin-hypercube", n, 0, "s")))
    except Exception as exc:
        print("samples", n, type(exc).__name__, exc)
fK = D.Factor("gains.pidff.Kp", low=1.0, high=100.0)
fv = D.Factor("velocity", levels=("exact", "difference"))
rng = np.random.default_rng(1)
rows = []
for i in range(64):
    kp, v = float(rng.uniform(1, 100)), ("exact", "difference")[int(rng.integers(2))]
    base = {"label": "1", "gains.pidff.Kp": kp, "reading.velocity": v}
    rows.append({**base, "controller": "pidff", "status": "ok", "rmse_T_mm": 1.0})
    rows.append({**base, "controller": "ff-st-smc", "status": "ok" if i != 5 else "incomplete",
                 "rmse_T_mm": 0.5 + kp / 150 + (0.1 if v == "exact" else 0.0)})
ver = D.verdicts(rows, ["gains.pidff.Kp", "velocity"])
print("verdicts", len(ver["1"]), [round(x, 6) for _, x in ver["1"][:6]])
sens = D.sensitivity(rows, [fK, fv])
print([(d["factor"], round(d["delta"], 6), round(d["S1"], 6), d["wins"]) for d in sens["1"]])
print(D.sensitivity_text(sens))
'''
_W_GEARBOX = '''
from pkm_pin.control.gains import joint_side_gains
from pkm_pin.control.registry import CONTROLLERS
for name in ("pidff", "ff-st-smc", "ct-st-smc"):
    cls = CONTROLLERS.get(name)
    g = joint_side_gains(cls.MOTOR_TO_JOINT, {k: [1.0, 2.0] for k in cls.MOTOR_TO_JOINT}, 22.0)
    print(name, {k: [round(x, 9) for x in v] for k, v in g.items()})
'''
_W_FIXES = '''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.ui.plots import run_plot_paths
for p in ("out/x.png", "out/x.PNG", "out/x", "out/x.svg"):
    try:
        print(p, [str(q) for q in run_plot_paths(p)])
    except Exception as exc:
        print(p, type(exc).__name__, exc)
for kw in ({"payload": -0.1}, {"payload": float("nan")}, {"simplified_payload": -1.0}):
    try:
        load_robot("delta", **kw)
        print(kw, "loaded")
    except Exception as exc:
        print(kw, type(exc).__name__, exc)
rob = load_robot("delta")
for X in ([0.0, 0.0, -450.0], [100.0, 0.0, -400.0], [0.0, 0.0, -5.0]):
    try:
        rob.kin.ik(np.array(X))
    except Exception as exc:
        print("ik", X, type(exc).__name__, exc)
'''
_W_NAMES = '''
import tempfile
from pathlib import Path
from pkm_pin.studies.study import load_study
d = Path(tempfile.mkdtemp())
for fname, name in (("s.toml", None), ("t.toml", "ok-name"), ("u.toml", ".hidden"),
                    ("v.toml", "a/../b"), ("w.toml", "good..x"), ("x.toml", "-dash")):
    text = ('[study]\\nrobot = "delta"\\nscenarios = [1]\\ndesign = "list"\\n'
            + (f'name = "{name}"\\n' if name else "") + "[[case]]\\ndelay = 0\\n")
    (d / fname).write_text(text)
    try:
        print(fname, name, "->", load_study(d / fname).name)
    except Exception as exc:
        print(fname, name, type(exc).__name__, str(exc).replace(str(d), "D"))
'''
_W_WORKER = '''
import re
from pkm_pin._version import __version__
from pkm_pin.studies import executor as E
from pkm_pin.studies.study import CaseSpec, robot_files_hash, source_hash
spec = CaseSpec("delta", 1, "1", "pidff", {})
key = E.case_keys([spec])[0]
good = {"robot files": robot_files_hash("delta"), "package source": source_hash(),
        "package version": __version__, "controller source": None}
def fn(s, k, keep):
    return {"computed": k == key}
def show(label, row):
    print(label, {k: re.sub(r"(pid \\d+|worker \\S+,)", "#", str(row.get(k)))
                  for k in ("computed", "error", "_uncached")})
show("match", E._checked_case(fn, spec, key, False, good))
show("another key", E._checked_case(fn, spec, "0" * 24, False, good))
show("another source", E._checked_case(fn, spec, key, False, {**good, "package source": "x"}))
bad = CaseSpec("delta", 1, "1", "no_such_module_w2:C", {})
show("unimportable", E._checked_case(fn, bad, "k", False, good))
'''
_W_OUTPUTS = '''
import os
import tempfile
from pathlib import Path
from pkm_pin.io import check_outputs
d = Path(tempfile.mkdtemp())
os.chdir(d)
(d / "in.ngc").write_text("G0 X0\\n")
(d / "afile").write_text("x")
cases = [("two outputs, one file", [("--json", "o.json"), ("--plot", str(d / "o.json"))], []),
         ("three outputs", [("--json", "a.json"), ("--plot", "b.png"), ("--csv", "a.json")], []),
         ("a file as the directory", [("--json", "afile/o.json")], []),
         ("the input", [("--json", str(d / "in.ngc"))], [("--gcode", "in.ngc")]),
         ("a directory", [("--json", ".")], []),
         ("fine", [("--json", "o.json"), ("--plot", "o.png")], [("--gcode", "in.ngc")])]
for label, outs, ins in cases:
    try:
        check_outputs(outs, ins)
        print(label, "accepted")
    except Exception as exc:
        print(label, type(exc).__name__, str(exc).replace(str(d), "D"))
'''
_W_COUNT = '''
import tempfile
from pathlib import Path
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.study import count_readings, load_study
print("count", count_readings("full-factorial", {"delay": [0, 1, 2],
                              "velocity": ["exact", "difference"]}, Reading(), []))
d = Path(tempfile.mkdtemp())
def study(text):
    p = d / "s.toml"
    p.write_text(text)
    try:
        print("cases", len(load_study(p).cases))
    except Exception as exc:
        print(type(exc).__name__, str(exc).replace(str(d), "D")[:300])
seeds = ", ".join(str(i) for i in range(30000))
study('[study]\\nrobot = "delta"\\nscenarios = [1]\\ndesign = "full-factorial"\\n'
      f"[factors]\\nnoise_seed = [{seeds}]\\n")
pays = ", ".join(f"{i * 1e-4:.4f}" for i in range(5000))
study('[study]\\nrobot = "delta"\\nscenarios = ["sweep"]\\ndesign = "list"\\n'
      f"sweep_payloads_kg = [{pays}]\\n[[case]]\\ndelay = 0\\n")
study('[study]\\nrobot = "delta"\\nscenarios = [1, 2]\\ndesign = "full-factorial"\\n'
      "[factors]\\ndelay = [0, 1]\\nvelocity = [\\"exact\\", \\"difference\\"]\\n")
'''
_W_ROW = '''
from pkm_pin.studies.study import CaseSpec, _row, row_problem
spec = CaseSpec("delta", 1, "1", "pidff", {"delay": 0})
good = _row(spec, "k")
good.update(status="ok", error="", n_cycles=2, rmse_T_mm=0.1)
for label, ch in (("good", {}), ("scenario True", {"scenario": True}),
                  ("scenario 1.0", {"scenario": 1.0}), ("delay False", {"reading.delay": False}),
                  ("status lost", {"status": "lost"}), ("two-line error", {"error": "a\\nb"}),
                  ("n_cycles True", {"n_cycles": True}), ("rmse True", {"rmse_T_mm": True}),
                  ("rmse 2**60", {"rmse_T_mm": 2**60})):
    print(label, row_problem({**good, **ch}, spec, "k"))
'''
_W_SCHEDULER = '''
import socket
import struct
import threading
import time
import msgpack
from pkm_pin.studies.executor import connect_scheduler, scheduler_address
for a in ("tcp://localhost:0", "tcp://localhost:8786", "tcp://[::1]:65536", "tls://h:1"):
    try:
        print(a, scheduler_address(a))
    except Exception as exc:
        print(a, type(exc).__name__)
def serve(handler):
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    def run():
        c, _ = s.accept()
        handler(c)
    threading.Thread(target=run, daemon=True).start()
    return s.getsockname()[1]
def not_dask(c):
    c.recv(65536)
    msg = msgpack.dumps({"hello": 1})
    body = struct.pack("QQ", 1, len(msg)) + msg
    c.sendall(struct.pack("Q", len(body)) + body)
    time.sleep(4)
def silent(c):
    time.sleep(6)
for label, h in (("a msgpack server that is not Dask", not_dask), ("a silent server", silent)):
    port = serve(h)
    t0 = time.monotonic()
    try:
        connect_scheduler(f"tcp://127.0.0.1:{port}", timeout_s=1.0)
        print(label, "connected")
    except Exception as exc:
        print(label, type(exc).__name__, str(exc).replace(str(port), "PORT"))
'''
_W_WORDS = '''
from pkm_pin.reference.gcode import parse_program
def tryp(label, text, **kw):
    try:
        bl = parse_program(text, **kw)
        print(label, "accepted", len(bl), [None if b.feed is None else round(b.feed * 6e4, 9)
                                           for b in bl])
    except Exception as exc:
        print(label, type(exc).__name__, exc)
tryp("two F", "G0 X0 Y0 Z0\\nG1 X1 F100 F200\\n")
tryp("G0 G1", "G0 X0 Y0 Z0\\nG0 G1 X1 F100\\n")
tryp("G20 G21", "G20 G21 G0 X0 Y0 Z0\\n")
tryp("arabic digits", "G0 X0 Y0 Z0\\nG1 X\\u0661\\u0662 F100\\n")
tryp("T max", "T2147483647\\nG0 X0 Y0 Z0\\n")
tryp("T over", "T2147483648\\nG0 X0 Y0 Z0\\n")
tryp("tiny F", "G0 X0 Y0 Z0\\nG1 X1 F0.000001\\n")
tryp("smallest F", "G0 X0 Y0 Z0\\nG1 X1 F0.00001\\n")
tryp("4 M", "G0 X0 Y0 Z0\\nM3 M8 M62 P1 M0\\n")
tryp("5 M", "G0 X0 Y0 Z0\\nM3 M8 M62 P1 M100 M0\\n")
'''
_W_EXPLORER = '''
import numpy as np
import pkm_pin.ui.explorer as X
class Stop(Exception):
    pass
def fake(robot, ctl, traj, **kw):
    sens = kw.get("sensors")
    model = getattr(ctl, "model", None)
    print("run:", getattr(ctl, "name", type(ctl).__name__), "model payload",
          getattr(model, "payload", None), "gains", ctl.gains, "noise std [rad]",
          None if sens is None else sens.noise_std, "samples", len(traj.t),
          "eq52", kw.get("project_redundancy"))
    raise Stop
X.simulate = fake
e = X.DeltaExplorer()
for ch in ({"payload_kg": 0.1}, {"reading": {"payload_known": True, "encoder_noise": 1.0}},
           {"controller": "pidff", "gains": {"Kp": 1234.0}}):
    try:
        e.update(**ch)
    except Stop:
        pass
m = X.ModelErrorExplorer()
out = m.update(accel_g=5.0, direction="-z", payload_kg=0.2)
print({k: {t: np.round(v, 6).tolist() for t, v in d.items()} for k, d in out.items()})
s = X.Spider4Explorer(seconds=0.05)
try:
    s.update(eq52=True, prestress=1.0)
except Stop:
    pass
'''
_W_PROGRESS = '''
import sys
import types
import pkm_pin.progress as P
import pkm_pin.ui.progress as UP
print("True ->", P.resolve_progress(True, "x") is not None)
print("auto ->", P.resolve_progress("auto", "x"))
for bad in ("yes", 1, 0.5):
    try:
        print(bad, P.resolve_progress(bad, "x"))
    except Exception as exc:
        print(bad, type(exc).__name__)
class TerminalInteractiveShell:
    pass
class ZMQInteractiveShell:
    pass
for cls in (TerminalInteractiveShell, ZMQInteractiveShell):
    sys.modules["IPython"] = types.SimpleNamespace(get_ipython=lambda cls=cls: cls())
    print(cls.__name__, "a Jupyter kernel:", P.in_jupyter_kernel())
del sys.modules["IPython"]
calls = []
class FakeBar:
    def __init__(self, **kw):
        self.n = 0
        calls.append(("open", kw.get("total"), kw.get("unit")))
    def update(self, k):
        self.n += k
        calls.append(("update", k, self.n))
    def set_postfix_str(self, s, refresh=True):
        calls.append(("postfix", s))
    def close(self):
        calls.append(("close", self.n))
UP._bar_class = lambda: (FakeBar, {})
cb = UP.tqdm_callback("cases", "case")
for k in (1, 2, 3):
    cb(k, 3, f"case {k}")
print(calls)
'''
_W_SUMMARY = '''
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.robustness import PointSummary
from pkm_pin.studies.scenarios import ScenarioResult
from pkm_pin.studies.summary import _cut, claims_table, failed_cases
def res(sc, ctl, rmse, complete=True, paper=None):
    return ScenarioResult(sc, str(sc), ctl, rmse, 0, 0, 0, 0, 0, 0, 0, 0, complete, paper)
R = [res(1, "pidff", 1.0, paper=(2.0, 0, 0)), res(1, "ff-st-smc", 0.5, paper=(1.0, 0, 0)),
     res(1, "ct-st-smc", 0.8), res(2, "pidff", 1.0, complete=False), res(2, "ff-st-smc", 0.7)]
S = [PointSummary("1", 10, 7, 20.0, -5.0, 40.0, 50.0, failed=1)]
print(claims_table("delta", R, S))
base = {f"reading.{k}": v for k, v in Reading().to_dict().items()}
rows = [{**base, "key": "a", "label": "1", "controller": "pidff", "status": "error",
         "error": "boom\\nmore"},
        {**base, "key": "a", "label": "1", "controller": "pidff", "status": "error",
         "error": "boom\\nmore"},
        {**base, "key": "b", "label": "2", "controller": "ff-st-smc", "status": "ok",
         "error": ""}]
print(failed_cases(rows))
print(len(_cut("x" * 150)), _cut("y" * 150)[-3:], len(_cut("z" * 100)))
'''
_W_CYCLES = '''
import numpy as np
from pkm_pin.reference.gcode import parse_program
def pts(label, text):
    try:
        bl = parse_program(text)
        print(label, len(bl), [np.round(b.segment.eval_many(np.array([b.segment.length]))[0]
                                        * 1e3, 6).tolist() for b in bl])
    except Exception as exc:
        print(label, type(exc).__name__, exc)
pts("G81 G98", "G0 X0 Y0 Z10\\nG98 G81 X1 Y0 Z-2 R2 F100\\nX2\\nG80\\n")
pts("G81 G99", "G0 X0 Y0 Z10\\nG99 G81 X1 Y0 Z-2 R2 F100\\nX2\\nG80\\n")
pts("G83", "G0 X0 Y0 Z10\\nG83 X1 Y0 Z-3.5 R1 Q1 F100\\nG80\\n")
pts("G73", "G0 X0 Y0 Z10\\nG73 X1 Y0 Z-3.5 R1 Q1 F100\\nG80\\n")
pts("G73 G20", "G20\\nG0 X0 Y0 Z1\\nG73 X0.1 Y0 Z-0.35 R0.1 Q0.1 F10\\nG80\\n")
pts("G91 G81 L2", "G0 X0 Y0 Z10\\nG91 G81 X1 Y0 Z-4 R-8 F100 L2\\nG90 G80\\n")
'''
_W_NAIVE = '''
from pkm_pin.reference.gcode import parse_program
from pkm_pin.reference.gcode.naivecam import linkable
def n(label, text):
    try:
        bl = parse_program(text)
        print(label, len(bl), [round(b.segment.length * 1e3, 6) for b in bl])
    except Exception as exc:
        print(label, type(exc).__name__, exc)
zig = "".join(f"G1 X{i} Y{0.004 if i % 2 else 0}\\n" for i in range(1, 11))
n("Q0.005", "G21 G64 P0.01 Q0.005\\nG0 X0 Y0 Z0\\nF600\\n" + zig)
n("Q0.003", "G21 G64 P0.01 Q0.003\\nG0 X0 Y0 Z0\\nF600\\n" + zig)
n("P only", "G21 G64 P0.005\\nG0 X0 Y0 Z0\\nF600\\n" + zig)
n("plain G64", "G21 G64\\nG0 X0 Y0 Z0\\nF600\\n" + zig)
zig_in = "".join(f"G1 X{i * 0.01:.2f} Y{0.0001 if i % 2 else 0}\\n" for i in range(1, 11))
n("G20 Q", "G20 G64 P0.001 Q0.0002\\nG0 X0 Y0 Z0\\nF10\\n" + zig_in)
line = "".join(f"G1 X{i * 0.01:.2f}\\n" for i in range(1, 121))
n("120 points", "G21 G64 P0.01 Q0.001\\nG0 X0 Y0 Z0\\nF600\\n" + line)
print("behind the end", linkable([[0, 0, 0], [1.0, 0.5, 0]], [0.5, 0, 0], 0.6))
print("within", linkable([[0, 0, 0], [0.5, 0.1, 0]], [1, 0, 0], 0.2))
'''
_W_EVENTS = '''
from pkm_pin.reference.gcode.interpreter import _parse
def ev(label, text):
    try:
        prog = _parse(text, "<g>", None, None, 1.0)
        print(label, [(k, line, n, d) for k, line, n, d in prog.events], sorted(prog.breaks))
    except Exception as exc:
        print(label, type(exc).__name__, exc)
head = "G0 X0 Y0 Z0\\nG1 X1 F100\\n"
for m in ("M62 P1", "M63 P1", "M64 P2", "M65 P2", "M66 P3 L0", "M66 P3 L1 Q0", "M66 P3 L1 Q2",
          "M66 E1", "M67 E1 Q5", "M68 E2 Q-1", "M100 P1 Q2", "M199 Q3", "M62 P-1"):
    ev(m, head + m + "\\nG1 X2\\n")
'''
_W_FRESH = '''
import numpy as np
from pkm_pin.reference.gcode.interpreter import _parse
def fr(label, text, origin=None, **kw):
    try:
        prog = _parse(text, "<g>", None, origin, 1.0, **kw)
        print(label, np.round(prog.ab * 1e3, 6).tolist(), prog.warnings)
    except Exception as exc:
        print(label, type(exc).__name__, exc)
for m in ("fresh", "frsh", "Fresh", None):
    fr(f"machine={m}", "G0 X1 Y0 Z0\\nG55 G0 X2\\n", machine=m)
fr("G43 fresh", "G0 X0 Y0 Z0\\nG43 H3\\nG0 X1\\n", machine="fresh")
fr("G28 fresh", "G0 X1 Y1 Z-1\\nG28\\n", machine="fresh", origin=[0.01, 0.0, -0.4])
fr("G55 fresh", "G0 X1 Y0 Z0\\nG55 G0 X2\\n", machine="fresh", origin=[0.01, 0.0, -0.4])
'''

WAVE2_PROBES = {"protocol": _W_PROTOCOL, "imported controllers": _W_IMPORTED,
                "simulate": _W_SIMULATE, "factors": _W_FACTORS, "designs": _W_DESIGNS,
                "gearbox": _W_GEARBOX, "small fixes": _W_FIXES, "study names": _W_NAMES,
                "worker check": _W_WORKER, "gcode words": _W_WORDS,
                "check_outputs": _W_OUTPUTS, "MAX_CASES": _W_COUNT, "row_problem": _W_ROW,
                "scheduler": _W_SCHEDULER, "explorers": _W_EXPLORER, "progress": _W_PROGRESS,
                "summary": _W_SUMMARY, "canned cycles": _W_CYCLES, "naive CAM": _W_NAIVE,
                "M events": _W_EVENTS, "machine fresh": _W_FRESH}


#: Issue 26, item 3, "run them in the suite": each wave-2 bug -> the test that catches it:
#: (new, test file, test function; all its parameters run). ``True``: a contract test written
#: for 33 of the 34 the first measurement missed (tests/test_contracts_wave2.py; the 34th is in
#: :data:`WAVE2_UNCAUGHT`); ``False``: the existing test that caught it first
#: (docs/planted_wave2.json).
WAVE2_CATCHERS: dict[str, tuple[bool, str, str]] = {
    'ControlContext accepts a period of 0 s (>= instead of >)':
        (True, 'tests/test_contracts_wave2.py',
         'test_control_context_refuses_a_zero_period_and_a_zero_or_nan_torque_limit'),
    'ControlContext lets a torque limit of 0 or NaN through (only < 0 refused)':
        (True, 'tests/test_contracts_wave2.py',
         'test_control_context_refuses_a_zero_period_and_a_zero_or_nan_torque_limit'),
    'a given feedforward is checked for its shape only (NaN accepted)':
        (True, 'tests/test_contracts_wave2.py',
         'test_control_context_refuses_a_feedforward_with_nan'),
    "a run records the class name, ignoring the controller's own name":
        (False, 'tests/test_own_controller.py',
         'test_the_controller_helper_needs_no_private_hook_and_gives_the_feedforward'),
    "an import path may hold a '/' (a file path passes the check)":
        (True, 'tests/test_contracts_wave2.py',
         'test_import_path_is_dotted_identifiers_colon_identifier_never_a_file_path'),
    'a class without reset(ctx) is accepted as a controller':
        (True, 'tests/test_contracts_wave2.py',
         'test_a_class_without_reset_is_not_a_controller'),
    "an imported controller's gains accept booleans (True as 1.0)":
        (True, 'tests/test_contracts_wave2.py',
         'test_imported_controller_gains_refuse_booleans'),
    "the cache key leaves out the controller's source hash":
        (False, 'tests/test_own_controller.py',
         'test_docs_controller_runs_in_a_study_on_two_workers'),
    'an edited controller module is never re-imported (hash not kept)':
        (False, 'tests/test_own_controller.py',
         'test_an_edited_controller_recomputes_its_cached_cases'),
    '--reading noise_seed=3 read as the float 3.0':
        (False, 'tests/test_own_controller.py',
         'test_simulate_reading_fields_are_checked_one_line'),
    'simulate --gcode --origin taken in metres (the mm -> m conversion dropped)':
        (False, 'tests/test_own_controller.py',
         'test_simulate_runs_a_gcode_program_at_its_origin_and_work_offset'),
    'simulate --gcode ignores --feed-override':
        (True, 'tests/test_contracts_wave2.py',
         'test_simulate_gcode_honours_feed_override'),
    'simulate --cycle pick-place passes --speed as the acceleration and back':
        (False, 'tests/test_own_controller.py',
         'test_docs_controller_runs_in_simulate'),
    'two of --scenario/--gcode/--cycle accepted (only three refused)':
        (True, 'tests/test_contracts_wave2.py',
         'test_simulate_refuses_two_of_scenario_gcode_cycle'),
    "the setup's gains override the case's gain factor (merge order)":
        (True, 'tests/test_contracts_wave2.py',
         'test_a_cases_gain_factor_wins_over_the_setups_gains_then_the_scale_applies'),
    'a robot-fact factor on a per-joint list sets a scalar, not every joint':
        (False, 'tests/test_study_factors.py',
         'test_robot_fact_and_gain_factors_change_the_results_as_physics_says'),
    'a gain scale of 0 accepted (>= 0 instead of > 0)':
        (False, 'tests/test_study_factors.py',
         'test_factor_keys_are_checked_against_the_robot_files'),
    'gains.<controller>.<gain> split at the first dot (pkg.mod:PD.Kp breaks)':
        (True, 'tests/test_contracts_wave2.py',
         'test_a_gain_key_splits_at_its_last_dot'),
    'a gain scale alone (gains.<ctl>.*) is not applied to the case':
        (False, 'tests/test_study_factors.py',
         'test_robot_fact_and_gain_factors_change_the_results_as_physics_says'),
    'a robot-fact factor on a text value (a source, a name) is accepted':
        (False, 'tests/test_study_factors.py',
         'test_factor_keys_are_checked_against_the_robot_files'),
    "a factor's level from u rounded, not floored (end levels half as likely)":
        (True, 'tests/test_contracts_wave2.py',
         'test_a_level_is_picked_by_floor_so_each_level_has_an_equal_share_of_u'),
    "latin-hypercube ignores the study's seed (not reproducible)":
        (False, 'tests/test_study_factors.py',
         'test_sampled_designs_are_seeded_and_in_range'),
    'samples has no upper bound (a study file allocates past MAX_SAMPLES)':
        (True, 'tests/test_contracts_wave2.py',
         'test_sampled_designs_have_an_upper_bound_on_samples'),
    'the verdict counts incomplete runs (status != error instead of == ok)':
        (True, 'tests/test_contracts_wave2.py',
         'test_the_verdict_is_the_proposed_controllers_gain_and_ignores_incomplete_runs'),
    "the verdict's improvement has its sign flipped":
        (True, 'tests/test_contracts_wave2.py',
         'test_the_verdict_is_the_proposed_controllers_gain_and_ignores_incomplete_runs'),
    'sensitivity sorted least influential first':
        (False, 'tests/test_study_factors.py',
         'test_sensitivity_names_the_factor_the_verdict_depends_on'),
    "PIDFF's motor-side Kd converted with N, not N²":
        (False, 'tests/test_gearbox.py',
         'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    "FF-ST-SMC's K2 converted with N^0.5, not N^1.5":
        (False, 'tests/test_gearbox.py',
         'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    "CT-ST-SMC's K2 multiplied by √N instead of divided":
        (False, 'tests/test_gearbox.py',
         'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    'each gain times N·p instead of N**p':
        (False, 'tests/test_gearbox.py',
         'test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals'),
    'the ik units hint suggests X x 1000 instead of X / 1000':
        (False, 'tests/test_hardening_api.py',
         'test_a_target_in_millimetres_gets_a_units_hint'),
    "the ik units hint only beyond 1000 x the robot's size (X in mm missed)":
        (False, 'tests/test_hardening_api.py',
         'test_a_target_in_millimetres_gets_a_units_hint'),
    'Run.plot refuses x.PNG (suffix compared case-sensitively)':
        (False, 'tests/test_hardening_api.py',
         'test_run_plot_writes_stem_tracking_and_torques'),
    "a study name may start with '.' or '-'":
        (False, 'tests/test_hardening_studies.py',
         'test_a_study_name_is_never_a_path'),
    "the name checked with match, not fullmatch ('a/../b' passes)":
        (False, 'tests/test_hardening_studies.py',
         'test_a_study_name_is_never_a_path'),
    "the default name is the file's name with its suffix (s.toml)":
        (False, 'tests/test_hardening_studies.py',
         'test_the_default_name_is_the_file_stem_and_checked_alike'),
    'the worker does not compare the case key, only the hashes':
        (True, 'tests/test_contracts_wave2.py',
         'test_the_worker_refuses_a_case_whose_key_is_not_its_own'),
    "a worker's 'cannot import the controller' row is cached":
        (False, 'tests/test_hardening_studies.py',
         'test_a_worker_that_cannot_import_the_users_controller_names_the_module'),
    'a WorkerMismatch row is cached':
        (False, 'tests/test_hardening_studies.py',
         'test_a_worker_with_other_robot_files_returns_an_uncached_error'),
    'a repeated F word on a line is accepted (the last wins)':
        (False, 'tests/test_gcode_words.py',
         'test_a_repeated_word_is_refused_at_its_second_occurrence'),
    'two G-codes of one modal group refused only when they are the same code':
        (False, 'tests/test_gcode_words.py',
         'test_two_g_codes_of_one_modal_group_are_refused'),
    'numbers matched with \\d (Unicode digits read as numbers)':
        (False, 'tests/test_gcode_words.py',
         'test_non_ascii_digits_are_refused_naming_the_character'),
    'T = INT_MAX refused (>= instead of >)':
        (False, 'tests/test_gcode_words.py',
         'test_the_largest_tool_number_is_read_exactly'),
    'the minimum feed compared in m/min (the /60 dropped)':
        (True, 'tests/test_contracts_wave2.py',
         'test_minimum_feed_is_compared_in_metres_per_second'),
    'five M-codes on a line accepted (> instead of ==)':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_io_and_user_m_code_refusals_are_located'),
    'an output is compared with the outputs before the previous one only':
        (False, 'tests/test_hardening.py',
         'test_cli_errors_are_one_line_exit_2'),
    'an output under a file (not a directory) passes':
        (True, 'tests/test_contracts_wave2.py',
         'test_check_outputs_refuses_an_output_under_a_regular_file'),
    'an output is compared with the inputs by path text, not as files':
        (False, 'tests/test_hardening_api.py',
         'test_trajectory_refuses_an_output_that_is_its_input_program'),
    'a full factorial counted as the sum of the levels, not their product':
        (False, 'tests/test_hardening_studies.py',
         'test_a_huge_full_factorial_is_refused_before_it_is_expanded'),
    'the bound compares the readings, not readings x runs each':
        (False, 'tests/test_hardening_studies.py',
         'test_the_case_cap_is_inclusive'),
    "the sweep counted with the setup's payloads, not the study's":
        (False, 'tests/test_hardening_studies.py',
         'test_the_case_cap_is_inclusive'),
    "the case's fields compared by value only (True == 1, 1.0 == 1)":
        (True, 'tests/test_contracts_wave2.py',
         'test_row_problem_compares_the_cases_fields_by_type_and_refuses_a_lost_status'),
    "a stored row may have status 'lost'":
        (True, 'tests/test_contracts_wave2.py',
         'test_row_problem_compares_the_cases_fields_by_type_and_refuses_a_lost_status'),
    'a multi-line error passes':
        (False, 'tests/test_hardening_studies.py',
         'test_a_damaged_cache_row_whose_key_matches_is_recomputed'),
    'a metric may be a bool or an integer past 2**53':
        (False, 'tests/test_hardening_studies.py',
         'test_a_damaged_cache_row_whose_key_matches_is_recomputed'),
    'port 0 accepted in a scheduler address':
        (False, 'tests/test_hardening_studies.py',
         'test_scheduler_addresses_other_than_tcp_host_port_are_one_line'),
    'the probe thread is joined without the deadline':
        (False, 'tests/test_hardening_studies.py',
         'test_a_scheduler_that_accepts_and_never_answers_is_refused_within_the_deadline'),
    'any msgpack map passes as a Dask handshake':
        (True, 'tests/test_contracts_wave2.py',
         'test_the_probe_takes_only_a_dask_handshake_map_for_a_scheduler'),
    "the model-error explorer's acceleration in G not converted to m/s²":
        (True, 'tests/test_contracts_wave2.py',
         'test_model_error_explorer_takes_its_acceleration_in_g'),
    "the Delta explorer's payload_known inverted":
        (True, 'tests/test_contracts_wave2.py',
         'test_delta_explorer_gives_the_model_the_payload_only_when_known'),
    "the Delta explorer's encoder noise without 2π (counts -> rad)":
        (True, 'tests/test_contracts_wave2.py',
         'test_delta_explorer_encoder_noise_counts_to_radians'),
    "the SPIDER4 explorer's segment length in samples is seconds x period":
        (True, 'tests/test_contracts_wave2.py',
         'test_spider4_explorer_segment_is_seconds_over_the_control_period'),
    'changing the controller replaces gains given in the same update':
        (True, 'tests/test_contracts_wave2.py',
         'test_delta_explorer_keeps_gains_given_with_a_controller_change'),
    'progress=True draws no bar off a terminal':
        (False, 'tests/test_progress.py',
         'test_progress_values'),
    'any IPython shell taken for a Jupyter kernel':
        (True, 'tests/test_contracts_wave2.py',
         'test_only_a_jupyter_kernels_shell_counts_as_a_kernel'),
    'the bar moved by done, not by done - n (it overshoots)':
        (False, 'tests/test_progress.py',
         'test_auto_draws_a_bar_in_a_terminal_only'),
    'the bar is never closed (done > total)':
        (True, 'tests/test_contracts_wave2.py',
         'test_the_progress_bar_is_closed_when_done_reaches_total'),
    "any string is taken for 'auto'":
        (False, 'tests/test_progress.py',
         'test_progress_values'),
    'our improvement in the claims table with its arguments swapped':
        (False, 'tests/test_summary.py',
         'test_claims_name_the_paper_our_figure_and_the_readings'),
    "a claim counts as run when only the proposed controller's run completed":
        (False, 'tests/test_summary.py',
         'test_claims_name_the_paper_our_figure_and_the_readings'),
    "the studies' 'holds in' (vs PIDFF) shown for every other controller":
        (True, 'tests/test_contracts_wave2.py',
         'test_the_studies_holds_in_is_shown_only_against_the_studied_controller'),
    'a failed case listed once per row, not once per case':
        (False, 'tests/test_summary.py',
         'test_each_failed_case_is_named_with_its_reason_once'),
    'a cut line is WIDTH + 1 columns':
        (False, 'tests/test_summary.py',
         'test_each_failed_case_is_named_with_its_reason_once'),
    'G98 and G99 swapped (the retract level)':
        (False, 'tests/test_gcode_cycles.py',
         'test_g81_g99_drills_to_z_and_returns_to_r_then_repeats_with_sticky_words'),
    'G91: the bottom Z is an increment from the initial level, not from R':
        (False, 'tests/test_gcode_cycles.py',
         'test_g91_repeats_l_times_at_increments_with_r_and_z_relative'),
    'G73 retracts to R after each peck and G83 does not (swapped)':
        (False, 'tests/test_gcode_cycles.py',
         'test_g83_pecks_retract_to_r_and_come_back_to_the_clearance'),
    'the default peck clearance in G20 is 0.05 mm, not 0.05 in':
        (True, 'tests/test_contracts_wave2.py',
         'test_g73_default_peck_clearance_is_0_05_inch_under_g20'),
    'L repeats one hole too few':
        (False, 'tests/test_gcode_cycles.py',
         'test_g81_g99_drills_to_z_and_returns_to_r_then_repeats_with_sticky_words'),
    'a chain stops at 100 merged points, not 101':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_g64_q_merges_at_most_101_points'),
    'distance to the line, not the segment (the projection not clamped)':
        (True, 'tests/test_contracts_wave2.py',
         'test_naive_cam_measures_the_distance_to_the_segment_not_the_line'),
    'the squared distance compared with Q, not Q²':
        (False, 'tests/test_gcode_cam.py',
         'test_shipped_cam_features_program_plans_and_is_feasible'),
    "plain G64 merges with the default blend tolerance (Q = P's default)":
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_g64_q_defaults_to_p_and_plain_g64_does_not_merge'),
    'G64 Q read in mm under G20':
        (True, 'tests/test_contracts_wave2.py',
         'test_g64_q_is_read_in_inches_under_g20'),
    'M64 does not stop the tool (> 64 instead of >= 64)':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_immediate_outputs_waits_and_user_commands_stop_the_tool'),
    'M63 switches the output on and M64 off':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_synchronised_digital_outputs_do_not_stop_and_come_as_the_next_move_starts'),
    'M66 L1-L4 accepts a timeout Q0':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_io_and_user_m_code_refusals_are_located'),
    "M66 P refused ('P' allowed with M62-M65 only)":
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_immediate_outputs_waits_and_user_commands_stop_the_tool'),
    "M100-M199's Q recorded as its P (copy-paste)":
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_immediate_outputs_waits_and_user_commands_stop_the_tool'),
    'any string accepted as machine (a typo runs strict)':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_machine_must_be_none_or_fresh'),
    'G43 with a fresh tool table warns nothing':
        (False, 'tests/test_gcode_linuxcnc.py',
         'test_strict_by_default_fresh_on_request'),
    'G28 under --machine fresh goes to program zero, not machine zero':
        (True, 'tests/test_contracts_wave2.py',
         'test_fresh_g28_goes_to_machine_zero_whatever_the_work_offset'),
    "a work system not given falls back to G54's offset, not 0":
        (True, 'tests/test_contracts_wave2.py',
         'test_fresh_work_system_not_given_is_zero_not_g54'),
}

#: The wave-2 bugs no test catches, and why that is acceptable: the user sees the same refusal.
WAVE2_UNCAUGHT = {
    "load_robot accepts a negative payload (the low bound dropped)":
        "build_tree refuses the negative payload next (ParameterError 'payload' = -0.1: must be "
        ">= 0 [kg]): only the message's wording changes",
}


def wave2_in_suite() -> list[tuple]:
    """The wave-2 bugs tests/test_planted_bugs.py plants: every one a new contract test catches,
    and every 4th (by its place in WAVE2_BUGS, deterministic) of the others: all 93 with their
    catching tests cost more than the suite's ~3 minutes for this check."""
    mapped = [b for b in WAVE2_BUGS if b[1] in WAVE2_CATCHERS]
    others = [b for b in mapped if not WAVE2_CATCHERS[b[1]][0]]
    return [b for b in mapped if WAVE2_CATCHERS[b[1]][0]] + others[::4]


def run_catchers(scratch: Path, bugs, timeout: float = 600.0,
                 catchers: dict | None = None) -> list[dict]:
    """Plant each bug alone in ``scratch`` (a copy of the project, :func:`_copy_all`) and run
    only its catching test (``catchers``, default :data:`WAVE2_CATCHERS`; -x); one row per bug:
    caught (the test failed), missed (it passed), or what else happened (a stale line, a
    timeout)."""
    env, _ = _env(scratch)
    catchers = WAVE2_CATCHERS if catchers is None else catchers
    rows = []
    for feature, bug, rel, old, new in bugs:
        _, test_file, name = catchers[bug]
        node = f"{test_file}::{name}"
        path, why = _target(scratch / "src", rel, old)
        if path is None:
            rows.append({"bug": bug, "node": node, "result": f"stale: {why}", "seconds": 0.0})
            continue
        text = path.read_text()
        path.write_text(text.replace(old, new))
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p",
                                   "no:cacheprovider", node], cwd=scratch, capture_output=True,
                                  text=True, env=env, timeout=timeout)
            result = {0: "missed", 1: "caught"}.get(proc.returncode,
                                                     f"pytest exit {proc.returncode}")
        except subprocess.TimeoutExpired:
            result = "timeout"
        finally:
            path.write_text(text)
        rows.append({"feature": feature, "bug": bug, "node": node, "result": result,
                     "seconds": round(time.perf_counter() - t0, 1)})
    return rows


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
        ".git", "__pycache__", "*.egg-info", ".ruff_cache", ".pytest_cache", ".hypothesis",
        "_build", ".venv"))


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


def _wave(wave: int):
    """The bugs of a wave, the tests of a bug (feature, file) and its probe's (name, script)."""
    if wave == 1:
        return (REVIEW_BUGS, lambda feature, rel: _by_file(REVIEW_TESTS, feature, rel),
                lambda feature, rel: (_by_file(PROBE_OF, feature, rel),
                                      PROBES[_by_file(PROBE_OF, feature, rel)]))
    if wave == 2:
        return (WAVE2_BUGS, lambda feature, rel: WAVE2_TESTS[feature],
                lambda feature, rel: (feature, WAVE2_PROBES[feature]))
    if wave == 3:
        bugs, tests, probes = wave3()
        return (bugs, lambda feature, rel: tests[feature],
                lambda feature, rel: (feature, probes[feature]))
    raise SystemExit(f"--wave {wave}: allowed 1 (REVIEW_BUGS), 2 (WAVE2_BUGS) or 3 "
                     "(tools/planted_wave3_*.py)")


#: The third wave's reviewer bugs (issue 26 for issues 21, 23 and 27's session-6 features) live
#: in one data module per reviewer, ``tools/planted_wave3_<area>.py``, each defining ``BUGS``
#: (feature, bug, file under src/pkm_pin, the line's text, the planted text), ``TESTS`` (the
#: test files run on a feature's bugs, chosen by file name only: the reviewer did not read them)
#: and ``PROBES`` (feature -> a short script printing what a user sees).
WAVE3_AREAS = ("gcode", "core", "speed", "floats", "lead", "s8harden", "s8twins", "s8speed")


def wave3_catchers() -> tuple[dict, dict]:
    """Every area's ``CATCHERS`` (bug -> (new, test file, test function)) and ``UNCAUGHT``
    (bug -> why no test can catch it), merged."""
    catchers: dict = {}
    uncaught: dict = {}
    for mod in _wave3_modules():
        catchers.update(getattr(mod, "CATCHERS", {}))
        uncaught.update(getattr(mod, "UNCAUGHT", {}))
    return catchers, uncaught


def wave3_in_suite() -> list[tuple]:
    """The wave-3 bugs tests/test_planted_bugs.py plants: every one a new contract test catches
    (the first measurement missed it) and every 3rd (by its place, deterministic) of the others
    that an existing test caught first."""
    bugs, _, _ = wave3()
    catchers, _ = wave3_catchers()
    mapped = [b for b in bugs if b[1] in catchers]
    others = [b for b in mapped if not catchers[b[1]][0]]
    return [b for b in mapped if catchers[b[1]][0]] + others[::3]


def _wave3_modules() -> list:
    import importlib.util

    mods = []
    for area in WAVE3_AREAS:
        path = Path(__file__).resolve().parent / f"planted_wave3_{area}.py"
        if path.is_file():
            spec = importlib.util.spec_from_file_location(f"planted_wave3_{area}", path)
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            mods.append(mod)
    return mods


def wave3() -> tuple[list[tuple], dict, dict]:
    """The wave-3 bugs, tests by feature and probes by feature, of every area's module."""
    bugs: list[tuple] = []
    tests: dict = {}
    probes: dict = {}
    for mod in _wave3_modules():
        clash = (set(tests) & set(mod.TESTS)) | (set(probes) & set(mod.PROBES))
        if clash:
            raise SystemExit(f"{mod.__name__}: features already defined by another area: "
                             f"{sorted(clash)}")
        bugs += list(mod.BUGS)
        tests.update(mod.TESTS)
        probes.update(mod.PROBES)
    return bugs, tests, probes


def _selected(bugs, only: list[str] | None, features: list[str] | None = None):
    return [b for b in bugs if (not only or any(o.lower() in (b[0] + " " + b[1]).lower()
                                                  for o in only))
            and (not features or b[0] in features)]


def review(scratch: Path, only: list[str] | None, files: list[str] | None, timeout: float,
           json_out: Path | None, plus: list[str] | None = None, wave: int = 1,
           features: list[str] | None = None) -> int:
    """Plant each review bug alone, run its selection with -x, report caught / MISSED.
    ``plus``: test files run first, before each bug's selection (the contract tests written
    after the reviewer's first measurement: the "after" figure). ``wave``: 1 (REVIEW_BUGS) or 2
    (WAVE2_BUGS, their tests by feature: WAVE2_TESTS)."""
    env, _ = _env(scratch)
    bugs, tests_of, _ = _wave(wave)
    results = []
    for feature, bug, rel, old, new in _selected(bugs, only, features):
        if json_out is not None and results:  # as it goes: an interrupted run keeps its rows
            json_out.write_text(json.dumps(results, indent=1) + "\n")
        path, why = _target(scratch / "src", rel, old)
        if path is None:
            print(f"STALE   [{feature}] {bug}: the text is {why}: update tools/planted_bugs.py")
            results.append({"feature": feature, "bug": bug, "file": rel, "result": "stale"})
            continue
        tests = list(plus or []) + [t for t in (files or tests_of(feature, rel))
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
                        "by": by, "seconds": round(dt, 1), "tests": tests, "passed": len(ran),
                        **({"wave": wave, "line": _line_of(path, text, old), "old": old,
                            "new": new} if wave != 1 else {})})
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


def _line_of(path: Path, text: str, old: str) -> str:
    """``src/pkm_pin/...:N``, the line where ``old`` starts in the clean file."""
    rel = path.as_posix().split("/src/", 1)[-1]
    return f"src/{rel}:{text[:text.index(old)].count(chr(10)) + 1}"


def verify(scratch: Path, only: list[str] | None, timeout: float, wave: int = 1) -> int:
    """Each review bug changes its probe's output (a user would see it): 1 if one does not."""
    env, extra = _env(scratch)
    env = {**env, **extra}
    clean: dict[str, str] = {}
    bugs, _, probe_of = _wave(wave)
    scripts: dict[str, str] = {}

    def probe(name: str) -> str:
        proc = subprocess.run([sys.executable, "-c", scripts[name]], cwd=scratch,
                              capture_output=True, text=True, env=env, timeout=timeout)
        return proc.stdout + (f"\n[exit {proc.returncode}] " + proc.stderr.strip()
                              .splitlines()[-1] if proc.returncode else "")

    same = 0
    for feature, bug, rel, old, new in _selected(bugs, only):
        name, scripts[name] = probe_of(feature, rel)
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


def markdown(results: list[dict]) -> str:
    """The per-bug and per-feature tables of a ``--review --json`` file, as Markdown."""
    def cell(text: str) -> str:
        return str(text).replace("|", "\\|")

    lines = ["| feature | bug | where | result | by which test (or what ran) |",
             "|---|---|---|---|---|"]
    tally: dict[str, list[int]] = {}
    for r in results:
        t = tally.setdefault(r["feature"], [0, 0, 0])
        t[0] += r["result"] == "caught"
        t[1] += r["result"] in ("caught", "missed")
        t[2] += 1
        res = "caught" if r["result"] == "caught" else f"**{r['result'].upper()}**"
        lines.append(f"| {cell(r['feature'])} | {cell(r['bug'])} | "
                     f"`{r.get('line', r['file'])}` | {res} | {cell(r.get('by', ''))} |")
    lines += ["", "| feature | planted | caught | missed | not measured |", "|---|---|---|---|---|"]
    for feature, (c, m, n) in tally.items():
        lines.append(f"| {cell(feature)} | {n} | {c} | {m - c} | {n - m} |")
    c, m, n = (sum(t[i] for t in tally.values()) for i in range(3))
    lines.append(f"| **all** | **{n}** | **{c}** | **{m - c}** | **{n - m}** |")
    return "\n".join(lines) + "\n"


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
    ap.add_argument("--features", nargs="+", help="review bugs of these features (exact names)")
    ap.add_argument("--wave", type=int, default=1, help="with --review/--verify: 1, the first "
                    "wave's REVIEW_BUGS (default), 2, WAVE2_BUGS (issues 21, 22, 24, 27), or 3, "
                    "tools/planted_wave3_*.py (session 6: issues 21, 23, 27)")
    ap.add_argument("--markdown", type=Path, metavar="JSON", help="print the tables of a "
                    "--review --json file as Markdown (docs/planted_wave2.md)")
    args = ap.parse_args(argv)
    if args.markdown is not None:
        print(markdown(json.loads(args.markdown.read_text())), end="")
        return 0
    if args.review or args.verify:
        scratch = Path(tempfile.mkdtemp(prefix="pkm_pin-review-")) if args.keep is None \
            else args.keep
        if args.keep is not None:
            shutil.rmtree(scratch, ignore_errors=True)
            scratch.mkdir(parents=True)
        _copy_all(scratch)
        try:
            if args.verify:
                return verify(scratch, args.only, args.timeout, args.wave)
            return review(scratch, args.only, args.files, args.timeout, args.json, args.plus,
                          args.wave, args.features)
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
