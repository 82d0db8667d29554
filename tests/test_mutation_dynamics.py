"""Behaviour tests of pkm_pin.dynamics written against the survivors of a mutation run
(docs/mutation.md, issue 15): the closed-loop completion of velocities and accelerations against
finite differences of the analytic assembly, the orientation of a closure not mattering, a
mechanism without closures, the prestress argument and the friction checks."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import compliant_robot

import pkm_pin
from pkm_pin.description.sidefile import ClosureSpec
from pkm_pin.dynamics.mechanism import Mechanism
from pkm_pin.dynamics.plant import Friction, Plant
from pkm_pin.exceptions import ParameterError

X0 = np.array([0.02, -0.03, -0.45])
XD0 = np.array([0.5, -0.3, 0.2])      # plate velocity [m/s]
XDD0 = np.array([30.0, 10.0, -20.0])  # plate acceleration [m/s^2]


def _motion(robot):
    return robot.kin.joint_motion(X0, XD0, XDD0)


# --- Friction ----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["viscous", "coulomb"])
def test_negative_friction_is_named_with_its_value(name):
    kw = {"viscous": np.zeros(3), "coulomb": np.zeros(3), name: np.array([0.1, -0.2, 0.0])}
    with pytest.raises(ParameterError) as ei:
        Friction(**kw)
    assert str(ei.value) == f"parameter 'friction.{name}' = [0.1, -0.2, 0.0]: must be finite and >= 0"


def test_zero_friction_is_allowed_and_gives_no_torque():
    f = Friction(viscous=np.zeros(3), coulomb=np.zeros(3))
    np.testing.assert_array_equal(f.torque(np.array([1.0, -2.0, 3.0])), np.zeros(3))


@pytest.mark.parametrize("smoothing", [0.0, -0.05])
def test_non_positive_coulomb_smoothing_is_refused(smoothing):
    with pytest.raises(ParameterError) as ei:
        Friction(viscous=np.zeros(3), coulomb=np.zeros(3), smoothing=smoothing)
    assert str(ei.value) == f"parameter 'friction.smoothing' = {smoothing!r}: must be > 0 [rad/s]"


# --- Mechanism: closed-loop completion ---------------------------------------------------------

def test_completed_velocity_and_acceleration_match_finite_differences(delta):
    """Along q_act(t) = q + qd t + qdd t^2/2 the analytic assembly gives the tree path q_tree(t);
    its central differences are the tree velocity and acceleration that complete_velocity and
    complete_acceleration (here without a precomputed Jacobian) must return."""
    mech = delta.mechanism
    q, qd, qdd = _motion(delta)
    qt = delta.assemble_from_q(q)
    v = mech.complete_velocity(qt, qd)
    a = mech.complete_acceleration(qt, v, qdd)

    def path(t):
        return delta.assemble_from_q(q + qd * t + 0.5 * qdd * t * t)

    h = 1e-3
    v_fd = (path(h) - path(-h)) / (2 * h)
    a_fd = (path(h) - 2 * path(0.0) + path(-h)) / h**2
    # Central differences err by O(h^2): measured 2.6e-5 rad/s and 1.5e-3 rad/s^2 at h = 1 ms
    # (a up to 145 rad/s^2; the errors fall 11x for h / 3.3). Bounds 1.5x the measured values.
    assert np.abs(v_fd - v).max() < 4e-5
    assert np.abs(a_fd - a).max() < 2.2e-3


def test_inverse_dynamics_does_not_depend_on_the_closure_orientation(delta):
    """A closure constrains p1 = p2: swapping frame1 and frame2 is the same mechanism, so the
    same torques (the bias acceleration enters as aa - ab, antisymmetric in the swap)."""
    mech = delta.mechanism
    swapped = Mechanism(mech.model, [ClosureSpec(c.name, c.frame2, c.frame1, c.type)
                                     for c in mech.closures],
                        mech.actuated_names, mech.end_effector, source="<swapped>")
    q, qd, qdd = _motion(delta)
    qt = delta.assemble_from_q(q)
    tau = mech.inverse_dynamics(qt, qd, qdd)
    np.testing.assert_allclose(swapped.inverse_dynamics(qt, qd, qdd), tau, rtol=1e-9,
                               atol=1e-9 * np.abs(tau).max())
    np.testing.assert_allclose(swapped.closure_residual(qt), -mech.closure_residual(qt),
                               atol=1e-15)


def test_a_mechanism_without_closures_is_a_plain_tree(delta):
    mech = delta.mechanism
    tree = Mechanism(mech.model, [], mech.actuated_names)
    nv = mech.model.nv
    qt = delta.assemble(X0)
    v = np.linspace(-1.0, 1.0, nv)
    assert tree.closure_residual(qt).shape == (0,)
    assert tree.residual_norm(qt) == 0.0
    assert tree.closure_jacobian(qt).shape == (0, nv)
    assert tree.closure_bias(qt, v).shape == (0,)
    np.testing.assert_array_equal(tree.mobility_basis(qt), np.eye(nv))
    # Every joint is free: the completion keeps the actuated values and moves nothing else.
    vt = tree.complete_velocity(qt, np.array([1.0, 2.0, 3.0]))
    assert vt[mech.idx_v_act].tolist() == [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(Mechanism.null_space(np.zeros((0, nv))), np.eye(nv))
    np.testing.assert_array_equal(tree.project_position(qt + 0.01), qt + 0.01)  # nothing to close


@pytest.mark.parametrize("scale", [1e-12, 1.0, 1e12])
def test_null_space_is_scale_invariant(delta, scale):
    """null(c Jc) = null(Jc) for any c > 0: the rank cut-off is relative to sigma_max."""
    Jc = delta.mechanism.closure_jacobian(delta.assemble(X0))
    N = Mechanism.null_space(scale * Jc)
    assert N.shape == (delta.mechanism.model.nv, 3)  # 21 tree DOF - rank 18 = the 3 plate DOF
    np.testing.assert_allclose(Jc @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(N.T @ N, np.eye(3), atol=1e-12)


def test_null_space_cuts_singular_values_relative_to_the_largest():
    # sigma = (1, 1e-11, 0): with rcond 1e-10 the second one is numerically zero as well.
    J = np.diag([1.0, 1e-11, 0.0])
    N = Mechanism.null_space(J, rcond=1e-10)
    np.testing.assert_allclose(np.abs(N.T @ np.eye(3)[:, 1:]), np.eye(2), atol=1e-15)


# --- Plant.inverse_dynamics: the prestress argument --------------------------------------------

def test_prestress_of_the_wrong_size_is_refused_with_the_redundancy_degree(delta):
    q, qd, qdd = _motion(delta)
    with pytest.raises(ParameterError) as ei:
        delta.plant.inverse_dynamics(q, qd, qdd, internal=[1.5])
    assert str(ei.value) == ("parameter 'internal' = [1.5]: needs 0 prestress coordinates "
                             "(the degree of actuation redundancy)")


def test_scalar_prestress_of_a_one_redundant_robot_moves_nothing():
    """SPIDER4 (4 drives, 3 DOF): a scalar prestress adds lam * n with n the unit vector of the
    null space of A^T (A = dq/dX): |tau - tau_0| = |lam| and A^T (tau - tau_0) = 0 (no work on
    any plate motion)."""
    robot = pkm_pin.load_robot("spider4")
    X = 0.5 * (robot.setup.workspace_low + robot.setup.workspace_high)  # its nominal pose
    q, qd, qdd = robot.kin.joint_motion(X, np.zeros(3), np.zeros(3))
    tau0 = robot.plant.inverse_dynamics(q, qd, qdd)
    tau = robot.plant.inverse_dynamics(q, qd, qdd, internal=2.0)
    d = tau - tau0
    assert np.linalg.norm(d) == pytest.approx(2.0, rel=1e-9)
    A = robot.kin.inverse_jacobian(q)
    np.testing.assert_allclose(A.T @ d, np.zeros(3), atol=1e-9)


def test_tree_inverse_dynamics_of_a_finite_difference_motion_drives_that_motion(delta):
    """inverse_dynamics_tree (null-space basis computed inside) on the tree velocity and
    acceleration of the analytic path (central differences, h = 30 us) gives torques under
    which Pinocchio's constrained forward dynamics accelerates the drives by q_dd."""
    mech = delta.mechanism
    q, qd, qdd = _motion(delta)

    def path(t):
        return delta.assemble_from_q(q + qd * t + 0.5 * qdd * t * t)

    h = 3e-5
    qt = path(0.0)
    v = (path(h) - path(-h)) / (2 * h)
    a = (path(h) - 2 * qt + path(-h)) / h**2
    tau = mech.inverse_dynamics_tree(qt, v, a)
    acc = delta.plant.acceleration(qt, v, tau)[mech.idx_v_act]
    # The O(h^2) error of the differences: measured 3.2e-6 rad/s^2 on q_dd (3.4e-4 at h = 0.3
    # ms, 100x for h x 10; with the exact completion 5e-13). Bound 1.5x: 5e-6, against q_dd of
    # 18..145 rad/s^2.
    np.testing.assert_allclose(acc, qdd, rtol=0, atol=5e-6)


def test_plant_reset_defaults_to_t0_and_checks_the_closure(delta):
    plant = pkm_pin.load_robot("delta").plant  # a private plant: the fixture's is not touched
    qt = delta.assemble(X0)
    plant.reset(qt)
    assert plant.t == 0.0 and np.all(plant.v == 0.0)
    v = delta.mechanism.complete_velocity(qt, np.array([0.5, -1.0, 2.0]))
    plant.reset(qt, v, t=0.25)
    np.testing.assert_array_equal(plant.v, v)
    assert plant.t == 0.25
    opened = qt.copy()
    opened[0] += 1e-3  # one drive turned by 1 mrad alone: the loops open by 0.46 mm
    with pytest.raises(pkm_pin.exceptions.DivergenceError,
                       match=r"^simulation diverged at t = 0\.500000 s: initial state does not "
                             r"close the loops \(closure residual 4\.57\de-04 m\)") as ei:
        plant.reset(opened, t=0.5)
    e = ei.value  # the error carries the refused state, its time and its residual
    assert e.t == 0.5 and e.residual == pytest.approx(delta.mechanism.residual_norm(opened))
    np.testing.assert_array_equal(e.q, opened)
    np.testing.assert_array_equal(e.v, np.zeros(plant.model.nv))
    plant.reset(opened, check=False)  # refused only when asked to check
    np.testing.assert_array_equal(plant.q, opened)


def test_non_euclidean_tree_integrates_on_its_manifold():
    """A pendulum on a continuous joint (q = (cos, sin), nq = 2, nv = 1): pin.integrate keeps
    |q| = 1 and RK4 conserves the energy (no friction, no torque)."""
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRUBY(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(j, pin.Inertia(1.0, np.array([0.0, 0.0, -0.5]), 1e-3 * np.eye(3)),
                            pin.SE3.Identity())
    plant = Plant(Mechanism(model, [], ["hinge"]))
    assert not plant._euclidean
    plant.reset(np.array([np.cos(1.0), np.sin(1.0)]))
    e0 = plant.energy()
    for _ in range(200):
        plant.step(np.zeros(1), 1e-3)
    assert np.linalg.norm(plant.q) == pytest.approx(1.0, abs=1e-12)
    assert abs(plant.v[0]) > 1.0  # it swings (released at 1 rad from the bottom)
    # RK4 at 1 ms on a 1.4 s pendulum: energy error measured 1.6e-12 J (of 2.65 J); bound 1.5x.
    assert abs(plant.energy() - e0) < 2.5e-12


# --- Plant: settings and state checks ------------------------------------------------------------

def test_reset_of_the_wrong_size_names_both_shapes(delta):
    plant = pkm_pin.load_robot("delta").plant
    nq, nv = plant.model.nq, plant.model.nv
    with pytest.raises(ParameterError) as ei:
        plant.reset(np.zeros(nq), np.zeros(nv - 1))  # v alone wrong: refused as well
    assert str(ei.value) == (f"parameter 'state' = (({nq},), ({nv - 1},)): "
                             f"needs q of size {nq} and v of size {nv}")
    with pytest.raises(ParameterError, match=rf"'state' = \(\({nq + 1},\), \({nv},\)\)"):
        plant.reset(np.zeros(nq + 1))


@pytest.mark.parametrize("kw, message", [
    ({"residual_bound": 0.0}, "parameter 'residual_bound' = 0.0: must be > 0 [m]"),
    ({"max_step": 0.0}, "parameter 'max_step' = 0.0: must be a finite number > 0 [s]"),
    ({"max_step": np.inf}, "parameter 'max_step' = inf: must be a finite number > 0 [s]"),
    ({"prox_mu": 0.0}, "parameter 'prox_mu' = 0.0: must be > 0 (mu = 0 gives NaN with redundant "
                       "closure rows)"),
    ({"max_substeps": 0}, "parameter 'max_substeps' = 0: must be an integer >= 1"),
    ({"max_substeps": 2.0}, "parameter 'max_substeps' = 2.0: must be an integer >= 1"),
    ({"max_substeps": True}, "parameter 'max_substeps' = True: must be an integer >= 1"),
    ({"friction": Friction(viscous=np.zeros(2), coulomb=np.zeros(3))},
     "parameter 'friction.viscous' = [0.0, 0.0]: needs 1 value or one per actuated joint (3)"),
    ({"friction": Friction(viscous=np.zeros(3), coulomb=np.zeros(4))},
     "parameter 'friction.coulomb' = [0.0, 0.0, 0.0, 0.0]: needs 1 value or one per actuated "
     "joint (3)"),
])
def test_plant_settings_out_of_range_are_named(delta, kw, message):
    with pytest.raises(ParameterError) as ei:
        Plant(delta.mechanism, **kw)
    assert str(ei.value) == message


def test_plant_accepts_the_smallest_valid_settings(delta):
    plant = Plant(delta.mechanism, max_substeps=1, residual_bound=1e-300, prox_mu=1e-300,
                  friction=Friction(viscous=np.array([0.1]), coulomb=np.zeros(3)))
    assert plant.max_substeps == 1
    # One scalar coefficient serves every drive.
    np.testing.assert_allclose(plant.joint_torque(np.ones(plant.model.nv), np.zeros(3))
                               [delta.mechanism.idx_v_act], -0.1)


def test_the_plant_names_its_integrator(delta):
    # The run's metadata reports it (sim.closed_loop): the name given, not the default.
    assert Plant(delta.mechanism, integrator="rk2").integrator == "rk2"


def test_unknown_integrator_lists_the_known_ones(delta):
    with pytest.raises(KeyError, match=r"unknown integrator 'rk3'.*'rk2'.*'rk4'"):
        Plant(delta.mechanism, integrator="rk3")


def test_plant_passes_its_solver_settings_to_pinocchio(delta):
    plant = Plant(delta.mechanism, baumgarte=(123.0, 4.5), prox_mu=2e-7, prox_iter=7)
    assert len(plant.cmodels) == len(delta.mechanism.closures) == len(plant.cdatas)
    for cm in plant.cmodels:
        assert (cm.m_baumgarte_parameters.Kp, cm.m_baumgarte_parameters.Kd) == (123.0, 4.5)
    assert (plant.prox.mu, plant.prox.max_iter, plant.prox.absolute_accuracy) == (2e-7, 7, 1e-14)
    # A fresh plant sits at the neutral configuration, at rest, at t = 0, with no report yet.
    assert plant.t == 0.0 and plant.last_report is None
    np.testing.assert_array_equal(plant.v, np.zeros(plant.model.nv))
    assert plant._euclidean  # every joint of the Delta's tree is a 1-DOF joint


# --- Mechanism: the closure declarations are checked against the tree ---------------------------

def _closures(delta):
    return list(delta.mechanism.closures)


def test_closure_naming_a_missing_frame(delta):
    mech = delta.mechanism
    bad = _closures(delta)
    bad[2] = ClosureSpec(bad[2].name, bad[2].frame1, "plate_att1_9", "point")
    with pytest.raises(pkm_pin.exceptions.ClosureFileError) as ei:
        Mechanism(mech.model, bad, mech.actuated_names, source="x.closures.toml")
    assert str(ei.value).startswith(
        f"closure file x.closures.toml: closure '{bad[2].name}' names frame 'plate_att1_9', "
        "which the model does not have; did you mean 'plate_att1_1'")


def test_actuated_joint_that_is_not_in_the_tree(delta):
    mech = delta.mechanism
    with pytest.raises(pkm_pin.exceptions.ClosureFileError) as ei:  # no source: the placeholder
        Mechanism(mech.model, _closures(delta), ["leg0_motr", "leg1_motor", "leg2_motor"])
    assert str(ei.value).startswith("closure file <closures>: actuated joint 'leg0_motr' "
                                    "is not a joint of the model; did you mean 'leg0_motor'")


def test_only_one_dof_joints_can_be_actuated():
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(pkm_pin.exceptions.ClosureFileError) as ei:
        Mechanism(model, [], ["ball"], source="x.closures.toml")
    assert str(ei.value) == ("closure file x.closures.toml: actuated joint 'ball' has 3 DOF; "
                             "only 1-DOF joints can be actuated")


def test_end_effector_that_is_not_a_frame(delta):
    mech = delta.mechanism
    with pytest.raises(pkm_pin.exceptions.ClosureFileError) as ei:
        Mechanism(mech.model, _closures(delta), mech.actuated_names, end_effector="platee",
                  source="x.closures.toml")
    assert str(ei.value).startswith("closure file x.closures.toml: end_effector 'platee' is not "
                                    "a frame of the model; did you mean 'plate'")


def test_mechanism_indices_and_actuation_selection(delta):
    mech = delta.mechanism
    model = mech.model
    names = list(model.names)
    for k, name in enumerate(mech.actuated_names):
        jid = names.index(name)
        assert mech.idx_v_act[k] == model.joints[jid].idx_v
        assert mech.idx_q_act[k] == model.joints[jid].idx_q
    assert mech.n_act == 3 and mech.n_rows == 3 * len(mech.closures) == 18
    # S maps drive torques into the tree: column k is the unit vector of drive k's dof.
    S = np.zeros((model.nv, 3))
    S[mech.idx_v_act, [0, 1, 2]] = 1.0
    np.testing.assert_array_equal(mech.S, S)
    assert model.frames[mech.ee_frame].name == mech.end_effector
    assert Mechanism(model, mech.closures, mech.actuated_names).ee_frame is None
    # Where the closures came from, kept for the messages of the tree layout.
    assert Mechanism(model, mech.closures, mech.actuated_names, source="s.toml").source == "s.toml"


def test_reset_actuated_sets_the_drive_velocity_and_time(delta):
    plant = pkm_pin.load_robot("delta").plant
    q = delta.ik(X0)
    qd = np.array([0.5, -1.0, 2.0])
    plant.reset_actuated(q, qd, t=0.3)
    assert plant.t == 0.3
    np.testing.assert_allclose(plant.q_act, q, atol=1e-15)
    np.testing.assert_allclose(plant.qd_act, qd, atol=1e-15)
    Jc = delta.mechanism.closure_jacobian(plant.q)
    np.testing.assert_allclose(Jc @ plant.v, 0.0, atol=1e-12)  # the tree velocity closes the loops
    plant.reset_actuated(q)
    assert plant.t == 0.0 and np.all(plant.v == 0.0)


def test_a_step_of_max_step_is_one_classic_rk4_step(delta):
    """dt = max_step: one RK4 step (no substeps) on the constrained dynamics, written out here;
    two half steps would differ by 2e-10 rad/s (measured), the bound is 1e-13."""
    plant = Plant(delta.mechanism, assemble=delta.layout.from_q, projection_threshold=1.0,
                  residual_bound=1.0)  # no projection: the raw integrator result
    plant.reset_actuated(delta.ik(X0), np.array([2.0, -1.0, 1.5]))
    q, v = plant.q.copy(), plant.v.copy()
    tau, h = np.array([5.0, -3.0, 2.0]), 1e-3

    def acc(q_, v_):
        return plant.acceleration(q_, v_, tau)

    a1 = acc(q, v)
    v2, q2 = v + 0.5 * h * a1, q + 0.5 * h * v
    a2 = acc(q2, v2)
    v3, q3 = v + 0.5 * h * a2, q + 0.5 * h * v2
    a3 = acc(q3, v3)
    v4, q4 = v + h * a3, q + h * v3
    a4 = acc(q4, v4)
    rep = plant.step(tau, h)
    np.testing.assert_allclose(plant.q, q + h / 6 * (v + 2 * v2 + 2 * v3 + v4), rtol=0, atol=1e-13)
    np.testing.assert_allclose(plant.v, v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4), rtol=0, atol=1e-13)
    assert rep.t == h and not rep.projected and rep.residual == rep.drift


def test_substep_cap_is_inclusive_and_its_message_says_what_to_do(delta):
    plant = Plant(delta.mechanism, assemble=delta.layout.from_q, max_substeps=2)
    plant.reset_actuated(delta.ik(X0))
    plant.step(np.zeros(3), 2e-3)  # exactly 2 substeps: allowed
    with pytest.raises(ParameterError) as ei:
        plant.step(np.zeros(3), 3e-3)
    assert str(ei.value) == ("parameter 'dt' = 0.003: needs 3 substeps of at most 0.001 s but "
                             "the cap is max_substeps = 2: step in shorter calls")
    with pytest.raises(ParameterError) as ei:
        plant.step(np.zeros(2), 1e-3)
    assert str(ei.value) == "parameter 'tau_act' = [0.0, 0.0]: needs 3 torques [N m]"


def test_drift_above_the_bound_raises_with_the_state_reached(delta):
    plant = Plant(delta.mechanism, assemble=delta.layout.from_q, residual_bound=1e-14)
    plant.reset_actuated(delta.ik(X0), np.array([2.0, -1.0, 1.5]))
    with pytest.raises(pkm_pin.exceptions.DivergenceError) as ei:
        plant.step(np.array([5.0, -3.0, 2.0]), 1e-3)  # RK4 drifts by ~2e-12 m in one step
    e = ei.value
    assert "closure drift above its bound 1e-14 m" in str(e)
    assert e.t == pytest.approx(1e-3) and e.residual > 1e-14
    assert e.q.shape == (plant.model.nq,) and e.v.shape == (plant.model.nv,)
    assert np.all(np.isfinite(e.v)) and np.abs(e.v).max() > 1.0  # the moving state, not zeros
    assert plant.t == 0.0  # the plant keeps its last accepted state


def test_projection_after_a_drifting_step_is_reported(delta):
    """With a threshold below the drift, the step projects: the report keeps the raw drift and
    gives the residual after the projection (Gauss-Newton to 1e-13 m)."""
    plant = Plant(delta.mechanism, assemble=delta.layout.from_q, projection_threshold=1e-13)
    plant.reset_actuated(delta.ik(X0), np.array([2.0, -1.0, 1.5]))
    rep = plant.step(np.array([5.0, -3.0, 2.0]), 1e-3)  # RK4 drift ~2e-12 m
    assert rep.projected and rep.drift > 1e-13 and rep.residual < 1e-13
    assert rep.residual == pytest.approx(delta.mechanism.residual_norm(plant.q), abs=1e-16)
    Jc = delta.mechanism.closure_jacobian(plant.q)
    np.testing.assert_allclose(Jc @ plant.v, 0.0, atol=1e-10)  # velocity projected as well
    assert plant.last_report is rep


def test_plant_without_assembly_function_closes_the_loops_by_gauss_newton(delta):
    """Plant(assemble=None): from its current configuration, the actuated joints set and held,
    the passive ones moved until every loop closes (<= 1e-13 m)."""
    fresh = Plant(delta.mechanism)  # starts from the neutral configuration
    np.testing.assert_allclose(fresh.assemble(delta.ik(X0)), delta.assemble(X0), atol=1e-9)
    plant = Plant(delta.mechanism)
    plant.reset(delta.assemble(X0))
    q_act = delta.ik(X0 + np.array([0.01, 0.0, -0.005]))
    qt = plant.assemble(q_act)
    np.testing.assert_array_equal(qt[delta.mechanism.idx_q_act], q_act)
    assert delta.mechanism.residual_norm(qt) < 1e-13
    np.testing.assert_allclose(qt, delta.assemble_from_q(q_act), atol=1e-9)  # the same pose
    # project_position's own default target is 1e-13 m as well.
    opened = qt.copy()
    opened[0] += 1e-3
    assert delta.mechanism.residual_norm(delta.mechanism.project_position(opened)) < 1e-13


def test_projection_that_does_not_converge_says_so(delta):
    mech = delta.mechanism
    opened = delta.assemble(X0)
    opened[0] += 0.05  # drive 0 turned by 50 mrad alone: the loops open by 23 mm
    with pytest.raises(pkm_pin.exceptions.KinematicsError,
                       match=r"^loop closure does not converge: residual \d\.\d{3}e-\d\d m after "
                             r"1 iterations$") as ei:
        mech.project_position(opened, max_iter=1)  # one Gauss-Newton step: not yet closed
    res = float(str(ei.value).split("residual ")[1].split(" m")[0])
    assert 1e-12 < res < 1e-3  # quadratic convergence: far below the 23 mm, far above the tol
    assert mech.residual_norm(mech.project_position(opened)) < 1e-13  # 20 iterations close it


# -- the compliant plant (springs on the arms' hinges) -----------------------------------------

def test_spring_energy_is_half_k_theta_squared_and_in_the_plants_energy():
    robot = compliant_robot()
    plant, sp = robot.plant, robot.plant.springs
    q = plant.static_equilibrium(robot.ik(np.array([0.0, 0.0, -0.45])))
    theta = q[sp.idx_q]
    assert np.all(theta != 0)  # the arms sag
    assert sp.energy(q) == pytest.approx(0.5 * np.sum(sp.stiffness * theta**2), rel=1e-14)
    plant.reset(q)
    kinetic, potential = robot.mechanism.energy(plant.q, plant.v)
    assert plant.energy() == pytest.approx(kinetic + potential + sp.energy(q), rel=1e-14)


def test_a_compliant_plant_starts_with_its_hinges_still():
    robot = compliant_robot()
    qa = robot.ik(np.array([0.0, 0.0, -0.45]))
    robot.plant.reset_actuated(qa, np.array([0.5, -0.2, 0.1]), t=0.25)
    assert robot.plant.t == 0.25  # the clock starts where asked
    np.testing.assert_array_equal(robot.plant.v[robot.plant.springs.idx_v], 0.0)
    np.testing.assert_allclose(robot.plant.qd_act, [0.5, -0.2, 0.1], atol=1e-12)


def test_compliance_only_methods_and_their_messages():
    rigid = pkm_pin.load_robot("delta")
    with pytest.raises(ParameterError) as err:
        rigid.plant.static_equilibrium(rigid.ik(np.array([0.0, 0.0, -0.45])))
    assert (err.value.key, err.value.value, err.value.allowed) == (
        "springs", None, "a static equilibrium needs springs")
    flex = compliant_robot()
    with pytest.raises(ParameterError) as err:
        flex.plant.inverse_dynamics(np.full(3, 0.5), np.zeros(3), np.zeros(3))
    assert (err.value.key, err.value.value) == ("plant", "compliant")
    assert err.value.allowed.startswith("a compliant plant has no inverse dynamics")


@pytest.mark.parametrize("name, bad", [("stiffness", [1.0, -1.0]), ("damping", [1.0, np.nan]),
                                        ("stiffness", [1.0])])
def test_springs_refuse_negative_non_finite_or_missing_values_naming_them(name, bad):
    from pkm_pin.dynamics.plant import Springs

    good = {"stiffness": [1.0, 2.0], "damping": [0.0, 0.1]}
    with pytest.raises(ParameterError) as err:
        Springs([3, 4], [3, 4], **{**good, name: bad})
    assert str(err.value) == (f"parameter 'springs.{name}' = {np.asarray(bad).tolist()}: "
                              "must be finite, >= 0, one per joint")


def test_static_equilibrium_that_does_not_converge_gives_its_residual():
    """Newton from the rigid assembly: the force residual after one step is 1.0e-5 N m, after
    two 1.8e-10 (quadratic), under the 1e-10 tolerance after three (measured). With max_iter=1
    the error gives the residual where it stopped, after that step (asserted below 1.5x the
    measured 1.0e-5 and above the tolerance); with 3 it converges."""
    import re

    from pkm_pin.exceptions import KinematicsError

    robot = compliant_robot()
    qa = robot.ik(np.array([0.0, 0.0, -0.45]))
    with pytest.raises(KinematicsError) as err:
        robot.plant.static_equilibrium(qa, max_iter=1)
    m = re.fullmatch(r"static equilibrium of the compliant structure does not converge in 1 "
                     r"Newton steps \(force residual (\d\.\d{3}e[-+]\d\d) N m\)", str(err.value))
    assert m is not None, str(err.value)
    assert 1e-10 < float(m.group(1)) < 1.5e-5
    robot.plant.static_equilibrium(qa, max_iter=np.int64(3))  # numpy integers are integers


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, np.int64(0)])
def test_static_equilibrium_needs_at_least_one_iteration(bad):
    """max_iter=0 used to end in an UnboundLocalError (the residual was never computed)."""
    robot = compliant_robot()
    with pytest.raises(ParameterError) as err:
        robot.plant.static_equilibrium(robot.ik(np.array([0.0, 0.0, -0.45])), max_iter=bad)
    assert (err.value.key, err.value.value, err.value.allowed) == (
        "max_iter", bad, "must be an integer >= 1")


def test_static_equilibrium_is_a_stationary_point_of_the_potential_energy():
    """Independent of the generalised forces it is solved with: in the structure's coordinates y
    (motors held), the gravity plus spring energy has zero slope at the equilibrium. Central
    differences at 1e-6: measured at most 2.2e-10 N m, one unit of round-off of the energies
    (~1 J) over 2e-6; asserted 1e-9 (a few such units: the bound is round-off, not a regression
    figure), against spring torques of ~0.4 N m and the hinges' own gravity torques of ~0.05 N m
    that a force dropped from the balance would leave. And a minimum (a stable structure): the
    finite-difference Hessian is positive definite (eigenvalues 361 to 3148 N m/rad, measured;
    round-off at h = 1e-4 is ~1e-8)."""
    robot = compliant_robot()
    plant = robot.plant
    q = plant.static_equilibrium(robot.ik(np.array([0.0, 0.0, -0.45])))
    W = plant.flex_basis(q)
    n = W.shape[1]

    def energy(y):
        qy = robot.mechanism.project_position(plant._integrate(q, W @ y), tol=1e-14,
                                              fixed=plant._iv)
        return robot.mechanism.energy(qy, np.zeros(robot.mechanism.model.nv))[1] + \
            plant.springs.energy(qy)

    E = np.eye(n) * 1e-6
    slopes = [(energy(e) - energy(-e)) / 2e-6 for e in E]
    assert np.max(np.abs(slopes)) < 1e-9
    E = np.eye(n) * 1e-4
    H = np.array([[(energy(E[i] + E[j]) - energy(E[i] - E[j]) - energy(E[j] - E[i])
                    + energy(-E[i] - E[j])) / (4e-8) for j in range(n)] for i in range(n)])
    assert np.linalg.eigvalsh(0.5 * (H + H.T)).min() > 0.0


def test_rigid_plant_energy_is_kinetic_plus_potential(delta):
    """The total energy of a rigid plant (no springs) is ½ vᵀ M v + the potential, nothing
    added: energy tests elsewhere use differences, which a constant offset would pass."""
    plant = delta.plant
    plant.reset_actuated(delta.ik(np.array([0.02, -0.01, -0.45])), np.array([0.3, -0.2, 0.1]))
    M = delta.mechanism.mass_matrix(plant.q)
    potential = delta.mechanism.energy(plant.q, np.zeros(delta.mechanism.model.nv))[1]
    assert plant.energy() == pytest.approx(0.5 * plant.v @ M @ plant.v + potential, rel=1e-14)


# -- session 7: the survivors of a fresh seed-7 sample of dynamics --------------------------------

def test_angle_errors_take_each_6d_closures_own_rows():
    # Mechanism._angle_errors: per closure, the norm of the orientation rows (the last 3 of its
    # 6) of the stacked residual. digit_like_2legs_6D has six 6d closures: with r = 0, 1, ..., 35
    # closure k's orientation rows are 6k + 3 .. 6k + 5.
    from pathlib import Path

    from pkm_pin.robot import load_closed_loop

    urdf = Path(__file__).resolve().parent.parent / "urdf" / "collection" / "gepetto"
    mech = load_closed_loop(urdf / "digit_like_2legs_6D" / "robot.urdf").mechanism
    assert tuple(mech.closure_rows) == (6,) * 6
    r = np.arange(36.0)
    want = [np.sqrt(sum(float(6 * k + j) ** 2 for j in (3, 4, 5))) for k in range(6)]
    np.testing.assert_allclose(mech._angle_errors(r), want, rtol=1e-15)


def test_project_position_with_an_empty_fixed_list_moves_every_joint(delta):
    # fixed: the indices of v that must not move; an empty list fixes none, as None does.
    mech = delta.mechanism
    q = delta.plant.q.copy()
    q[mech.idx_q_act] += 0.01  # open the loops a little
    np.testing.assert_array_equal(mech.project_position(q, fixed=[]),
                                  mech.project_position(q, fixed=None))


def test_reset_actuated_names_the_joint_angles_it_needs(delta):
    with pytest.raises(ParameterError) as err:
        delta.plant.reset_actuated(np.zeros(2))
    assert str(err.value) == ("parameter 'q_act' = [0.0, 0.0]: needs 3 finite real joint angles "
                              "[rad] of magnitude at most 1000")


def test_reset_names_the_tree_coordinates_it_needs(delta):
    # The Delta's tree has 21 coordinates; a NaN among them is refused naming what q holds.
    q = delta.plant.q.copy()
    q[0] = np.nan
    with pytest.raises(ParameterError) as err:
        delta.plant.reset(q)
    assert err.value.key == "q"
    assert err.value.allowed == ("needs 21 finite real tree coordinates [rad, m] of magnitude "
                                 "at most 1000")
