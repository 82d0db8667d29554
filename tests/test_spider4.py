"""The SPIDER4: four legs drive three translations. Its kinematics, the redundant constrained
plant (24 closure rows of rank 23), the minimum-norm inverse dynamics and the internal forces
(prestress) that a null-space torque causes, eq. 52 in closed loop."""

from __future__ import annotations

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import SensorModel, controller_for, redundancy_projection
from pkm_pin.exceptions import KinematicsError, ParameterError
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


@pytest.fixture(scope="module")
def sp():
    return pkm_pin.load_robot("spider4")


@pytest.fixture(scope="module")
def motion(sp):
    """A consistent motion at a pose of the workspace: (X, q, qd, qdd)."""
    rng = np.random.default_rng(44)
    X = np.array([0.12, -0.08, -0.80])
    q, qd, qdd = sp.kin.joint_motion(X, rng.normal(size=3) * 0.3, rng.normal(size=3) * 2.0)
    return X, q, qd, qdd


def _short(robot, sc_id, seconds):
    setup = robot.setup
    k = int(round(seconds / setup.control_period))
    tr = scenario_plan(robot, setup, setup.scenarios[sc_id]).discretize(setup.control_period)
    return tr.head(k).to_joint_space(robot)


def test_fk_is_least_squares_over_four_legs_and_rejects_inconsistent_angles(sp, motion):
    X, q, _, _ = motion
    np.testing.assert_allclose(sp.fk(q), X, atol=1e-12)  # closed forms: round-off
    bad = q + np.array([0.0, 0.0, 0.0, 1e-3])  # leg 3 1 mrad off: ~0.5 mm inconsistent
    with pytest.raises(KinematicsError, match=r"inconsistent for 4 legs: loop error \d"):
        sp.fk(bad)


def test_jacobians_against_finite_differences(sp, motion):
    """A = ∂q/∂X (4 x 3) against central differences of the IK; J (3 x 4) is its left inverse
    on consistent motions: J A = I. Central differences at h = 1e-6 m err by O(h²) ~ 1e-10."""
    X, q, _, _ = motion
    A = sp.kin.inverse_jacobian(q, X)
    h = 1e-6
    A_fd = np.column_stack([(sp.ik(X + h * e) - sp.ik(X - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(A, A_fd, rtol=1e-7, atol=1e-7)
    J = sp.jacobian(q)
    assert J.shape == (3, 4) and A.shape == (4, 3)
    np.testing.assert_allclose(J @ A_fd, np.eye(3), atol=1e-7)


def test_closure_rows_are_redundant(sp, motion):
    X = motion[0]
    Jc = sp.mechanism.closure_jacobian(sp.assemble(X))
    sv = np.linalg.svd(Jc, compute_uv=False)
    assert Jc.shape[0] == 24
    assert np.sum(sv > 1e-10 * sv[0]) == 23  # one row too many: needs mu > 0 in the KKT solve


def test_min_norm_torque_has_no_internal_part_and_prestress_moves_nothing(sp, motion):
    X, q, qd, qdd = motion
    tau = sp.plant.inverse_dynamics(q, qd, qdd)
    N = sp.plant.internal_force_basis(q)
    assert N.shape == (4, 1)
    # The tree's null space of WᵀS is the kinematics' null space of Aᵀ (same line).
    np.testing.assert_allclose(abs(N[:, 0] @ sp.internal_basis(q)[:, 0]), 1.0, atol=1e-12)
    assert abs(N[:, 0] @ tau) < 1e-9 * np.linalg.norm(tau)  # minimum norm: no internal part
    tau_p = sp.plant.inverse_dynamics(q, qd, qdd, internal=[500.0])
    np.testing.assert_allclose(tau_p - tau, 500.0 * N[:, 0], atol=1e-9)
    qt = sp.assemble(X)
    vt = sp.mechanism.complete_velocity(qt, qd)
    a0, a1 = sp.plant.acceleration(qt, vt, tau), sp.plant.acceleration(qt, vt, tau_p)
    # Same motion (the KKT solve's mu = 1e-8 bounds the difference); other rod forces.
    assert np.abs(a1 - a0).max() <= 1e-9 * max(1.0, np.abs(a0).max())
    np.testing.assert_allclose(a0[sp.mechanism.idx_v_act], qdd, atol=1e-9 * np.abs(qdd).max())
    df = sp.rod_forces(qt, vt, tau_p) - sp.rod_forces(qt, vt, tau)
    assert np.abs(df).min() > 1.0  # 500 N m of prestress loads every rod (~300 N measured)
    with pytest.raises(ParameterError, match=r"internal.*needs 1 prestress"):
        sp.plant.inverse_dynamics(q, qd, qdd, internal=[1.0, 2.0])


def test_lumped_plant_min_norm_torque_is_the_projected_simplified_model(motion):
    """With the forearm mass lumped as Assumption 2 says, the plant is the simplified model;
    its minimum-norm torque is the model's torque projected by eq. 52 (identity: 1e-9)."""
    X, q, qd, qdd = motion
    lumped = pkm_pin.load_robot("spider4", forearm="lumped", split=0.5)
    tau_plant = lumped.plant.inverse_dynamics(q, qd, qdd)
    tau_model = lumped.simplified.inverse_dynamics(q, qd, qdd)
    R = redundancy_projection(lumped.kin.inverse_jacobian(q, X))
    np.testing.assert_allclose(tau_plant, R @ tau_model,
                               rtol=1e-9, atol=1e-9 * np.abs(tau_model).max())


def test_min_norm_torque_replayed_open_loop_follows_the_motion(sp):
    """The plant's minimum-norm ID torques of scenario 2 (the fast feed), replayed without
    feedback at 2.5 kHz (sampled mid-period: ZOH error O(dt²)), follow 0.5 s of it to 10 µm."""
    tr = _short(sp, 2, 0.6)
    plant = pkm_pin.load_robot("spider4").plant
    plant.reset_actuated(tr.q[0], tr.qd[0])
    plan = scenario_plan(sp, sp.setup, sp.setup.scenarios[2])
    dt = sp.setup.control_period
    err = 0.0
    for k in range(int(0.5 / dt)):
        X, Xd, Xdd, _ = plan.sample((k + 0.5) * dt)
        plant.step(sp.plant.inverse_dynamics(*sp.kin.joint_motion(X, Xd, Xdd)), dt)
        err = max(err, np.linalg.norm(sp.fk(plant.q_act) - plan.sample((k + 1) * dt)[0]))
    assert err <= 10e-6


def test_step_halving_and_closure_residual_in_closed_loop(sp):
    """0.5 s of scenario 2 with PIDFF and the setup's friction: the closure residual stays
    below 1 µm at every step, and replaying its torques with half the integrator step moves
    the joints by < 1e-6 rad (RK4 is O(h⁴))."""
    robot = pkm_pin.load_robot("spider4", friction=setup_friction(sp.setup))
    tr = _short(robot, 2, 0.5)
    run = pkm_pin.simulate(robot, controller_for(robot, "pidff"), tr)
    assert run.complete and np.nanmax(run.residual) <= 1e-6
    qs = {}
    for h in (4e-4, 2e-4):
        p = pkm_pin.load_robot("spider4", friction=setup_friction(sp.setup), max_step=h).plant
        p.reset_actuated(tr.q[0], tr.qd[0])
        out = []
        for tau in run.tau[:-1]:
            p.step(tau, sp.setup.control_period)
            out.append(p.q_act)
        qs[h] = np.array(out)
    assert np.abs(qs[4e-4] - qs[2e-4]).max() < 1e-6


def test_energy_is_conserved_without_torque_or_friction(sp):
    robot = pkm_pin.load_robot("spider4", max_step=0.2e-3)
    plant = robot.plant
    plant.reset_actuated(robot.ik(np.array([0.1, 0.05, -0.8])),
                         robot.kin.inverse_jacobian(robot.ik(np.array([0.1, 0.05, -0.8])))
                         @ np.array([0.3, -0.2, 0.1]))
    e0 = plant.energy()
    kin_max, errs = 0.0, []
    for _ in range(300):  # 0.3 s of free fall of a 51 kg nacelle and 70 kg of arms
        plant.step(np.zeros(4), 1e-3)
        errs.append(plant.energy() - e0)
        kin_max = max(kin_max, robot.mechanism.energy(plant.q, plant.v)[0])
    assert kin_max > 10.0  # it really moves
    # Same bound and reasoning as the Delta's energy test (1e-5 of the peak kinetic energy).
    assert np.abs(errs).max() < 1e-5 * kin_max


def test_projection_removes_the_internal_torque_in_closed_loop(sp):
    """PIDFF on 0.3 s of scenario 2 with encoder noise: without eq. 52 the applied torque has an
    internal part that loads the rods; with it the internal part vanishes (up to round-off) and
    so does the prestress it caused."""
    robot = pkm_pin.load_robot("spider4", friction=setup_friction(sp.setup))
    tr = _short(robot, 2, 0.3)
    sensors = SensorModel.from_setup(sp.setup, noise_std=2e-5, seed=1)
    m = {}
    for proj in (False, True):
        run = pkm_pin.simulate(robot, controller_for(robot, "pidff"), tr, sensors=sensors,
                               project_redundancy=proj)
        assert run.complete and run.meta.redundancy_projection is proj
        m[proj] = run.metrics()
    # Measured: 29 N m of internal torque and 20 N RMS of rod prestress without eq. 52 (most of
    # it from the feedforward: the arms' gravity torques, per joint, are not in the range of A);
    # with it 3e-14 N m (round-off) and 2e-7 N (the KKT solve's mu = 1e-8 regularisation).
    assert m[False].internal_torque_rms > 10.0 and m[False].internal_rod_force_rms > 5.0
    assert m[True].internal_torque_rms < 1e-9
    assert m[True].internal_rod_force_rms < 1e-5


@pytest.mark.parametrize(
    ("file", "old", "new", "message"),
    [
        (".setup.toml", "Kp = 3500.0", "Kp = [3500.0, 3500.0, 3500.0]",
         r"gains\.pidff\.Kp.*\[3500\.0, 3500\.0, 3500\.0\].*one per actuated joint \(4\)"),
        (".setup.toml", "viscous = { value = [5.0, 5.0, 5.0, 5.0]",
         "viscous = { value = [5.0, 5.0, 5.0]", r"friction\.viscous.*list of 4 numbers"),
        (".setup.toml", 'joint_speed = { value = 19.79', 'joint_speed = { value = 0.0',
         r"limits\.joint_speed.*0\.0.*must be > 0"),
        (".toml", "torque_limit = { value = 3100.0", "torque_limit = { value = -3100.0",
         r"rear_arm\.torque_limit.*-3100\.0.*must be > 0"),
    ],
)
def test_bad_spider4_files_name_the_key_value_and_range(tmp_path, monkeypatch, file, old, new,
                                                        message):
    from helpers import copy_robot

    from pkm_pin.description.resources import ROBOT_PATH_ENV

    copy_robot("spider4", "sp4bad", tmp_path)
    p = tmp_path / f"sp4bad{file}"
    text = p.read_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    with pytest.raises(ParameterError, match=message) as err:
        pkm_pin.load_robot("sp4bad")
    assert f"sp4bad{file}" in str(err.value)


def test_program_outside_the_workspace_is_refused_before_simulation(sp):
    """Fig. 7 moved 1 m further out: refused at its first unreachable line, with the point and
    the leg that cannot reach it."""
    from pkm_pin.exceptions import GCodeError
    from pkm_pin.reference.gcode import MachineLimits, load_gcode, program_path

    with pytest.raises(GCodeError, match=r"spider4_fig7\.ngc:\d+:\d+: target outside the "
                       r"workspace at \(.*\) mm.*leg \d is out of reach"):
        load_gcode(program_path("spider4_fig7.ngc"), MachineLimits.from_setup(sp.setup),
                   robot=sp, origin=np.array([0.0, 0.0, -1.75]))
