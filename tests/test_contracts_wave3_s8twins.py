"""Contract tests of session 8's "one law, one code" (issue 26, item 3, wave 3, area
``s8twins``), written for the reviewer bugs of tools/planted_wave3_s8twins.py that the suite
missed (docs/planted_wave3_s8twins.json), and for a real bug the review found:

* PIDFF's conditional integration decides on **this period's increment** (base.py: a joint's
  integrator does not move where its output exceeds the limit *and the increment has the
  output's sign*), not on the sign of the integral it has accumulated: a feedforward that holds
  the output saturated while the error reverses makes the two differ;
* ``SimplifiedModel.M_C_G`` refuses a q̇ that is not n real, finite numbers (a NaN list, the
  wrong length) with a ParameterError naming ``qd`` (``_joint``'s documented check), also as
  CT-ST-SMC calls it online;
* ``DeltaKinematics.jdot_qdot`` is J̇q̇, a 3-vector, for every q̇ ``jdot`` accepts (a (1, n) row,
  an (n, 1) column): it used ``np.asarray(qd)`` unchecked, so a row was numpy's ValueError and a
  column a (3, 1) result.

Every expected value is worked out here by hand (the PID arithmetic, forward Euler at the
period) or by a central difference of J(q) q̇ along q̇ (independent of the J̇ formula).
"""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.control.base import ControlContext, JointReference, controller_torque
from pkm_pin.control.gains import PIDGains
from pkm_pin.control.laws import PIDFF
from pkm_pin.control.registry import controller_for
from pkm_pin.exceptions import ParameterError
from pkm_pin.robot import load_robot


@pytest.fixture(scope="module")
def delta():
    return load_robot("delta")


# -- PIDFF's clamp: this period's increment decides -----------------------------------------------

DT, LIMIT = 1e-3, 1.0  # [s], [N m]
KP, KD, KI = 10.0, 1.0, 100.0  # [N m/rad], [N m s/rad], [N m/(rad s)]
Q0 = np.array([0.5, 0.6, 0.7])
FF = np.array([5.0, -5.0, 0.0])  # [N m]: joints 0 and 1 held saturated by the feedforward
# e = q_d - q (ė = 0: q̇ = q̇_d = 0). Period 0: e0, increment e0 dt = -1e-5, +1e-5, +1e-5 rad s.
E0 = np.array([-0.01, 0.01, 0.01])
# By hand: Γ = ff + Kp e + Ki (∫e + e dt) = 5 - 0.1 - 0.001, -5 + 0.1 + 0.001, 0.1 + 0.001.
# Joints 0 and 1 exceed 1 N m but their increment has the other sign: they integrate; joint 2
# is below the limit: it integrates. ∫e = -1e-5, +1e-5, +1e-5.
OUT0 = np.array([4.899, -4.899, 0.101])
INT0 = np.array([-1e-5, 1e-5, 1e-5])
# Period 1: the error reverses on joints 0 and 1: e1 dt = +1e-5, -1e-5, +1e-5. Candidate ∫e =
# 0, 0, 2e-5; Γ = 5.1, -5.1, 0.102: joints 0 and 1 saturate WITH the increment's sign (wound:
# ∫e held at -1e-5, +1e-5, the output recomputed 5 + 0.1 - 0.001 = 5.099, -5.099). The sign of
# the accumulated integral (0 after the candidate step, or the opposite sign before it) would
# let them integrate: 5.1, -5.1 and ∫e = 0.
E1 = np.array([0.01, -0.01, 0.01])
OUT1 = np.array([5.099, -5.099, 0.102])
INT1 = np.array([-1e-5, 1e-5, 2e-5])
# Period 2, the same error: joints 0 and 1 stay wound and held; joint 2 integrates to 3e-5.
OUT2 = np.array([5.099, -5.099, 0.103])
INT2 = np.array([-1e-5, 1e-5, 3e-5])
# Sums of a few numbers of order 1 and 1e-3: round-off ~1e-15 N m; 1e-12 is far below the
# 1e-3 N m a wrongly taken increment makes (Ki e dt), and 1e-15 rad s below the 1e-5 of ∫e.
TOL, ITOL = 1e-12, 1e-15


def _reference(n=3):
    return JointReference(np.tile(Q0, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))


def _three_periods(ctl, as_input=lambda x: x):
    outs, ints = [], []
    for k, e in enumerate((E0, E1, E1)):
        outs.append(ctl.torque(k, as_input(Q0 - e), as_input(np.zeros(3))))
        ints.append(ctl.integral.copy())
    return outs, ints


def _assert_hand(outs, ints):
    for out, want in zip(outs, (OUT0, OUT1, OUT2), strict=True):
        np.testing.assert_allclose(out, want, rtol=0, atol=TOL)
    for got, want in zip(ints, (INT0, INT1, INT2), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=ITOL)


def test_pidff_clamp_decides_on_this_periods_increment(delta):
    """PIDFF with anti_windup = "clamp", held saturated by its feedforward while the error
    reverses: a joint integrates while its increment opposes the output and holds its integral
    (the output recomputed on it) once the increment takes the output's sign, whatever the
    integral's own sign; a joint below the limit always integrates. On float64 vectors and on
    lists (the two ways into the one code)."""
    for as_input in (lambda x: x, lambda x: x.tolist()):
        ctl = PIDFF(delta.simplified, PIDGains(Kp=KP, Kd=KD, Ki=KI), anti_windup="clamp")
        ctl.reset(_reference(), DT, feedforward=np.tile(FF, (3, 1)), torque_limit=LIMIT)
        _assert_hand(*_three_periods(ctl, as_input))


def test_pidff_clamp_as_a_run_builds_it(delta):
    """The same hand case through controller_for and a ControlContext (what a run with the
    reading anti_windup = "clamp" builds, the gains replaced as a study's gains.* do) and
    controller_torque (the loop's call); "off" takes every increment (∫e = -1e-5, 0, 0 for
    joint 0 over the three periods)."""
    gains = {"Kp": KP, "Kd": KD, "Ki": KI}
    ctx = ControlContext(delta, delta.simplified, _reference(), DT, LIMIT,
                         feedforward=np.tile(FF, (3, 1)))
    ctl = controller_for(delta, "pidff", anti_windup="clamp", gains=gains)
    ctl.reset(ctx)
    outs, ints = [], []
    for k, e in enumerate((E0, E1, E1)):
        outs.append(controller_torque(ctl, k, Q0 - e, np.zeros(3), k * DT))
        ints.append(ctl.integral.copy())
    _assert_hand(outs, ints)
    off = controller_for(delta, "pidff", anti_windup="off", gains=gains)
    off.reset(ctx)
    outs, ints = _three_periods(off)
    np.testing.assert_allclose([i[0] for i in ints], [-1e-5, 0.0, 1e-5], rtol=0, atol=ITOL)
    # Period 1 without the clamp: Γ0 = 5 + 0.1 + 100 * 0 = 5.1.
    np.testing.assert_allclose(outs[1][0], 5.1, rtol=0, atol=TOL)


# -- M_C_G's q̇ check ------------------------------------------------------------------------------

BAD_QD = {
    "nan": [float("nan"), 0.0, 0.0],
    "inf": [0.0, float("inf"), 0.0],
    "four": [0.1, 0.2, 0.3, 0.4],
    "two": [0.1, 0.2],
    "string": "abc",
}


@pytest.mark.parametrize("label", list(BAD_QD))
def test_m_c_g_refuses_a_joint_velocity_that_is_not_n_finite_numbers(delta, label):
    """M_C_G(q, q̇) with a q̇ list that is not 3 real, finite numbers: a ParameterError naming
    qd (never a NaN C, never the kinematics' error or numpy's)."""
    q = [0.5, 0.6, 0.7]
    with pytest.raises(ParameterError, match="'qd'"):
        delta.simplified.M_C_G(q, BAD_QD[label])
    with pytest.raises(ParameterError, match="'qd'"):
        delta.simplified.M_C_G(np.array(q), BAD_QD[label])


def test_m_c_g_takes_a_list_velocity_as_the_array(delta):
    """The accepted forms agree: a list q̇ gives the array's M, C, G (the same numbers)."""
    q, qd = np.array([0.5, 0.6, 0.7]), np.array([0.8, -0.15, -1.1])
    for a, b in zip(delta.simplified.M_C_G(q, qd.tolist()), delta.simplified.M_C_G(q, qd),
                    strict=True):
        np.testing.assert_array_equal(a, b)


def test_ct_st_smc_refuses_a_nan_velocity_list_online(delta):
    """CT-ST-SMC evaluates M_C_G on the measured q̇ every period: a NaN in a q̇ list is the
    ParameterError naming qd through controller_torque (the loop's call), not a NaN torque."""
    ref = _reference()
    ctl = controller_for(delta, "ct-st-smc")
    ctl.reset(ControlContext(delta, delta.simplified, ref, DT))
    with pytest.raises(ParameterError, match="'qd'"):
        controller_torque(ctl, 0, Q0 - E0, [float("nan"), 0.0, 0.0], 0.0)


# -- jdot_qdot on every q̇ jdot accepts (a real bug, fixed) ---------------------------------------

def test_jdot_qdot_is_the_derivative_of_j_qdot_for_every_accepted_shape(delta):
    """J̇q̇ = d/dt (J(q) q̇) at constant q̇ = lim (J(q + h q̇) - J(q - h q̇)) q̇ / 2h: a (3,) vector
    for q̇ as a vector, a list, a (1, 3) row and a (3, 1) column (all accepted by jdot).
    Central difference, h = 1e-6 s: truncation ~h² x J''' ~1e-12, round-off ~1e-16/h ~1e-10 of
    J q̇'s size ~1: rtol 1e-6 is 1e4 x those and far below a wrong term."""
    kin = delta.kin
    q, qd = np.array([0.5, 0.6, 0.7]), np.array([0.8, -0.15, -1.1])
    h = 1e-6
    want = (kin.jacobian(q + h * qd) - kin.jacobian(q - h * qd)) @ qd / (2 * h)
    for v in (qd, qd.tolist(), qd.reshape(1, 3), qd.reshape(3, 1)):
        got = kin.jdot_qdot(q, v)
        assert got.shape == (3,)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-9)
