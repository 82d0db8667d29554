"""Behaviour tests of pkm_pin.models written against the survivors of a mutation run
(docs/mutation.md, issue 15). The batched kinematics and model (``*_many``) are specified as the
scalar method applied to each row, which the scalar tests check against finite differences and
physics; here each batched form is checked row by row on random poses of a 3- and a 4-leg
robot, and on a failure it must name the first failing sample."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import random_workspace_points
from helpers import al_arm

import pkm_pin
from pkm_pin.exceptions import KinematicsError, SingularityError, UnreachableError

N = 12

#: Delta angles [rad] where the three virtual sphere centres are collinear: (C2 - C1) x (C3 - C1)
#: = 0 solved by least squares (residual 5e-17 m²).
COLLINEAR_Q = np.array([2.812130642943571, -0.49806678948644856, 1.0711099506929413])


@pytest.fixture(scope="module")
def spider4():
    return pkm_pin.load_robot("spider4")


@pytest.fixture(params=["delta", "spider4"])
def robot(request, delta, spider4):
    return delta if request.param == "delta" else spider4


def _samples(robot, rng):
    X = random_workspace_points(rng, N, robot.name)
    Xd = rng.normal(size=(N, 3))
    Xdd = 50.0 * rng.normal(size=(N, 3))
    return X, Xd, Xdd


# Round-off: the batched and scalar forms evaluate the same closed forms in another order
# (einsum, batched SVD); measured differences <= 4e-15 rad, 3e-16 m and 4e-12 N m. The bounds
# are relative 1e-12 (atol 1e-12 on values of order 1): far below any modelling change.
def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_ik_many_is_ik_of_each_row(robot, rng):
    X, _, _ = _samples(robot, rng)
    _close(robot.kin.ik_many(X), np.array([robot.kin.ik(x) for x in X]))


def test_fk_many_is_fk_of_each_row(robot, rng):
    X, _, _ = _samples(robot, rng)
    q = np.array([robot.kin.ik(x) for x in X])
    Xf = robot.kin.fk_many(q)
    _close(Xf, np.array([robot.kin.fk(qk) for qk in q]))
    _close(Xf, X)  # and it inverts the IK


def test_joint_motion_many_is_joint_motion_of_each_row(robot, rng):
    X, Xd, Xdd = _samples(robot, rng)
    got = robot.kin.joint_motion_many(X, Xd, Xdd)
    want = [robot.kin.joint_motion(*row) for row in zip(X, Xd, Xdd, strict=True)]
    for k in range(3):
        _close(got[k], np.array([w[k] for w in want]))


def test_jacobian_and_jdot_many_are_those_of_each_row(robot, rng):
    X, Xd, _ = _samples(robot, rng)
    q = robot.kin.ik_many(X)
    qd = np.array([robot.kin.inverse_jacobian(qk, x) @ v for qk, x, v in zip(q, X, Xd,
                                                                              strict=True)])
    J, Jd = robot.kin.jacobian_and_jdot_many(q, qd, X)
    for k in range(N):
        Jk, Jdk = robot.kin.jacobian_and_jdot(q[k], qd[k], X[k])
        _close(J[k], Jk)
        _close(Jd[k], Jdk)


def test_singularity_measures_many_are_those_of_each_row(robot, rng):
    X, _, _ = _samples(robot, rng)
    q = robot.kin.ik_many(X)
    par, ser = robot.kin.singularity_measures_many(q, X)
    for k in range(N):
        m = robot.kin.singularity_measures(q[k], X[k])
        _close([par[k], ser[k]], [m.parallel, m.serial])
        assert 0.0 < par[k] <= 1.0 and 0.0 < ser[k] <= 1.0


def test_inverse_dynamics_many_is_eq51_of_each_row(robot, rng):
    X, Xd, Xdd = _samples(robot, rng)
    q, qd, qdd = robot.kin.joint_motion_many(X, Xd, Xdd)
    model = robot.simplified
    tau = model.inverse_dynamics_many(q, qd, qdd)
    for k in range(N):
        M, C, G = model.M_C_G(q[k], qd[k])
        _close(tau[k], M @ qdd[k] + C @ qd[k] + G)  # eq. 51 written out
    _close(model.inverse_dynamics_many(q, qd, qdd, X), tau)  # with X given: the same


# --- on a failure, the batched form names the first failing sample ---------------------------

def _with_bad_row(X, bad, k=3):
    X = np.array(X, dtype=float)
    X[k] = bad
    X[k + 2] = bad + 0.01  # a later failing row must not be the one reported
    return X


def test_ik_many_reports_the_first_unreachable_row(delta, rng):
    X, _, _ = _samples(delta, rng)
    far = np.array([0.0, 0.0, -1.5])  # 1.5 m below the base: beyond every leg
    with pytest.raises(UnreachableError) as ei:
        delta.kin.ik_many(_with_bad_row(X, far))
    np.testing.assert_array_equal(ei.value.X, far)


@pytest.mark.parametrize("bad, message", [
    (np.nan, r"^X = array\(\[ *0\. *, *nan, *-0\.45\]\): needs 3 finite coordinates"),
    (2e6, r"^X = \[0\.0, 2000000\.0, -0\.45\] m is unreachable: beyond 1e\+06 m$")])
def test_ik_many_reports_the_first_non_finite_or_huge_row(delta, rng, bad, message):
    X, _, _ = _samples(delta, rng)
    row = np.array([0.0, bad, -0.45])
    with pytest.raises(KinematicsError, match=message):
        delta.kin.ik_many(_with_bad_row(X, row))


def test_ik_many_reports_a_serial_singular_row(delta, rng):
    """Leg 0 stretched (forearm in line with its arm) in row 3: the batch raises the scalar
    error for it (a singularity of leg 0, or a reach failure by round-off), no angle."""
    kin = delta.kin
    q0 = 0.6
    arm_dir = np.cos(q0) * kin.u[0] - np.sin(q0) * kin.ez
    X_sing = kin.elbows(np.array([q0, 0.0, 0.0]))[0] + kin.l * arm_dir - kin.r * kin.u[0]
    X, _, _ = _samples(delta, rng)
    X[3] = X_sing
    with pytest.raises(KinematicsError, match="leg 0") as ei:
        kin.ik_many(X)
    if isinstance(ei.value, UnreachableError):
        assert ei.value.excess < 1e-12
        np.testing.assert_array_equal(ei.value.X, X_sing)
    else:
        assert isinstance(ei.value, SingularityError) and ei.value.measure < 1e-6


def test_fk_many_reports_the_first_non_finite_row(delta, rng):
    X, _, _ = _samples(delta, rng)
    q = delta.kin.ik_many(X)
    q[4] = [0.1, np.inf, 0.2]
    q[6] = [np.nan, 0.0, 0.0]
    with pytest.raises(KinematicsError, match=r"q = array\(\[0\.1, +inf, 0\.2\]\)"):
        delta.kin.fk_many(q)


def test_fk_many_reports_the_first_row_without_assembly(delta, rng):
    X, _, _ = _samples(delta, rng)
    q = delta.kin.ik_many(X)
    q[2] = [0.0, 0.0, np.pi]  # arm 2 folded inward: its elbow is too far from the others
    q[4] = [0.0, np.pi, 0.0]
    with pytest.raises(KinematicsError, match=r"q = \[0\.0, 0\.0, 3\.14159\d*\] rad: no assembly"):
        delta.kin.fk_many(q)


def test_fk_many_of_four_legs_reports_the_first_inconsistent_row(spider4, rng):
    X, _, _ = _samples(spider4, rng)
    q = spider4.kin.ik_many(X)
    q[5, 3] += 1e-3  # the redundant leg 1 mrad off: the loops cannot all close
    with pytest.raises(KinematicsError, match="inconsistent for 4 legs") as ei:
        spider4.kin.fk_many(q)
    assert str(q[5, 0])[:8] in str(ei.value)
    # With a loose tolerance the inconsistent row is the least-squares plate position: that of
    # the scalar Gauss-Newton to round-off, not the closed form of the first three legs.
    X_ls = spider4.kin.fk_many(q, tol=1e-2)
    _close(X_ls, np.array([spider4.kin.fk(qk, tol=1e-2) for qk in q]))
    assert np.linalg.norm(X_ls[5] - X[5]) > 1e-6  # the 1 mrad moves it


def test_batched_context_reports_the_first_singular_row(delta, rng):
    X, _, _ = _samples(delta, rng)
    q = delta.kin.ik_many(X)
    # Rods all horizontal (coplanar s_i): A loses rank, a parallel singularity; rows 7 and 9.
    for k, angle in ((7, 0.4), (9, 0.5)):
        q[k] = angle
        X[k] = [0.0, 0.0, delta.kin.elbows(q[k])[0][2]]
    with pytest.raises(SingularityError, match=r"parallel.*q = \[0\.4, 0\.4, 0\.4\]"):
        delta.kin.jacobian_and_jdot_many(q, np.zeros_like(q), X)


# --- messages and bounds of the scalar forms -----------------------------------------------------

def test_unreachable_far_names_the_nearest_elbow_point(delta):
    kin = delta.kin
    with pytest.raises(UnreachableError) as ei:
        kin.ik(np.array([0.0, 0.0, -0.80]))
    e = ei.value
    dmin = kin.l + e.excess  # the nearest elbow point is the forearm plus the excess away
    assert str(e) == (f"X = [ 0.   0.  -0.8] m is unreachable: leg 0 is out of reach by "
                      f"{e.excess * 1e3:.3f} mm (attachment {dmin:.6f} m from the nearest elbow "
                      f"point, forearm {kin.l} m)")


def test_unreachable_near_names_the_farthest_elbow_point(delta):
    kin = delta.kin
    X = (kin.R - kin.r) * kin.u[0]  # attachment of leg 0 on its motor axis: every elbow point
    with pytest.raises(UnreachableError) as ei:  # is L < l away
        kin.ik(X)
    e = ei.value
    assert e.leg == 0 and e.excess == pytest.approx(kin.l - kin.L, abs=1e-12)
    assert f"(attachment {kin.L:.6f} m from the farthest elbow point, forearm {kin.l} m)" in str(e)


def test_bad_coordinates_and_angles_are_named(delta):
    kin = delta.kin
    with pytest.raises(KinematicsError,
                       match=r"^X = array\(\[ *0\. *, *nan, *-0\.4\]\): needs 3 finite coordinates \[m\]$"):
        kin.ik([0.0, np.nan, -0.4])
    with pytest.raises(KinematicsError) as ei:
        kin.ik([2e6, 0.0, 0.0])
    assert str(ei.value) == "X = [2000000.0, 0.0, 0.0] m is unreachable: beyond 1e+06 m"
    kin.ik(np.array([0.0, 0.0, -0.45]))  # and 1e6 m itself is only refused by the reach
    with pytest.raises(UnreachableError):
        kin.ik([1e6, 0.0, 0.0])
    with pytest.raises(KinematicsError) as ei:
        kin.fk([0.1, 0.2])
    assert str(ei.value) == "q = array([0.1, 0.2]): needs 3 finite joint angles [rad]"


def test_simplified_model_bounds_and_messages(delta):
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.simplified import SimplifiedModel
    p = delta.params
    with pytest.raises(ParameterError) as ei:
        SimplifiedModel(p, delta.kin, split=1.5)
    assert str(ei.value) == "parameter 'split' = 1.5: must be in [0, 1] (fraction at the elbow)"
    with pytest.raises(ParameterError) as ei:
        SimplifiedModel(p, delta.kin, split=-0.1)
    assert "'split' = -0.1" in str(ei.value)
    with pytest.raises(ParameterError) as ei:
        SimplifiedModel(p, delta.kin, payload=-1.0)
    assert str(ei.value) == "parameter 'payload' = -1.0: must be >= 0 [kg]"
    for split in (0.0, 1.0):  # both ends of [0, 1] are valid models
        m = SimplifiedModel(p, delta.kin, split=split, payload=0.0)
        # eq. 42 and eq. 48 written out
        assert m.m_tp == pytest.approx(p.plate_mass + p.n_legs * (1.0 - split) * p.forearm_mass)
        assert m.I_arm == pytest.approx(p.actuator_inertia + p.arm_inertia_axis
                                        + split * p.forearm_mass * p.arm_length**2)


def test_build_tree_refuses_unknown_forearm_and_negative_payload(delta_params):
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.tree import build_tree
    with pytest.raises(ParameterError) as ei:
        build_tree(delta_params, forearm="rigid")
    assert str(ei.value) == "parameter 'forearm' = 'rigid': allowed: ['distributed', 'lumped']"
    with pytest.raises(ParameterError) as ei:
        build_tree(delta_params, payload=-0.1)
    assert str(ei.value) == "parameter 'payload' = -0.1: must be >= 0 [kg]"


def _s_rows(kin, q, X):
    return X + kin.r * kin.u - kin.elbows(q)  # s_i = X + r u_i - E_i(q_i)


def test_parallel_singularity_error_gives_the_measure(delta):
    kin = delta.kin
    q = np.full(3, 0.4)
    # Rods 2e-7 m off the horizontal plane: A nearly of rank 2 (measure ~5e-7 < 1e-6).
    X = np.array([0.0, 0.0, kin.elbows(q)[0][2] - 2e-7])
    with pytest.raises(SingularityError) as ei:
        kin.jacobian(q, X)
    e = ei.value
    sv = np.linalg.svd(_s_rows(kin, q, X), compute_uv=False)
    assert e.measure == pytest.approx(sv[-1] / sv[0], rel=1e-6) and 1e-7 < e.measure < 1e-6
    assert str(e) == (f"Jacobian (parallel singularity) is singular at q = [0.4, 0.4, 0.4] rad: "
                      f"conditioning measure {e.measure:.3e} beyond the bound 1.000e-06")


def test_near_parallel_singularity_is_still_served(delta):
    """sigma_min/sigma_max of A = 3e-6 (rods 1.3e-6 m off the horizontal plane): above the bound
    1e-6, so J is returned; its measure is the ratio written out."""
    kin = delta.kin
    q = np.full(3, 0.4)
    X = np.array([0.0, 0.0, kin.elbows(q)[0][2] - 1.3e-6])
    sv = np.linalg.svd(_s_rows(kin, q, X), compute_uv=False)
    assert 1.5e-6 < sv[-1] / sv[0] < 1e-5
    kin.jacobian(q, X)
    assert kin.singularity_measures(q, X).parallel == pytest.approx(sv[-1] / sv[0], rel=1e-9)


def _near_serial(kin, delta_angle):
    """q = (0.6, 0, 0) and X with leg 0's forearm at delta_angle [rad] from its arm's line:
    B_0 = s_0 . E_0' = L l sin(delta_angle), so the serial measure is sin(delta_angle)."""
    q = np.array([0.6, 0.0, 0.0])
    a = q[0] + delta_angle
    arm = np.cos(a) * kin.u[0] - np.sin(a) * kin.ez
    return q, kin.elbows(q)[0] + kin.l * arm - kin.r * kin.u[0]


def test_serial_singularity_of_the_jacobian_is_named(delta):
    kin = delta.kin
    q, X = _near_serial(kin, 0.0)
    with pytest.raises(SingularityError) as ei:
        kin.jacobian(q, X)
    e = ei.value
    assert (e.what, e.bound) == ("Jacobian (serial singularity)", 1e-6) and e.measure < 1e-12
    assert str(e).startswith("Jacobian (serial singularity) is singular at q = [0.6, 0.0, 0.0] "
                             "rad: conditioning measure ")


def test_near_serial_singularity_is_still_served(delta):
    kin = delta.kin
    q, X = _near_serial(kin, 3e-6)  # measure 3e-6 > bound 1e-6
    kin.jacobian(q, X)
    assert kin.singularity_measures(q, X).serial == pytest.approx(np.sin(3e-6), rel=1e-6)


def test_unreachable_excess_is_positive_at_the_folded_boundary(delta):
    """Leg 0's attachment on the elbow circle (distance L = l/2 from the motor axis): the only
    solution has the forearm folded back along the arm, a serial singularity at the reach
    boundary. It was reported "out of reach by -480 mm" (found by the mutation audit); it is the
    serial singularity it is, and an UnreachableError would have to say by how much (> 0)."""
    kin = delta.kin
    q0 = -1.0
    X = (kin.R - kin.r) * kin.u[0] + (kin.L - kin.l) * (np.cos(q0) * kin.u[0] - np.sin(q0) * kin.ez)
    with pytest.raises(KinematicsError) as ei:
        kin.ik(X)
    if isinstance(ei.value, UnreachableError):
        assert ei.value.excess > 0
    with pytest.raises(KinematicsError) as batched:
        kin.ik_many(X[None, :])
    assert str(batched.value) == str(ei.value)


def test_tree_layout_names_a_missing_contract_joint(delta, spider4):
    """A 4-leg layout on the Delta's 3-leg tree: leg 3's first rod joint is missing; the error
    names the URDF, the joint and the nearest names."""
    from pkm_pin.exceptions import RobotFileError
    from pkm_pin.models.tree import TreeLayout
    with pytest.raises(RobotFileError) as ei:
        TreeLayout(delta.mechanism.model, spider4.kin, delta.mechanism.idx_q_act, source="x.urdf")
    assert str(ei.value) == ("URDF x.urdf: joint 'leg3_rod0_u1' of the naming contract is "
                             "missing; did you mean 'leg2_rod0_u1' or 'leg1_rod0_u1' or "
                             "'leg0_rod0_u1'? (see pkm_pin.description.naming)")
    with pytest.raises(RobotFileError, match=r"^URDF <tree>: joint 'leg3_rod0_u1' "):
        TreeLayout(delta.mechanism.model, spider4.kin, delta.mechanism.idx_q_act)  # no source


def test_a_generated_trees_error_names_the_robot_it_was_generated_from(delta_params,
                                                                        monkeypatch):
    """With no URDF file the tree is generated from the parameters: an error (here a motor
    joint renamed in the generated text) names "<generated from NAME>"."""
    from pkm_pin.description.urdfgen import generate_urdf
    from pkm_pin.exceptions import RobotFileError
    from pkm_pin.models import tree

    monkeypatch.setattr(tree, "generate_urdf",
                        lambda params: generate_urdf(params).replace('"leg0_motor"', '"leg0_m"'))
    with pytest.raises(RobotFileError) as ei:
        tree.build_tree(delta_params)
    assert str(ei.value).startswith(f"URDF <generated from {delta_params.name}>: joint "
                                    "'leg0_motor' of the naming contract is missing")


def test_fk_refuses_collinear_elbows_with_the_measure_and_the_angles(delta):
    """At COLLINEAR_Q the three virtual sphere centres are collinear: the three spheres'
    intersection is not unique. The error gives the measure |ey|/L (8e-16, round-off) under
    the bound and the q."""
    from pkm_pin.models.kinematics import SINGULAR_TOL

    q = COLLINEAR_Q.tolist()
    with pytest.raises(SingularityError) as ei:
        delta.kin.fk(COLLINEAR_Q)
    assert ei.value.measure < 1e-12 and ei.value.bound == SINGULAR_TOL
    assert str(ei.value).startswith(f"forward kinematics (collinear elbows) is singular at "
                                    f"q = {q} rad: conditioning measure ")


# -- the flexible arm (models/beam.py) and the FK saved by a given pose ------------------------

@pytest.mark.parametrize("n", [1, 3, 8])
def test_tip_stiffness_is_the_cantilevers_and_the_chains(n):
    """3 EI / L³: the inverse of the Euler–Bernoulli tip deflection per newton, and of the
    hinge chain's (which matches the beam for every N by construction)."""
    from pkm_pin.models.beam import beam_tip_deflection, chain_tip_deflection

    arm = al_arm()
    assert arm.tip_stiffness() == pytest.approx(3.0 * 69e9 * arm.second_moment / 0.24**3,
                                                rel=1e-14)
    assert arm.tip_stiffness() * beam_tip_deflection(arm, 2.0) == pytest.approx(2.0, rel=1e-14)
    assert arm.tip_stiffness() * chain_tip_deflection(arm, n, 2.0) == pytest.approx(2.0, rel=1e-12)


def test_segments_for_searches_up_to_n_max_and_names_the_limit():
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.beam import beam_frequency, segments_for

    arm = al_arm()
    assert segments_for(arm, 0.0, n_max=3) == 3  # the answer at the end of the search
    with pytest.raises(ParameterError) as err:
        segments_for(arm, 0.0, n_max=2)
    fb = beam_frequency(arm, 0.0)
    assert (err.value.key, err.value.value) == ("arm_compliance.segments", 2)
    assert err.value.allowed == (f"no segment count up to 2 is within 2% of the beam's first "
                                 f"frequency {fb:.4g} Hz")
    with pytest.raises(ParameterError) as err:  # by default the search stops at 64
        segments_for(arm, 0.0, tol=1e-12)
    assert err.value.value == 64 and "up to 64 is within 0%" in err.value.allowed


def test_a_given_pose_saves_the_forward_kinematics(delta, monkeypatch):
    """X, where a method takes it, is the pose at q: with it, no FK runs (the controllers pass
    the one they have), and the result is the one computed without it."""
    sm, kin = delta.simplified, delta.kin
    X = np.array([0.03, -0.02, -0.45])
    q, qd, qdd = kin.joint_motion(X, np.array([0.4, -0.2, 0.3]), np.array([5.0, 2.0, -3.0]))
    without = {"M": sm.M(q), "C": sm.C(q, qd), "G": sm.G(q), "id": sm.inverse_dynamics(q, qd, qdd),
               "jdot": kin.jdot(q, qd), "jdot_qdot": kin.jdot_qdot(q, qd)}
    calls = []
    fk = kin.fk
    monkeypatch.setattr(kin, "fk", lambda *a, **k: calls.append(1) or fk(*a, **k))
    given = {"M": sm.M(q, X), "C": sm.C(q, qd, X), "G": sm.G(q, X),
             "id": sm.inverse_dynamics(q, qd, qdd, X=X), "jdot": kin.jdot(q, qd, X),
             "jdot_qdot": kin.jdot_qdot(q, qd, X)}
    kin.joint_motion(X, np.array([0.4, -0.2, 0.3]), np.array([5.0, 2.0, -3.0]))  # from X itself
    fk_many = kin.fk_many
    monkeypatch.setattr(kin, "fk_many", lambda *a, **k: calls.append(2) or fk_many(*a, **k))
    batched = sm.inverse_dynamics_many(q[None], qd[None], qdd[None], X[None])
    np.testing.assert_allclose(batched[0], without["id"], rtol=1e-10, atol=1e-12)
    assert calls == []
    for key in without:  # X from the closed form vs its FK: round-off only
        np.testing.assert_allclose(given[key], without[key], rtol=1e-10, atol=1e-12, err_msg=key)


#: A parallel (type II) singularity of the Delta inside its reach, found by minimising
#: σ_min/σ_max of the loop matrix over 20 000 random reachable poses then Nelder–Mead:
#: σ = (0.741, 0.376, 1e-18) there.
DELTA_TYPE_II = np.array([-0.2733616917530592, 0.39191915525385956, -0.2637018298304546])


def _parallel_measure(kin, X):
    q = kin.ik(X)
    sv = np.linalg.svd(X + kin.r * kin.u - kin.elbows(q), compute_uv=False)
    return q, sv


def test_jacobian_refuses_a_parallel_singularity_by_sigma_min_over_sigma_max(delta):
    """Near a type II singularity the Jacobian raises when σ_min/σ_max < 1e-6, reporting that
    ratio. The pose is placed (by bisection towards a regular pose) where σ_min/σ_max is
    0.7e-6 but σ_min/σ_mid is 1.4e-6: a check against the middle singular value passes it."""
    from pkm_pin.models.kinematics import SINGULAR_TOL

    kin = delta.kin
    away = DELTA_TYPE_II + np.array([0.0, 0.0, -0.01])
    lo, hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        _, sv = _parallel_measure(kin, DELTA_TYPE_II + mid * (away - DELTA_TYPE_II))
        lo, hi = (mid, hi) if sv[-1] / sv[0] < 0.7e-6 else (lo, mid)
    X = DELTA_TYPE_II + lo * (away - DELTA_TYPE_II)
    q, sv = _parallel_measure(kin, X)
    assert sv[-1] / sv[0] < SINGULAR_TOL <= sv[-1] / sv[1]  # the case that tells them apart
    with pytest.raises(SingularityError) as err:
        kin.jacobian(q, X)
    assert "parallel" in str(err.value)
    assert err.value.measure == pytest.approx(sv[-1] / sv[0], rel=1e-6)
    # And a regular pose nearby is accepted.
    q_far, _ = _parallel_measure(kin, away)
    kin.jacobian(q_far, away)


FIELDS = ("length", "mass", "outer_diameter", "wall", "youngs_modulus", "density")


@pytest.mark.parametrize("key", FIELDS)
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), True, "1"])
def test_tube_arm_refuses_each_bad_dimension_naming_it(key, bad):
    """TubeArm checks its own inputs (the robot file's parser checks them too, but the class is
    public: tools build arms directly)."""
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.beam import TubeArm

    args = {**al_arm().__dict__, key: bad}
    with pytest.raises(ParameterError) as err:
        TubeArm(**args)
    assert (err.value.key, err.value.allowed) == (f"arm_compliance.{key}",
                                                  "must be a finite number > 0")
    assert err.value.value is bad


def test_tube_arm_wall_and_loss_factor_bounds():
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.beam import TubeArm

    base = al_arm().__dict__
    TubeArm(**{**base, "wall": 0.01})  # wall = D/2: a solid rod
    TubeArm(**{**base, "loss_factor": 0.0})  # no structural damping
    with pytest.raises(ParameterError) as err:
        TubeArm(**{**base, "wall": 0.0101})
    assert (err.value.key, err.value.value) == ("arm_compliance.wall", 0.0101)
    assert err.value.allowed == ("must be <= half the outer diameter (0.01 m): a tube's wall "
                                 "cannot be thicker than its radius")
    for eta in (-0.1, 1.0, float("nan"), True, False, "0.1"):
        with pytest.raises(ParameterError) as err:
            TubeArm(**{**base, "loss_factor": eta})
        assert (err.value.key, err.value.allowed) == ("arm_compliance.loss_factor",
                                                      "must be in [0, 1)")
        assert err.value.value is eta


@pytest.mark.parametrize("n", [0, -2, True, 1.5, "3"])
def test_segment_count_must_be_a_positive_integer(n):
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.beam import hinge_positions

    with pytest.raises(ParameterError) as err:
        hinge_positions(al_arm(), n)
    assert (err.value.key, err.value.allowed) == ("arm_compliance.segments",
                                                  "must be an integer >= 1")
    assert err.value.value is n


def test_hinge_positions_and_damping():
    """x_k = (k − ½) L/N (numpy integers count too); c = η k_N / ω₁ with ω₁ = 2π f₁."""
    from pkm_pin.models.beam import beam_frequency, hinge_damping, hinge_positions, hinge_stiffness

    arm = al_arm()
    np.testing.assert_allclose(hinge_positions(arm, np.int64(4)), [0.03, 0.09, 0.15, 0.21],
                               rtol=1e-14)
    for n, tip in ((1, 0.0), (3, 0.144)):
        expected = 0.002 * hinge_stiffness(arm, n) / (2 * np.pi * beam_frequency(arm, tip))
        assert hinge_damping(arm, n, tip) == pytest.approx(expected, rel=1e-14)


# -- the tree builder and the IK's reach branches ----------------------------------------------

def test_lumped_tree_defaults_to_the_half_split_and_is_for_rigid_arms(delta_params):
    """build_tree's lumped forearm (Assumption 2 as a degenerate plant) splits each rod's mass
    half and half by default, refuses a compliant robot, and names the allowed models."""
    from pkm_pin.description.params import load_params
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.models.tree import build_tree

    default = build_tree(delta_params, forearm="lumped")
    half = build_tree(delta_params, forearm="lumped", split=0.5)
    third = build_tree(delta_params, forearm="lumped", split=1.0 / 3.0)
    masses = [[i.mass for i in m.inertias] for m in (default, half, third)]
    assert masses[0] == masses[1] and masses[0] != masses[2]
    with pytest.raises(ParameterError) as err:
        build_tree(delta_params, forearm="lumpy")
    assert err.value.allowed == "allowed: ['distributed', 'lumped']"
    from pathlib import Path

    flex = load_params(Path(__file__).resolve().parent.parent / "tools" / "robots"
                       / "delta_flex.toml")
    with pytest.raises(ParameterError, match="the lumped forearm model is for rigid arms: "
                                             "delta_flex has \\[arm_compliance\\]") as err:
        build_tree(flex, forearm="lumped")
    assert (err.value.key, err.value.value) == ("forearm", "lumped")


def test_flex_joint_indices_are_integer_index_arrays(delta, delta_params):
    from pkm_pin.models.tree import flex_joint_indices

    iq, iv = flex_joint_indices(delta.plant.model, delta_params)  # rigid: none
    assert iq.size == iv.size == 0 and iq.dtype.kind == iv.dtype.kind == "i"
    np.zeros(5)[iq]  # usable as an index, even empty


def test_ik_on_the_arm_axis_and_too_close_reports_the_reach_excess(delta):
    """Attachment on leg 0's arm axis (rho = 0: every arm angle is as far, L): out of reach by
    l - L = 0.24 m. 50 mm off the axis in the arm plane: the farthest elbow point is at
    0.05 + L, out of reach by l - 0.29 = 0.19 m."""
    kin = delta.kin
    on_axis = (kin.R - kin.r) * kin.u[0]
    with pytest.raises(UnreachableError) as err:
        kin.ik(on_axis)
    assert err.value.leg == 0 and err.value.excess == pytest.approx(kin.l - kin.L, abs=1e-12)
    near = (kin.R - kin.r + 0.05) * kin.u[0]
    with pytest.raises(UnreachableError) as err:
        kin.ik(near)
    assert err.value.leg == 0
    assert err.value.excess == pytest.approx(kin.l - (0.05 + kin.L), abs=1e-12)


def test_singularity_measures_without_the_pose_compute_it(delta):
    X = np.array([0.02, -0.03, -0.45])
    q = delta.ik(X)
    a, b = delta.kin.singularity_measures(q), delta.kin.singularity_measures(q, X)
    assert a.parallel == pytest.approx(b.parallel, rel=1e-9)
    assert a.serial == pytest.approx(b.serial, rel=1e-9)


def test_fk_just_outside_the_collinear_bound_is_not_called_singular(delta):
    """The collinear-elbows test is |ey|/L < SINGULAR_TOL (the measure the error reports): 1e-5
    rad from the collinear angles the measure is 9.5e-6, above the bound, so the configuration
    is not singular; it has no assembly instead (the spheres are 28 km short of meeting)."""
    q = COLLINEAR_Q + np.array([0.0, 0.0, 1e-5])
    with pytest.raises(KinematicsError, match="no assembly") as ei:
        delta.kin.fk(q)
    assert not isinstance(ei.value, SingularityError)


def test_fk_without_assembly_says_how_far_the_spheres_are_from_meeting(delta):
    """Three spheres of radius l about the virtual centres C_i meet iff the circumradius ρ of
    C1 C2 C3 is at most l; the gap is sqrt(ρ² - l²) (ρ from the triangle: abc / (4 area)). Near
    the collinear angles ρ is 28 m: the message's figure agrees to 1.7e-8 (its 3 decimals);
    asserted 1e-6."""
    import re

    kin = delta.kin
    q = COLLINEAR_Q + np.array([0.0, 0.0, 1e-2])
    C = kin.elbows(q) - kin.r * kin.u
    a, b, c = (np.linalg.norm(C[i] - C[j]) for i, j in ((1, 2), (0, 2), (0, 1)))
    rho = a * b * c / (2.0 * np.linalg.norm(np.cross(C[1] - C[0], C[2] - C[0])))
    with pytest.raises(KinematicsError) as ei:
        kin.fk(q)
    gap_mm = float(re.search(r"short by ([0-9.]+) mm\)$", str(ei.value)).group(1))
    assert gap_mm == pytest.approx(np.sqrt(rho**2 - kin.l**2) * 1e3, rel=1e-6)


def test_fk_is_the_lower_intersection_even_when_the_centres_turn_over(delta, rng):
    """Over a wide range of angles (arms up to 160° down: some virtual centres cross the axis and
    the triangle C1 C2 C3 turns over, its normal pointing down), fk is a point on the three
    spheres (1e-12 m: round-off of 0.5 m) and the lower of the two (the mirror image across the
    centres' plane is not below it)."""
    kin = delta.kin
    turned = 0
    for q in rng.uniform(-1.0, 2.8, size=(200, 3)):
        try:
            X = kin.fk(q)
        except KinematicsError:
            continue
        C = kin.elbows(q) - kin.r * kin.u
        np.testing.assert_allclose(np.linalg.norm(X - C, axis=1), kin.l, atol=1e-12)
        n = np.cross(C[1] - C[0], C[2] - C[0])
        n /= np.linalg.norm(n)
        mirror = X - 2.0 * ((X - C[0]) @ n) * n
        assert X[2] <= mirror[2] + 1e-12
        turned += n[2] < 0
    assert turned >= 20  # 38 of the 186 that assemble, with the suite's seed (measured)


def test_ik_names_a_leg_stretched_within_round_off(delta):
    """Leg 0 stretched to 1e-14 of its reach (arm and forearm in line, 1.9 rad down): the IK
    is singular for that leg, with its measure under the bound and the point; at 1e-12 it is
    served (q0 = 1.9 rad)."""
    kin = delta.kin

    def stretched(d):
        return (kin.R - kin.r) * kin.u[0] + (kin.L + kin.l) * (1 - d) * (
            np.cos(1.9) * kin.u[0] - np.sin(1.9) * kin.ez)

    with pytest.raises(SingularityError) as ei:
        kin.ik(stretched(1e-14))
    assert ei.value.measure < 1e-6
    assert str(ei.value).startswith("inverse kinematics of leg 0 (serial: arm and forearm "
                                    "aligned) is singular at X = [")
    assert kin.ik(stretched(1e-12))[0] == pytest.approx(1.9, abs=1e-5)
