"""The simplified model (eqs. 42–51): structure, gravity as a gradient, and the identity that
proves plant and model alike: a degenerate plant with lumped forearms gives the same torques."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_workspace_points

import pkm_pin
from pkm_pin.exceptions import ParameterError
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

#: The Delta's C3 point-to-point cycle ([model_error] cycle of its setup file) [m].
DELTA_P2P_POINTS = robot_setup("delta").model_error_points


def test_mass_matrix_is_the_kinetic_energy_of_the_point_masses(delta, rng):
    """1/2 q̇ᵀ M q̇ equals the kinetic energy of the model's bodies computed independently: the
    arms rotating (rotor + arm about the motor axis), half of each forearm at its elbow and the
    plate with the other halves (Assumption 2, split ½), their velocities from central
    differences of the closed-form elbows and FK (not from J)."""
    p, kin, h = delta.params, delta.kin, 1e-6
    m_elbow = 0.5 * p.forearm_mass
    m_plate = p.plate_mass + p.n_legs * 0.5 * p.forearm_mass
    for X in random_workspace_points(rng, 20):
        q, qd = delta.ik(X), rng.normal(size=3) * 3.0
        Xd = (kin.fk(q + h * qd) - kin.fk(q - h * qd)) / (2 * h)
        Ed = (kin.elbows(q + h * qd) - kin.elbows(q - h * qd)) / (2 * h)
        T = (0.5 * (p.actuator_inertia + p.arm_inertia_axis) * qd @ qd
             + 0.5 * m_elbow * np.sum(Ed**2) + 0.5 * m_plate * Xd @ Xd)
        # Central differences: truncation O(h^2) ~ 1e-12 and round-off 1e-16/h ~ 1e-10 relative.
        assert 0.5 * qd @ delta.simplified.M(q) @ qd == pytest.approx(T, rel=1e-8)


def test_gravity_is_the_gradient_of_the_potential(delta, rng):
    sm, h = delta.simplified, 1e-6
    for X in random_workspace_points(rng, 10):
        q = delta.ik(X)
        g_fd = np.array([(sm.potential(q + h * e) - sm.potential(q - h * e)) / (2 * h)
                         for e in np.eye(3)])
        # Central difference of a smooth V ~ 1 J: truncation ~1e-12, round-off ~1e-10.
        np.testing.assert_allclose(sm.G(q), g_fd, atol=1e-8)


def test_mdot_minus_2c_is_skew_symmetric(delta, rng):
    sm, h = delta.simplified, 1e-6
    for X in random_workspace_points(rng, 10):
        q, qd = delta.ik(X), rng.normal(size=3) * 2
        Mdot = (sm.M(q + h * qd) - sm.M(q - h * qd)) / (2 * h)
        N = Mdot - 2 * sm.C(q, qd)
        np.testing.assert_allclose(N, -N.T, atol=1e-7)  # finite-difference accuracy of Mdot


def test_static_gravity_exact_for_half_split(delta, rng):
    """A uniform rod's potential is exactly that of half its mass at each end: with split ½ the
    simplified gravity equals the plant's (no approximation at rest)."""
    for X in random_workspace_points(rng, 10):
        q = delta.ik(X)
        z = np.zeros(3)
        tau_p = delta.plant.inverse_dynamics(q, z, z)
        np.testing.assert_allclose(delta.simplified.G(q), tau_p, atol=1e-12)


@pytest.mark.parametrize("split", [0.5, 2.0 / 3.0])
@pytest.mark.parametrize("payload", [0.0, 0.21])
def test_lumped_plant_equals_simplified_model(split, payload):
    """Massless rods with point masses at their ends, on the full constrained tree, must give
    the simplified model's torques along a whole 20 G cycle: 1e-9 relative (an identity,
    limited by the least-squares completions of the tree velocity and acceleration)."""
    lumped = pkm_pin.load_robot("delta", payload=payload, forearm="lumped", split=split)
    sm = SimplifiedModel(lumped.params, lumped.kin, split=split, payload=payload)
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 20 * G0)
    worst = 0.0
    for t in np.arange(0.0, cyc.period, 2e-3):
        q, qd, qdd = lumped.kin.joint_motion(*cyc.sample(t))
        tau_p = lumped.plant.inverse_dynamics(q, qd, qdd)
        tau_s = sm.inverse_dynamics(q, qd, qdd)
        worst = max(worst, np.linalg.norm(tau_p - tau_s) / max(np.linalg.norm(tau_s), 1.0))
    assert worst < 1e-9


def test_distributed_rods_differ_from_the_model(delta):
    """The real plant (uniform rods) differs from the simplified model (a dumbbell per rod, split
    ½) by the rods' rotational inertia alone: a uniform rod has m l²/12 about its COM, the
    dumbbell m l²/4. At rest each rod turns with |ω| = |ṡ|, ṡ = (Ẋ - Ė_i)/l, so the torque
    difference is Σ_rods (m l²/12 - m l²/4) A_iᵀ A_i q̈ / l², A_i = J - ∂E_i/∂q."""
    kin, p = delta.kin, delta.params
    q, qd, qdd = kin.joint_motion(np.array([0.0, 0.0, -0.45]), np.zeros(3),
                                  np.array([100.0, 0.0, 0.0]))
    diff = delta.plant.inverse_dynamics(q, qd, qdd) - delta.simplified.inverse_dynamics(q, qd, qdd)
    m, l_rod = p.forearm_mass / 2, p.forearm_length
    J, (dE, _) = kin.jacobian(q), kin.elbow_derivatives(q)
    hand = np.zeros(3)
    for i in range(p.n_legs):
        A = J - np.outer(dE[i], np.eye(3)[i])
        hand += 2 * (m * l_rod**2 / 12 - m * l_rod**2 / 4) / l_rod**2 * A.T @ A @ qdd  # 2 rods
    # Identity (the KKT completions are exact at rest): 3e-14 N m measured, bound 1e-12.
    np.testing.assert_allclose(diff, hand, atol=1e-12)
    # And two-sided against the measured value: 0.9258 N m on joint 0 (1e-4: 4 printed digits).
    assert diff[0] == pytest.approx(0.9258, abs=1e-4)


def test_bad_split_and_payload(delta):
    with pytest.raises(ParameterError, match="split"):
        SimplifiedModel(delta.params, delta.kin, split=1.5)
    with pytest.raises(ParameterError, match="payload"):
        SimplifiedModel(delta.params, delta.kin, payload=-1.0)


def test_gravity_direction_is_a_parameter(delta, delta_params, rng):
    """SPIDER4 has gravity along +y: plant and model must agree at rest for any direction."""
    params = delta_params.with_(gravity=np.array([0.0, 9.81, 0.0]))
    robot = pkm_pin.load_robot(params=params)
    for X in random_workspace_points(rng, 5):
        q = robot.ik(X)
        tau_p = robot.plant.inverse_dynamics(q, np.zeros(3), np.zeros(3))
        np.testing.assert_allclose(robot.simplified.G(q), tau_p, atol=1e-12)
        # And it is not the -z answer: the direction really enters both models.
        assert np.abs(tau_p - delta.simplified.G(q)).max() > 1e-3
