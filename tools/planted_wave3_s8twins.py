# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``s8twins``: realistic one-line bugs in session 8's "one law,
one code" (branch s8-twins: commits c1bb301, cd968b5, 9b4725e, ecaa66b): PIDFF's every input
through the one float loop and its conditional integration, the super-twisting laws (eqs. 19,
20) as they are now with and without the clamp, ``DeltaKinematics._AB`` / ``inverse_jacobian``
/ ``jacobian_and_jdot`` onto the float code with their input checks, and the simplified model's
``_gravity`` / ``M_C_G``. Written by a reviewer who read only their code and docs (src/pkm_pin,
the paper), never the tests. Loaded by :func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3 --only "pidff one code" "super-twisting laws" \
        "delta kinematics one code" "simplified model gravity"
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_s8twins.json \
        --features "pidff one code" "super-twisting laws" "delta kinematics one code" "simplified model gravity"
"""

_PID = "pidff one code"
_ST = "super-twisting laws"
_KIN = "delta kinematics one code"
_GRAV = "simplified model gravity"

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- PIDFF: every input through the one float loop, then the conditional integration ------
    (_PID, "the held integral aliases the live one (before = self.integral: the clamp never holds)",
     "control/laws.py",
     "before = self.integral.copy()",
     "before = self.integral"),
    (_PID, "the clamp's recomputed output advances the integral again (dt = 0 left out)",
     "control/laws.py",
     "out = self._torque_floats(k, q, qd, dt=0.0)  # the law on the held integral",
     "out = self._torque_floats(k, q, qd)  # the law on the held integral"),
    (_PID, "_torque_floats takes dt or self.dt (a held dt = 0.0 is falsy: integrates again)",
     "control/laws.py",
     "g, dt = self.g, self.dt if dt is None else dt",
     "g, dt = self.g, dt or self.dt"),
    (_PID, "the clamp tests the sign of Ki times the whole integral, not of this period's increment",
     "control/laws.py",
     'wound = self._windup(out, self.g["Ki"] * inc)',
     'wound = self._windup(out, self.g["Ki"] * self.integral)'),
    (_PID, "the clamp resets a wound joint's integral to 0 instead of holding it",
     "control/laws.py",
     "self.integral[wound] = before[wound]",
     "self.integral[wound] = 0.0"),
    (_PID, "_joint_vectors checks q twice (qd's slot reads q: a list qd is replaced by q)",
     "control/laws.py",
     'for name, x in (("q", q), ("qd", qd)):',
     'for name, x in (("q", q), ("qd", q)):'),
    (_PID, "_joint_vectors lets a scalar or wrong-length q through (shape check left out)",
     "control/laws.py",
     "if arr is None or arr.shape != (n,):",
     "if arr is None:"),
    (_PID, "any call without anti-windup takes the float loop at once (lists, ints unconverted)",
     "control/laws.py",
     'if self.anti_windup == "off" and _floats_ok(self, q, qd):',
     'if self.anti_windup == "off":'),
    # -- the super-twisting laws, eqs. 19 and 20, with and without the clamp -------------------
    (_ST, "the sliding surface s = ė - Λe (sign of Λe)",
     "control/laws.py",
     's = ed + self.g["Lambda"] * e',
     's = ed - self.g["Lambda"] * e'),
    (_ST, "ẇ = K3 s, not K3 sign(s) (the sign left out of the increment)",
     "control/laws.py",
     'self._inc = self.dt * self.g["K3"] * sg',
     'self._inc = self.dt * self.g["K3"] * s'),
    (_ST, "u uses w after this period's increment (w_{k+1} for w_k)",
     "control/laws.py",
     'u = self.g["K1"] * s + self.g["K2"] * np.sqrt(np.abs(s)) * sg + self.w',
     'u = self.g["K1"] * s + self.g["K2"] * np.sqrt(np.abs(s)) * sg + self.w + self.dt * self.g["K3"] * sg'),
    (_ST, "CT-ST-SMC: r̈ = q̈_d, the Λė shift left out",
     "control/laws.py",
     'rdd = self.ref.qdd[k] + self.g["Lambda"] * ed',
     "rdd = self.ref.qdd[k]"),
    (_ST, "CT-ST-SMC: the super-twisting term added as a torque, not through M(q)",
     "control/laws.py",
     "out = M @ (rdd + u) + C @ qd + G",
     "out = M @ rdd + u + C @ qd + G"),
    (_ST, "the super-twisting clamp tests the sign of w, not of this period's increment",
     "control/laws.py",
     "wound = self._windup(out, self._inc)",
     "wound = self._windup(out, self.w)"),
    (_ST, "the super-twisting clamp resets a wound joint's w to 0 instead of holding it",
     "control/laws.py",
     "self.w[wound] -= self._inc[wound]",
     "self.w[wound] = 0.0"),
    # -- DeltaKinematics: _AB via _check_X, inverse_jacobian, jacobian_and_jdot's q̇ check -----
    (_KIN, "_float_X converts any X with np.asarray (no _check_X: wrong length, NaN, 1e9 m through)",
     "models/kinematics.py",
     "        return self._check_X(X)\n\n    def _AB_f",
     "        return np.asarray(X, dtype=float)\n\n    def _AB_f"),
    (_KIN, "_float_X takes any float64 array of 3 elements as is (a (3, 1) column unflattened)",
     "models/kinematics.py",
     "if type(X) is np.ndarray and X.shape == (3,) and X.dtype == np.float64:",
     "if type(X) is np.ndarray and X.size == 3 and X.dtype == np.float64:"),
    (_KIN, "inverse_jacobian checks only that X is an ndarray (a column or a 4-vector taken as is)",
     "models/kinematics.py",
     "elif type(X) is not np.ndarray or X.shape != (3,) or X.dtype != np.float64:",
     "elif type(X) is not np.ndarray:"),
    (_KIN, "inverse_jacobian's parallel test inverts the ratio (sigma_max/sigma_min: never singular)",
     "models/kinematics.py",
     "sv = singular_values(np.array(rows))\n            if sv[-1] / sv[0] < SINGULAR_TOL:",
     "sv = singular_values(np.array(rows))\n            if sv[0] / sv[-1] < SINGULAR_TOL:"),
    (_KIN, "_check_qd accepts more than n velocities (size < n for size != n)",
     "models/kinematics.py",
     "if real is None or real.size != self.n:",
     "if real is None or real.size < self.n:"),
    (_KIN, "_check_qd's error names q, not qd (copied from _check_q)",
     "models/kinematics.py",
     'raise KinematicsError(f"qd = {qd!r}: needs',
     'raise KinematicsError(f"q = {qd!r}: needs'),
    (_KIN, "jacobian_and_jdot converts q̇ with np.asarray again (the _check_qd call dropped)",
     "models/kinematics.py",
     "qd = self._check_qd(qd)\n        J = Ainv * B[None, :]",
     "qd = np.asarray(qd, dtype=float)\n        J = Ainv * B[None, :]"),
    # -- the simplified model's gravity and M_C_G ----------------------------------------------
    (_GRAV, "_gravity checks only that q is an ndarray (a float64 column from M_C_G unflattened)",
     "models/simplified.py",
     "if type(q) is not np.ndarray or q.shape != (k.n,):",
     "if type(q) is not np.ndarray:"),
    (_GRAV, "_gravity's arm and elbow terms without the minus of G = -(dx/dq)ᵀ m g",
     "models/simplified.py",
     "arm = -np.array(rows) @ self.g",
     "arm = np.array(rows) @ self.g"),
    (_GRAV, "_gravity's plate term uses J, not Jᵀ (J g for Jᵀ g)",
     "models/simplified.py",
     "return arm - self.m_tp * J.T @ self.g",
     "return arm - self.m_tp * J @ self.g"),
    (_GRAV, "_gravity's arm term in z without arm_com (the arm's mass at the elbow)",
     "models/simplified.py",
     "ma * (ac * (a * u3 - b * e3))",
     "ma * (a * u3 - b * e3)"),
    (_GRAV, "_gravity's elbow derivative with cos and sin swapped (E' = -(L cos q) u - (L sin q) e_z)",
     "models/simplified.py",
     "a, b, a1, b1 = -sn, c, mL * sn, L * c",
     "a, b, a1, b1 = -sn, c, mL * c, L * sn"),
    (_GRAV, "M_C_G hands q̇ to the kinematics unchecked (a NaN q̇ list gives a NaN C)",
     "models/simplified.py",
     'J, Jd = self.kin.jacobian_and_jdot(q, _joint(qd, "qd", self.kin.n, fast=True), X)',
     "J, Jd = self.kin.jacobian_and_jdot(q, qd, X)"),
]

#: The test files run on a feature's bugs, chosen by their names only (the reviewer did not read
#: tests/ before the before measurement).
TESTS = {
    _PID: ["tests/test_controllers.py", "tests/test_twins.py", "tests/test_mutation_control.py",
           "tests/test_behaviour.py"],
    _ST: ["tests/test_controllers.py", "tests/test_twins.py", "tests/test_mutation_control.py",
          "tests/test_behaviour.py"],
    _KIN: ["tests/test_kinematics.py", "tests/test_twins.py", "tests/test_mutation_models.py",
           "tests/test_hardening_s8.py"],
    _GRAV: ["tests/test_simplified.py", "tests/test_twins.py", "tests/test_mutation_models.py",
            "tests/test_contracts_physics.py"],
}

_SHOW = r'''
import numpy as np
np.set_printoptions(precision=17)
def show(label, f):
    try:
        out = f()
    except Exception as exc:
        print(label, "->", type(exc).__name__, str(exc)[:160])
    else:
        print(label, "->", repr(out))
'''

_PID_PROBE = _SHOW + r'''
from pkm_pin.robot import load_robot
from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.registry import controller_for
r = load_robot("delta")
m = r.simplified
N = 10
q0 = np.array([0.5, 0.6, 0.7])
qs = np.array([q0 + 0.01 * i for i in range(N)])
qds = np.array([[0.5, -0.3, 0.2]] * N)
ref = JointReference(qs, qds, np.zeros((N, 3)))
ff = np.tile(np.array([3.0, -0.5, 0.05]), (N, 1))
for aw, lim in (("off", np.inf), ("clamp", 2.0)):
    for kind in ("array", "list", "ints", "float32"):
        ctl = controller_for(r, "pidff", anti_windup=aw)
        ctl.reset(ControlContext(r, m, ref, 1e-3, lim, feedforward=ff))
        for i in range(N):
            sgn = 1.0 if i < 6 else -1.0
            q = qs[i] - sgn * np.array([0.004, -0.003, 0.002]) * (i + 1)
            qd = np.array([0.1, 0.2, -0.1])
            if kind == "list":
                q, qd = q.tolist(), qd.tolist()
            elif kind == "ints":
                q, qd = qs[i] - sgn * np.array([0.004, -0.003, 0.002]) * (i + 1), [0, 1, 0]
            elif kind == "float32":
                q, qd = q.astype(np.float32), qd.astype(np.float32)
            show(f"{aw} {kind} {i} torque", lambda: ctl.torque(i, q, qd))
            print("   integral", repr(ctl.integral))
    ctl = controller_for(r, "pidff", anti_windup=aw)
    ctl.reset(ControlContext(r, m, ref, 1e-3, lim, feedforward=ff))
    for label, q, qd in (("scalar q", 0.5, [0.0, 0.0, 0.0]), ("2 angles", [0.5, 0.6], [0.0, 0.0, 0.0]),
                         ("4 angles", [0.5, 0.6, 0.7, 0.8], [0.0, 0.0, 0.0]), ("scalar qd", [0.5, 0.6, 0.7], 0.0),
                         ("string qd", [0.5, 0.6, 0.7], "abc"), ("2 velocities", [0.5, 0.6, 0.7], [0.0, 0.0])):
        show(f"{aw} {label}", lambda: ctl.torque(0, q, qd))
# Held saturated by a large feedforward while the error reverses: only this period's increment
# (not the integral's sign) decides whether the integral may move.
ctl = controller_for(r, "pidff", anti_windup="clamp")
ctl.reset(ControlContext(r, m, ref, 1e-3, 2.0, feedforward=np.tile(np.array([50.0, -50.0, 0.05]), (N, 1))))
for i in range(N):
    sgn = -1.0 if i < 4 else 1.0
    show(f"held {i} torque", lambda: ctl.torque(i, qs[i] - sgn * np.array([0.004, -0.003, 0.002]), qds[i]))
    print("   integral", repr(ctl.integral))
'''

_ST_PROBE = _SHOW + r'''
from pkm_pin.robot import load_robot
from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.registry import controller_for
r = load_robot("delta")
m = r.simplified
N = 10
q0 = np.array([0.5, 0.6, 0.7])
qs = np.array([q0 + 0.01 * i for i in range(N)])
qds = np.tile(np.array([0.3, -0.2, 0.1]), (N, 1))
qdds = np.tile(np.array([1.0, -2.0, 0.5]), (N, 1))
ref = JointReference(qs, qds, qdds)
ff = np.tile(np.array([1.5, -0.2, 0.05]), (N, 1))
for ctl_name in ("ff-st-smc", "ct-st-smc"):
    for aw in ("off", "clamp"):
        ctl = controller_for(r, ctl_name, anti_windup=aw)
        ctl.reset(ControlContext(r, m, ref, 1e-3, 1.0, feedforward=ff))
        for i in range(N):
            dq = np.array([0.002, -0.001, 0.0005]) * (i + 1) if i < 5 else np.array([-0.004, 0.003, 0.001])
            show(f"{ctl_name} {aw} {i} torque", lambda: ctl.torque(i, qs[i] - dq, np.array([0.1, 0.0, -0.05])))
            print("   w", repr(ctl.w))
# Held saturated by a large feedforward while s reverses: only this period's increment (not the
# sign of w) decides whether w may move.
for ctl_name in ("ff-st-smc", "ct-st-smc"):
    ctl = controller_for(r, ctl_name, anti_windup="clamp")
    ctl.reset(ControlContext(r, m, ref, 1e-3, 1.0, feedforward=np.tile(np.array([5.0, -5.0, 0.05]), (N, 1))))
    for i in range(N):
        sgn = -1.0 if i < 5 else 1.0
        show(f"held {ctl_name} {i} torque", lambda: ctl.torque(i, qs[i] - sgn * np.array([0.002, -0.001, 0.0005]), qds[i]))
        print("   w", repr(ctl.w))
'''

_KIN_PROBE = _SHOW + r'''
from pkm_pin.robot import load_robot
for name in ("delta", "spider4"):
    k = load_robot(name).kin
    q = np.array([0.5, 0.6, 0.7]) if name == "delta" else k.ik(np.array([0.03, -0.02, -0.75]))
    X = k.fk(q)
    qd = np.linspace(0.8, -1.1, k.n)
    for label, x in (("X array", X), ("X list", X.tolist()), ("X column", X.reshape(3, 1)),
                     ("X row", X.reshape(1, 3)), ("X float32", X.astype(np.float32)),
                     ("X ints", np.array([0, 0, -1])), ("X 4", np.append(X, 0.0)), ("X 2", X[:2].tolist()),
                     ("X nan", [np.nan, 0.0, -0.5]), ("X far", [1e9, 0.0, 0.0])):
        show(f"{name} {label} J", lambda: k.jacobian(q, x))
        show(f"{name} {label} Jinv", lambda: k.inverse_jacobian(q, x))
        show(f"{name} {label} Jdot", lambda: k.jacobian_and_jdot(q, qd, x)[1])
        show(f"{name} {label} measures", lambda: k.singularity_measures(q, x))
    for label, v in (("qd array", qd), ("qd list", qd.tolist()), ("qd row", qd.reshape(1, -1)),
                     ("qd +1", np.append(qd, 0.3)), ("qd +1 list", np.append(qd, 0.3).tolist()),
                     ("qd -1", qd[:-1]), ("qd scalar", 0.5), ("qd string", "abc"), ("qd complex", qd + 1j)):
        show(f"{name} {label} Jdot", lambda: k.jacobian_and_jdot(q, v)[1])
        show(f"{name} {label} jdot_qdot", lambda: k.jdot_qdot(q, v))
k = load_robot("delta").kin
qs = np.array([0.5, 0.5, 0.5])
Xs = np.array([0.0, 0.0, -k.L * np.sin(0.5)])  # every s_i in the base plane: A of rank 2
show("singular Jinv", lambda: k.inverse_jacobian(qs, Xs))
show("singular Jinv list", lambda: k.inverse_jacobian(qs, Xs.tolist()))
show("singular J", lambda: k.jacobian(qs, Xs))
'''

_GRAV_PROBE = _SHOW + r'''
from pkm_pin.robot import load_robot
for name in ("delta", "spider4"):
    r = load_robot(name)
    k, m = r.kin, r.simplified
    q = np.array([0.5, 0.6, 0.7]) if name == "delta" else k.ik(np.array([0.03, -0.02, -0.75]))
    qd = np.linspace(0.8, -1.1, k.n)
    show(f"{name} G", lambda: m.G(q))
    show(f"{name} G list", lambda: m.G(q.tolist()))
    show(f"{name} G at 0", lambda: m.G(np.zeros(k.n)))
    for label, qq, vv in (("arrays", q, qd), ("lists", q.tolist(), qd.tolist()), ("q column", q.reshape(-1, 1), qd),
                          ("q row", q.reshape(1, -1), qd), ("nan qd list", q, [np.nan] + [0.0] * (k.n - 1)),
                          ("qd +1 list", q, qd.tolist() + [0.0]), ("q string", "abc", qd)):
        show(f"{name} M_C_G {label}", lambda: m.M_C_G(qq, vv))
    show(f"{name} inverse_dynamics", lambda: m.inverse_dynamics(q, qd, np.ones(k.n)))
'''

PROBES = {_PID: _PID_PROBE, _ST: _ST_PROBE, _KIN: _KIN_PROBE, _GRAV: _GRAV_PROBE}


#: The one test that catches each bug: ``True``: a test of tests/test_contracts_wave3_s8twins.py,
#: written after the before measurement (docs/planted_wave3_s8twins.json) for a missed bug;
#: ``False``: the existing test that caught it first in that measurement.
CATCHERS: dict[str, tuple[bool, str, str]] = {
    'the held integral aliases the live one (before = self.integral: the clamp never holds)':
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    "the clamp's recomputed output advances the integral again (dt = 0 left out)":
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    '_torque_floats takes dt or self.dt (a held dt = 0.0 is falsy: integrates again)':
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    "the clamp tests the sign of Ki times the whole integral, not of this period's increment":
        (True, 'tests/test_contracts_wave3_s8twins.py', 'test_pidff_clamp_decides_on_this_periods_increment'),
    "the clamp resets a wound joint's integral to 0 instead of holding it":
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    "_joint_vectors checks q twice (qd's slot reads q: a list qd is replaced by q)":
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    '_joint_vectors lets a scalar or wrong-length q through (shape check left out)':
        (False, 'tests/test_twins.py', 'test_pidff_refuses_joint_vectors_of_the_wrong_size'),
    'any call without anti-windup takes the float loop at once (lists, ints unconverted)':
        (False, 'tests/test_twins.py', 'test_pidff_is_its_law_on_every_path'),
    'the sliding surface s = ė - Λe (sign of Λe)':
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'ẇ = K3 s, not K3 sign(s) (the sign left out of the increment)':
        (False, 'tests/test_twins.py', 'test_ff_st_smc_is_eq20_on_every_path'),
    "u uses w after this period's increment (w_{k+1} for w_k)":
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'CT-ST-SMC: r̈ = q̈_d, the Λė shift left out':
        (False, 'tests/test_twins.py', 'test_ct_st_smc_is_eq19_on_every_path'),
    'CT-ST-SMC: the super-twisting term added as a torque, not through M(q)':
        (False, 'tests/test_controllers.py', 'test_closed_loop_tracks_with_bounded_error'),
    "the super-twisting clamp tests the sign of w, not of this period's increment":
        (False, 'tests/test_twins.py', 'test_ff_st_smc_is_eq20_on_every_path'),
    "the super-twisting clamp resets a wound joint's w to 0 instead of holding it":
        (False, 'tests/test_twins.py', 'test_ff_st_smc_is_eq20_on_every_path'),
    '_float_X converts any X with np.asarray (no _check_X: wrong length, NaN, 1e9 m through)':
        (False, 'tests/test_twins.py', 'test_inverse_jacobian_and_jacobian_are_the_ik_derivative_on_every_path'),
    '_float_X takes any float64 array of 3 elements as is (a (3, 1) column unflattened)':
        (False, 'tests/test_twins.py', 'test_inverse_jacobian_and_jacobian_are_the_ik_derivative_on_every_path'),
    'inverse_jacobian checks only that X is an ndarray (a column or a 4-vector taken as is)':
        (False, 'tests/test_twins.py', 'test_inverse_jacobian_and_jacobian_are_the_ik_derivative_on_every_path'),
    "inverse_jacobian's parallel test inverts the ratio (sigma_max/sigma_min: never singular)":
        (False, 'tests/test_twins.py', 'test_inverse_jacobian_refuses_exactly_where_the_svd_of_its_rows_is_singular'),
    '_check_qd accepts more than n velocities (size < n for size != n)':
        (False, 'tests/test_twins.py', 'test_jacobian_and_jdot_refuses_a_joint_velocity_of_the_wrong_size'),
    "_check_qd's error names q, not qd (copied from _check_q)":
        (False, 'tests/test_twins.py', 'test_jacobian_and_jdot_refuses_a_joint_velocity_of_the_wrong_size'),
    'jacobian_and_jdot converts q̇ with np.asarray again (the _check_qd call dropped)':
        (False, 'tests/test_twins.py', 'test_jacobian_and_jdot_refuses_a_joint_velocity_of_the_wrong_size'),
    '_gravity checks only that q is an ndarray (a float64 column from M_C_G unflattened)':
        (False, 'tests/test_twins.py', 'test_gravity_is_the_gradient_of_the_potential_on_every_path'),
    "_gravity's arm and elbow terms without the minus of G = -(dx/dq)ᵀ m g":
        (False, 'tests/test_simplified.py', 'test_gravity_is_the_gradient_of_the_potential'),
    "_gravity's plate term uses J, not Jᵀ (J g for Jᵀ g)":
        (False, 'tests/test_simplified.py', 'test_gravity_is_the_gradient_of_the_potential'),
    "_gravity's arm term in z without arm_com (the arm's mass at the elbow)":
        (False, 'tests/test_simplified.py', 'test_gravity_is_the_gradient_of_the_potential'),
    "_gravity's elbow derivative with cos and sin swapped (E' = -(L cos q) u - (L sin q) e_z)":
        (False, 'tests/test_simplified.py', 'test_gravity_is_the_gradient_of_the_potential'),
    'M_C_G hands q̇ to the kinematics unchecked (a NaN q̇ list gives a NaN C)':
        (True, 'tests/test_contracts_wave3_s8twins.py', 'test_m_c_g_refuses_a_joint_velocity_that_is_not_n_finite_numbers'),
}
