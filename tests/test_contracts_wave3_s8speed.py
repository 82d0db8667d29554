"""Contract tests for session 8's speed work (issue 26, item 3, wave 3, area ``s8speed``): the
plant step's memo (a solve is reused only at the very same state and torque) and
``Mechanism.residual_norm`` (the largest closure gap). Each was written for a reviewer bug
(tools/planted_wave3_s8speed.py) the suite missed, and seen failing on it; the expected values
come from the step's contract (the memo is invisible: the step equals a step without it; from
rest, the velocity change over a short step is the acceleration times h) and from the geometry
of a rotated leg (a point at distance r from the axis moves by the chord 2 r sin(δ/2)), not
read back from the code."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from pkm_pin.exceptions import DivergenceError
from pkm_pin.robot import load_robot


@pytest.fixture(scope="module")
def delta():
    return load_robot("delta")


def _centre(rob):
    return 0.5 * (rob.setup.workspace_low + rob.setup.workspace_high)


def _moving(rob):
    """The Delta's plant at the workspace centre, moving (a few steps under a torque)."""
    p = rob.plant
    p.reset_actuated(rob.ik(_centre(rob)), np.array([0.4, -0.2, 0.1]))
    for _ in range(3):
        p.step(np.array([1.0, -0.5, 0.2]), 1e-3)
    return p


# -- the step's memo: a solve is reused only at the very same state and torque ----------------
def test_a_solve_at_another_torque_does_not_change_the_next_step(delta):
    """A user who asks the rod forces of a candidate torque (a solve at the plant's state, kept
    as the memo) and then steps with another torque gets the step of that torque: the same
    bits as the step without the earlier solve. The memo may only stand in for the first stage
    at the same state AND torque."""
    tau, candidate = np.array([2.0, -1.0, 0.5]), np.array([7.0, 3.0, -4.0])
    p = _moving(delta)
    q, v = p.q.copy(), p.v.copy()
    p.step(tau, 1e-3)
    ref = (p.q.copy(), p.v.copy())  # the step without any solve before it
    p.q, p.v = q.copy(), v.copy()  # the same start (a step keeps no solve: the memo is empty)
    delta.rod_forces(p.q, p.v, candidate)  # the candidate's solve, at this very state
    p.step(tau, 1e-3)
    assert np.array_equal(p.q, ref[0]) and np.array_equal(p.v, ref[1])


def test_the_step_from_rest_accelerates_as_its_own_torque_after_a_solve_at_another(delta):
    """From rest the velocity change over a short step is a h to O(h²) (a the constrained
    acceleration at the state under the step's torque). After a solve at a torque 10 N m away
    (accelerations ~400 rad/s² away, against 20-70), reusing it as the first stage would move
    Δv/h by a sixth of that difference (RK4's first weight): far outside the 1e-3 relative
    tolerance, which bounds the change of a over 1e-5 s from rest (measured 3e-9)."""
    p = delta.plant
    p.reset_actuated(delta.ik(_centre(delta)))
    tau, other = np.array([1.0, -0.5, 0.2]), np.array([11.0, -10.5, 10.2])
    a = p.acceleration(p.q, p.v, tau)[delta.mechanism.idx_v_act]
    p.closure_forces(p.q, p.v, other)  # the solve at another torque, kept as the memo
    h = 1e-5
    p.step(tau, h)
    np.testing.assert_allclose(p.qd_act / h, a, rtol=1e-3)


# -- residual_norm: the largest closure gap, over every closure --------------------------------
def _open_legs(rob, angles):
    """The closed tree at the centre with leg k's motor turned by angles[k] and nothing else
    moved, and each closure's gap from geometry: leg k turns rigidly about its motor axis, so
    its rod ends move on circles, by the chord 2 r sin(δ/2) (r: the end's distance from the
    axis); the plate's attachment points stay."""
    mech, p = rob.mechanism, rob.plant
    p.reset_actuated(rob.ik(_centre(rob)))
    q0 = p.q.copy()
    m, d = mech.model, mech.data
    pin.computeJointJacobians(m, d, q0)
    pin.updateFramePlacements(m, d)
    q = q0.copy()
    gaps = []
    for a, _b in mech.frame_pairs:
        motor = m.supports[m.frames[a].parentJoint][1]  # the chain's first joint: its motor
        leg = mech.idx_q_act.tolist().index(m.idx_qs[motor])
        axis = pin.getJointJacobian(m, d, motor, pin.LOCAL_WORLD_ALIGNED)[3:, m.idx_vs[motor]]
        axis = axis / np.linalg.norm(axis)
        rel = d.oMf[a].translation - d.oMi[motor].translation
        r = np.linalg.norm(rel - (rel @ axis) * axis)
        gaps.append(2.0 * r * math.sin(abs(angles[leg]) / 2.0))
    for k, iq in enumerate(mech.idx_q_act):
        q[iq] += angles[k]
    return q, np.array(gaps)


def test_residual_norm_is_the_largest_gap_over_every_closure(delta):
    """Legs 1 and 2 opened by 1 and 2 mrad (leg 0, the first closures, closed): the residual is
    the largest of the six chords, a leg-2 one (9.2e-4 m), not the first closure's 0 nor the
    smallest. Tolerance 1e-9 relative: math.dist and the chord formula agree to the round-off
    of positions ~0.5 m (measured 5e-14 relative)."""
    q, gaps = _open_legs(delta, [0.0, 1e-3, 2e-3])
    assert gaps[:2].max() == 0.0 and gaps.argmax() in (4, 5) and gaps.max() > 1e-5
    assert delta.mechanism.residual_norm(q) == pytest.approx(gaps.max(), rel=1e-9)
    q, gaps = _open_legs(delta, [0.0, 3e-3, 0.0])  # only leg 1, the middle closures
    assert delta.mechanism.residual_norm(q) == pytest.approx(gaps.max(), rel=1e-9)


def test_a_step_from_a_state_with_a_later_loop_open_raises_closure_drift(delta):
    """Plant.step's drift check reads residual_norm: a state assigned by hand with leg 2 open by
    1 mrad (a chord 4.6e-4 m, the first closures closed) is 460x above the 1e-6 m bound, so the
    step raises 'closure drift above its bound' carrying that gap. The gap changes over the
    1 ms step by the Baumgarte pull, ½ Kp h² = 2e-4 relative (at rest; measured
    -1.97e-4): tolerance 1e-3."""
    q, gaps = _open_legs(delta, [0.0, 0.0, 1e-3])
    p = delta.plant
    p.q, p.v = q, np.zeros(p.model.nv)
    with pytest.raises(DivergenceError, match="closure drift above its bound") as info:
        p.step(np.zeros(3), 1e-3)
    assert info.value.residual == pytest.approx(gaps.max(), rel=1e-3)
