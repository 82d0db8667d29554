"""The exponential integrator ``etd4`` (Cox-Matthews ETDRK4 around the plant's linearisation):
its matrix functions, its order, a hinge mass-spring-damper against its closed form, and the
loop closure of the compliant Delta under it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg
from helpers import compliant_robot, delta_with_setup_section

import pkm_pin
from pkm_pin.dynamics.integrators import INTEGRATORS, ExponentialRK4, phi_functions
from pkm_pin.dynamics.mechanism import Mechanism
from pkm_pin.dynamics.plant import Plant, Springs
from pkm_pin.exceptions import DivergenceError, ParameterError
from pkm_pin.reference.motion import G0, PointToPointCycle
from pkm_pin.robot import robot_setup

CYCLE_30G = PointToPointCycle(robot_setup("delta").model_error_points, 30 * G0)


def _bench_torques(n, dt=1e-3):
    """The rigid Delta's inverse-dynamics torques of the 30 G cycle, held per 1 ms (the
    torques tools/bench_plant.py --compliant drives the compliant plant with)."""
    rigid = pkm_pin.load_robot("delta")
    taus = [rigid.plant.inverse_dynamics(*rigid.kin.joint_motion(*CYCLE_30G.sample((k + .5) * dt)))
            for k in range(n)]
    X0, Xd0, _ = CYCLE_30G.sample(0.0)
    q0, qd0, _ = rigid.kin.joint_motion(X0, Xd0, np.zeros(3))
    return taus, q0, qd0


def _open_loop(h, integrator, taus, q0, qd0, dt=1e-3):
    robot = compliant_robot(max_step=h, integrator=integrator)
    plant = robot.plant
    plant.reset_actuated(q0, qd0)
    qs, drift = [], []
    for tau in taus:
        drift.append(plant.step(tau, dt).drift)
        qs.append(plant.q.copy())
    return np.array(qs), np.array(drift), plant


def test_phi_functions_are_the_augmented_matrix_exponential():
    """φ₀..φ₃ of h L (and φ₀, φ₁ of h L / 2), L the compliant Delta's linearisation at a moving
    state, h = 0.25 ms (h ω = 7 on its 4.4 kHz hinge modes, a norm of 2e5 before balancing),
    against scipy's expm of the block matrix [[A, I, 0, 0], [0, 0, I, 0], [0, 0, 0, I], 0],
    whose first block row is [φ₀, φ₁, φ₂, φ₃](A) (Higham, Functions of Matrices, §10.7).
    Measured agreement <= 7.2e-13 relative to each block's largest entry (1e-14 at h/2);
    asserted 1e-10 (the two algorithms' own round-off on a balanced norm ~13, with margin)."""
    robot = compliant_robot()
    plant = robot.plant
    q = plant.static_equilibrium(robot.ik(np.array([0.02, -0.03, -0.45])))
    v = plant.mech.complete_velocity(q, np.array([1.0, -2.0, 0.5]), still=plant.springs.idx_v)
    A = 0.25e-3 * plant.linearisation(q, v, np.array([1.0, -0.5, 0.2]))
    n = len(A)
    big = np.zeros((4 * n, 4 * n))
    big[:n, :n] = A
    for k in range(3):
        big[k * n:(k + 1) * n, (k + 1) * n:(k + 2) * n] = np.eye(n)
    ref = scipy.linalg.expm(big)[:n]
    ref_half = scipy.linalg.expm(0.5 * A)
    P, half = phi_functions(A)
    for k in range(4):
        blk = ref[:, k * n:(k + 1) * n]
        assert np.abs(P[k] - blk).max() <= 1e-10 * np.abs(blk).max()
    assert np.abs(half[0] - ref_half).max() <= 1e-10 * np.abs(ref_half).max()
    # φ₁(A/2) A/2 = φ₀(A/2) - I: the half-step function from its own exponential.
    assert np.abs(half[1] @ (0.5 * A) - (ref_half - np.eye(n))).max() <= \
        1e-10 * np.abs(ref_half).max()


def test_spring_linearisation_is_the_hinges_part_of_the_jacobian_and_its_phi_functions():
    """The compliant plant's etd4 linear part: ∂a/∂τ read from the KKT factorisation's inverse
    equals computeConstraintDynamicsDerivatives' on the hinge columns (measured 8e-11 relative:
    the proximal damping mu = 1e-8; asserted 1e-8), and the φ functions made on the 18 hinge
    states equal the general algorithm's on the full 60 x 60 L (measured 3.6e-15; asserted
    1e-11, the general algorithm's own accuracy on this L)."""
    robot = compliant_robot()
    plant = robot.plant
    sp = plant.springs
    q = plant.static_equilibrium(robot.ik(np.array([0.02, -0.03, -0.45])))
    v = plant.mech.complete_velocity(q, np.array([1.0, -2.0, 0.5]), still=sp.idx_v)
    tau = np.array([1.0, -0.5, 0.2])
    lin = plant.spring_linearisation(q, v, tau)
    m, d = plant.model, plant.data
    pin.constraintDynamics(m, d, q, v, plant.joint_torque(v, tau, q), plant.cmodels,
                           plant.cdatas, plant.prox)
    pin.computeConstraintDynamicsDerivatives(m, d, plant.cmodels, plant.cdatas, plant.prox)
    g = d.ddq_dtau[:, sp.idx_v]
    assert np.abs(lin.G - g).max() <= 1e-8 * np.abs(g).max()
    h = 0.25e-3
    P, half = lin.phi(h)
    Pf, Hf = phi_functions(h * lin.matrix())
    for a, b in [*zip(P, Pf, strict=True), *zip(half, Hf, strict=True)]:
        assert np.abs(a - b).max() <= 1e-11 * np.abs(b).max()


def _hinge_plant(k, c, m, h, integrator="etd4"):
    """One hinge as a mass-spring-damper: a prismatic 'motor' along x (a 1 kg carriage) carrying
    a prismatic 'hinge' along y (mass m) with a spring k and damper c; no gravity, no closure.
    The two axes are orthogonal and nothing rotates, so the mass matrix is diag(1 + m, m) and
    the hinge is exactly m ÿ + c ẏ + k y = 0."""
    model = pin.Model()
    model.gravity.linear[:] = 0.0
    j1 = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "motor")
    model.appendBodyToJoint(j1, pin.Inertia(1.0, np.zeros(3), 1e-3 * np.eye(3)),
                            pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelPY(), pin.SE3.Identity(), "hinge")
    model.appendBodyToJoint(j2, pin.Inertia(m, np.zeros(3), 1e-6 * np.eye(3)), pin.SE3.Identity())
    mech = Mechanism(model, [], ["motor"])
    springs = Springs(np.array([1]), np.array([1]), np.array([k]), np.array([c]))
    return Plant(mech, springs=springs, max_step=h, integrator=integrator)


@pytest.mark.parametrize("zeta", [0.0, 0.047])
def test_etd4_gives_the_hinge_oscillators_closed_form_and_energy(zeta):
    """The hinge at 4.4 kHz (the compliant arm's highest mode), undamped and at its damping
    ratio 4.7 %, with a step of 0.25 ms (h ω = 6.9, beyond RK4's stability limit 2.8: RK4
    diverges here). The closed form y(t) = e^(-ζωt)(y₀ cos ω_d t + ζω y₀/ω_d sin ω_d t); the
    energy ½ m ẏ² + ½ k y² constant (ζ = 0) or decaying as the closed form's. On a linear system
    etd4 is the exact flow up to its matrix functions' round-off: measured 6e-13 (undamped) and
    2e-15 (damped) of y₀ over 0.1 s (400 steps, 440 periods); asserted 1e-9 of y₀, far above
    that round-off and far below what a step-limited scheme makes of this mode (RK4 at its
    stable 0.05 ms: 1.0 y₀ off undamped, 0.2 y₀ damped, after 0.1 s: it damps the mode away)."""
    m, f = 0.02, 4400.0
    w = 2 * math.pi * f
    k, c = m * w * w, 2 * zeta * m * w
    h, y0, n = 0.25e-3, 1e-4, 400
    plant = _hinge_plant(k, c, m, h)
    plant.reset(np.array([0.0, y0]), np.zeros(2))
    t = h * np.arange(1, n + 1)
    wd = w * math.sqrt(1 - zeta**2)
    env = np.exp(-zeta * w * t)
    y = env * (y0 * np.cos(wd * t) + zeta * w * y0 / wd * np.sin(wd * t))
    yd = -env * (w * w * y0 / wd) * np.sin(wd * t)
    got = np.empty((n, 2))
    for i in range(n):
        plant.step(np.zeros(1), h)
        got[i] = plant.q[1], plant.v[1]
    assert np.abs(got[:, 0] - y).max() <= 1e-9 * y0
    assert np.abs(got[:, 1] - yd).max() <= 1e-9 * y0 * w
    energy = 0.5 * m * got[:, 1] ** 2 + 0.5 * k * got[:, 0] ** 2
    exact = 0.5 * m * yd**2 + 0.5 * k * y**2
    e0 = 0.5 * k * y0**2
    assert np.abs(energy - exact).max() <= 1e-8 * e0
    if zeta == 0.0:
        assert np.ptp(energy) <= 1e-8 * e0
    # The carriage is untouched (the axes are orthogonal).
    assert abs(plant.q[0]) < 1e-15
    rk4 = _hinge_plant(k, c, m, h, "rk4")
    rk4.reset(np.array([0.0, y0]), np.zeros(2))
    with pytest.raises(DivergenceError):
        for _ in range(n):
            rk4.step(np.zeros(1), h)


def test_etd4_is_fourth_order():
    """The rigid Delta on 0.2 s of the 30 G cycle (as rk2's and ralston3's tests), one
    linearisation for the whole run (refresh 1 s: the remainder N = F - L u then carries the
    whole nonlinearity, so every stage counts), against RK4 at 0.0625 ms: halving the step from
    0.5 to 0.25 ms divides the error by ~2⁴ (measured 15.95; 15.85 from 1 to 0.5 ms). Seen
    failing: a third stage without its 2N(b) - N(y) correction gives 4.2, a second stage on
    N(y) instead of N(a) 4.2 (order 2). On the compliant Delta the ratios are not yet
    asymptotic at these steps with one fixed linearisation (measured with the full Jacobian:
    4.4, 112, 12.7 from 0.5 to 0.0625 ms): the rigid Delta is the smooth case."""
    rigid = pkm_pin.load_robot("delta")
    dt = 1e-3
    taus = [rigid.plant.inverse_dynamics(*rigid.kin.joint_motion(*CYCLE_30G.sample((k + .5) * dt)))
            for k in range(200)]
    X0, Xd0, _ = CYCLE_30G.sample(0.0)
    q0, qd0, _ = rigid.kin.joint_motion(X0, Xd0, np.zeros(3))

    def run(h, integrator):
        plant = pkm_pin.load_robot("delta", max_step=h, integrator=integrator).plant
        if integrator == "etd4":
            plant._step.refresh = 1.0  # one linearisation, at the start
        plant.reset_actuated(q0, qd0)
        qs = []
        for tau in taus:
            plant.step(tau, dt)
            qs.append(plant.q_act)
        return np.array(qs)
    ref = run(0.0625e-3, "rk4")
    err = [np.abs(run(h, "etd4") - ref).max() for h in (0.5e-3, 0.25e-3)]
    assert 12.0 < err[0] / err[1] < 20.0, err


def test_etd4_keeps_the_compliant_delta_closed_and_is_deterministic():
    """22 ms of the compliant Delta at 0.25 ms steps (5x RK4's 0.05 ms, past its stability
    limit): the closure drift of every step within the plant's residual bound (1 um; measured
    1.1e-8 m), and the same run twice from a reset gives the same bytes (the integrator's
    linearisation is forgotten on reset; 88 substeps are no multiple of its 20-substep refresh,
    so a kept one would differ: seen failing without the reset)."""
    taus, q0, qd0 = _bench_torques(22)
    qs, drift, plant = _open_loop(0.25e-3, "etd4", taus, q0, qd0)
    assert drift.max() <= plant.residual_bound
    assert np.all(np.isfinite(qs))
    plant.reset_actuated(q0, qd0)
    again = []
    for tau in taus:
        plant.step(tau, 1e-3)
        again.append(plant.q.copy())
    assert np.array_equal(np.array(again), qs)


def test_etd4_is_registered_and_needs_a_euclidean_tree():
    """etd4 integrates q + dq: a tree with a spherical joint (a quaternion) is refused by name."""
    assert "etd4" in INTEGRATORS.names() and INTEGRATORS.get("etd4") is ExponentialRK4
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "motor")
    model.appendBodyToJoint(j1, pin.Inertia.Random(), pin.SE3.Identity())
    j2 = model.addJoint(j1, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.appendBodyToJoint(j2, pin.Inertia.Random(), pin.SE3.Identity())
    with pytest.raises(ParameterError, match=r"integrator.*etd4.*revolute and prismatic"):
        Plant(Mechanism(model, [], ["motor"]), integrator="etd4")


def test_friction_band_is_where_the_coulomb_tanh_turns():
    """The plant's rough-spot test for etd4: an actuated joint within 5 smoothing widths of zero
    velocity (tanh(5) = 0.99991: outside it the Coulomb term is constant to 1e-4) or changing
    sign along the step. Smoothing 0.05 rad/s: 0.2 rad/s is inside, 0.3 outside."""
    from pkm_pin.dynamics.plant import Friction

    fr = Friction(np.full(3, 0.01), np.full(3, 0.05), 0.05)
    plant = compliant_robot(friction=fr, integrator="etd4").plant
    iv = plant._iv
    v = np.zeros(plant.model.nv)
    out, inside, flip = v.copy(), v.copy(), v.copy()
    out[iv] = [0.3, -0.3, 1.0]
    inside[iv] = [0.3, -0.2, 1.0]
    flip[iv] = [-0.3, -0.3, 1.0]
    assert not plant._in_friction_band(out, out)
    assert plant._in_friction_band(out, inside)
    assert plant._in_friction_band(out, flip)
    nofric = compliant_robot(integrator="etd4").plant
    assert not nofric._in_friction_band(v, v)


def test_a_rough_step_is_redone_as_rk4_substeps_to_the_bit():
    """A step the rough-spot test flags is the RK4 substeps of at most fine_step: with the test
    always true, one 0.25 ms etd4 step of the compliant Delta equals five RK4 steps of 50 us
    (the setup's step) exactly (the same function on the same numbers)."""
    taus, q0, qd0 = _bench_torques(1)
    a = compliant_robot(max_step=0.25e-3, integrator="etd4").plant
    a._step.rough = lambda *vs: True
    b = compliant_robot(max_step=50e-6).plant
    for p in (a, b):
        p.reset_actuated(q0, qd0)
        p.step(taus[0], 0.25e-3)
    assert np.array_equal(a.q, b.q) and np.array_equal(a.v, b.v)
    assert a._step.stats["redone"] == 1 and a._step.stats["substeps_redone"] == 5


def test_setup_files_plant_integrator_is_the_runs_integrator(tmp_path, monkeypatch):
    # [plant] integrator in a setup file chooses the integrator of every scenario run of that
    # robot: the run file records the plant's integrator (sim.closed_loop's metadata).
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    delta_with_setup_section(tmp_path, '[plant]\nintegrator = "rk2"')
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    out = tmp_path / "r.npz"
    assert main(["simulate", "delta", "--scenario", "1", "--controller", "pidff", "--cycles",
                 "1", "--out", str(out), "-q"]) == 0
    assert Run.load(out).meta.plant["integrator"] == "rk2"


@pytest.mark.parametrize("value, allowed", [('"rk5"', "one of "), ("4", "an integrator's name")])
def test_an_unknown_plant_integrator_is_one_line_naming_the_file_and_key(tmp_path, monkeypatch,
                                                                         capsys, value, allowed):
    from pkm_pin.ui.cli import main

    setup = delta_with_setup_section(tmp_path, f"[plant]\nintegrator = {value}")
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    code = main(["simulate", "delta", "--scenario", "1", "--cycles", "1", "--out",
                 str(tmp_path / "r.npz"), "-q"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert "plant.integrator" in err[0] and str(setup) in err[0] and allowed in err[0], err
    if value == '"rk5"':
        assert all(n in err[0] for n in ("rk4", "rk2", "ralston3", "etd4")), err
