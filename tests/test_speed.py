"""Speed changes of issue 23 that must not change a result (no timing here: tools/bench_*.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import pkm_pin
from pkm_pin.robot import robot_setup
from pkm_pin.studies import scenarios as sc_mod


def _arrays(tr):
    return {k: getattr(tr, k) for k in sc_mod._TRAJ_ARRAYS}


def test_cached_reference_is_the_planned_one_and_keyed_by_every_input(monkeypatch):
    """A study's worker plans each distinct reference once (studies.scenarios._cached_reference).
    The cached one must be the planned one to the bit, not shared with a run that changes it,
    and a change of any input the reference depends on (the reading's cycle, the scenario's
    payload, the robot's geometry) must plan anew."""
    monkeypatch.setattr(sc_mod, "_REFERENCES", type(sc_mod._REFERENCES)())
    setup = robot_setup("delta")
    sc = sc_mod.get_scenario(setup, 1)
    robot = pkm_pin.load_robot("delta")
    planned = sc_mod.scenario_reference(robot, setup, sc, 1, "widened")
    for _ in range(2):  # planned, then from the cache
        got = sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
        got.q[:] = 0.0  # a run that writes into its reference must not reach the cache
        got.spec["n_cycles"] = -1
    third = sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
    assert len(sc_mod._REFERENCES) == 1 and third.spec == planned.spec
    for k, a in _arrays(planned).items():
        assert np.array_equal(a, getattr(third, k)), k
    calls = []
    real = sc_mod.scenario_reference

    def counting(*args, **kw):
        calls.append(args[2:])
        return real(*args, **kw)

    monkeypatch.setattr(sc_mod, "scenario_reference", counting)
    sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
    assert calls == []  # the same inputs: from the cache
    fig8 = sc_mod._cached_reference("delta", robot, setup, sc, 1, "fig8")
    heavy = replace(sc, payload=sc.payload + 0.1)
    sc_mod._cached_reference("delta", pkm_pin.load_robot("delta", payload=heavy.payload), setup,
                        heavy, 1, "widened")
    longer = robot.params.with_(arm_length=robot.params.arm_length * 1.01)
    other = sc_mod._cached_reference("delta", pkm_pin.load_robot(params=longer, setup=setup), setup,
                                sc, 1, "widened")
    assert len(calls) == 3 and len(sc_mod._REFERENCES) == 4
    assert not np.array_equal(fig8.X, planned.X)
    assert not np.array_equal(other.q, planned.q)  # same path, other joints


# -- the SPIDER4's once-a-period kinematics on Python floats (session 7) -----------------------

def _poses(robot, n=150, seed=7):
    """Joint angles and plate positions of n random poses within 8 cm of the pose where every
    arm is 0.4 rad below the horizontal (in reach)."""
    rng = np.random.default_rng(seed)
    X0 = robot.kin.fk(np.full(robot.kin.n, 0.4))
    out = []
    while len(out) < n:
        X = X0 + rng.uniform(-0.08, 0.08, 3)
        try:
            out.append((robot.kin.ik(X), X))
        except pkm_pin.exceptions.PkmError:
            continue
    return out


def _inverse_jacobian_by_the_formula(kin, q, X):
    """J⁻¹ from the module's documented formula, on numpy arrays: rows s_i / (s_i · E_i'),
    s_i = X + r u_i - E_i, E_i = (R + L cos q_i) u_i - L sin q_i e_z."""
    c, s = np.cos(q)[:, None], np.sin(q)[:, None]
    E = (kin.R + kin.L * c) * kin.u - kin.L * s * np.array([0.0, 0.0, 1.0])
    dE = -kin.L * s * kin.u - kin.L * c * np.array([0.0, 0.0, 1.0])
    rows = X + kin.r * kin.u - E
    return rows / np.sum(rows * dE, axis=1)[:, None]


def test_inverse_jacobian_on_floats_is_the_documented_formula():
    """DeltaKinematics.inverse_jacobian (Python floats, once a SPIDER4 period) against the
    formula on arrays. The float path repeats the arrays' element operations (bit-identical with
    numpy 2.4 here); 1e-14 of each row's size allows another summation order of the three
    products of s·E' (a few ulp where B = s·E' is not small; the serial test keeps
    B >= 1e-6 L l)."""
    for name in ("spider4", "delta"):
        robot = pkm_pin.load_robot(name)
        for q, X in _poses(robot):
            got = robot.kin.inverse_jacobian(q, X)
            want = _inverse_jacobian_by_the_formula(robot.kin, q, X)
            scale = np.abs(want).max(axis=1, keepdims=True)
            assert np.all(np.abs(got - want) <= 1e-14 * scale), (name, q)
            # and the float path's elbows, which fk uses too
            E = np.array([e for e, _, _ in robot.kin._elbows_f(q.tolist())])
            np.testing.assert_allclose(E, robot.kin.elbows(q), rtol=0, atol=1e-15)


def test_inverse_jacobian_raises_at_a_parallel_singularity_where_the_svd_says():
    """Equal arm angles q and X_z = -L sin q put every s_i in the plane z = 0 (rank 2: a
    parallel singularity); X_z offset by d moves sigma_min/sigma_max of A off 0 in proportion.
    J⁻¹ decides by gram_ratio_bound and, below its margin, by the SVD; an X given as a float64
    array or as a list (converted, the same code since session 8) must raise alike, with the
    same message (tests/test_twins.py checks the decision against numpy's SVD)."""
    from pkm_pin.exceptions import SingularityError
    kin = pkm_pin.load_robot("spider4").kin
    q = np.full(4, 0.3)
    outcomes = set()
    for d in [0.0, *np.geomspace(1e-10, 1e-2, 33)]:
        X = np.array([0.0, 0.0, -kin.L * np.sin(0.3) + d])
        msgs = []
        for x in (X, X.tolist()):  # an array as is; a list checked and converted
            try:
                kin.inverse_jacobian(q, x)
                msgs.append(None)
            except SingularityError as exc:
                msgs.append(str(exc))
        assert msgs[0] == msgs[1], (d, msgs)
        outcomes.add(msgs[0] is None)
    assert outcomes == {True, False}  # the scan crosses the threshold


def test_gram_ratio_bound_never_exceeds_the_squared_singular_value_ratio():
    """gram_ratio_bound (det G / (tr G)³) must stay below (sigma_min/sigma_max)² from the SVD,
    near-singular matrices included, else the float path would skip the SVD at a singularity:
    wherever the ratio is below SINGULAR_TOL the bound must be below the path's 2 TOL². The
    bound's round-off is absolute, a few eps of (tr G)³ in det G: 1e-14 allows it (TOL² is
    1e-12)."""
    from pkm_pin.models.kinematics import SINGULAR_TOL, gram_ratio_bound
    rng = np.random.default_rng(11)
    below = 0
    for k in range(3000):
        a = rng.normal(size=(4, 3))
        a[:, 2] = a[:, 2] * 10.0 ** -rng.uniform(0, 9) + a[:, 0] * (k % 2)  # near rank 2
        sv = np.linalg.svd(a, compute_uv=False)
        ratio2 = (sv[-1] / sv[0]) ** 2
        bound = gram_ratio_bound([tuple(r) for r in a.tolist()])
        assert bound <= ratio2 * (1 + 1e-3) + 1e-14, (a, bound, sv)
        if ratio2 < SINGULAR_TOL**2:
            below += 1
            assert not bound > 2.0 * SINGULAR_TOL**2
    assert below > 100  # the sample reaches the singular side
    assert gram_ratio_bound([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)]) == 1 / 27


def test_left_null_space_is_the_svd_null_space():
    """left_null_space of the SPIDER4's J⁻¹ (the normalised cofactor vector) against the last
    left singular vector of its SVD, at poses of the workspace: the same vector to round-off
    (1e-14; the sign included, as LAPACK chose it there), Nᵀ J⁻¹ = 0 and eq. 52's I - N Nᵀ =
    U₁U₁ᵀ; on random 4 x 3 matrices the sign-free properties."""
    from pkm_pin.models.kinematics import left_null_space, left_singular_vectors
    robot = pkm_pin.load_robot("spider4")
    for q, X in _poses(robot):
        A = robot.kin.inverse_jacobian(q, X)
        N, U = left_null_space(A), left_singular_vectors(A)
        np.testing.assert_allclose(N, U[:, 3:], rtol=0, atol=1e-14)
        np.testing.assert_allclose(np.eye(4) - N @ N.T, U[:, :3] @ U[:, :3].T, atol=1e-14)
    rng = np.random.default_rng(12)
    for _ in range(500):
        a = rng.normal(size=(4, 3))
        N = left_null_space(a)
        U = np.linalg.svd(a)[0]
        assert N.shape == (4, 1) and abs(np.linalg.norm(N) - 1.0) < 1e-15
        np.testing.assert_allclose(N @ N.T, U[:, 3:] @ U[:, 3:].T, atol=1e-12)
        assert np.abs(N.T @ a).max() <= 1e-13 * np.abs(a).max()
    assert left_null_space(rng.normal(size=(5, 3))).shape == (5, 2)  # the SVD's, elsewhere


def test_rod_forces_internal_part_from_one_solve_is_the_difference_of_two():
    """Robot.rod_forces(q, v, τ, internal) gives the rod forces and the part the torque
    `internal` alone causes, from one solve (back-substitutions through its factorisation),
    against two solves rod_forces(τ) - rod_forces(τ - internal), at a state with a 30 N m
    internal torque (eq. 52 off). The rod forces are the same solve: bit-identical. The
    change agrees to round-off off the hyperstatic direction n of the 24 x 26 closure
    Jacobian (it lies in the rods' axial rows): measured 1.5e-13 N of 18 N, bound 1e-10 of the
    change (one proximal iteration instead of three is 2.6e-6 N off); along n both carry the
    solver's iterations x (n·γ)/mu of round-off, held to the NOISY bound of
    tools/bench_identity.py (1e-7 of the rod forces)."""
    import pinocchio as pin

    from pkm_pin.models.kinematics import left_null_space
    from pkm_pin.robot import setup_friction
    robot = pkm_pin.load_robot("spider4", friction=setup_friction(robot_setup("spider4")))
    plant = robot.plant
    X = np.array([0.05, -0.03, -0.90])
    q_act = robot.kin.ik(X)
    qd = robot.kin.inverse_jacobian(q_act, X) @ np.array([0.2, -0.1, 0.3])
    plant.reset_actuated(q_act, qd)
    q, v = plant.q, plant.v
    N = left_null_space(robot.kin.inverse_jacobian(q_act, X))
    tau = plant.inverse_dynamics(q_act, qd, np.zeros(4)) + 30.0 * N[:, 0]
    t_int = N @ (N.T @ tau)
    rod, change = robot.rod_forces(q, v, tau, t_int)
    rod_alone = robot.rod_forces(q, v, tau)
    assert np.array_equal(rod, rod_alone)
    two = rod_alone - robot.rod_forces(q, v, tau - t_int)
    assert np.abs(two).max() > 5.0  # a real internal part (17.7 N measured)
    robot.rod_forces(q, v, tau)  # the constraint Jacobian at this state, in λ's frames
    Jc = pin.getConstraintsJacobian(plant.model, plant.data, plant.cmodels, plant.cdatas)
    n = np.linalg.svd(Jc)[0][:, -1]
    assert np.linalg.norm(n[2::3]) > 1 - 1e-12  # the hyperstatic direction: axial rows only
    nz = n[2::3]
    diff = change - two
    assert np.abs(diff - nz * (nz @ diff)).max() <= 1e-10 * np.abs(two).max()
    assert abs(nz @ diff) <= 1e-7 * np.abs(rod).max()


def test_jacobian_and_jdot_and_gravity_on_floats_are_the_documented_formulas():
    """CT-ST-SMC's model, online once a period: DeltaKinematics.jacobian_and_jdot and
    SimplifiedModel._gravity, whose element work runs on Python floats, against the formulas on
    arrays: J = A⁺ diag(B), J̇ = A⁺(diag(Ḃ) - ṡ J) with ṡ_i = Ẋ - E_i' q̇_i,
    Ḃ = ṡ·E' + (s·E'') q̇ (E'' = -L cos q u + L sin q e_z), and
    G = -(m_arm dcom + split m_fa E')ᵀ g - m_tp Jᵀ g (dcom = arm_com (-sin q u - cos q e_z)).
    Bound 1e-13 of each array's size: np.linalg.pinv and the code's SVD product differ by
    round-off times A's condition (~10 here); the float paths repeat the array operations."""
    from pkm_pin.models.kinematics import reduced_svd
    for name in ("spider4", "delta"):
        robot = pkm_pin.load_robot(name)
        kin, sm = robot.kin, robot.simplified
        p = robot.params
        rng = np.random.default_rng(13)
        ez = np.array([0.0, 0.0, 1.0])
        for q, X in _poses(robot, n=60):
            qd = rng.normal(size=kin.n)
            J, Jd = kin.jacobian_and_jdot(q, qd, X)
            c, s = np.cos(q)[:, None], np.sin(q)[:, None]
            E = (kin.R + kin.L * c) * kin.u - kin.L * s * ez
            d1 = -kin.L * s * kin.u - kin.L * c * ez
            d2 = -kin.L * c * kin.u + kin.L * s * ez
            A = X + kin.r * kin.u - E
            B = np.sum(A * d1, axis=1)
            Ap = np.linalg.pinv(A)
            J_ref = Ap * B[None, :]
            sdot = (J_ref @ qd)[None, :] - d1 * qd[:, None]
            Bdot = np.sum(sdot * d1, axis=1) + np.sum(A * d2, axis=1) * qd
            Jd_ref = Ap @ (np.diag(Bdot) - sdot @ J_ref)
            assert np.abs(J - J_ref).max() <= 1e-13 * np.abs(J_ref).max(), name
            assert np.abs(Jd - Jd_ref).max() <= 1e-13 * np.abs(Jd_ref).max(), name
            dcom = p.arm_com * (-s * kin.u - c * ez)
            G_ref = -(p.arm_mass * dcom + sm.split * p.forearm_mass * d1) @ sm.g \
                - sm.m_tp * J_ref.T @ sm.g
            G = sm._gravity(q, J)
            assert np.abs(G - G_ref).max() <= 1e-13 * np.abs(G_ref).max(), name
            for got, want in zip(reduced_svd(A), np.linalg.svd(A, full_matrices=False),
                                 strict=True):
                assert np.array_equal(got, want)  # the same LAPACK call


def test_pidff_on_floats_is_its_array_formula_to_the_bit():
    """PIDFF without anti-windup takes its Python-float code at once for float64 joint vectors;
    lists are converted first (since session 8 the same code: tests/test_twins.py checks the
    law on every path). Along 300 periods of noisy measurements around scenario 1 of the
    SPIDER4 (an error exactly 0 included) both must give the same torques and integral to the
    bit. (The super-twisting laws, array code only, are checked alike.)"""
    from pkm_pin.control import controller_for
    from pkm_pin.control.base import ControlContext, JointReference
    from pkm_pin.studies.scenarios import scenario_plan
    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    dt = setup.control_period
    tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(dt).head(300)
    tr.to_joint_space(robot)
    ctx = ControlContext(robot, robot.simplified, JointReference(tr.q, tr.qd, tr.qdd, t=tr.t,
                                                                 X=tr.X), dt, torque_limit=3100.0)
    rng = np.random.default_rng(21)
    for name in ("pidff", "ff-st-smc", "ct-st-smc"):
        a, b = controller_for(robot, name), controller_for(robot, name)
        a.reset(ctx)
        b.reset(ctx)
        for k in range(300):
            q = tr.q[k] + rng.normal(size=4) * 1e-5
            qd = tr.qd[k] + rng.normal(size=4) * 1e-3
            if k == 7:  # e = 0 and ed = 0 exactly on joint 0 (s = 0 for the ST laws)
                q[0], qd[0] = tr.q[k][0], tr.qd[k][0]
            ta, tb = a.torque(k, q, qd), b.torque(k, q.tolist(), qd.tolist())
            assert np.array_equal(ta, tb), (name, k)
            for attr in ("integral", "w", "_inc"):
                if hasattr(a, attr):
                    assert np.array_equal(getattr(a, attr), getattr(b, attr)), (name, attr, k)


def test_fk_memo_is_keyed_by_the_angles_and_the_tolerance():
    """DeltaKinematics.fk keeps its last result: the same angles and tolerance give the same
    numbers as a fresh computation, the caller's copy cannot change it, and another tolerance
    is another question (angles 1 mrad inconsistent pass at 1e-2 m and must still be refused
    at the default 1e-9 m)."""
    from pkm_pin.exceptions import KinematicsError
    kin = pkm_pin.load_robot("spider4").kin
    fresh = pkm_pin.load_robot("spider4").kin
    q = np.array([0.4, 0.42, 0.38, 0.41])
    q = kin.ik(kin.fk(q, tol=1e-2))
    X1 = kin.fk(q)
    X1[:] = 0.0  # the caller's array
    assert np.array_equal(kin.fk(q), fresh._fk(q, 1e-9))
    bad = q + np.array([0.0, 0.0, 0.0, 1e-3])
    assert np.array_equal(kin.fk(bad, tol=1e-2), fresh._fk(bad, 1e-2))
    with pytest.raises(KinematicsError, match="inconsistent"):
        kin.fk(bad)
