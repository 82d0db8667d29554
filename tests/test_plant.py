"""The constrained plant: loop closure, integrator convergence, energy, inverse dynamics replay,
divergence detection, friction, the 4-leg variant."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import track

import pkm_pin
from pkm_pin.dynamics.plant import Friction
from pkm_pin.exceptions import DivergenceError, ParameterError
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

#: The Delta's C3 point-to-point cycle ([model_error] cycle of its setup file) [m].
DELTA_P2P_POINTS = robot_setup("delta").model_error_points

CYCLE_30G = PointToPointCycle(DELTA_P2P_POINTS, 30 * G0)


def test_closure_residual_below_1um_on_a_30g_cycle(delta):
    rec = track(delta, CYCLE_30G, t_end=CYCLE_30G.period)
    assert rec["drift"].max() <= 1e-6  # the project's requirement (the brief), at every step
    # Regression bound: measured 1.38e-9 m; 1.5x that. A weaker integrator or closure solve
    # shows here long before it breaks the requirement.
    assert rec["drift"].max() <= 2.1e-9
    # The plate stays parallel to the base: an outcome of the closures, not an assumption.
    M = delta.plate_pose(delta.plant.q)
    assert np.abs(M.rotation - np.eye(3)).max() < 1e-9
    # And the plant is really driven along the cycle: the 1 kHz ZOH computed-torque loop
    # tracks 30 G to 1.03e-4 rad (measured); regression bound 1.5x.
    assert np.abs(rec["q"] - rec["q_d"]).max() < 1.5e-4
    assert np.ptp(rec["q"][:, 0]) > 0.1  # the arms moved through > 0.1 rad


def _open_loop(robot, taus, dt, max_step, integrator="rk4"):
    plant = pkm_pin.load_robot("delta", max_step=max_step, integrator=integrator).plant
    X0, Xd0, _ = CYCLE_30G.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    plant.reset_actuated(q0, qd0)
    qs = []
    for tau in taus:
        plant.step(tau, dt)
        qs.append(plant.q_act)
    return np.array(qs)


def test_halving_the_step_changes_1s_of_30g_motion_by_less_than_1urad(delta):
    dt = 1e-3
    taus = [delta.plant.inverse_dynamics(*delta.kin.joint_motion(*CYCLE_30G.sample((k + .5) * dt)))
            for k in range(1000)]
    q_1 = _open_loop(delta, taus, dt, max_step=1e-3)
    q_half = _open_loop(delta, taus, dt, max_step=0.5e-3)
    # RK4 is O(h^4): measured ~3e-8 rad; the bound is the project's requirement (the brief),
    # 1e-6 rad, not a regression bound.
    assert np.abs(q_1 - q_half).max() < 1e-6


def test_energy_is_conserved_without_torque_or_friction():
    robot = pkm_pin.load_robot("delta", max_step=0.25e-3)
    plant = robot.plant
    plant.reset_actuated(robot.ik(np.array([0.05, 0.02, -0.42])), np.array([2.0, -1.0, 0.5]))
    e0 = plant.energy()
    kin_max, errs = 0.0, []
    for _ in range(1000):  # 1 s: the arms swing through large angles under gravity
        plant.step(np.zeros(3), 1e-3)
        errs.append(plant.energy() - e0)
        kin_max = max(kin_max, robot.mechanism.energy(plant.q, plant.v)[0])
    # RK4 at h = 0.25 ms: measured max|dE| = 2.6e-7 J against a peak kinetic energy of 1.6 J,
    # i.e. 1.6e-7 of it; regression bound 1.5x: 2.4e-7. This test is about the integrator and
    # the KKT solve conserving energy; it is NOT a Baumgarte test: the projection at 1e-8 m
    # hides the stabilisation terms (3.3e-7 with zero gains, 9.9e-7 with the sign flipped, only
    # 2-6x the nominal value). The Baumgarte terms are tested with the projection off in
    # tests/test_behaviour.py::test_baumgarte_alone_holds_the_loops_closed_without_projection.
    assert np.abs(errs).max() < 2.4e-7 * kin_max


def _friction_power(qd):
    """q̇ᵀ τ_f of the test's friction, written out: τ_f = -(0.05 q̇ + 0.02 tanh(q̇ / 0.05))."""
    return float(qd @ -(0.05 * qd + 0.02 * np.tanh(qd / 0.05)))


def test_friction_energy_balance():
    """The energy lost equals the work of the friction torques: E(t) - E(0) = ∫ q̇ᵀ τ_f dt."""
    fr = Friction(viscous=np.full(3, 0.05), coulomb=np.full(3, 0.02))  # default smoothing 0.05
    robot = pkm_pin.load_robot("delta", friction=fr)
    plant = robot.plant
    plant.reset_actuated(robot.ik(np.array([0.05, 0.02, -0.42])))
    dt = 1e-3  # the plant's step; the work is integrated over the same steps (trapezoid)
    energies, power = [plant.energy()], [_friction_power(plant.qd_act)]
    for _ in range(300):
        plant.step(np.zeros(3), dt)
        energies.append(plant.energy())
        power.append(_friction_power(plant.qd_act))
    power = np.array(power)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * dt)])
    dE = np.array(energies) - energies[0]
    # 0.97 J dissipated in 0.3 s; the balance holds to 6.8e-6 J (measured: the trapezoid's
    # O(dt^2) error, 4.3e-7 J at dt = 0.25 ms). Regression bound 1.5x: 1e-5 J.
    assert work[-1] < -0.5
    assert np.abs(dE - work).max() < 1e-5
    assert np.all(np.diff(energies) < 1e-7)  # passive friction never adds energy


def test_inverse_dynamics_replayed_open_loop_follows_the_motion():
    """Plant ID torques, replayed without feedback, reproduce the motion to <= 10 µm (0.5 s)."""
    robot = pkm_pin.load_robot("delta")
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 10 * G0)
    plant = robot.plant
    X0, _, _ = cyc.sample(0.0)
    plant.reset_actuated(robot.ik(X0))
    dt = 2e-4  # torque replayed at 5 kHz, sampled mid-period: ZOH error O(dt^2)
    err = 0.0
    ids = pkm_pin.load_robot("delta").plant  # a second plant only computes the torques
    for k in range(int(0.5 / dt)):
        tau = ids.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + 0.5) * dt)))
        plant.step(tau, dt)
        err = max(err, np.linalg.norm(robot.fk(plant.q_act) - cyc.sample((k + 1) * dt)[0]))
    assert err <= 10e-6


def test_inverse_dynamics_matches_forward_dynamics(delta, rng):
    """ID then constrained FD returns the same actuated acceleration (KKT round trip, 1e-9)."""
    for _ in range(5):
        X = np.array([*rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.49, -0.41)])
        q, qd, qdd = delta.kin.joint_motion(X, rng.normal(size=3), rng.normal(size=3) * 100)
        tau = delta.plant.inverse_dynamics(q, qd, qdd)
        qt = delta.assemble(X)
        vt = delta.mechanism.complete_velocity(qt, qd)
        a = delta.plant.acceleration(qt, vt, tau)
        np.testing.assert_allclose(a[delta.mechanism.idx_v_act], qdd, atol=1e-9 * 100)


def test_our_closure_jacobian_spans_pinocchios(delta, rng):
    """Cross-check: the rows of our frame-based closure Jacobian span the same space as
    Pinocchio's getConstraintsJacobian (identity up to a rotation of each 3-row block)."""
    qt = delta.assemble(np.array([0.03, -0.04, -0.45]))
    m, d = delta.mechanism.model, delta.mechanism.model.createData()
    cms, cds = delta.plant.cmodels, [cm.createData() for cm in delta.plant.cmodels]
    pin.computeJointJacobians(m, d, qt)
    pin.framesForwardKinematics(m, d, qt)
    for cm, cd in zip(cms, cds, strict=True):
        cm.calc(m, d, cd)
    cds_vec = pin.StdVec_RigidConstraintData()
    for cd in cds:
        cds_vec.append(cd)
    Jpin = pin.getConstraintsJacobian(m, d, cms, cds_vec)
    Jour = delta.mechanism.closure_jacobian(qt)
    for k in range(len(cms)):
        A, B = Jpin[3 * k:3 * k + 3], Jour[3 * k:3 * k + 3]
        R = A @ np.linalg.pinv(B)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-10)
        np.testing.assert_allclose(R @ B, A, atol=1e-10)


def test_divergence_raises_with_time_and_state(delta):
    robot = pkm_pin.load_robot("delta", residual_bound=1e-14)
    robot.plant.reset_actuated(robot.ik(np.array([0.0, 0.0, -0.45])))
    with pytest.raises(DivergenceError) as err:
        for _ in range(200):
            robot.plant.step(np.full(3, 5.0), 1e-3)
    e = err.value
    assert e.t > 0 and e.residual > 1e-14 and e.q.shape == (robot.mechanism.model.nq,)
    assert "t = " in str(e) and "q = " in str(e)
    plant = delta.plant
    plant.reset_actuated(delta.ik(np.array([0.0, 0.0, -0.45])))
    with pytest.raises(DivergenceError, match="non-finite"):
        plant.step(np.array([np.nan, 0.0, 0.0]), 1e-3)


def test_bad_plant_inputs(delta):
    with pytest.raises(ParameterError, match="tau_act"):
        delta.plant.step(np.zeros(2), 1e-3)
    with pytest.raises(ParameterError, match="dt"):
        delta.plant.step(np.zeros(3), 0.0)
    with pytest.raises(ParameterError, match="prox_mu"):
        pkm_pin.load_robot("delta", prox_mu=0.0)
    with pytest.raises(ParameterError, match=r"friction\.viscous"):
        Friction(viscous=np.array([-1.0, 0, 0]), coulomb=np.zeros(3))


def test_payload_changes_the_plant(delta):
    heavy = pkm_pin.load_robot("delta", payload=0.21)
    q = delta.ik(np.array([0.0, 0.0, -0.45]))
    tau0 = delta.plant.inverse_dynamics(q, np.zeros(3), np.zeros(3))
    tau1 = heavy.plant.inverse_dynamics(q, np.zeros(3), np.zeros(3))
    # Static: the payload's weight m g maps through J^T (virtual work), to round-off.
    J = delta.jacobian(q)
    np.testing.assert_allclose(tau1 - tau0, -J.T @ (0.21 * delta.params.gravity), atol=1e-12)


def test_four_leg_variant_closes_and_simulates(delta4_params):
    robot = pkm_pin.load_robot(params=delta4_params)
    mech = robot.mechanism
    qt = robot.assemble(np.array([0.01, -0.02, -0.45]))
    Jc = mech.closure_jacobian(qt)
    # 26 tree DOF, 24 closure rows of rank 23: 3 DOF and one redundant row (actuation redundancy).
    assert mech.model.nv == 26 and Jc.shape[0] == 24
    assert np.linalg.matrix_rank(Jc, tol=1e-10) == 23
    assert mech.mobility_basis(qt).shape[1] == 3
    rec = track(robot, PointToPointCycle(DELTA_P2P_POINTS, 5 * G0), t_end=0.2)
    assert np.all(rec["drift"] <= 1e-6)  # the project's requirement
    assert rec["drift"].max() <= 1.5e-10  # regression bound: 9.4e-11 m measured, 1.5x
    # Tracking: 1.1e-5 rad measured; regression bound 1.5x.
    assert np.abs(rec["q"] - rec["q_d"]).max() < 1.7e-5
    # Redundant actuation: ID returns the minimum-norm torque, orthogonal to the internal
    # (antagonistic) direction, the null space of J^-T.
    q = robot.ik(np.array([0.0, 0.0, -0.45]))
    tau = robot.plant.inverse_dynamics(q, np.zeros(4), np.zeros(4))
    Jinv = robot.kin.inverse_jacobian(q)
    internal = np.linalg.svd(Jinv.T)[2][-1]
    assert abs(internal @ tau) < 1e-10 * np.linalg.norm(tau)


def test_rk2_is_second_order_and_rk4_fourth(delta):
    """The integrator registry's two schemes on 0.2 s of the 30 G cycle against RK4 at
    h = 0.0625 ms: halving the step divides RK2's error by ~4 and RK4's by ~16 (their orders;
    measured 4.14 and 15.94, the bounds leave the leading-term estimate its spread)."""
    dt = 1e-3
    taus = [delta.plant.inverse_dynamics(*delta.kin.joint_motion(*CYCLE_30G.sample((k + .5) * dt)))
            for k in range(200)]
    ref = _open_loop(delta, taus, dt, max_step=0.0625e-3)
    err = {(name, h): np.abs(_open_loop(delta, taus, dt, h, name) - ref).max()
           for name in ("rk2", "rk4") for h in (0.5e-3, 0.25e-3)}
    assert 3.0 < err[("rk2", 0.5e-3)] / err[("rk2", 0.25e-3)] < 5.0
    assert 10.0 < err[("rk4", 0.5e-3)] / err[("rk4", 0.25e-3)] < 20.0
    from pkm_pin.dynamics.integrators import INTEGRATORS

    assert INTEGRATORS.names() == ["rk4", "rk2", "ralston3", "etd4"]


def test_ralston3_is_third_order(delta):
    """Ralston's RK3 on the same 0.2 s of the 30 G cycle against RK4 at h = 0.03125 ms: halving
    the step from 0.25 to 0.125 ms divides its error by ~2³ = 8 (its order; measured 8.00; an
    order-2 scheme gives ~4, order 4 ~16). At longer steps the ratio is not yet asymptotic
    (measured 10.4 from 1 to 0.5 ms, 13.2 from 0.5 to 0.25 ms)."""
    dt = 1e-3
    taus = [delta.plant.inverse_dynamics(*delta.kin.joint_motion(*CYCLE_30G.sample((k + .5) * dt)))
            for k in range(200)]
    ref = _open_loop(delta, taus, dt, max_step=0.03125e-3)
    err = [np.abs(_open_loop(delta, taus, dt, h, "ralston3") - ref).max()
           for h in (0.25e-3, 0.125e-3)]
    assert 6.5 < err[0] / err[1] < 10.0, err


def _moving_state(robot, steps=20):
    """A plant state along the 5 G cycle after a few steps under its own ID torques."""
    cyc = PointToPointCycle(DELTA_P2P_POINTS, 5 * G0)
    dt = 1e-3
    X0, Xd0, _ = cyc.sample(0.0)
    q0, qd0, _ = robot.kin.joint_motion(X0, Xd0, np.zeros(3))
    plant = pkm_pin.load_robot(params=robot.params).plant
    plant.reset_actuated(q0, qd0)
    for k in range(steps):
        tau = robot.plant.inverse_dynamics(*robot.kin.joint_motion(*cyc.sample((k + .5) * dt)))
        plant.step(tau, dt)
    return plant, tau


def test_redundant_closure_rows_cap_the_stage_iterations_not_the_acceleration(delta4_params):
    """24 closure rows of rank 23: the solver cannot remove the residual along the redundant
    direction, so its iterations always run to the cap; the stages stop at 3, and their
    acceleration is the 30-iteration one to round-off (measured <= 6e-16 relative; one iteration
    is 1e-6 off, so the bound, 1e-13, tells a capped-too-early solver apart)."""
    robot = pkm_pin.load_robot(params=delta4_params)
    plant, tau = _moving_state(robot)
    a_stage = plant._stage_acceleration(plant.q, plant.v, tau)
    prox = plant.prox
    plant.prox = pin.ProximalSettings(1e-14, 1e-8, 30)
    a_full = plant.acceleration(plant.q, plant.v, tau)
    assert np.abs(a_stage - a_full).max() <= 1e-13 * np.abs(a_full).max()
    assert prox.max_iter == 10 and plant._prox_stage.max_iter == 3
    # Redundant rows keep the plant's proximal regularisation (mu = 0 is singular there).
    assert plant._prox_stage.mu == prox.mu > 0


def test_full_rank_closure_force_change_from_one_solve_is_the_difference_of_two(delta):
    """closure_force_component's change for a torque change dtau (back-substitutions through
    the solve's factorisation, replaying the iterations the solve made: 3-4 at mu = 1e-8 on
    the Delta's full-rank rows) equals the difference of two solves, at moving states, to
    round-off: bound 1e-12 of the forces (measured <= 3.4e-15 along a 30 G run; one
    back-substitution without the proximal term, mu = 0, is 5e-9 N off of 0.43 N)."""
    dtau = np.array([3.0, -5.0, 2.0])
    for steps in (5, 20):
        plant, tau = _moving_state(delta, steps=steps)
        for axis in range(3):
            comp, change = plant.closure_force_component(plant.q, plant.v, tau, axis, dtau)
            other = plant.closure_force_component(plant.q, plant.v, tau + dtau, axis)
            two = other - comp
            assert np.abs(two).max() > 1e-2 * np.abs(other).max()  # a real change
            assert np.abs(change - two).max() <= 1e-12 * np.abs(other).max()


def test_step_reuses_the_closure_force_solve_only_at_the_very_same_state(delta):
    """A closed loop solves the closure forces at the state and torque it then steps with; the
    step's first stage reuses that solve. The result is the step without it, to the bit, and a
    state changed in place after the solve is not mistaken for the one solved."""
    tau = np.array([1.0, -2.0, 0.5])
    a, _ = _moving_state(delta, steps=3)
    b, _ = _moving_state(delta, steps=3)
    a.closure_forces(a.q, a.v, tau)
    a.step(tau, 1e-3)
    b.step(tau, 1e-3)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)
    a.closure_forces(a.q, a.v, tau)
    a.v[a.mech.idx_v_act[0]] += 1e-3  # in place: the same array object, another state
    b.v[b.mech.idx_v_act[0]] += 1e-3
    a.step(tau, 1e-3)
    b.step(tau, 1e-3)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)


@pytest.mark.parametrize("friction", [None, Friction(viscous=[0.02, 0.03, 0.01],
                                                     coulomb=[0.05], smoothing=0.05)])
def test_step_stage_function_is_the_stage_acceleration_to_the_bit(delta, friction):
    """The step's stages make the held torque's scatter and the friction coefficients once per
    step (Plant._stage_function); each stage must still be Plant._stage_acceleration (torque
    through joint_torque, friction on the stage's own velocity) to the bit, at several stage
    velocities: the same numbers, the same operations."""
    plant, tau = _moving_state(delta, steps=3)
    plant.friction = friction
    stage = plant._stage_function(tau)
    for scale in (1.0, -0.7, 3.0):  # the stage velocities differ from the state's
        v = plant.v * scale
        ref = plant._stage_acceleration(plant.q, v, tau)
        assert np.array_equal(stage(plant.q, v, tau), ref)
    # and the friction really acts on these stages (the test would not see it missing otherwise)
    if friction is not None:
        plant.friction = None
        assert not np.array_equal(plant._stage_acceleration(plant.q, v, tau), ref)


def test_redundant_closure_forces_differ_from_the_full_solve_only_along_the_hyperstatic_direction(
        delta4_params):
    """closure_forces solves as the stages do (3 proximal iterations on redundant rows). The
    forces then differ from a 30-iteration solve only along the left null vector n of the
    constraint Jacobian (J^T n = 0: a component no motion sees, set by the solver's iterations
    from round-off); off n they agree to 1e-9 relative (measured ~1e-15; one iteration is ~1e-6
    off, so the bound tells a capped-too-early solve apart)."""
    robot = pkm_pin.load_robot(params=delta4_params)
    plant, tau = _moving_state(robot)
    lam3 = plant.closure_forces(plant.q, plant.v, tau).reshape(-1)
    J = pin.getConstraintsJacobian(plant.model, plant.data, plant.cmodels, plant.cdatas)
    plant.prox = pin.ProximalSettings(1e-14, 1e-8, 30)
    pin.constraintDynamics(plant.model, plant.data, plant.q, plant.v,
                           plant.joint_torque(plant.v, tau, plant.q), plant.cmodels,
                           plant.cdatas, plant.prox)
    lam30 = np.array(plant.data.lambda_c, dtype=float)
    U, sv, _ = np.linalg.svd(J)
    assert sv[-1] < 1e-10 * sv[0] and sv[-2] > 1e-6 * sv[0]  # one redundant row exactly
    n = U[:, -1]
    d = lam3 - lam30
    assert np.abs(d - (n @ d) * n).max() <= 1e-9 * np.abs(lam30).max()


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("stacked", [False, True])
@pytest.mark.parametrize("part", ["q", "v", "overflow"])
def test_step_finds_a_non_finite_substep_in_q_or_v_alone(delta, part, stacked):
    """The step's finite check (one sum each of q and v, or one of the array both are views
    of, as rk4's stacked y) sees a NaN in q alone or in v alone (RK4's last stage reaches v
    only), at the substep it appears in: the error carries the time and state before that
    substep. Finite elements whose sum overflows (two 1e308) are not a divergence: the element
    test decides there. A stand-in integrator makes the substeps (the third one bad), so the
    expected state is known without the dynamics."""
    plant, _ = _moving_state(delta, steps=2)
    q0, v0, t0 = plant.q.copy(), plant.v.copy(), plant.t
    good = []

    def fake(acc, integ, q, v, tau, h):
        if len(good) == 2:
            if stacked:
                y = np.concatenate((q, v))
                qn, vn = y[:len(q)], y[len(q):]
            else:
                qn, vn = q.copy(), v.copy()
            if part == "overflow":
                vn[:2] = 1e308
            else:
                (qn if part == "q" else vn)[3] = np.nan
            return qn, vn
        good.append((q, v))
        return q.copy(), v.copy()
    plant._step = fake
    if part == "overflow":
        plant.step(np.zeros(3), 4e-3)  # 4 substeps of 1 ms
        assert plant.v[0] == 1e308 and np.isinf(plant.v[:2].sum())
        return
    with pytest.raises(DivergenceError, match="non-finite state") as e:
        plant.step(np.zeros(3), 4e-3)
    assert e.value.t == pytest.approx(t0 + 2e-3, abs=1e-15)
    np.testing.assert_array_equal(e.value.q, q0)
    np.testing.assert_array_equal(e.value.v, v0)


@pytest.mark.parametrize("name", ["rk4", "ralston3", "rk2"])
def test_euclidean_fast_path_is_the_integrators_formula_to_the_bit(delta, name):
    """On a tree of revolute joints the integrators take their fast path (``integ is np.add``:
    rk4 and ralston3 on y = (q, v) stacked). The result must be the general formula's, with
    the configuration update q + dq handed in as a plain function (the general path), to the
    bit: the same element operations in the same order. At a moving state of the Delta, with
    the real stage accelerations, and with random states and step sizes through a smooth
    stand-in acceleration (every element different)."""
    from pkm_pin.dynamics.integrators import INTEGRATORS
    step = INTEGRATORS.get(name)

    def plain_add(q, dq):
        return q + dq

    plant, tau = _moving_state(delta, steps=10)
    acc = plant._stage_function(tau)
    fast = step(acc, np.add, plant.q, plant.v, tau, 1e-3)
    slow = step(acc, plain_add, plant.q, plant.v, tau, 1e-3)
    assert all(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))
    rng = np.random.default_rng(7)
    w = rng.normal(size=9)

    def smooth(q, v, _tau):
        return np.sin(q * w) * 30.0 - v * np.cos(v) + q * v

    for _ in range(50):
        q, v = rng.normal(size=9), rng.normal(size=9) * 10.0
        h = rng.uniform(1e-5, 1e-2)
        fast = step(smooth, np.add, q, v, tau, h)
        slow = step(smooth, plain_add, q, v, tau, h)
        assert all(np.array_equal(a, b) for a, b in zip(fast, slow, strict=True))


def test_step_memo_never_matches_a_state_of_another_dtype(delta):
    """The step's memo keys are the bytes of its float64 state. A state assigned by hand in
    another dtype whose bytes equal those of the solved float64 state (int64 bit patterns of
    the same 8 bytes) is another state: the step must not reuse the solve (it would step from
    the solved state's accelerations), so it equals a step without any memo."""
    plant, tau = _moving_state(delta, steps=3)
    ref, _ = _moving_state(delta, steps=3)
    plant.closure_forces(plant.q, plant.v, tau)  # memo at the float64 state
    plant.q = plant.q.view(np.int64)  # the same bytes, as integers (a huge, other state)
    ref.q = ref.q.view(np.int64)
    with np.errstate(all="ignore"):
        outcomes = []
        for p in (plant, ref):
            try:
                p.step(tau, 1e-3)
                outcomes.append(("ok", p.q.tobytes(), p.v.tobytes()))
            except Exception as e:  # either outcome, as long as both agree
                outcomes.append((type(e).__name__, str(e)))
    assert outcomes[0] == outcomes[1]
