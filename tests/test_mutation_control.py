"""Behaviour tests of pkm_pin.control written against the survivors of a mutation run
(docs/mutation.md, issue 15): the validation messages name key, value and what is allowed, the
stability conditions are strict inequalities, the sensor noise has the stated distribution, and
the setup/estimator plumbing passes every argument on."""

from __future__ import annotations

import dataclasses
import types

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control.base import JointReference
from pkm_pin.control.gains import PIDGains, STSMCGains
from pkm_pin.control.registry import controller_for, make_controller, setup_gains
from pkm_pin.control.sensors import LowPassDifference, SensorModel, Sensors, VelocityEstimator
from pkm_pin.control.stability import STConditions, check_super_twisting
from pkm_pin.description.setup import GainTable
from pkm_pin.exceptions import ParameterError
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.robot import robot_setup

DT = 1e-3


def _message(exc_info) -> str:
    return str(exc_info.value)


# --- stability.py: eq. 11 and det Q~ > 0 are strict -------------------------------------------

def test_st_conditions_fail_at_equality_of_the_k2_bound():
    # eq. 11 is k2 > bound: k2 exactly at the bound is not enough.
    c = STConditions(k1=1.0, k2=2.0, eps=0.0, k1_bound=0.0, k2_bound=2.0, det_Q=1.0)
    assert not c.ok
    assert c.failures() == ["k2 = 2 must exceed k1 (5 eps k1 + 4 eps^2)/(2 (k1 - 2 eps)) = 2"]


def test_st_conditions_fail_at_a_singular_q_tilde():
    # Q~ must be positive definite: det Q~ = 0 fails.
    c = STConditions(k1=1.0, k2=3.0, eps=0.0, k1_bound=0.0, k2_bound=2.0, det_Q=0.0)
    assert not c.ok
    assert c.failures() == ["det Q~ = 0 must be > 0"]


@pytest.mark.parametrize("gains", [(0.0, 1.0, 0.0), (1.0, -1.0, 0.0), (1.0, 1.0, -0.1)])
def test_check_super_twisting_names_the_bad_gains(gains):
    with pytest.raises(ParameterError) as ei:
        check_super_twisting(*gains)
    assert _message(ei) == (f"parameter 'super-twisting gains' = {gains!r}: "
                            "need k1 > 0, k2 > 0, eps >= 0")


# --- base.py: the controller interface ---------------------------------------------------------

def _reference(n_samples=4, n=3, short_qd=False):
    q = np.zeros((n_samples, n))
    qd = np.zeros((n_samples - 1 if short_qd else n_samples, n))
    return JointReference(q=q, qd=qd, qdd=np.zeros((n_samples, n)))


def _pid(delta):
    return make_controller("pidff", delta.simplified, PIDGains(Kp=1.0, Kd=1.0, Ki=1.0))


@pytest.mark.parametrize("dt", [0.0, -1e-3])
def test_reset_refuses_a_non_positive_period(delta, dt):
    with pytest.raises(ParameterError) as ei:
        _pid(delta).reset(_reference(), dt)
    assert _message(ei) == f"parameter 'dt' = {dt!r}: must be > 0 [s]"
    assert (ei.value.key, ei.value.value) == ("dt", dt)


def test_feedforward_refuses_a_reference_of_unequal_lengths(delta):
    # q, qd, qdd must be sampled at the same instants: one sample short is an error, not a
    # silently truncated feedforward.
    with pytest.raises(ValueError):
        _pid(delta).reset(_reference(short_qd=True), DT)


# --- gains.py: every message names the gain, its value and the rule ----------------------------

def test_non_numeric_gain_is_named_with_its_value():
    with pytest.raises(ParameterError) as ei:
        PIDGains(Kp="stiff", Kd=1.0, Ki=1.0)
    assert _message(ei) == ("parameter 'PIDGains.Kp' = 'stiff': "
                            "must be a number or a list of numbers")


def test_matrix_gain_is_named_with_its_value():
    with pytest.raises(ParameterError) as ei:
        PIDGains(Kp=[[1, 2], [3, 4]], Kd=1.0, Ki=1.0)
    assert (ei.value.key, ei.value.value) == ("PIDGains.Kp", [[1, 2], [3, 4]])
    assert ei.value.allowed.startswith("must be a scalar or a vector of")


@pytest.mark.parametrize("field, value, rule", [
    ("Kp", -1.0, "> 0"), ("Kp", 0.0, "> 0"), ("Kd", -1.0, ">= 0"), ("Ki", np.inf, ">= 0")])
def test_out_of_range_gain_is_named_with_its_value(field, value, rule):
    kw = {"Kp": 1.0, "Kd": 1.0, "Ki": 1.0, field: value}
    with pytest.raises(ParameterError) as ei:
        PIDGains(**kw)
    assert _message(ei) == f"parameter 'PIDGains.{field}' = [{value!r}]: gains must be finite and {rule}"


def test_zero_is_allowed_exactly_for_the_listed_gains():
    assert PIDGains(Kp=1.0, Kd=0.0, Ki=0.0).Kd.tolist() == [0.0]
    assert STSMCGains(Lambda=1.0, K1=0.0, K2=1.0, K3=1.0).K1.tolist() == [0.0]


def test_gain_vector_of_the_wrong_size_for_the_robot():
    g = STSMCGains(Lambda=[1.0, 2.0], K1=0.0, K2=1.0, K3=1.0)
    with pytest.raises(ParameterError) as ei:
        g.for_joints(3)
    assert _message(ei) == ("parameter 'STSMCGains.Lambda' = [1.0, 2.0]: "
                            "needs 1 or 3 values for a 3-actuator robot")


# --- registry.py: gains from the setup file ----------------------------------------------------

def _stub_robot(setup, n=3):
    """What setup_gains uses of a robot: its setup and its number of actuators."""
    return types.SimpleNamespace(require_setup=lambda what: setup, n=n)


def _with_pid_gains(values):
    setup = robot_setup("delta")
    gains = {**setup.gains, "pidff": GainTable("pidff", values, "test")}
    return dataclasses.replace(setup, gains=gains)


def test_setup_gains_with_wrong_names_lists_them_and_the_file():
    setup = _with_pid_gains({"Kp": 1.0, "Kd": 1.0})
    with pytest.raises(ParameterError) as ei:
        setup_gains(_stub_robot(setup), "pidff")
    e = ei.value
    assert (e.key, e.value, e.source) == ("gains.pidff", ["Kd", "Kp"], setup.file)
    assert e.allowed == "pidff takes exactly ['Kp', 'Kd', 'Ki']"
    assert setup.file.endswith("delta.setup.toml")


@pytest.mark.parametrize("values, allowed", [
    ({"Kp": -1.0, "Kd": 1.0, "Ki": 1.0}, "gains must be finite and > 0"),
    ({"Kp": [1.0, 2.0], "Kd": 1.0, "Ki": 1.0}, "needs 1 or 3 values for a 3-actuator robot")])
def test_setup_gains_with_a_bad_value_names_table_rule_and_file(values, allowed):
    setup = _with_pid_gains(values)
    with pytest.raises(ParameterError) as ei:
        setup_gains(_stub_robot(setup), "pidff")
    e = ei.value
    assert (e.key, e.value, e.allowed, e.source) == ("gains.pidff", values, allowed, setup.file)
    assert "delta.setup.toml" in str(e)


def test_setup_gains_of_a_robot_without_setup_says_what_needs_it(delta_params):
    robot = pkm_pin.load_robot(params=delta_params)
    with pytest.raises(ParameterError) as ei:
        setup_gains(robot, "ff-st-smc")
    assert "the ff-st-smc gains needs the robot's setup file" in _message(ei)


def test_controller_for_uses_the_model_it_is_given(delta):
    other = SimplifiedModel(delta.params, delta.kin, split=0.25, payload=0.1)
    assert controller_for(delta, "pidff", model=other).model is other
    assert controller_for(delta, "pidff").model is delta.simplified


# --- sensors.py --------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, message", [
    ({"counts_per_rev": 0}, "parameter 'counts_per_rev' = 0: "
                            "must be a positive integer or None (ideal encoder)"),
    ({"noise_std": -1.0}, "parameter 'noise_std' = -1.0: must be a finite number >= 0 [rad]"),
    ({"velocity_cutoff_hz": 0.0}, "parameter 'velocity_cutoff_hz' = 0.0: "
                                  "must be a finite number > 0 [Hz] or None (no filter)"),
    ({"seed": -1}, "parameter 'seed' = -1: must be an integer >= 0")])
def test_sensor_model_messages_name_key_value_and_rule(kw, message):
    args = {"counts_per_rev": None, "velocity_cutoff_hz": None, **kw}
    with pytest.raises(ParameterError) as ei:
        SensorModel(**args)
    assert _message(ei) == message


def test_sensor_model_accepts_the_smallest_valid_values():
    # One count per revolution and a sub-hertz cut-off are odd but valid (> 0).
    m = SensorModel(counts_per_rev=1, velocity_cutoff_hz=0.5)
    assert m.resolution == pytest.approx(2 * np.pi)
    est = LowPassDifference(DT, 0.5)
    assert est.alpha == pytest.approx(1.0 - np.exp(-2.0 * np.pi * 0.5 * DT))


def test_sensor_model_from_setup_copies_the_sensors_section():
    setup = robot_setup("delta")
    # delta.setup.toml [sensors]: 131072 counts, lowpass-difference at 200 Hz.
    m = SensorModel.from_setup(setup)
    assert (m.counts_per_rev, m.velocity_cutoff_hz, m.velocity_estimator, m.noise_std,
            m.seed) == (131072, 200.0, "lowpass-difference", 0.0, 0)
    other = dataclasses.replace(setup, velocity_estimator="difference")
    m = SensorModel.from_setup(other, noise_std=1e-4, seed=3)
    assert (m.velocity_estimator, m.noise_std, m.seed) == ("difference", 1e-4, 3)


def test_sensor_model_from_setup_names_an_unknown_estimator_and_the_file():
    setup = dataclasses.replace(robot_setup("delta"), velocity_estimator="lowpas-difference")
    with pytest.raises(ParameterError) as ei:
        SensorModel.from_setup(setup)
    e = ei.value
    assert (e.key, e.value, e.source) == ("sensors.velocity_estimator", "lowpas-difference",
                                          setup.file)
    assert e.allowed.startswith("unknown velocity estimator 'lowpas-difference'")
    assert "did you mean 'lowpass-difference'" in e.allowed


def test_lowpass_estimator_starts_from_the_given_velocity():
    # First update after reset(q0, qd0) with raw difference v: qd = qd0 + alpha (v - qd0).
    q0, qd0, v = np.array([0.1, 0.2, 0.3]), np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.0, -1.0])
    alpha = 1.0 - np.exp(-2.0 * np.pi * 200.0 * DT)
    est = LowPassDifference(DT, 200.0)
    est.reset(q0, qd0)
    np.testing.assert_allclose(est.update(q0 + v * DT), qd0 + alpha * (v - qd0), rtol=1e-9)
    raw = VelocityEstimator(DT, None)
    raw.reset(q0, qd0)
    np.testing.assert_allclose(raw.update(q0 + v * DT), v, rtol=1e-9)


def test_sensors_reset_passes_the_initial_velocity_to_the_estimator():
    q0, qd0 = np.array([0.1, 0.2, 0.3]), np.array([1.0, -2.0, 0.5])
    alpha = 1.0 - np.exp(-2.0 * np.pi * 200.0 * DT)
    s = Sensors(SensorModel(counts_per_rev=None, velocity_cutoff_hz=200.0), DT)
    s.reset(q0, qd0)
    q, qd = s.measure(q0)  # no motion: raw difference 0, qd = (1 - alpha) qd0
    np.testing.assert_array_equal(q, q0)
    np.testing.assert_allclose(qd, (1.0 - alpha) * qd0, rtol=1e-12)


def test_position_noise_is_zero_mean_gaussian_of_the_given_std_per_joint():
    sigma, n = 1e-3, 4000
    s = Sensors(SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                            velocity_estimator="difference", noise_std=sigma, seed=11), DT)
    q_true = np.array([0.3, -0.2, 0.1])
    s.reset(q_true)
    noise = np.array([s.measure(q_true)[0] - q_true for _ in range(n)])
    # Sample statistics of n draws: mean within 5 sigma/sqrt(n), std within 10 % (its relative
    # spread is 1/sqrt(2n) = 1.1 %), cross-joint correlation below 0.15 (spread 1/sqrt(n) = 1.6 %).
    assert np.all(np.abs(noise.mean(axis=0)) < 5 * sigma / np.sqrt(n))
    np.testing.assert_allclose(noise.std(axis=0), sigma, rtol=0.1)
    corr = np.corrcoef(noise.T)
    assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 0.15)


def test_noise_is_added_before_the_encoder_quantisation():
    # With noise, the measure is still a multiple of the encoder step.
    m = SensorModel(counts_per_rev=4096, velocity_cutoff_hz=None, noise_std=1e-3, seed=5)
    s = Sensors(m, DT)
    s.reset(np.zeros(3))
    q = np.array([s.measure(np.array([0.1, 0.2, 0.3]))[0] for _ in range(50)])
    steps = q / m.resolution
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert np.ptp(q) > 0  # the noise (about 0.7 steps) moves the count


def test_measured_angles_are_floats_even_for_integer_input():
    # An ideal noiseless encoder returns the angles unchanged, but as float [rad]: integer
    # input must not leak an integer array into the controller's arithmetic.
    s = Sensors(SensorModel(counts_per_rev=None, velocity_cutoff_hz=None), DT)
    s.reset([0, 1, 2])
    q, qd = s.measure([0, 1, 3])
    assert q.dtype == np.float64 and q.tolist() == [0.0, 1.0, 3.0]
    np.testing.assert_allclose(qd, [0.0, 0.0, 1.0 / DT])


def test_a_matrix_gain_is_refused_with_a_readable_message():
    """A 2-D gain: the message once read 'a vector of None per-joint gains' (found by the
    mutation audit: `_gain`'s joint count was never passed)."""
    from pkm_pin.control.gains import PIDGains
    from pkm_pin.exceptions import ParameterError

    with pytest.raises(ParameterError) as exc:
        PIDGains(Kp=[[1.0, 2.0]], Kd=1.0, Ki=1.0)
    assert str(exc.value) == ("parameter 'PIDGains.Kp' = [[1.0, 2.0]]: must be a scalar or a "
                              "vector of per-joint gains")


# -- anti-windup of the super-twisting laws, the exact and alpha-beta estimators ---------------

@pytest.mark.parametrize("name", ["ff-st-smc", "ct-st-smc"])
def test_super_twisting_clamp_freezes_w_while_saturated(name):
    """A constant 0.1 rad error the drives cannot correct (limit 5 N m): without anti-windup w
    integrates K3 sign(s) dt every period; with the clamp it stays at 0 (the first output is
    already beyond the limit, with the sign of the increment)."""
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for

    robot = pkm_pin.load_robot("delta")
    n = 100
    q_ref = robot.ik(np.array([0.0, 0.0, -0.45]))
    ref = JointReference(np.tile(q_ref, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    w = {}
    for mode in ("off", "clamp"):
        ctl = controller_for(robot, name, anti_windup=mode)
        ctl.reset(ref, 1e-3, torque_limit=5.0)
        for k in range(n):
            ctl.torque(k, q_ref - 0.1, np.zeros(3))
        w[mode] = ctl.w.copy()
    K3 = np.asarray(ctl.g["K3"])
    np.testing.assert_allclose(w["off"], n * 1e-3 * K3 * np.ones(3), rtol=1e-12)
    np.testing.assert_array_equal(w["clamp"], 0.0)


def test_exact_velocity_is_the_true_velocity_and_needs_it():
    from pkm_pin.control.sensors import ExactVelocity

    est = ExactVelocity(1e-3, None)
    est.reset(np.zeros(3))
    qd = np.array([0.5, -1.0, 2.0])
    out = est.update(np.ones(3), qd)
    np.testing.assert_array_equal(out, qd)
    out[0] = 99.0  # a copy: the estimator's state is its own
    np.testing.assert_array_equal(est.qd, qd)
    np.testing.assert_array_equal(est.q_prev, np.ones(3))
    with pytest.raises(ParameterError) as err:
        est.update(np.ones(3))
    assert (err.value.key, err.value.value) == ("velocity_estimator", "exact")
    assert err.value.allowed == "needs the true velocity: Sensors.measure(q_true, qd_true)"


def test_alpha_beta_needs_its_acceleration_std_and_is_the_raw_difference_when_ideal():
    import warnings

    from pkm_pin.control.sensors import AlphaBeta, SensorModel

    for sm in (None, SensorModel(counts_per_rev=1000, velocity_cutoff_hz=None)):
        with pytest.raises(ParameterError) as err:
            AlphaBeta(1e-3, None, sm)
        assert (err.value.key, err.value.value, err.value.allowed) == (
            "observer_accel_std", None, "the alpha-beta observer needs it [rad/s²]")
    ideal = SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                        velocity_estimator="alpha-beta", observer_accel_std=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by the zero measurement noise
        est = AlphaBeta(1e-3, None, ideal)
    assert (est.alpha, est.beta) == (1.0, 1.0)  # an ideal encoder is trusted
    q0, qd0 = np.zeros(3), np.array([1.0, 0.0, -1.0])
    est.reset(q0, qd0)
    assert est.x is not est.q_prev and np.array_equal(est.x, q0)
    q1 = np.array([0.0012, 0.0001, -0.0009])
    np.testing.assert_allclose(est.update(q1), (q1 - q0) / 1e-3, atol=1e-12)  # raw difference


def test_alpha_beta_starts_from_the_given_velocity():
    from pkm_pin.control.sensors import AlphaBeta, SensorModel

    sm = SensorModel(counts_per_rev=2**17, velocity_cutoff_hz=None,
                     velocity_estimator="alpha-beta", observer_accel_std=100.0)
    est = AlphaBeta(1e-3, None, sm)
    q0, qd0 = np.zeros(3), np.array([1.0, 0.0, -1.0])
    est.reset(q0, qd0)
    q1 = np.array([0.0012, 0.0001, -0.0009])
    pred = q0 + 1e-3 * qd0
    np.testing.assert_allclose(est.update(q1), qd0 + est.beta / 1e-3 * (q1 - pred), rtol=1e-12)


def test_pidff_clamped_output_is_the_law_with_the_undone_integral():
    """With the clamp, a saturated period's output is eq. PIDFF with that period's integral
    increment undone: ff + Kp e + Kd ė + Ki ∫e (the ∫e of the periods before)."""
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for

    robot = pkm_pin.load_robot("delta")
    n = 5
    q_ref = robot.ik(np.array([0.0, 0.0, -0.45]))
    ref = JointReference(np.tile(q_ref, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    ctl = controller_for(robot, "pidff", anti_windup="clamp")
    ctl.reset(ref, 1e-3, torque_limit=5.0)
    e, ed = np.array([0.1, -0.1, 0.05]), np.array([0.2, 0.0, -0.3])
    out = ctl.torque(0, q_ref - e, -ed)
    g = ctl.g
    np.testing.assert_allclose(ctl.integral, 0.0, atol=0)  # the increment was undone
    np.testing.assert_allclose(out, ctl.ff[0] + g["Kp"] * e + g["Kd"] * ed, rtol=1e-12)
    # After an unsaturated period has built an integral, a saturated one keeps it (and only it).
    ctl.reset(ref, 1e-3, torque_limit=5.0)
    small = np.full(3, 1e-3)
    ctl.torque(0, q_ref - small, np.zeros(3))
    integral = ctl.integral.copy()
    np.testing.assert_allclose(integral, small * 1e-3, rtol=1e-12)
    out = ctl.torque(1, q_ref - e, -ed)
    np.testing.assert_allclose(ctl.integral, integral, rtol=1e-9)  # += then -= : round-off
    np.testing.assert_allclose(out, ctl.ff[1] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * integral,
                               rtol=1e-12)


def test_a_given_feedforward_is_used_and_checked():
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for

    robot = pkm_pin.load_robot("delta")
    n = 4
    q_ref = robot.ik(np.array([0.0, 0.0, -0.45]))
    ref = JointReference(np.tile(q_ref, (n, 1)), np.zeros((n, 3)), np.zeros((n, 3)))
    ff = np.arange(12.0).reshape(4, 3)
    for name in ("pidff", "ff-st-smc"):
        ctl = controller_for(robot, name)
        ctl.reset(ref, 1e-3, feedforward=ff)
        np.testing.assert_array_equal(ctl.ff, ff)
        np.testing.assert_allclose(ctl.torque(2, q_ref, np.zeros(3)), ff[2], atol=1e-12)
        for bad in (ff[:3], np.full((4, 3), np.nan)):
            with pytest.raises(ParameterError) as err:
                ctl.reset(ref, 1e-3, feedforward=bad)
            assert (err.value.key, err.value.value) == ("feedforward",
                                                        f"array of shape {bad.shape}")
            assert err.value.allowed == ("needs finite values of the reference's shape (4, 3) "
                                         "[N m]")


def test_sensor_model_from_setup_carries_the_observer_std():
    from pkm_pin.control.sensors import SensorModel

    robot = pkm_pin.load_robot("delta")
    assert SensorModel.from_setup(robot.setup).observer_accel_std == 1000.0  # delta.setup.toml
    sp = pkm_pin.load_robot("spider4")
    assert SensorModel.from_setup(sp.setup).observer_accel_std == 3.0  # spider4.setup.toml


def test_controller_settings_are_checked_with_their_messages():
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for
    from pkm_pin.control.sensors import SensorModel

    robot = pkm_pin.load_robot("delta")
    with pytest.raises(ParameterError) as err:
        controller_for(robot, "pidff", anti_windup="on")
    assert (err.value.key, err.value.value, err.value.allowed) == (
        "anti_windup", "on", "allowed: ['off', 'clamp']")
    ctl = controller_for(robot, "pidff")
    ref = JointReference(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))
    for lim in (0.0, -1.0, float("nan")):
        with pytest.raises(ParameterError) as err:
            ctl.reset(ref, 1e-3, torque_limit=lim)
        assert err.value.key == "torque_limit" and err.value.value is lim
        assert err.value.allowed == "must be > 0 [N m] (inf: none)"
    ctl.reset(ref, 1e-3, torque_limit=1e-3)  # any positive limit
    for std in (0.0, -1.0, float("inf")):
        with pytest.raises(ParameterError) as err:
            SensorModel(counts_per_rev=None, velocity_cutoff_hz=None, observer_accel_std=std)
        assert (err.value.key, err.value.value) == ("observer_accel_std", std)
        assert err.value.allowed == "must be a finite number > 0 [rad/s²] or None"
    assert SensorModel(counts_per_rev=None, velocity_cutoff_hz=None,
                       observer_accel_std=0.5).observer_accel_std == 0.5


# --- session 7: the survivors of the seed-6 sample with test_own_controller.py selected -------

def test_sensor_model_from_setup_names_an_unknown_estimator_argument():
    # from_setup's docstring: an unknown velocity_estimator argument names the argument and
    # lists the estimators; the kind ("velocity estimator") is what the user looks up.
    from pkm_pin.exceptions import UnknownNameError

    with pytest.raises(UnknownNameError) as ei:
        SensorModel.from_setup(robot_setup("delta"), velocity_estimator="kalman")
    assert ei.value.kind == "velocity estimator"
    assert _message(ei).startswith("unknown velocity estimator 'kalman' in argument "
                                   "velocity_estimator of SensorModel.from_setup")
    assert "'lowpass-difference'" in _message(ei)


def test_motor_side_gains_of_a_law_without_exponents_say_what_is_missing(monkeypatch):
    # [gains] side = "motor" needs the law's MOTOR_TO_JOINT exponents (registry.setup_gains'
    # docstring); a law without them is refused naming the key, the law and what it lacks.
    from pkm_pin.control.laws import PIDFF

    monkeypatch.setattr(PIDFF, "MOTOR_TO_JOINT", None)
    setup = dataclasses.replace(robot_setup("delta"), gains_side="motor", gear_ratio=10.0)
    with pytest.raises(ParameterError) as ei:
        setup_gains(_stub_robot(setup), "pidff")
    e = ei.value
    assert (e.key, e.value, e.source) == ("gains.side", "motor", setup.file)
    assert "pidff" in e.allowed and "MOTOR_TO_JOINT" in e.allowed


def test_setup_gains_overrides_replace_a_known_gain_and_refuse_an_unknown_one():
    # delta.setup.toml [gains.pidff]: Kp 720, Kd 2, Ki 3600 (joint side); an override replaces
    # the one gain it names and leaves the others at the file's values.
    robot = _stub_robot(robot_setup("delta"))
    g = setup_gains(robot, "pidff", {"Kp": 7.0})
    assert (float(np.max(g.Kp)), float(np.max(g.Kd)), float(np.max(g.Ki))) == (7.0, 2.0, 3600.0)
    assert float(np.min(g.Kp)) == 7.0
    with pytest.raises(ParameterError) as ei:
        setup_gains(robot, "pidff", {"Kq": 7.0})
    assert (ei.value.key, ei.value.value) == ("gains.pidff.Kq", 7.0)
    assert ei.value.allowed == "unknown gain: pidff takes ['Kp', 'Kd', 'Ki']"


def test_a_backslash_file_path_controller_is_refused_with_the_advice():
    # control/imported.py: a file path (with / or \) is never imported; the message says to put
    # the file's folder on PYTHONPATH (a Windows-style path included).
    from pkm_pin.control.imported import load_controller_class

    with pytest.raises(ParameterError) as ei:
        load_controller_class("ctl\\my_ctl:PD")
    assert ei.value.key == "controller"
    assert "put the file's folder on PYTHONPATH" in ei.value.allowed


def test_a_controller_of_a_module_without_a_file_loads(monkeypatch):
    # A module built in memory has no __file__ (no source to hash): its class still loads and
    # its cache key is the documented "no-source-file".
    import sys

    from pkm_pin.control import imported

    mod = types.ModuleType("pkm_pin_test_in_memory_ctl")

    class Zero:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return np.zeros(3)

    Zero.__module__ = mod.__name__
    mod.Zero = Zero
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setattr(imported, "_IMPORTED", {})
    assert imported.load_controller_class(f"{mod.__name__}:Zero") is Zero
    assert imported.controller_source_hash(f"{mod.__name__}:Zero") == "no-source-file"


def test_imported_gains_messages_name_key_value_and_file():
    # check_gains: the key is gains."<spec>"[.<gain>] unless given, the value is the one read,
    # and the file (source) is named, for both refusals.
    from pkm_pin.control.imported import check_gains

    with pytest.raises(ParameterError) as ei:
        check_gains("my_ctl:PD", [1.0, 2.0], source="study.toml")
    assert (ei.value.key, ei.value.value, ei.value.source) == (
        'gains."my_ctl:PD"', [1.0, 2.0], "study.toml")
    with pytest.raises(ParameterError) as ei:
        check_gains("my_ctl:PD", {"1kp": 2.0}, source="study.toml")
    assert (ei.value.key, ei.value.value, ei.value.source) == (
        'gains."my_ctl:PD".1kp', 2.0, "study.toml")
    assert ei.value.allowed == ("a gain's name must be a Python identifier (it is a keyword "
                                "argument of the class)")
    assert check_gains("my_ctl:PD", {"kp": 2, "kd": [1, 2.5]}) == {"kp": 2.0, "kd": [1.0, 2.5]}
