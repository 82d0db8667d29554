"""The sensors' float path (Sensors.measure for the built-in difference estimators) against the
array path it replaces: the same bits, not a tolerance (the float path does numpy's element
operations in numpy's order; IEEE makes each one the same)."""

import math

import numpy as np
import pytest

from pkm_pin.control.sensors import (
    LowPassDifference,
    SensorModel,
    Sensors,
    VelocityEstimator,
    quantise_floats,
)


def bits(x):
    """The float64 bit patterns (so -0.0 differs from 0.0 and NaNs compare)."""
    return np.asarray(x, dtype=float).view(np.uint64)


def test_float_quantiser_is_np_round_on_ties_negatives_zeros_and_large_values():
    # Exact binary resolutions make q / res an exact tie: numpy rounds ties to even (0.5 -> 0,
    # 1.5 -> 2, -2.5 -> -2), and a negative that rounds to zero is -0.0.
    for res in (1.0, 0.25, 2.0**-20):
        ties = [(k + 0.5) * res for k in range(-6, 6)]
        near = [np.nextafter(x, s) for x in ties for s in (-np.inf, np.inf)]
        signs = [0.0, -0.0, -0.3 * res, 0.3 * res, -1e-300, 5e-324, -5e-324]
        large = [2.0**52 + 1, -(2.0**52) - 1, 2.0**53, 2.0**52 + 0.5, 1e300 * res, -1e300 * res,
                 4503599627370495.5, -4503599627370495.5]
        q = [float(x) for x in ties + near + signs + large]
        expected = np.round(np.array(q) / res) * res
        np.testing.assert_array_equal(bits(quantise_floats(q, res)), bits(expected))


def test_float_quantiser_is_np_round_at_the_encoder_resolution():
    rng = np.random.default_rng(3)
    res = 2.0 * np.pi / 2**17  # the Delta's encoder
    q = np.concatenate([rng.uniform(-10.0, 10.0, 20000),
                        (rng.integers(-10**6, 10**6, 5000) + 0.5) * res,  # near ties
                        -rng.uniform(0.0, 0.5 * res, 100)])  # rounding to -0.0
    np.testing.assert_array_equal(bits(quantise_floats(q.tolist(), res)),
                                  bits(np.round(q / res) * res))


def test_float_quantiser_refuses_a_non_finite_angle():
    # The float path relies on these to fall back to numpy's rint, which keeps inf and NaN.
    with pytest.raises(OverflowError):
        quantise_floats([0.1, math.inf], 1e-3)
    with pytest.raises(ValueError):
        quantise_floats([math.nan], 1e-3)


class _ArrayPath(LowPassDifference):
    """A subclass: Sensors.measure takes the array path for it (the code before the float
    path, unchanged)."""


class _ArrayDifference(VelocityEstimator):
    pass


@pytest.mark.parametrize("estimator, counts, cutoff, noise", [
    ("lowpass-difference", 2**17, 50.0, 0.0), ("lowpass-difference", 2**17, None, 0.0),
    ("lowpass-difference", None, 80.0, 0.0), ("lowpass-difference", 4096, 30.0, 1e-4),
    ("difference", 2**17, None, 0.0), ("difference", None, None, 2e-5)])
def test_measure_on_floats_is_the_array_path_to_the_bit(estimator, counts, cutoff, noise):
    dt = 4e-4
    model = SensorModel(counts_per_rev=counts, velocity_cutoff_hz=cutoff, noise_std=noise, seed=7,
                        velocity_estimator=estimator)
    fast, slow = Sensors(model, dt), Sensors(model, dt)
    lowpass = estimator == "lowpass-difference"
    assert type(fast.estimator) is (LowPassDifference if lowpass else VelocityEstimator)
    slow.estimator = (_ArrayPath if lowpass else _ArrayDifference)(dt, cutoff, model)
    rng = np.random.default_rng(11)
    q0 = np.array([0.5, -0.25, 0.75, 0.1])
    qd0 = np.array([0.1, -2.0, 0.3, 0.0])
    fast.reset(q0, qd0)
    slow.reset(q0, qd0)
    q = q0.copy()
    for k in range(400):
        q = q + rng.normal(0.0, 1e-3, 4)
        if k == 200:
            q[1] = -1e-9  # an angle whose reading is -0.0
        qf, qdf = fast.measure(q)
        qs, qds = slow.measure(q)
        np.testing.assert_array_equal(bits(qf), bits(qs))
        np.testing.assert_array_equal(bits(qdf), bits(qds))
    # The estimator's state is the array path's, and the returned velocity is a copy of it.
    np.testing.assert_array_equal(bits(fast.estimator.q_prev), bits(slow.estimator.q_prev))
    np.testing.assert_array_equal(bits(fast.estimator.qd), bits(slow.estimator.qd))
    qdf[0] = 99.0
    assert fast.estimator.qd[0] != 99.0


def test_measure_of_a_non_finite_angle_is_the_array_paths():
    dt = 1e-3
    model = SensorModel(counts_per_rev=2**17, velocity_cutoff_hz=50.0)
    fast, slow = Sensors(model, dt), Sensors(model, dt)
    slow.estimator = _ArrayPath(dt, 50.0, model)
    for s in (fast, slow):
        s.reset(np.zeros(3))
    with np.errstate(invalid="ignore"):
        for q in ([0.1, np.inf, -0.2], [np.nan, 0.3, 0.1], [0.2, 0.1, 0.0]):
            (qf, qdf), (qs, qds) = fast.measure(np.array(q)), slow.measure(np.array(q))
            np.testing.assert_array_equal(bits(qf), bits(qs))
            np.testing.assert_array_equal(bits(qdf), bits(qds))
