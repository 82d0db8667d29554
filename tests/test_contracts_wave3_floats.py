"""Contract tests of session 7's fast paths on Python floats (issue 26, item 3, wave 3, area
``floats``), written for the reviewer bugs of tools/planted_wave3_floats.py that the suite missed
(docs/planted_wave3_floats.json): ``fk``'s memo hands out a fresh array every call, the elbows'
memo tells apart angles closer than float32 can, and the super-twisting laws' anti-windup
("clamp": a joint's w does not move in a period where that joint's output, feedforward included,
exceeds the torque limit with the increment's sign) acts joint by joint.

Every expected value is worked out here independently: the Delta's leg-length equations from the
numbers of urdf/delta.toml, and the laws' arithmetic by hand (eq. 20 with ẇ = K3 sign(s), forward
Euler at the period; base.py's documented clamp).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pkm_pin.control.base import ControlContext, JointReference
from pkm_pin.control.gains import STSMCGains
from pkm_pin.control.laws import FFSTSMC
from pkm_pin.control.registry import controller_for
from pkm_pin.robot import load_robot

# -- the Delta's geometry by hand (urdf/delta.toml) -----------------------------------------------
R, L, LF, RP = 0.150, 0.240, 0.480, 0.050  # base radius, rear arm, forearm, plate radius [m]
AZ = [math.radians(a) for a in (0.0, 120.0, 240.0)]


def leg_length_errors(q, X) -> list[float]:
    """|X + r u_i - E_i(q_i)| - l per leg [m], E_i = (R + L cos q_i) u_i - (L sin q_i) e_z."""
    out = []
    for qi, phi in zip(q, AZ, strict=True):
        ux, uy = math.cos(phi), math.sin(phi)
        a = R + L * math.cos(qi)
        e = (a * ux, a * uy, -L * math.sin(qi))
        d = (X[0] + RP * ux - e[0], X[1] + RP * uy - e[1], X[2] - e[2])
        out.append(math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2) - LF)
    return out


# Round-off on lengths of ~0.5 m through a few dozen float operations: ~1e-15 m; 1e-12 m is a
# thousand times that and a thousand times below the 2e-9 m a stale elbow (1e-8 rad) makes.
LEG_TOL = 1e-12


@pytest.fixture(scope="module")
def delta():
    return load_robot("delta")


# -- fk's memo ------------------------------------------------------------------------------------

def test_fk_hands_out_a_fresh_array_every_call(delta):
    """Editing what fk returned (a user's `X[2] -= 0.01`) never changes a later answer: the
    memo keeps its own copy and returns a copy."""
    q = np.array([0.5, 0.6, 0.7])
    for fk in (delta.kin.fk, delta.fk):  # the kinematics, and the Robot as a user calls it
        first = fk(q)
        assert max(abs(x) for x in leg_length_errors(q, first)) < LEG_TOL
        truth = first.copy()
        first[2] -= 0.01
        second = fk(q)
        np.testing.assert_array_equal(second, truth)
        second[0] += 0.02
        third = fk(q)
        np.testing.assert_array_equal(third, truth)
        assert third is not second and third is not first


def test_fk_tells_apart_angles_closer_than_float32(delta):
    """The elbows' memo is keyed by the exact float64 angles: q and q + 1e-8 rad (the same
    float32 numbers) give each its own assembly, each closing the three leg loops."""
    kin = delta.kin
    q = np.array([0.5, 0.625, 0.75])  # exact in float32, so q + 1e-8 rounds back to q there
    near = q + np.array([1e-8, -1e-8, 1e-8])
    assert np.array_equal(q.astype(np.float32), near.astype(np.float32))
    for fk in (kin.fk, delta.fk):
        for angles in (q, near, q, near):
            X = fk(angles)
            errs = leg_length_errors(angles, X)
            assert max(abs(x) for x in errs) < LEG_TOL, (angles.tolist(), errs)


# -- the super-twisting laws' anti-windup ---------------------------------------------------------

DT, LIMIT = 1e-3, 1.0  # [s], [N m]
# Λ [1/s], K1 [N m], K2 [N m], K3 [N m/s]: s = Λ e with ė = 0.
GAINS = {"Lambda": 10.0, "K1": 1.0, "K2": 1.0, "K3": 100.0}
Q0 = np.array([0.5, 0.6, 0.7])
# e = q_d - q per joint: s = 0.04, -0.01, 0.81 so that sqrt(abs(s)) = 0.2, 0.1, 0.9.
E = np.array([0.004, -0.001, 0.081])
FF = np.array([1.0, 0.0, -0.2])  # [N m]
# By hand, period 0 (w = 0): u = K1 s + K2 sqrt(abs(s)) sign(s) = 0.24, -0.11, 1.71, the output
# ff + u = 1.24, -0.11, 1.51. The increment dt K3 sign(s) = +0.1, -0.1, +0.1: joints 0 and 2
# exceed the 1 N m limit with the increment's sign (joint 0 only through its feedforward) and
# keep w = 0; joint 1 does not: w = -0.1.
OUT0 = np.array([1.24, -0.11, 1.51])
W0 = np.array([0.0, -0.1, 0.0])
# Period 1, same errors: the output adds w: 1.24, -0.21, 1.51; joint 1 integrates again.
OUT1 = np.array([1.24, -0.21, 1.51])
W1 = np.array([0.0, -0.2, 0.0])
# The additions above are of a few numbers of order 1: round-off ~1e-15; 1e-12 is far below the
# 0.1 a wrongly kept or undone increment makes.
TOL = 1e-12


def _context(robot, n=3):
    ref = JointReference(np.tile(Q0, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    return ControlContext(robot, robot.simplified, ref, DT, LIMIT, feedforward=np.tile(FF, (n, 1)))


def _two_periods(ctl):
    out0 = ctl.torque(0, Q0 - E, np.zeros(3))
    w0 = ctl.w.copy()
    out1 = ctl.torque(1, Q0 - E, np.zeros(3))
    return out0, w0, out1, ctl.w.copy()


def test_ff_st_smc_clamp_freezes_each_saturated_joint_alone(delta):
    """FF-ST-SMC (eq. 20) with anti_windup = "clamp": the joints whose output (feedforward
    included) winds up keep w, the other joint integrates, in the same period."""
    ctl = FFSTSMC(delta.simplified, STSMCGains(**GAINS), anti_windup="clamp")
    ctl.reset(_context(delta))
    out0, w0, out1, w1 = _two_periods(ctl)
    np.testing.assert_allclose(out0, OUT0, rtol=0, atol=TOL)
    np.testing.assert_allclose(w0, W0, rtol=0, atol=TOL)
    np.testing.assert_allclose(out1, OUT1, rtol=0, atol=TOL)
    np.testing.assert_allclose(w1, W1, rtol=0, atol=TOL)


def test_ff_st_smc_clamp_as_a_study_builds_it(delta):
    """The same hand case through controller_for (what a run with the reading anti_windup =
    "clamp" builds, gains from the setup replaced as a study's gains.* do), and "off" leaves
    every joint integrating (w = dt K3 sign(s) each period)."""
    ctl = controller_for(delta, "ff-st-smc", anti_windup="clamp", gains=GAINS)
    ctl.reset(_context(delta))
    out0, w0, out1, w1 = _two_periods(ctl)
    np.testing.assert_allclose(out0, OUT0, rtol=0, atol=TOL)
    np.testing.assert_allclose(w0, W0, rtol=0, atol=TOL)
    np.testing.assert_allclose(w1, W1, rtol=0, atol=TOL)
    off = controller_for(delta, "ff-st-smc", anti_windup="off", gains=GAINS)
    off.reset(_context(delta))
    out0, w0, out1, w1 = _two_periods(off)
    np.testing.assert_allclose(w0, [0.1, -0.1, 0.1], rtol=0, atol=TOL)
    np.testing.assert_allclose(out1, OUT0 + np.array([0.1, -0.1, 0.1]), rtol=0, atol=TOL)
    np.testing.assert_allclose(w1, [0.2, -0.2, 0.2], rtol=0, atol=TOL)
