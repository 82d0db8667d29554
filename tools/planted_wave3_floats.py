# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``floats``: realistic one-line bugs in session 7's fast paths
on Python floats (issue 23, branch s7-spider4: commits c7f2d48, 5d636a9, ab792aa): CT-ST-SMC's
online model (``DeltaKinematics._AB_f``, ``jacobian_and_jdot``'s ṡ and Ḃ, ``_gravity``'s arm
terms, ``reduced_svd``), PIDFF without anti-windup on floats, ``fk``'s memo (and the elbows'),
and the super-twisting laws' anti-windup returning at once when off. Written by a reviewer who
read only their code and docs (src/pkm_pin, docs/speed.md), never the tests. Loaded by
:func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3
    python tools/planted_bugs.py --review --wave 3 --timeout 600 --json docs/planted_wave3_floats.json

Each bug sits in the fast path (what users now run), not in the array form it mirrors.
"""

_CT = "ct-st-smc model on floats"
_PID = "pidff on floats"
_FK = "fk memo"
_AW = "anti-windup early return"

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- CT-ST-SMC's online model: s, B, E', E'' (eqs. 42-51's J, J̇), G's arm terms, the SVD --
    (_CT, "E'' on floats: the (L sin q) e_z term subtracted, not added (J̇ wrong)",
     "models/kinematics.py",
     "a2 * u3 + b2 * e3))",
     "a2 * u3 - b2 * e3))"),
    (_CT, "E'' on floats: cos and sin swapped (copied from E''s line)",
     "models/kinematics.py",
     "a2, b2 = mL * c, L * sn",
     "a2, b2 = mL * sn, L * c"),
    (_CT, "B = s·E' on floats sums s2 times E'_z (index typo)",
     "models/kinematics.py",
     "B.append(s1 * d1[0] + s3 * d1[2] + s2 * d1[1])",
     "B.append(s1 * d1[0] + s3 * d1[2] + s2 * d1[2])"),
    (_CT, "Ḃ on floats: the (s·E'') term not multiplied by q̇ (a unit slip)",
     "models/kinematics.py",
     "Bdot.append(t1 * a1 + t3 * a3 + t2 * a2 + (s1 * b1 + s3 * b3 + s2 * b2) * w)",
     "Bdot.append(t1 * a1 + t3 * a3 + t2 * a2 + (s1 * b1 + s3 * b3 + s2 * b2))"),
    (_CT, "G on floats: the elbow masses not scaled by split (the whole forearm at the elbow)",
     "models/simplified.py",
     "ma, ms = p.arm_mass, self.split * p.forearm_mass",
     "ma, ms = p.arm_mass, p.forearm_mass"),
    (_CT, "the reduced SVD bound to numpy's full-matrices kernel (svd_f for svd_s)",
     "models/kinematics.py",
     "_SVD_FULL, _SVD_REDUCED, _SVD_VALUES = _npla.svd_f, _npla.svd_s, _npla.svd",
     "_SVD_FULL, _SVD_REDUCED, _SVD_VALUES = _npla.svd_f, _npla.svd_f, _npla.svd"),
    # -- PIDFF without anti-windup on floats ---------------------------------------------------
    (_PID, "PIDFF on floats: Ki uses the integral before this period's update (order swapped)",
     "control/laws.py",
     "            integral[i] += e * dt\n            out.append(f + kp * e + kd * (qdr - xd) + ki * integral[i])",
     "            out.append(f + kp * e + kd * (qdr - xd) + ki * integral[i])\n            integral[i] += e * dt"),
    (_PID, "PIDFF on floats: the integral sums e, not e dt (period left out)",
     "control/laws.py",
     "integral[i] += e * dt",
     "integral[i] += e"),
    (_PID, "PIDFF on floats: the derivative error is q̇ - q̇_d (sign)",
     "control/laws.py",
     "out.append(f + kp * e + kd * (qdr - xd) + ki * integral[i])",
     "out.append(f + kp * e + kd * (xd - qdr) + ki * integral[i])"),
    (_PID, "PIDFF on floats: Kp and Kd swapped in the zip",
     "control/laws.py",
     'self.ff[k].tolist(), g["Kp"].tolist(), g["Kd"].tolist(), g["Ki"].tolist(),',
     'self.ff[k].tolist(), g["Kd"].tolist(), g["Kp"].tolist(), g["Ki"].tolist(),'),
    (_PID, "PIDFF takes the float path (no anti-windup) even with anti_windup = clamp",
     "control/laws.py",
     'if self.anti_windup == "off" and _floats_ok(self, q, qd):',
     "if _floats_ok(self, q, qd):"),
    # -- fk's memo (last result per (angles, tolerance)) and the kept elbows -------------------
    (_FK, "fk's memo keyed on the angles alone (a strict tol answered from a loose one)",
     "models/kinematics.py",
     "key = (q.tobytes(), tol)",
     "key = q.tobytes()"),
    (_FK, "fk returns the memo's own array (a caller's edit changes later answers)",
     "models/kinematics.py",
     "return last[1].copy()",
     "return last[1]"),
    (_FK, "fk keeps the array it returns (no copy into the memo)",
     "models/kinematics.py",
     "self._fk_last = (key, X.copy())",
     "self._fk_last = (key, X)"),
    (_FK, "the elbows' memo packs q as float32 (nearby angles share elbows)",
     "models/kinematics.py",
     'key = struct.pack(f"{len(q)}d", *q)',
     'key = struct.pack(f"{len(q)}f", *q)'),
    # -- the super-twisting laws' anti-windup, returning at once when off ---------------------
    (_AW, "the early return tests 'clamp' (branch swapped: clamp never clamps)",
     "control/laws.py",
     'if self.anti_windup == "off":  # nothing winds up',
     'if self.anti_windup == "clamp":  # nothing winds up'),
    (_AW, "anti-windup adds this period's increment again instead of undoing it",
     "control/laws.py",
     "self.w[wound] -= self._inc[wound]",
     "self.w[wound] += self._inc[wound]"),
    (_AW, "anti-windup undoes only when every joint winds up (all for any)",
     "control/laws.py",
     "        if np.any(wound):\n            self.w[wound] -= self._inc[wound]",
     "        if np.all(wound):\n            self.w[wound] -= self._inc[wound]"),
    (_AW, "FF-ST-SMC's anti-windup tests the ST term, not the output with the feedforward",
     "control/laws.py",
     "out = self.ff[k] + u\n        self._clamp(out)",
     "out = self.ff[k] + u\n        self._clamp(u)"),
]

#: The test files run on a feature's bugs, chosen by their names only (the reviewer did not read
#: tests/ before the before measurement).
TESTS = {
    _CT: ["tests/test_kinematics.py", "tests/test_simplified.py", "tests/test_speed.py",
          "tests/test_controllers.py"],
    _PID: ["tests/test_controllers.py", "tests/test_speed.py", "tests/test_mutation_control.py"],
    _FK: ["tests/test_kinematics.py", "tests/test_speed.py", "tests/test_spider4.py"],
    _AW: ["tests/test_controllers.py", "tests/test_speed.py", "tests/test_mutation_control.py"],
}

_CT_PROBE = r'''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.registry import controller_for
np.set_printoptions(precision=17)
for name in ("delta", "spider4"):
    r = load_robot(name)
    k, m = r.kin, r.simplified
    q = np.array([0.5, 0.6, 0.7]) if name == "delta" else k.ik(np.array([0.03, -0.02, -0.75]))
    qd = np.linspace(0.8, -1.1, k.n)
    print(name, "J", repr(k.jacobian(q)))
    print(name, "Jinv", repr(k.inverse_jacobian(q)))
    J, Jd = k.jacobian_and_jdot(q, qd)
    print(name, "Jdot", repr(Jd))
    M, C, G = m.M_C_G(q, qd)
    print(name, "M", repr(M), "C", repr(C), "G", repr(G))
    N = 4
    qs = np.array([q + 0.01 * i for i in range(N)])
    ref = JointReference(qs, np.tile(qd, (N, 1)), np.full((N, k.n), 2.0))
    ctl = controller_for(r, "ct-st-smc")
    ctl.reset(ControlContext(r, m, ref, 1e-3))
    for i in range(3):
        print(name, "ct-st-smc", i, repr(ctl.torque(i, q - 0.002 * (i + 1), qd * 0.9)))
'''

_PID_PROBE = r'''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.registry import controller_for
np.set_printoptions(precision=17)
r = load_robot("delta")
m = r.simplified
N = 6
q0 = np.array([0.5, 0.6, 0.7])
qs = np.array([q0 + 0.01 * i for i in range(N)])
qds = np.array([[0.5, -0.3, 0.2]] * N)
ref = JointReference(qs, qds, np.zeros((N, 3)))
for aw, lim in (("off", np.inf), ("clamp", 2.0)):
    ctl = controller_for(r, "pidff", anti_windup=aw)
    ctl.reset(ControlContext(r, m, ref, 1e-3, lim, feedforward=np.full((N, 3), 0.1)))
    for i in range(N):
        out = ctl.torque(i, q0 - np.array([0.001, -0.002, 0.003]) * (i + 1), np.array([0.1, 0.2, -0.1]))
        print(aw, i, "torque", repr(out), "integral", repr(ctl.integral))
'''

_FK_PROBE = r'''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.exceptions import KinematicsError
from pkm_pin.models.kinematics import MEASURED_FK_TOL
np.set_printoptions(precision=17)
d = load_robot("delta").kin
q = np.array([0.5, 0.6, 0.7])
a = d.fk(q)
print("first", repr(a))
a[0] += 1.0
b = d.fk(q)
print("after editing the first", repr(b))
b[1] += 1.0
print("after editing the second", repr(d.fk(q)))
q2 = q + np.array([1e-10, -2e-10, 3e-10])
print("nearby", repr(d.fk(q2)), "moved", repr(d.fk(q2) - d.fk(q)))
s = load_robot("spider4").kin
qs = s.ik(np.array([0.03, -0.02, -0.75])) + np.array([0.0, 0.0, 0.0, 2e-5])
print("loose", repr(s.fk(qs, tol=MEASURED_FK_TOL)))
try:
    print("strict", repr(s.fk(qs)))
except KinematicsError as exc:
    print("strict refused:", str(exc)[:80])
'''

_AW_PROBE = r'''
import numpy as np
from pkm_pin.robot import load_robot
from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.registry import controller_for
np.set_printoptions(precision=17)
r = load_robot("delta")
m = r.simplified
N = 8
q0 = np.array([0.5, 0.6, 0.7])
qs = np.array([q0 + 0.01 * i for i in range(N)])
ref = JointReference(qs, np.zeros((N, 3)), np.zeros((N, 3)))
ff = np.tile(np.array([1.5, -0.2, 0.05]), (N, 1))
for ctl_name in ("ff-st-smc", "ct-st-smc"):
    for aw in ("off", "clamp"):
        ctl = controller_for(r, ctl_name, anti_windup=aw)
        ctl.reset(ControlContext(r, m, ref, 1e-3, 1.0, feedforward=ff))
        for i in range(N):
            dq = np.array([0.002, -0.001, 0.0005]) * (i + 1) if i < 5 else np.array([-0.004, 0.003, 0.001])
            out = ctl.torque(i, qs[i] - dq, np.zeros(3))
            print(ctl_name, aw, i, "torque", repr(out), "w", repr(ctl.w))
'''

PROBES = {_CT: _CT_PROBE, _PID: _PID_PROBE, _FK: _FK_PROBE, _AW: _AW_PROBE}


#: The one test that catches each bug: ``True``: a test of tests/test_contracts_wave3_floats.py,
#: written after the before measurement (docs/planted_wave3_floats.json) for a missed bug;
#: ``False``: the existing test that caught it first in that measurement.
CATCHERS: dict[str, tuple[bool, str, str]] = {
    "E'' on floats: the (L sin q) e_z term subtracted, not added (J̇ wrong)":
        (False, 'tests/test_kinematics.py', 'test_jdot_against_finite_differences'),
    "E'' on floats: cos and sin swapped (copied from E''s line)":
        (False, 'tests/test_kinematics.py', 'test_jdot_against_finite_differences'),
    "B = s·E' on floats sums s2 times E'_z (index typo)":
        (False, 'tests/test_kinematics.py', 'test_jacobian_against_finite_differences'),
    "Ḃ on floats: the (s·E'') term not multiplied by q̇ (a unit slip)":
        (False, 'tests/test_kinematics.py', 'test_jdot_against_finite_differences'),
    'G on floats: the elbow masses not scaled by split (the whole forearm at the elbow)':
        (False, 'tests/test_simplified.py', 'test_gravity_is_the_gradient_of_the_potential'),
    "the reduced SVD bound to numpy's full-matrices kernel (svd_f for svd_s)":
        (False, 'tests/test_kinematics.py', 'test_four_legs_kinematics'),
    "PIDFF on floats: Ki uses the integral before this period's update (order swapped)":
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'PIDFF on floats: the integral sums e, not e dt (period left out)':
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'PIDFF on floats: the derivative error is q̇ - q̇_d (sign)':
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'PIDFF on floats: Kp and Kd swapped in the zip':
        (False, 'tests/test_controllers.py', 'test_feedforward_is_precomputed_from_the_reference'),
    'PIDFF takes the float path (no anti-windup) even with anti_windup = clamp':
        (False, 'tests/test_mutation_control.py', 'test_pidff_clamped_output_is_the_law_with_the_undone_integral'),
    "fk's memo keyed on the angles alone (a strict tol answered from a loose one)":
        (False, 'tests/test_speed.py', 'test_fk_memo_is_keyed_by_the_angles_and_the_tolerance'),
    "fk returns the memo's own array (a caller's edit changes later answers)":
        (True, 'tests/test_contracts_wave3_floats.py', 'test_fk_hands_out_a_fresh_array_every_call'),
    'fk keeps the array it returns (no copy into the memo)':
        (False, 'tests/test_speed.py', 'test_fk_memo_is_keyed_by_the_angles_and_the_tolerance'),
    "the elbows' memo packs q as float32 (nearby angles share elbows)":
        (True, 'tests/test_contracts_wave3_floats.py', 'test_fk_tells_apart_angles_closer_than_float32'),
    "the early return tests 'clamp' (branch swapped: clamp never clamps)":
        (False, 'tests/test_mutation_control.py', 'test_super_twisting_clamp_freezes_w_while_saturated'),
    "anti-windup adds this period's increment again instead of undoing it":
        (False, 'tests/test_mutation_control.py', 'test_super_twisting_clamp_freezes_w_while_saturated'),
    'anti-windup undoes only when every joint winds up (all for any)':
        (True, 'tests/test_contracts_wave3_floats.py', 'test_ff_st_smc_clamp_freezes_each_saturated_joint_alone'),
    "FF-ST-SMC's anti-windup tests the ST term, not the output with the feedforward":
        (True, 'tests/test_contracts_wave3_floats.py', 'test_ff_st_smc_clamp_freezes_each_saturated_joint_alone'),
}
