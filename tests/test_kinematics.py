"""Closed-form kinematics: IK/FK round trip, Jacobians against finite differences (fixed seed),
assembly of the tree, unreachable and singular inputs."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_workspace_points

from pkm_pin import load_robot
from pkm_pin.exceptions import KinematicsError, SingularityError, UnreachableError
from pkm_pin.models.kinematics import DeltaKinematics


def test_ik_fk_round_trip(delta, rng):
    for X in random_workspace_points(rng, 50):
        q = delta.ik(X)
        # Closed forms both ways: round-off only (1e-12 m).
        np.testing.assert_allclose(delta.fk(q), X, atol=1e-12)
        E = delta.kin.elbows(q)
        np.testing.assert_allclose(np.linalg.norm(X + delta.kin.r * delta.kin.u - E, axis=1),
                                   delta.params.forearm_length, atol=1e-12)


def test_arm_convention(delta):
    """q = 0 is the horizontal outward arm; q > 0 turns it downward (elbow z < 0)."""
    E = delta.kin.elbows(np.array([0.0, 0.3, -0.3]))
    # At q = 0 the elbow is straight out: base radius R plus arm length L along the leg's x.
    R, L = delta.params.base_radius, delta.params.arm_length
    assert E[0] == pytest.approx([R + L, 0.0, 0.0], abs=1e-15)
    assert E[1][2] < 0 < E[2][2]


def test_jacobian_against_finite_differences(delta, rng):
    h = 1e-6
    for X in random_workspace_points(rng, 10):
        q = delta.ik(X)
        J = delta.jacobian(q)
        Jfd = np.column_stack([(delta.fk(q + h * e) - delta.fk(q - h * e)) / (2 * h)
                               for e in np.eye(3)])
        # Central differences: truncation O(h^2 |X'''|) ~ 1e-12 plus round-off 1e-16/h ~ 1e-10.
        np.testing.assert_allclose(J, Jfd, atol=1e-8)
        np.testing.assert_allclose(delta.kin.inverse_jacobian(q) @ J, np.eye(3), atol=1e-12)


def test_jdot_against_finite_differences(delta, rng):
    h = 1e-6
    for X in random_workspace_points(rng, 10):
        q = delta.ik(X)
        qd = rng.normal(size=3) * 3.0
        Jd = delta.kin.jdot(q, qd)
        Jd_fd = (delta.jacobian(q + h * qd) - delta.jacobian(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(Jd, Jd_fd, atol=1e-7)  # |qd| ~ 5 rad/s scales the FD error
        np.testing.assert_allclose(delta.kin.jdot_qdot(q, qd), Jd @ qd, atol=1e-12)


def test_joint_motion_is_consistent(delta, rng):
    X = np.array([0.03, -0.02, -0.46])
    Xd, Xdd = rng.normal(size=3), rng.normal(size=3) * 50
    q, qd, qdd = delta.kin.joint_motion(X, Xd, Xdd)
    J = delta.jacobian(q)
    np.testing.assert_allclose(J @ qd, Xd, atol=1e-12)
    np.testing.assert_allclose(J @ qdd + delta.kin.jdot_qdot(q, qd), Xdd, atol=1e-10)


def test_assemble_closes_every_loop(delta, rng):
    for X in random_workspace_points(rng, 20):
        qt = delta.assemble(X)
        assert delta.mechanism.residual_norm(qt) <= 1e-12
        # The plate frame sits at X with the base orientation.
        M = delta.plate_pose(qt)
        np.testing.assert_allclose(M.translation, X, atol=1e-12)
        np.testing.assert_allclose(M.rotation, np.eye(3), atol=1e-12)


def test_unreachable_names_leg_and_distance(delta):
    X = np.array([0.0, 0.0, -0.80])  # far below: every leg is too short
    with pytest.raises(UnreachableError) as err:
        delta.ik(X)
    e = err.value
    assert e.leg == 0 and e.excess > 0
    assert "leg 0" in str(e) and "mm" in str(e)
    # The reported distance is right: the nearest elbow point of leg 0 is l + excess away.
    kin = delta.kin
    D = X + (kin.r - kin.R) * kin.u[0]
    dmin = np.hypot(np.hypot(D @ kin.u[0], D[2]) - kin.L, D @ kin.t[0])
    assert e.excess == pytest.approx(dmin - kin.l, abs=1e-12)
    # The reach boundary below the base centre: z* = -sqrt((L + l)^2 - (R - r)^2).
    z_star = -np.sqrt((kin.L + kin.l) ** 2 - (kin.R - kin.r) ** 2)
    with pytest.raises(UnreachableError) as err:
        delta.ik(np.array([0.0, 0.0, z_star - 1e-6]))
    assert err.value.excess == pytest.approx(1e-6, rel=0.02)  # |dz| maps ~1:1 onto the reach
    delta.ik(np.array([0.0, 0.0, z_star + 1e-6]))


def test_serial_singularity_is_reported_not_returned(delta):
    """Leg 0 fully stretched (forearm in line with its arm): an error naming leg 0, no angle."""
    kin = delta.kin
    q0 = 0.6
    arm_dir = np.cos(q0) * kin.u[0] - np.sin(q0) * kin.ez
    X = kin.elbows(np.array([q0, 0.0, 0.0]))[0] + kin.l * arm_dir - kin.r * kin.u[0]
    with pytest.raises(KinematicsError, match="leg 0") as err:
        delta.ik(X)
    if isinstance(err.value, UnreachableError):  # round-off put X a hair outside the boundary
        assert err.value.excess < 1e-12
    else:
        assert isinstance(err.value, SingularityError)


def test_parallel_singularity_is_reported(delta):
    # Rods all horizontal (coplanar s_i): A loses rank, J = A^+ B would be garbage.
    kin = delta.kin
    q = np.full(3, 0.4)
    X = np.array([0.0, 0.0, kin.elbows(q)[0][2]])
    with pytest.raises(SingularityError, match="parallel"):
        kin.jacobian(q, X)


def test_bad_shapes_are_refused(delta):
    with pytest.raises(KinematicsError, match="3 finite"):
        delta.ik([0.0, np.nan, -0.4])
    with pytest.raises(KinematicsError, match="needs 3 finite joint angles"):
        delta.fk([0.1, 0.2])


def test_four_legs_kinematics(delta4_params, rng):
    kin = DeltaKinematics(delta4_params)
    for X in random_workspace_points(rng, 10):
        q = kin.ik(X)
        np.testing.assert_allclose(kin.fk(q), X, atol=1e-12)
        Jinv = kin.inverse_jacobian(q)
        np.testing.assert_allclose(kin.jacobian(q) @ Jinv, np.eye(3), atol=1e-12)
    with pytest.raises(KinematicsError, match="inconsistent"):
        kin.fk(kin.ik(np.array([0.0, 0.0, -0.45])) + np.array([0.0, 0.0, 0.0, 0.05]))
    rob = load_robot(params=delta4_params)
    assert rob.mechanism.residual_norm(rob.assemble(np.array([0.02, 0.01, -0.44]))) <= 1e-12
