# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``s8speed``: realistic one-line bugs in session 8's speed work
(issue 23: the plant's friction stage on Python floats, the step's finiteness test, memo keys
and residual loop, Ralston's RK3 on the stacked state, the sensors' float path, the closed
loop's torque path), written by a reviewer who read only their code and docs (src/pkm_pin,
docs/speed.md, docstrings, the commit messages), never the tests. Loaded by
:func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3 --features ...
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_s8speed.json
"""

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- plant friction stage: _stage_function's and joint_torque's friction on Python floats ---
    ("plant friction stage", "the stages write the friction torques at tree indices 0..n-1, not the actuated joints'",
     "dynamics/plant.py",
     "held = list(zip(self._iv_list,",
     "held = list(zip(range(len(self._iv_list)),"),
    ("plant friction stage", "the stages' Coulomb term tanh(v s), not tanh(v / s) (the smoothing as a gain)",
     "dynamics/plant.py",
     "buf[i] = t - (b * x + c * th(x / s))",
     "buf[i] = t - (b * x + c * th(x * s))"),
    ("plant friction stage", "the stages' friction at the step's starting velocity (self.v), not the stage's",
     "dynamics/plant.py",
     "            vl = v.tolist()\n",
     "            vl = self.v.tolist()\n"),
    ("plant friction stage", "joint_torque's parentheses lost: tau - b v + c tanh(v/s) (the Coulomb term's sign)",
     "dynamics/plant.py",
     "tau[i] = t - (b * x + c * th(x / s))",
     "tau[i] = t - b * x + c * th(x / s)"),
    # -- plant step checks: the finiteness test, the memo keys, residual_norm's loop ------------
    ("plant step checks", "the stacked sum reads q's half only (a non-finite v passes the step)",
     "dynamics/plant.py",
     "total = _sum(base) if base is not None and base is vn.base else _sum(qn) + _sum(vn)",
     "total = _sum(qn) if base is not None and base is vn.base else _sum(qn) + _sum(vn)"),
    ("plant step checks", "the element fallback passes a state where q or v alone is finite (or for and)",
     "dynamics/plant.py",
     "np.isfinite(qn).all() and np.isfinite(vn).all()):",
     "np.isfinite(qn).all() or np.isfinite(vn).all()):"),
    ("plant step checks", "the memo matched on the state alone (a solve at another torque reused)",
     "dynamics/plant.py",
     "memo = next((m for m in memos if m[:3] == key), None)",
     "memo = next((m for m in memos if m[:2] == key[:2]), None)"),
    ("plant step checks", "residual_norm keeps the smallest closure gap (x < out)",
     "dynamics/mechanism.py",
     "if out is None or x > out:",
     "if out is None or x < out:"),
    ("plant step checks", "residual_norm keeps the first closure's gap only",
     "dynamics/mechanism.py",
     "if out is None or x > out:",
     "if out is None:"),
    ("plant step checks", "residual_norm measures frame a against itself (always 0)",
     "dynamics/mechanism.py",
     "x = dist(frame(m, d, a).translation.tolist(), frame(m, d, b).translation.tolist())",
     "x = dist(frame(m, d, a).translation.tolist(), frame(m, d, a).translation.tolist())"),
    # -- ralston3 stacked: order 3, nodes 0, 1/2, 3/4, weights 2/9, 3/9, 4/9 --------------------
    ("ralston3 stacked", "the third node at h/2, not 3h/4",
     "dynamics/integrators.py",
     "y3 = y + 0.75 * h * k2",
     "y3 = y + 0.5 * h * k2"),
    ("ralston3 stacked", "the weights of the second and third slopes swapped (4/9, 3/9)",
     "dynamics/integrators.py",
     "(2.0 * k1 + 3.0 * k2 + 4.0 * k3)",
     "(2.0 * k1 + 4.0 * k2 + 3.0 * k3)"),
    ("ralston3 stacked", "the weights' denominator 6 (rk4's), not 9",
     "dynamics/integrators.py",
     "yn = y + (h / 9.0) *",
     "yn = y + (h / 6.0) *"),
    ("ralston3 stacked", "ralston3 on a Euclidean tree dispatches to rk4's stacked code (copy-paste)",
     "dynamics/integrators.py",
     "return _ralston3_stacked(acc, q, v, tau, h)",
     "return _rk4_stacked(acc, q, v, tau, h)"),
    ("ralston3 stacked", "the third slope's q part is the second stage's velocity (y2, not y3)",
     "dynamics/integrators.py",
     "y3 = y + 0.75 * h * k2\n    k3 = np.concatenate((y3[n:],",
     "y3 = y + 0.75 * h * k2\n    k3 = np.concatenate((y2[n:],"),
    # -- sensors float path: quantiser, difference estimators, noise ----------------------------
    ("sensors float path", "the quantiser rounds half up (floor(x + 1/2)), not half to even as np.round",
     "control/sensors.py",
     "return [round(x / resolution) * resolution or math.copysign(0.0, x) for x in q]",
     "return [math.floor(x / resolution + 0.5) * resolution or math.copysign(0.0, x) for x in q]"),
    ("sensors float path", "the quantiser's zero loses the reading's sign (-0.0 becomes 0.0)",
     "control/sensors.py",
     "* resolution or math.copysign(0.0, x) for x in q]",
     "* resolution or 0.0 for x in q]"),
    ("sensors float path", "the float low-pass uses 1 - alpha (alpha read as the retention)",
     "control/sensors.py",
     "alpha = float(est.alpha)",
     "alpha = 1.0 - float(est.alpha)"),
    ("sensors float path", "the float low-pass differences the true angles, not the quantised ones",
     "control/sensors.py",
     "for a, b, d in zip(ql, est.q_prev.tolist(), est.qd.tolist(), strict=False)]",
     "for a, b, d in zip(q_true.tolist(), est.q_prev.tolist(), est.qd.tolist(), strict=False)]"),
    ("sensors float path", "the float path's noise drawn with the variance noise_std**2 as the std",
     "control/sensors.py",
     "normal(0.0, model.noise_std, size=q_true.shape)",
     "normal(0.0, model.noise_std ** 2, size=q_true.shape)"),
    ("sensors float path", "the float path taken for every estimator subclass (isinstance: alpha-beta and exact run a difference)",
     "control/sensors.py",
     "if (lowpass or kind is VelocityEstimator) and",
     "if (lowpass or isinstance(est, VelocityEstimator)) and"),
    ("sensors float path", "the float raw difference's sign flipped (q_prev - q)",
     "control/sensors.py",
     "qd = [(a - b) / dt for a, b in zip(ql, est.q_prev.tolist(), strict=False)]",
     "qd = [(b - a) / dt for a, b in zip(ql, est.q_prev.tolist(), strict=False)]"),
    # -- closed-loop torque path: the finiteness test by one sum, saturation where beyond -------
    ("closed-loop torque path", "a non-finite torque passes the loop's check (the element test's not dropped)",
     "sim/closed_loop.py",
     "if not math.isfinite(sum(tl)) and not np.isfinite(tau).all():",
     "if not math.isfinite(sum(tl)) and np.isfinite(tau).all():"),
    ("closed-loop torque path", "finite torques whose sum overflows are refused as non-finite (or for and)",
     "sim/closed_loop.py",
     "if not math.isfinite(sum(tl)) and not np.isfinite(tau).all():",
     "if not math.isfinite(sum(tl)) or not np.isfinite(tau).all():"),
    ("closed-loop torque path", "simulate saturates only when elements are beyond both limits (and for or)",
     "sim/closed_loop.py",
     "if max(tl) > lim or min(tl) < -lim:",
     "if max(tl) > lim and min(tl) < -lim:"),
    ("closed-loop torque path", "the saturation decided on the command before eq. 52's projection",
     "sim/closed_loop.py",
     "tau = tau - N @ (N.T @ tau)\n                tl = tau.tolist()",
     "tau = tau - N @ (N.T @ tau)"),
    ("closed-loop torque path", "simulate keeps the controller's own array (no copy): a delayed torque is overwritten",
     "sim/closed_loop.py",
     "            tau = tau.copy()\n",
     "            pass  # the same values: no copy needed\n"),
    ("closed-loop torque path", "track saturates only the upper side (a torque below -limit passes)",
     "sim/generic_loop.py",
     "if max(tl) > lim or min(tl) < -lim:",
     "if max(tl) > lim:"),
]

#: The test files run on a feature's bugs, chosen by file NAME only (the reviewer had not read them).
TESTS = {
    "plant friction stage": ["tests/test_plant.py", "tests/test_speed.py", "tests/test_contracts_physics.py"],
    "plant step checks": ["tests/test_plant.py", "tests/test_speed.py", "tests/test_mutation_dynamics.py"],
    "ralston3 stacked": ["tests/test_plant.py", "tests/test_integrators_etd.py", "tests/test_speed.py"],
    "sensors float path": ["tests/test_sensors_floats.py", "tests/test_reading.py", "tests/test_mutation_control.py"],
    "closed-loop torque path": ["tests/test_closed_loop_floats.py", "tests/test_closed_loop_robots.py", "tests/test_behaviour.py"],
}

_FRICTION = r'''
import numpy as np
from pkm_pin.dynamics.plant import Friction
from pkm_pin.robot import load_robot
np.set_printoptions(precision=17)
fr = Friction(viscous=np.array([0.02, 0.05, 0.1]), coulomb=np.array([0.3, 0.1, 0.2]), smoothing=0.05)
rob = load_robot("delta", friction=fr)
p = rob.plant
q0 = rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high))
p.reset_actuated(q0, np.array([0.3, -0.02, 0.01]))
tau = np.array([1.0, -0.5, 0.2])
print("joint_torque", p.joint_torque(p.v, tau)[p.mech.idx_v_act], "all", np.count_nonzero(p.joint_torque(p.v, tau)))
print("acceleration", p.acceleration(p.q, p.v, tau)[p.mech.idx_v_act])
print("closure forces", p.closure_forces(p.q, p.v, tau)[0])
p.reset_actuated(q0, np.array([0.3, -0.02, 0.01]))
for _ in range(5):
    p.step(tau, 1e-3)
print("after 5 ms", p.q_act, p.qd_act)
'''
_STEP = r'''
import numpy as np
from pkm_pin.dynamics.integrators import INTEGRATORS, rk4
from pkm_pin.exceptions import DivergenceError
from pkm_pin.robot import load_robot
np.set_printoptions(precision=17)

def nan_v(acc, integ, q, v, tau, h):  # a user's integrator: stacked views, a NaN in v only
    qn, vn = rk4(acc, integ, q, v, tau, h)
    y = np.concatenate((qn, vn))
    y[len(q) + 1] = np.nan
    return y[:len(q)], y[len(q):]

def nan_v_split(acc, integ, q, v, tau, h):  # the same, q and v separate arrays
    qn, vn = rk4(acc, integ, q, v, tau, h)
    vn = vn.copy()
    vn[1] = np.nan
    return qn, vn

INTEGRATORS.register("probe-nan-v", nan_v)
INTEGRATORS.register("probe-nan-v-split", nan_v_split)
for name in ("probe-nan-v", "probe-nan-v-split"):
    rob = load_robot("delta", integrator=name)
    p = rob.plant
    p.reset_actuated(rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high)))
    try:
        p.step(np.zeros(3), 1e-3)
        print(name, "stepped: v finite", bool(np.isfinite(p.v).all()))
    except DivergenceError as exc:
        print(name, "refused:", str(exc).splitlines()[0][:90])
rob = load_robot("delta")
p = rob.plant
q0 = rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high))
p.reset_actuated(q0)
p.closure_forces(p.q, p.v, np.array([5.0, -3.0, 1.0]))  # a solve at another torque
p.step(np.zeros(3), 1e-3)
print("after a solve at another torque", p.q_act, p.qd_act)
m = rob.mechanism
q = p.q.copy()
q[1] += 1e-3
q[7] += 3e-3
q[12] += 2e-3
gaps = np.linalg.norm(m.closure_residual(q).reshape(-1, 3), axis=1)
print("residual_norm", repr(m.residual_norm(q)), "gaps", gaps)
q = p.q.copy()
q[1] += 4e-3
print("residual_norm leg 1", repr(m.residual_norm(q)))
'''
_RALSTON = r'''
import numpy as np
from pkm_pin.dynamics.integrators import ralston3
from pkm_pin.robot import load_robot
np.set_printoptions(precision=17)
acc = lambda q, v, tau: -q + tau  # a harmonic oscillator, exact solution cos/sin
for h in (0.1, 0.05, 0.025):
    q, v = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    for _ in range(int(round(0.4 / h))):
        q, v = ralston3(acc, np.add, q, v, np.zeros(2), h)
    print("h", h, "q", q, "v", v, "err", abs(q[0] - np.cos(0.4)) + abs(q[1] - np.sin(0.4)))
rob = load_robot("delta", integrator="ralston3")
p = rob.plant
p.reset_actuated(rob.ik(0.5 * (rob.setup.workspace_low + rob.setup.workspace_high)), np.array([0.5, -0.3, 0.1]))
for _ in range(5):
    p.step(np.array([1.0, -0.5, 0.2]), 1e-3)
print("plant", p.q_act, p.qd_act)
'''
_SENSORS = r'''
import numpy as np
from pkm_pin.control.sensors import SensorModel, Sensors
np.set_printoptions(precision=17)
res = 2 * np.pi / 8
for est, extra in (("lowpass-difference", {}), ("difference", {}), ("alpha-beta", {"observer_accel_std": 50.0}), ("exact", {})):
    s = Sensors(SensorModel(counts_per_rev=8, velocity_cutoff_hz=50.0, velocity_estimator=est, **extra), 1e-3)
    s.reset(np.zeros(3))
    for q in ([2.5 * res, -0.3 * res, 0.4 * res], [3.5 * res, -0.2 * res, 1.4 * res], [3.7 * res, 0.1 * res, -1.6 * res]):
        qm, qd = s.measure(np.array(q), np.array([1.0, 2.0, 3.0]))
        print(est, "q", [repr(x) for x in qm.tolist()], "qd", qd)
s = Sensors(SensorModel(counts_per_rev=None, velocity_cutoff_hz=None, velocity_estimator="difference", noise_std=0.01, seed=3), 1e-3)
s.reset(np.zeros(3))
print("noise", s.measure(np.array([0.1, 0.2, 0.3])))
'''
_LOOP = r'''
import numpy as np
from pkm_pin.control.registry import controller_for
from pkm_pin.models.kinematics import MEASURED_FK_TOL, left_null_space
from pkm_pin.robot import load_closed_loop, load_robot, robot_setup
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.sim.generic_loop import track
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.scenarios import get_scenario, scenario_reference
np.set_printoptions(precision=12)

class Fixed:  # a user's controller returning fixed torques
    def __init__(self, values, reuse=False):
        self.values, self.reuse, self.buf = values, reuse, None
    def reset(self, ctx):
        pass
    def torque(self, k, q, qd):
        tau = np.array(self.values[min(k, len(self.values) - 1)], dtype=float)
        if not self.reuse:
            return tau
        if self.buf is None:
            self.buf = np.zeros(len(tau))
        self.buf[:] = tau  # the controller writes into its own array each period
        return self.buf

rob = load_robot("delta")
setup = robot_setup("delta")
traj = scenario_reference(rob, setup, get_scenario(setup, 1), cycles=1).head(4)
for label, ctrl, kw in (("nan", Fixed([[np.nan, 0.0, 0.0]]), {}),
                        ("huge", Fixed([[1e308, 1e308, 1e308]]), {}),
                        ("one side", Fixed([[50.0, -5.0, 0.0]]), {}),
                        ("reuse delayed", Fixed([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], [4.0, 0.0, 0.0]], reuse=True), {"reading": Reading(delay=1)})):
    run = simulate(rob, ctrl, traj, **kw)
    print(label, "complete", run.meta.complete, "error", (run.meta.error or "")[:60], "tau", run.tau[:3].tolist())

rob = load_robot("spider4")
setup = robot_setup("spider4")
traj = scenario_reference(rob, setup, get_scenario(setup, 1), cycles=1).head(2)
lim = rob.params.torque_limit

class WithinThenBeyond:  # a command within the limit whose eq. 52 projection is beyond it
    def reset(self, ctx):
        pass
    def torque(self, k, q, qd):
        X = rob.kin.fk(q, tol=MEASURED_FK_TOL)
        N = left_null_space(rob.kin.inverse_jacobian(q, X))[:, 0]
        p = np.array([1.0, 0.0, 0.0, 0.0]) - N[0] * N  # orthogonal to N
        p *= 1.2 * lim / np.abs(p).max()
        ts = np.linspace(-3 * lim, 3 * lim, 6001)
        best = min(ts, key=lambda t: np.abs(p + t * N).max())
        return p + best * N

run = simulate(rob, WithinThenBeyond(), traj)
print("spider4 projected beyond: max abs tau / lim", np.abs(run.tau[0]).max() / lim)

r = load_closed_loop("urdf/collection/gepetto/5bar_linkage_iso3d/robot.urdf", frame="effector")
t = np.arange(4) * 1e-3
q_d = np.tile([0.1, -0.05], (4, 1))
tr = track(r, Fixed([[-5.0, 0.5]]), t, q_d, np.zeros((4, 2)), np.zeros((4, 2)), torque_limit=1.0)
print("track tau", tr.tau[:2].tolist())
'''

PROBES = {
    "plant friction stage": _FRICTION,
    "plant step checks": _STEP,
    "ralston3 stacked": _RALSTON,
    "sensors float path": _SENSORS,
    "closed-loop torque path": _LOOP,
}

#: For every bug, the one test that catches it: (new, test file, test function). New (True): written
#: after the before measurement for a bug it missed (tests/test_contracts_wave3_s8speed.py); else
#: the existing test that caught it first there (docs/planted_wave3_s8speed.json's "by").
CATCHERS = {
    "the stages write the friction torques at tree indices 0..n-1, not the actuated joints'":
        (False, "tests/test_plant.py", "test_friction_energy_balance"),
    "the stages' Coulomb term tanh(v s), not tanh(v / s) (the smoothing as a gain)":
        (False, "tests/test_plant.py", "test_friction_energy_balance"),
    "the stages' friction at the step's starting velocity (self.v), not the stage's":
        (False, "tests/test_plant.py", "test_friction_energy_balance"),
    "joint_torque's parentheses lost: tau - b v + c tanh(v/s) (the Coulomb term's sign)":
        (False, "tests/test_plant.py", "test_step_stage_function_is_the_stage_acceleration_to_the_bit"),
    "the stacked sum reads q's half only (a non-finite v passes the step)":
        (False, "tests/test_plant.py", "test_step_finds_a_non_finite_substep_in_q_or_v_alone"),
    "the element fallback passes a state where q or v alone is finite (or for and)":
        (False, "tests/test_plant.py", "test_step_finds_a_non_finite_substep_in_q_or_v_alone"),
    "the memo matched on the state alone (a solve at another torque reused)":
        (True, "tests/test_contracts_wave3_s8speed.py", "test_a_solve_at_another_torque_does_not_change_the_next_step"),
    "residual_norm keeps the smallest closure gap (x < out)":
        (False, "tests/test_mutation_dynamics.py", "test_plant_reset_defaults_to_t0_and_checks_the_closure"),
    "residual_norm keeps the first closure's gap only":
        (True, "tests/test_contracts_wave3_s8speed.py", "test_residual_norm_is_the_largest_gap_over_every_closure"),
    "residual_norm measures frame a against itself (always 0)":
        (False, "tests/test_plant.py", "test_divergence_raises_with_time_and_state"),
    "the third node at h/2, not 3h/4":
        (False, "tests/test_plant.py", "test_ralston3_is_third_order"),
    "the weights of the second and third slopes swapped (4/9, 3/9)":
        (False, "tests/test_plant.py", "test_ralston3_is_third_order"),
    "the weights' denominator 6 (rk4's), not 9":
        (False, "tests/test_plant.py", "test_ralston3_is_third_order"),
    "ralston3 on a Euclidean tree dispatches to rk4's stacked code (copy-paste)":
        (False, "tests/test_plant.py", "test_ralston3_is_third_order"),
    "the third slope's q part is the second stage's velocity (y2, not y3)":
        (False, "tests/test_plant.py", "test_ralston3_is_third_order"),
    "the quantiser rounds half up (floor(x + 1/2)), not half to even as np.round":
        (False, "tests/test_sensors_floats.py", "test_float_quantiser_is_np_round_on_ties_negatives_zeros_and_large_values"),
    "the quantiser's zero loses the reading's sign (-0.0 becomes 0.0)":
        (False, "tests/test_sensors_floats.py", "test_float_quantiser_is_np_round_on_ties_negatives_zeros_and_large_values"),
    "the float low-pass uses 1 - alpha (alpha read as the retention)":
        (False, "tests/test_sensors_floats.py", "test_measure_on_floats_is_the_array_path_to_the_bit"),
    "the float low-pass differences the true angles, not the quantised ones":
        (False, "tests/test_sensors_floats.py", "test_measure_on_floats_is_the_array_path_to_the_bit"),
    "the float path's noise drawn with the variance noise_std**2 as the std":
        (False, "tests/test_sensors_floats.py", "test_measure_on_floats_is_the_array_path_to_the_bit"),
    "the float path taken for every estimator subclass (isinstance: alpha-beta and exact run a difference)":
        (False, "tests/test_sensors_floats.py", "test_measure_on_floats_is_the_array_path_to_the_bit"),
    "the float raw difference's sign flipped (q_prev - q)":
        (False, "tests/test_sensors_floats.py", "test_measure_on_floats_is_the_array_path_to_the_bit"),
    "a non-finite torque passes the loop's check (the element test's not dropped)":
        (False, "tests/test_closed_loop_floats.py", "test_the_applied_torque_is_the_clipped_command_to_the_bit"),
    "finite torques whose sum overflows are refused as non-finite (or for and)":
        (False, "tests/test_closed_loop_floats.py", "test_the_applied_torque_is_the_clipped_command_to_the_bit"),
    "simulate saturates only when elements are beyond both limits (and for or)":
        (False, "tests/test_closed_loop_floats.py", "test_the_applied_torque_is_the_clipped_command_to_the_bit"),
    "the saturation decided on the command before eq. 52's projection":
        (False, "tests/test_closed_loop_floats.py", "test_spider4_eq52_and_internal_part_are_the_matrix_forms_to_the_bit"),
    "simulate keeps the controller's own array (no copy): a delayed torque is overwritten":
        (False, "tests/test_closed_loop_floats.py", "test_the_applied_torque_is_the_clipped_command_to_the_bit"),
    "track saturates only the upper side (a torque below -limit passes)":
        (False, "tests/test_closed_loop_floats.py", "test_the_generic_loop_applies_the_clipped_command_to_the_bit"),
}
