"""Contract tests for session 7's speed work (issue 26, item 3, wave 3, area ``speed``): the
SPIDER4's kinematics on Python floats and its singularity shortcut, eq. 52's cofactor null vector,
the rod forces' internal part from one solve, and the exponential integrator etd4. Each was
written for a reviewer bug (tools/planted_wave3_speed.py) the suite missed, and seen failing on
it; the expected values are worked out by hand (cofactors, statics, the documented defaults), not
read back from the code."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pkm_pin.control.sensors import SensorModel
from pkm_pin.dynamics.integrators import ExponentialRK4
from pkm_pin.dynamics.plant import Friction
from pkm_pin.exceptions import KinematicsError, ParameterError, SingularityError
from pkm_pin.models.kinematics import DeltaKinematics, gram_ratio_bound, left_null_space
from pkm_pin.reference.trajectory import Trajectory
from pkm_pin.robot import load_robot
from pkm_pin.sim.closed_loop import simulate

G = 9.81


@pytest.fixture(scope="module")
def spider4():
    return load_robot("spider4")


@pytest.fixture(scope="module")
def delta():
    return load_robot("delta")


def _centre(rob):
    return 0.5 * (rob.setup.workspace_low + rob.setup.workspace_high)


def _hold(rob, X, n=4, dt=1e-3):
    """A reference that holds the plate at X (n samples)."""
    z = np.zeros((n, 3))
    return Trajectory(t=dt * np.arange(n), X=np.tile(X, (n, 1)), Xd=z, Xdd=z.copy(),
                      Xddd=z.copy()).to_joint_space(rob)


class _Constant:
    """A user's controller: the same torque every period."""

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return self.tau.copy()


# -- spider4 kinematics ---------------------------------------------------------------------------
def test_fk_and_inverse_jacobian_at_a_nearby_q_are_a_fresh_kinematics_answer(spider4):
    """The elbows are cached for the last q: a q 1e-11 rad away (one float32 apart from none)
    must get its own elbows, i.e. the same bits as a kinematics object that never saw q."""
    k = spider4.kin
    q = spider4.ik(_centre(spider4) + np.array([0.03, -0.02, 0.01]))
    q2 = q + np.array([0.0, 1e-11, -1e-11, 0.0])
    k.fk(q)
    warm_X, warm_J = k.fk(q2), k.inverse_jacobian(q2)
    fresh = DeltaKinematics(spider4.params)
    assert warm_X.tolist() == fresh.fk(q2).tolist()
    assert warm_J.tolist() == DeltaKinematics(spider4.params).inverse_jacobian(q2).tolist()
    # and q2 is not q to the fk: the plate moves by J dq (~1e-11 m), seen at 1e-13 m
    assert np.abs(warm_X - k.fk(q)).max() > 1e-13


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_joint_angle_is_refused_as_not_finite(spider4, bad):
    """A NaN or infinite q is refused by name ('finite joint angles') by fk and by J⁻¹ at a
    given X, not computed with (J⁻¹ of NaN) or refused for another reason."""
    k = spider4.kin
    q = np.array([0.1, bad, 0.1, 0.1])
    with pytest.raises(KinematicsError, match="finite joint angles"):
        k.fk(q)
    with pytest.raises(KinematicsError, match="finite joint angles"):
        k.inverse_jacobian(q, _centre(spider4))


def test_inverse_jacobian_refuses_a_serial_singular_pose(spider4):
    """B_0 = s_0·E_0' = 1e-9 l abs(E_0') by construction (s_0 perpendicular to E_0' but for
    1e-9 of it): the serial measure min abs(B_i)/(L l) ~ 1e-9 is below SINGULAR_TOL = 1e-6 while
    the other legs' B_i are O(L l): a serial singularity, refused by name."""
    k = spider4.kin
    q = spider4.ik(_centre(spider4) + np.array([0.03, -0.02, 0.01]))
    dE, _ = k.elbow_derivatives(q)
    C = k.elbows(q) - k.r * k.u
    w = np.cross(dE[0], k.u[0])
    X = C[0] + k.l * w / np.linalg.norm(w) + 1e-9 * dE[0] / np.linalg.norm(dE[0])
    with pytest.raises(SingularityError, match="serial"):
        k.inverse_jacobian(q, X)


def test_inverse_jacobian_refuses_a_parallel_singular_pose(spider4):
    """At equal joint angles the four virtual centres C_i = E_i - r u_i share their height
    (the legs are the same leg turned about z); with X at their centroid every row
    s_i = X - C_i is horizontal: A = [s_i] has rank 2, a parallel singularity, refused."""
    k = spider4.kin
    q = np.full(4, 0.5)
    C = k.elbows(q) - k.r * k.u
    assert np.ptp(C[:, 2]) < 1e-12
    with pytest.raises(SingularityError, match="parallel"):
        k.inverse_jacobian(q, C.mean(axis=0))


def test_gram_ratio_bound_is_det_over_trace_cubed():
    """Rows 2 e_x, 2 e_y, 2 e_z: G = 4 I, det G = 64, tr G = 12, 64 / 12³ = 1/27 (by hand);
    rows e_x, e_y: det G = 0, the bound 0. And it is a lower bound of (sigma_min/sigma_max)²
    on rows of the SPIDER4's scale (1 m; tr G > 1, where (tr G)² in place of (tr G)³ is not)."""
    assert gram_ratio_bound([(2.0, 0.0, 0.0), (0.0, 2.0, 0.0), (0.0, 0.0, 2.0)]) == \
        pytest.approx(1.0 / 27.0, rel=1e-15)
    assert gram_ratio_bound([(1.0, 0.0, 0.0), (0.0, 1.0, 0.0)]) == 0.0
    rng = np.random.default_rng(7)
    for _ in range(50):
        A = rng.normal(scale=1.1, size=(4, 3))
        sv = np.linalg.svd(A, compute_uv=False)
        assert gram_ratio_bound([tuple(r) for r in A.tolist()]) <= (sv[-1] / sv[0]) ** 2


# -- eq. 52 null vector --------------------------------------------------------------------------
def test_left_null_space_of_a_hand_matrix_is_the_cofactor_vector():
    """A = [e_x; e_y; e_z; (1, 1, 1)]: the cofactors c_i = (-1)^i det(A without row i) are
    det[e_y; e_z; 1] = 1, -det[e_x; e_z; 1] = 1, det[e_x; e_y; 1] = 1, -det[e_x; e_y; e_z] = -1
    (by hand), so N = (1, 1, 1, -1)/2, with that sign (the documented convention)."""
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    N = left_null_space(A)
    assert N.shape == (4, 1)
    assert N.ravel().tolist() == pytest.approx([0.5, 0.5, 0.5, -0.5], abs=1e-15)


def test_left_null_space_of_a_5x3_has_two_orthonormal_columns():
    """Other shapes: the left null space of a full-rank 5 x 3 matrix has 5 - 3 = 2 dimensions,
    an orthonormal basis with Nᵀ A = 0."""
    A = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0],
                  [0.0, 2.0, 1.0]])
    N = left_null_space(A)
    assert N.shape == (5, 2)
    assert np.abs(N.T @ A).max() < 1e-14  # round-off of a unit-scale SVD
    assert np.abs(N.T @ N - np.eye(2)).max() < 1e-14


def test_spider4_tau_internal_is_the_cofactor_coordinate_of_the_applied_torque(spider4):
    """Without eq. 52, the recorded internal coordinate is c = Nᵀ Γ with N the normalised
    cofactor vector of J⁻¹ at the measured pose (sign included), by hand from its four 3 x 3
    minors (ideal encoder: the measured pose is the true one)."""
    tau = np.array([30.0, -10.0, 20.0, 5.0])
    X = _centre(spider4) + np.array([0.03, -0.02, 0.01])
    ideal = SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                        velocity_estimator="exact")
    run = simulate(spider4, _Constant(tau), _hold(spider4, X, n=2), sensors=ideal,
                   project_redundancy=False)
    Jinv = spider4.kin.inverse_jacobian(run.q_meas[0])
    c = np.array([(-1) ** i * np.linalg.det(np.delete(Jinv, i, axis=0)) for i in range(4)])
    n = c / np.linalg.norm(c)
    # 1e-9 N m: det's LU round-off on entries ~1, times a torque of ~40 N m
    assert run.tau_internal[0, 0] == pytest.approx(n @ tau, abs=1e-9)
    assert abs(n @ tau) > 1.0  # a case where a flipped sign shows


# -- rod forces ------------------------------------------------------------------------------------
def _delta_static(rob):
    """The Delta at its workspace centre at rest under its static torque, and the rod tension
    by hand: by symmetry the six rods carry the same axial T at the same angle phi from the
    vertical (cos phi = -s_z/l); a uniform pinned rod of mass m_r passes half its weight's
    transverse part to the plate, so the plate's vertical balance is
    6 T cos phi = m_p g + 6 (m_r/2) g sin² phi (m_r: half the forearm's mass, both rods)."""
    X = _centre(rob)
    q = rob.ik(X)
    s = X + rob.kin.r * rob.kin.u - rob.kin.elbows(q)
    cos = -s[0, 2] / rob.kin.l
    m_p, m_r = rob.params.plate_mass, rob.params.forearm_mass / 2.0
    T = (m_p * G + 6.0 * (m_r / 2.0) * G * (1.0 - cos**2)) / (6.0 * cos)
    tau = rob.plant.inverse_dynamics(q, np.zeros(3), np.zeros(3))
    return X, q, tau, T


def test_delta_rods_at_rest_are_in_tension_carrying_the_plate(delta):
    """Issue 26's gap: tension > 0 (documented). At rest under gravity (g = 9.81 along -z) each
    rod pulls the hanging plate up: T by the statics of _delta_static (~0.795 N here)."""
    _, q, tau, T = _delta_static(delta)
    p = delta.plant
    p.reset_actuated(q)
    rods = delta.rod_forces(p.q, p.v, tau)
    assert T > 0.5
    # 1e-6 relative: the proximal solve's mu = 1e-8 regularisation and the static torque's
    # solve; a flipped sign or a wrong component is off by O(1)
    assert rods.tolist() == pytest.approx([T] * 6, rel=1e-6)


def test_closed_loop_records_the_rods_in_tension(delta):
    """Wiring: a run holding the plate at the centre with the static torque records at k = 0
    (the plant at rest there) the hand tension of each rod."""
    X, _, tau, T = _delta_static(delta)
    run = simulate(delta, _Constant(tau), _hold(delta, X))
    assert run.rod_force[0].tolist() == pytest.approx([T] * 6, rel=1e-6)  # as above


def test_rod_forces_internal_part_is_the_difference_of_two_solves(spider4):
    """Documented: rod_forces(tau, internal) = (rod(tau), rod(tau) - rod(tau - internal)). Two
    separate solves give the right side; at rest the SPIDER4's internal torque along its null
    vector moves nothing, so its rod forces are an antagonistic prestress."""
    q = spider4.ik(_centre(spider4))
    p = spider4.plant
    p.reset_actuated(q)
    tau = p.inverse_dynamics(q, np.zeros(4), np.zeros(4))
    internal = 40.0 * spider4.internal_basis(q)[:, 0]
    rod, change = spider4.rod_forces(p.q, p.v, tau, internal)
    two = spider4.rod_forces(p.q, p.v, tau) - spider4.rod_forces(p.q, p.v, tau - internal)
    assert rod.tolist() == spider4.rod_forces(p.q, p.v, tau).tolist()
    # 1e-4 N on changes of ~10 N: the hyperstatic direction's round-off, amplified by
    # iterations/mu in both solves (docs/speed.md)
    assert np.abs(change - two).max() < 1e-4
    assert np.abs(change).max() > 1.0


def test_closure_force_component_refuses_axis_3_and_is_a_column_of_closure_forces(delta):
    """axis is 0, 1 or 2 (documented); anything else is refused naming 'axis'. Each component is
    the column of closure_forces."""
    q = delta.ik(_centre(delta))
    p = delta.plant
    p.reset_actuated(q)
    tau = np.array([0.3, -0.2, 0.1])
    full = p.closure_forces(p.q, p.v, tau)
    for axis in range(3):
        assert p.closure_force_component(p.q, p.v, tau, axis).tolist() == \
            pytest.approx(full[:, axis].tolist(), abs=1e-12)
    for axis in (3, -1):
        with pytest.raises(ParameterError, match="axis"):
            p.closure_force_component(p.q, p.v, tau, axis)


def test_closed_loop_rod_force_internal_is_the_internal_torques_rod_forces(spider4):
    """Wiring: with the projection off, the run records at k = 0 (the plant at rest) the rod
    forces of the applied torque's internal part N Nᵀ Γ: rod(Γ) - rod(Γ - N Nᵀ Γ), two solves."""
    tau = np.array([30.0, -10.0, 20.0, 5.0])
    X = _centre(spider4) + np.array([0.03, -0.02, 0.01])
    ideal = SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                        velocity_estimator="exact")
    run = simulate(spider4, _Constant(tau), _hold(spider4, X, n=2), sensors=ideal,
                   project_redundancy=False)
    N = spider4.internal_basis(run.q_meas[0])
    qt = run.q_tree[0]
    v0 = np.zeros(spider4.plant.model.nv)
    want = spider4.rod_forces(qt, v0, tau) - spider4.rod_forces(qt, v0, tau - N @ (N.T @ tau))
    assert np.abs(want).max() > 1.0
    assert np.abs(run.rod_force_internal[0] - want).max() < 1e-4  # as above


# -- etd4 --------------------------------------------------------------------------------------
FR = Friction(viscous=np.array([0.02, 0.05, 0.1]), coulomb=np.array([0.3, 0.1, 0.2]),
              smoothing=0.05)


def _etd_delta(friction=None):
    return load_robot("delta", friction=friction, integrator="etd4", max_step=0.5e-3)


def test_load_robot_selects_etd4_and_it_linearises_every_5_ms():
    """load_robot(..., integrator="etd4") gives a plant integrated by etd4; its documented
    linearisation interval is 5 ms: 30 ms at 0.5 ms steps is 60 steps and 30/5 = 6
    linearisations (the first step's included), none redone without friction."""
    rob = _etd_delta()
    p = rob.plant
    assert p.integrator == "etd4" and isinstance(p._step, ExponentialRK4)
    assert p._step.refresh == 5e-3
    p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.1]))
    for _ in range(30):
        p.step(np.array([1.0, -2.0, 0.5]), 1e-3)
    assert p._step.stats == {"steps": 60, "linearisations": 6, "redone": 0,
                             "substeps_redone": 0}


def test_etd4_redoes_a_step_inside_the_friction_band_of_5_smoothing_widths():
    """Documented: a step whose stage velocities put an actuated joint within 5 smoothing widths
    (abs(v) < 0.25 rad/s here) is redone in RK4 substeps of 0.05 ms: one 0.5 ms step from
    v = 3 smoothing widths (0.15 rad/s, changed by ~1e-3 in 0.5 ms under these torques) is
    redone in 0.5/0.05 = 10 substeps; from 10 widths (0.5 rad/s) it is not."""
    rob = _etd_delta(FR)
    p = rob.plant
    tau = rob.plant.inverse_dynamics(np.array([0.5, 0.6, 0.7]), np.zeros(3), np.zeros(3))
    for v, redone in ((0.15, 1), (0.5, 0)):
        p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.full(3, v))
        p.step(tau, 0.5e-3)
        assert p._step.stats["redone"] == redone, v
        assert p._step.stats["substeps_redone"] == 10 * redone
    assert p._in_friction_band(np.full(p.model.nv, 0.24)) and \
        not p._in_friction_band(np.full(p.model.nv, 0.26))


def test_etd4_runs_after_a_reset_are_the_same_bytes_and_counted_afresh():
    """The plant's reset resets etd4 (documented: deterministic): the same run twice gives the
    same bytes, and the counters count the second run alone (10 steps, 1 linearisation)."""
    p = _etd_delta(FR).plant
    out = []
    for _ in range(2):
        p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.01]))
        for _ in range(7):
            p.step(np.array([1.0, -2.0, 0.5]), 1e-3)
        p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.3, -0.2, 0.01]))
        for _ in range(5):
            p.step(np.array([1.0, -2.0, 0.5]), 1e-3)
        out.append((p.q.tobytes(), p.v.tobytes(), dict(p._step.stats)))
    assert out[0] == out[1]
    assert out[0][2]["steps"] == 10 and out[0][2]["linearisations"] == 1


def test_linearisation_friction_slope_matches_finite_differences():
    """Plant.linearisation's velocity block is ∂a/∂v: against central differences of the
    plant's own acceleration at v = 0.2 smoothing (where the Coulomb tanh's slope
    c/s / cosh² ~ 6 N m s/rad dominates the viscous 0.02-0.1)."""
    rob = load_robot("delta", friction=FR)
    p = rob.plant
    p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([0.01, -0.01, 0.02]))
    tau = np.array([0.2, -0.3, 0.1])
    L = p.linearisation(p.q, p.v, tau)
    nv, iv = p.model.nv, p._iv
    eps = 1e-6
    for j in iv:
        dv = np.zeros(nv)
        dv[j] = eps
        fd = (p.acceleration(p.q, p.v + dv, tau) - p.acceleration(p.q, p.v - dv, tau)) / (2 * eps)
        an = L[nv:, nv + j]
        # central differences: truncation eps² a''' (~1e-12 x c/s³ ~ 1e-8) plus round-off
        # 1e-16 abs(a)/eps (~1e-8); 1e-5 of the entries' scale is far above both and far below
        # the Coulomb slope's O(1) share
        assert np.abs(an[iv] - fd[iv]).max() < 1e-5 * max(1.0, np.abs(fd[iv]).max()), j
    assert math.isfinite(float(L.sum()))


# -- a real inconsistency the review found: two signs of one null vector ------------------------
#: A SPIDER4 pose inside the workspace analysis's default grid (twice the setup box about its
#: centre) where LAPACK's left singular vector of J⁻¹ has the opposite sign of the cofactor
#: vector (330 of 18948 such poses in that grid, none of 20000 inside the box)
OUTSIDE = np.array([0.32793241, -0.56358479, -0.68012443])


def test_internal_basis_is_the_basis_the_run_records_tau_internal_in(spider4):
    """Robot.internal_basis (the explorer adds its prestress along it) and the closed loop's
    tau_internal (the cofactor vector since session 7) must share one sign: a prestress of
    +25 N m added along internal_basis reads back as +25 N m at every pose, here one where the
    SVD's sign is the other (it read -25 before the fix)."""
    q = spider4.ik(OUTSIDE)
    Jinv = spider4.kin.inverse_jacobian(q, OUTSIDE)
    c = np.array([(-1) ** i * np.linalg.det(np.delete(Jinv, i, axis=0)) for i in range(4)])
    N = spider4.internal_basis(q, OUTSIDE)
    assert N[:, 0] @ c > 0  # the cofactor's sign (by hand from the minors)
    tau = spider4.plant.inverse_dynamics(q, np.zeros(4), np.zeros(4)) + 25.0 * N[:, 0]
    ideal = SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                        velocity_estimator="exact")
    run = simulate(spider4, _Constant(tau), _hold(spider4, OUTSIDE, n=2), sensors=ideal,
                   project_redundancy=False)
    # 1e-6 N m: the minimum-norm torque's own internal part (round-off) and the FK at the
    # measured angles (1e-4 m tolerance, exact here with an ideal encoder)
    assert run.tau_internal[0, 0] == pytest.approx(25.0, abs=1e-6)


def test_linearisation_of_a_fast_joint_has_no_overflow_and_keeps_the_viscous_slope():
    """At 40 rad/s = 800 smoothing widths cosh(800) overflows a float: the linearisation (and
    an etd4 step) must not warn, and the friction's slope there is the viscous coefficient
    alone (the Coulomb part c/s / cosh(800)² ~ 1e-693 by hand): the same column as a plant
    without the Coulomb term."""
    import warnings

    p = load_robot("delta", friction=FR, integrator="etd4", max_step=0.5e-3).plant
    p.reset_actuated(np.array([0.5, 0.6, 0.7]), np.array([40.0, -0.2, 0.3]))
    q, v, tau = p.q.copy(), p.v.copy(), np.zeros(3)
    viscous = Friction(viscous=FR.viscous, coulomb=np.zeros(3), smoothing=FR.smoothing)
    L0 = load_robot("delta", friction=viscous).plant.linearisation(q, v, tau)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        L = p.linearisation(q, v, tau)
        p.step(tau, 1e-3)
    nv, j = p.model.nv, p._iv[0]
    # 1e-9 of the block's scale: the two plants' solves differ by the Coulomb torque's
    # -c tanh(800) = -c in the held torque (round-off of the factorisation, not the slope)
    assert np.abs(L[nv:, nv + j] - L0[nv:, nv + j]).max() < 1e-9 * np.abs(L0[nv:, nv:]).max()
