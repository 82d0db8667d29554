"""Readings of the unstated settings (velocity estimator, feedforward timing, delay, torque
limit, anti-windup, ...) and the batched kinematics behind a study's set-up."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from pkm_pin.control.sensors import AlphaBeta, SensorModel, Sensors, alpha_beta_gains
from pkm_pin.exceptions import ParameterError
from pkm_pin.robot import load_robot, robot_setup
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.scenarios import get_scenario, hold_feedforward, run_scenario, scenario_reference

# -- readings -------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("torque_limit", "none"), ("payload_known", 1), ("velocity", "kalman"),
    ("feedforward", "mean"), ("delay", True), ("delay", 2), ("anti_windup", "on"),
    ("split", 0.5), ("cycle", "fig9"), ("encoder_noise", -1.0), ("encoder_noise", float("nan")),
    ("noise_seed", -1), ("noise_seed", 1.5)])
def test_reading_rejects_a_bad_level_naming_key_value_and_levels(field, value):
    with pytest.raises(ParameterError) as exc:
        Reading(**{field: value})
    msg = str(exc.value)
    assert f"reading.{field}" in msg and "allowed" in msg and "\n" not in msg


def test_reading_from_dict_names_an_unknown_field_and_the_source():
    with pytest.raises(ParameterError, match=r"case\[0\]\.speed.*in f\.toml.*allowed \["):
        Reading.from_dict({"speed": 1}, "f.toml", "case[0]")


def _scenario3(reading, controller="pidff", cycles=1):
    return run_scenario("delta", 3, controller, cycles=cycles, reading=reading)


@pytest.mark.slow
def test_unlimited_torque_exceeds_the_paper_limit_and_the_paper_limit_holds():
    lim = load_robot("delta").params.torque_limit
    paper, free = _scenario3(Reading()), _scenario3(Reading(torque_limit="unlimited"))
    assert np.max(np.abs(paper.tau)) <= lim  # clipped at the limit, exactly
    # The 30 G cycle asks 40.5 N m of the model (README table): well over the 23 N m limit.
    assert np.max(np.abs(free.tau)) > 1.3 * lim
    assert np.isinf(free.meta.torque_limit) and free.meta.reading["torque_limit"] == "unlimited"


class _Recorder:
    """Wraps a controller and keeps every torque it commands."""

    def __init__(self, ctl):
        self.ctl, self.out = ctl, []

    def __getattr__(self, name):
        return getattr(self.ctl, name)

    def reset(self, *a, **k):
        self.ctl.reset(*a, **k)

    def torque(self, k, q, qd):
        tau = self.ctl.torque(k, q, qd)
        self.out.append(np.array(tau))
        return tau


def test_delay_of_one_period_applies_the_previous_command():
    from pkm_pin.control.registry import controller_for
    from pkm_pin.sim.closed_loop import simulate

    robot = load_robot("delta")
    setup = robot.setup
    traj = scenario_reference(robot, setup, get_scenario(setup, 1), cycles=1)
    traj = traj.head(300)
    rec = _Recorder(controller_for(robot, "pidff"))
    run = simulate(robot, rec, traj, reading=Reading(delay=1))
    cmd = np.clip(np.array(rec.out), -23.0, 23.0)
    # Applied torque k = the command of period k-1 (and the first command at k = 0), exactly.
    np.testing.assert_array_equal(run.tau[1:], cmd[:-1])
    np.testing.assert_array_equal(run.tau[0], cmd[0])


def test_exact_velocity_is_the_plants():
    run = _scenario3(Reading(velocity="exact"))
    np.testing.assert_array_equal(run.qd_meas, run.qd)


def test_alpha_beta_gains_are_the_steady_state_kalman_gains():
    """Kalata's closed form against the discrete Riccati equation of the constant-velocity
    model (x = [q, q̇], white acceleration σ_a, measurement σ_v): the two must agree to
    round-off (1e-9 relative covers the DARE solver's)."""
    dt, sa, sv = 1e-3, 1000.0, 1.4e-5
    F = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[dt**2 / 2], [dt]])
    H = np.array([[1.0, 0.0]])
    P = scipy.linalg.solve_discrete_are(F.T, H.T, sa**2 * G @ G.T, np.array([[sv**2]]))
    K = P @ H.T / (H @ P @ H.T + sv**2)
    alpha, beta = alpha_beta_gains(sa * dt**2 / sv)
    np.testing.assert_allclose([alpha, beta], [K[0, 0], K[1, 0] * dt], rtol=1e-9)


def test_alpha_beta_observer_tracks_a_ramp_without_lag():
    """A constant-velocity model has no steady-state error on a ramp: on the 17-bit encoder the
    estimate jitters by the quantisation (±0.05 rad/s measured) but its mean over 1.8 s is the
    slope: the mean error telescopes to one count over the window, 4.8e-5 rad / 1.8 s =
    2.7e-5 rad/s; 1e-4 rad/s bounds it (a lagging filter would be off by a constant)."""
    sm = SensorModel(counts_per_rev=2**17, velocity_cutoff_hz=None,
                     velocity_estimator="alpha-beta", observer_accel_std=100.0)
    s = Sensors(sm, 1e-3)
    assert isinstance(s.estimator, AlphaBeta)
    # λ = 100 x 1e-6 / (2π/2^17/√12) = 7.2: α = 0.966, β = 1.331 (Kalata's formulas).
    np.testing.assert_allclose([s.estimator.alpha, s.estimator.beta], [0.96607, 1.33107],
                               atol=1e-5)
    s.reset(np.zeros(3), np.zeros(3))
    errs = []
    for k in range(1, 2000):
        errs.append(s.measure(np.full(3, 2.0 * k * 1e-3) + np.array([0.0, 1e-5, 2e-5]))[1] - 2.0)
    assert np.max(np.abs(np.mean(errs[200:], axis=0))) < 1e-4


def test_hold_feedforward_is_the_model_at_the_hold_times():
    robot = load_robot("delta")
    setup = robot.setup
    traj = scenario_reference(robot, setup, get_scenario(setup, 3), cycles=1)
    dt = setup.control_period
    model = robot.simplified
    mid = hold_feedforward(model, traj, robot, "hold-mid")
    mean = hold_feedforward(model, traj, robot, "hold-mean")
    assert hold_feedforward(model, traj, robot, "sample") is None
    sample = model.inverse_dynamics_many(traj.q, traj.qd, traj.qdd)
    for k in (10, 200, 400):
        X, Xd, Xdd, _ = traj.plan.sample(traj.t[k] + dt / 2)
        q, qd, qdd = robot.kin.joint_motion(X, Xd, Xdd)
        np.testing.assert_allclose(mid[k], model.inverse_dynamics(q, qd, qdd), rtol=1e-9,
                                   atol=1e-9)
        # The 3-point Gauss mean against a 201-point Simpson mean of the same period. Where the
        # torque is smooth they agree to 1e-8 N m (measured at k = 10, 200); across a jerk switch
        # (a kink of the torque, k = 400) Gauss is off by 3.7e-3 N m, still 780x closer than the
        # value at t_k (2.9 N m off): 1 % of the latter bounds the error everywhere.
        taus = []
        for t in traj.t[k] + np.linspace(0.0, dt, 201):
            X, Xd, Xdd, _ = traj.plan.sample(t)
            taus.append(model.inverse_dynamics(*robot.kin.joint_motion(X, Xd, Xdd)))
        w = np.ones(201)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        ref = (w @ np.array(taus)) / w.sum()
        assert np.max(np.abs(mean[k] - ref)) < 0.01 * np.max(np.abs(sample[k] - ref))
        if k != 400:
            np.testing.assert_allclose(mean[k], ref, atol=1e-6)


def test_anti_windup_changes_nothing_unsaturated_and_bounds_the_integral_saturated():
    # Scenario 1 never saturates (README: peak 3.3 N m of 23): clamp = off, exactly.
    a = run_scenario("delta", 1, "pidff", cycles=1)
    b = run_scenario("delta", 1, "pidff", cycles=1, reading=Reading(anti_windup="clamp"))
    np.testing.assert_array_equal(a.tau, b.tau)
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for

    robot = load_robot("delta")
    n = 200
    ref = JointReference(np.full((n, 3), 0.5), np.zeros((n, 3)), np.zeros((n, 3)))
    outs = {}
    for mode in ("off", "clamp"):
        ctl = controller_for(robot, "pidff", anti_windup=mode)
        ctl.reset(ref, 1e-3, torque_limit=5.0)
        for k in range(n):  # a constant 0.1 rad error that the drives cannot correct
            ctl.torque(k, np.full(3, 0.4), np.zeros(3))
        outs[mode] = ctl.integral.copy()
    # Off: ∫e = 0.1 rad x 0.2 s; clamp: the first period's Kp e already exceeds 5 N m, so the
    # integral never moves.
    np.testing.assert_allclose(outs["off"], 0.02, rtol=1e-9)
    np.testing.assert_array_equal(outs["clamp"], 0.0)


@pytest.mark.slow
def test_reading_sets_the_model_sensors_and_cycle():
    r = run_scenario("delta", 2, "ff-st-smc", cycles=1,
                     reading=Reading(payload_known=True, split="2/3", encoder_noise=1.0,
                                     noise_seed=4))
    assert r.meta.controller_model == {"split": 2.0 / 3.0, "payload_kg": 0.21}
    counts = robot_setup("delta").counts_per_rev
    assert r.meta.sensors["noise_std"] == pytest.approx(2 * np.pi / counts)
    assert r.meta.sensors["seed"] == 4
    setup = robot_setup("delta")
    robot = load_robot("delta")
    sc1 = get_scenario(setup, 1)
    fig8 = scenario_reference(robot, setup, sc1, 1, cycle="fig8")
    np.testing.assert_allclose(fig8.spec["waypoints_m"][0], setup.paper_picks[0])
    # 1.5 m/s is out of reach on Fig. 8's spans at 2.5 G: the shortest move (158.7 mm) reaches
    # 1363 mm/s at most (bisection; 1.36 plans, 1.37 does not).
    assert 1.36 <= fig8.spec["speed_m_s"] < 1.37
    one = scenario_reference(robot, setup, sc1, 1, cycle="1s")
    # Two of the four pairs at 2.5 G: 4 moves of 0.234 s (the widened cycle is 1.862 s).
    assert abs(one.spec["cycle_duration_s"] - 1.0) < 0.1 and len(one.spec["waypoints_m"]) == 4


def test_a_reading_that_does_not_apply_is_refused():
    with pytest.raises(ParameterError, match="pick-and-place scenarios only"):
        run_scenario("spider4", 1, "pidff", cycles=1, reading=Reading(cycle="fig8"))


# -- batched kinematics ------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_batched_kinematics_equal_the_scalar_ones(name):
    robot = load_robot(name)
    k, setup = robot.kin, robot.setup
    rng = np.random.default_rng(1)
    X = setup.workspace_low + rng.uniform(0, 1, (50, 3)) * (setup.workspace_high
                                                             - setup.workspace_low)
    Xd, Xdd = rng.normal(0, 1, (50, 3)), rng.normal(0, 50, (50, 3))
    q, qd, qdd = k.joint_motion_many(X, Xd, Xdd)
    for i in range(50):
        # Same formulas, other summation order: round-off only (q̈ ~ 1e3 rad/s² here).
        for a, b in zip((q[i], qd[i], qdd[i]), k.joint_motion(X[i], Xd[i], Xdd[i]), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(k.fk_many(q), X, atol=1e-12)
    tau = robot.simplified.inverse_dynamics_many(q, qd, qdd)
    for i in range(0, 50, 7):
        np.testing.assert_allclose(tau[i], robot.simplified.inverse_dynamics(q[i], qd[i], qdd[i]),
                                   rtol=1e-11, atol=1e-9)


def test_batched_ik_raises_the_scalar_error_of_the_first_failing_sample():
    from pkm_pin.exceptions import UnreachableError

    k = load_robot("delta").kin
    X = np.array([[0.0, 0.0, -0.45], [0.0, 0.0, -2.0], [0.0, 0.0, -3.0]])
    with pytest.raises(UnreachableError) as batched:
        k.ik_many(X)
    with pytest.raises(UnreachableError) as scalar:
        k.ik(X[1])
    assert str(batched.value) == str(scalar.value)


def test_energy_per_cycle_and_per_second():
    run = _scenario3(Reading(), cycles=2)
    m = run.metrics()
    assert m.E_tau_per_cycle == pytest.approx(m.E_tau / 2, rel=1e-15)
    assert m.E_tau_per_s == pytest.approx(m.E_tau / (len(run.t) * 1e-3), rel=1e-15)
