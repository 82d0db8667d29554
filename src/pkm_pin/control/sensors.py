"""Sensor model of the closed loop: what the controller measures.

* Encoder quantisation of the actuated angles: ``counts_per_rev`` counts per revolution (None:
  ideal). The robot's value is in its setup file (``[sensors]``; the Delta's 2^17 is assumed).
* Optional Gaussian position noise ``noise_std`` [rad], from a seeded generator.
* Velocity: an estimator of :data:`VELOCITY_ESTIMATORS` on the measured angles —
  ``"lowpass-difference"``: backward difference through a first-order low-pass filter of cut-off
  ``velocity_cutoff_hz``, discretised exactly (exponential smoothing with
  α = 1 − exp(−2π f_c dt)); ``"difference"``: the raw backward difference; ``"alpha-beta"``: the
  steady-state Kalman filter of a constant-velocity model on the encoder (an alpha-beta filter,
  gains from Kalata's tracking index λ = σ_a dt²/σ_v with σ_v the quantisation and noise std and
  σ_a ``observer_accel_std``); ``"exact"``: the true velocity (an oracle, for studies).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..checks import is_real_number
from ..description.setup import RobotSetup
from ..exceptions import ParameterError, UnknownNameError
from ..registry import Registry


def quantise_floats(q: list[float], resolution: float) -> list[float]:
    """``np.round(q / resolution) * resolution`` element by element on Python floats, the same
    bits for finite q / resolution: Python's ``round`` is numpy's ``rint`` (the nearest
    integer, ties to even; an integer's product with a float is the float product, exact below
    2^53 and x / resolution itself above), and a zero keeps x's sign as rint's does
    (``rint(-0.3)`` is -0.0).

    Raises:
        OverflowError, ValueError: an infinite or NaN q / resolution (numpy's path keeps them).
    """
    return [round(x / resolution) * resolution or math.copysign(0.0, x) for x in q]


class VelocityEstimator:
    """Velocity from successive measured angles: ``reset(q0, qd0)``, then ``update(q)``."""

    def __init__(self, dt: float, cutoff_hz: float | None, sensors: SensorModel | None = None):
        self.dt = float(dt)
        self.q_prev: np.ndarray | None = None
        self.qd: np.ndarray | None = None

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.q_prev = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q_prev) if qd0 is None else np.array(qd0, dtype=float)

    def update(self, q: np.ndarray, qd_true: np.ndarray | None = None) -> np.ndarray:
        """The estimate [rad/s] after the measured angles q [rad] (``qd_true`` [rad/s]: the
        plant's velocity, used only by the oracle)."""
        raw = (q - self.q_prev) / self.dt
        self.qd = self._filter(raw)
        self.q_prev = q
        return self.qd.copy()

    def _filter(self, raw: np.ndarray) -> np.ndarray:
        return raw


VELOCITY_ESTIMATORS: Registry[type[VelocityEstimator]] = Registry(
    "velocity estimator",
    "add one with pkm_pin.control.sensors.VELOCITY_ESTIMATORS.register(name, EstimatorClass)")
VELOCITY_ESTIMATORS.register("difference", VelocityEstimator)


@VELOCITY_ESTIMATORS.register("lowpass-difference")
class LowPassDifference(VelocityEstimator):
    """Backward difference through a first-order low-pass filter (exact discretisation)."""

    def __init__(self, dt: float, cutoff_hz: float | None, sensors: SensorModel | None = None):
        super().__init__(dt, cutoff_hz)
        self.alpha = 1.0 if cutoff_hz is None else 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt)

    def _filter(self, raw: np.ndarray) -> np.ndarray:
        return self.qd + self.alpha * (raw - self.qd)


@VELOCITY_ESTIMATORS.register("exact")
class ExactVelocity(VelocityEstimator):
    """The plant's true velocity (an oracle: no lag, no quantisation noise)."""

    def update(self, q: np.ndarray, qd_true: np.ndarray | None = None) -> np.ndarray:
        if qd_true is None:
            raise ParameterError("velocity_estimator", "exact", "needs the true velocity: "
                                 "Sensors.measure(q_true, qd_true)")
        self.q_prev = q
        self.qd = np.array(qd_true, dtype=float)
        return self.qd.copy()


def alpha_beta_gains(tracking_index: float) -> tuple[float, float]:
    """Steady-state Kalman gains (α, β) of the constant-velocity model with white acceleration
    (Kalata 1984): λ = σ_a dt²/σ_v, r = √(λ² + 8λ)."""
    lam = float(tracking_index)
    r = np.sqrt(lam * lam + 8.0 * lam)
    return (-(lam * lam + 8.0 * lam - (lam + 4.0) * r) / 8.0,
            (lam * lam + 4.0 * lam - lam * r) / 4.0)


@VELOCITY_ESTIMATORS.register("alpha-beta")
class AlphaBeta(VelocityEstimator):
    """Alpha-beta observer on the encoder: predict x̂⁻ = x̂ + dt v̂, correct with the residual
    r = q − x̂⁻: x̂ = x̂⁻ + α r, v̂ = v̂ + (β/dt) r (the steady-state Kalman filter of the
    constant-velocity model; see the module docstring for the gains)."""

    def __init__(self, dt: float, cutoff_hz: float | None, sensors: SensorModel | None = None):
        super().__init__(dt, cutoff_hz)
        if sensors is None or sensors.observer_accel_std is None:
            raise ParameterError("observer_accel_std", None,
                                 "the alpha-beta observer needs it [rad/s²]")
        sigma_v = np.hypot(sensors.resolution / np.sqrt(12.0), sensors.noise_std)
        lam = np.inf if sigma_v == 0 else sensors.observer_accel_std * self.dt**2 / sigma_v
        # An ideal, noise-free encoder: the filter trusts the measurement (the raw difference).
        self.alpha, self.beta = (1.0, 1.0) if not np.isfinite(lam) else alpha_beta_gains(lam)
        self.x: np.ndarray | None = None

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        super().reset(q0, qd0)
        self.x = self.q_prev.copy()

    def update(self, q: np.ndarray, qd_true: np.ndarray | None = None) -> np.ndarray:
        pred = self.x + self.dt * self.qd
        r = q - pred
        self.x = pred + self.alpha * r
        self.qd = self.qd + (self.beta / self.dt) * r
        self.q_prev = q
        return self.qd.copy()


@dataclass(frozen=True)
class SensorModel:
    """Encoder + velocity estimation settings (see module docstring).

    Attributes:
        counts_per_rev: encoder counts per revolution (None: ideal encoder).
        velocity_cutoff_hz: cut-off of the velocity filter [Hz] (None: no filter).
        velocity_estimator: a name of :data:`VELOCITY_ESTIMATORS`.
        noise_std: Gaussian position noise [rad].
        seed: seed of the noise.
        observer_accel_std: white-acceleration std of the alpha-beta observer [rad/s²] (None:
            that estimator is unavailable).
    """

    counts_per_rev: int | None
    velocity_cutoff_hz: float | None
    velocity_estimator: str = "lowpass-difference"
    noise_std: float = 0.0
    seed: int = 0
    observer_accel_std: float | None = None

    def __post_init__(self):
        # numpy scalars are numbers too; stored as Python's (the run file's JSON takes them).
        for name in ("counts_per_rev", "seed"):
            v = getattr(self, name)
            if isinstance(v, np.integer):
                object.__setattr__(self, name, int(v))
        for name in ("velocity_cutoff_hz", "noise_std", "observer_accel_std"):
            v = getattr(self, name)
            if isinstance(v, np.integer | np.floating):
                object.__setattr__(self, name, float(v))
        if self.counts_per_rev is not None and not (
                isinstance(self.counts_per_rev, int) and not isinstance(self.counts_per_rev, bool)
                and self.counts_per_rev > 0):
            raise ParameterError("counts_per_rev", self.counts_per_rev,
                                 "must be a positive integer or None (ideal encoder)")
        if not (is_real_number(self.noise_std) and np.isfinite(self.noise_std)
                and self.noise_std >= 0):
            raise ParameterError("noise_std", self.noise_std, "must be a finite number >= 0 [rad]")
        if self.velocity_cutoff_hz is not None and not (
                is_real_number(self.velocity_cutoff_hz) and self.velocity_cutoff_hz > 0
                and np.isfinite(self.velocity_cutoff_hz)):
            raise ParameterError("velocity_cutoff_hz", self.velocity_cutoff_hz,
                                 "must be a finite number > 0 [Hz] or None (no filter)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "must be an integer >= 0")
        if self.observer_accel_std is not None and not (
                isinstance(self.observer_accel_std, int | float)
                and not isinstance(self.observer_accel_std, bool)
                and np.isfinite(self.observer_accel_std) and self.observer_accel_std > 0):
            raise ParameterError("observer_accel_std", self.observer_accel_std,
                                 "must be a finite number > 0 [rad/s²] or None")
        VELOCITY_ESTIMATORS.get(self.velocity_estimator)

    @classmethod
    def from_setup(cls, setup: RobotSetup, noise_std: float = 0.0, seed: int = 0,
                   velocity_estimator: str | None = None) -> SensorModel:
        """The robot's sensors (``[sensors]`` of its setup file), with optional noise and
        another velocity estimator than the file's.

        Raises:
            UnknownNameError: an unknown ``velocity_estimator`` (names the argument and lists the
                estimators), or the setup file's (names the file and its key).
        """
        if velocity_estimator is not None and velocity_estimator not in VELOCITY_ESTIMATORS:
            raise UnknownNameError(VELOCITY_ESTIMATORS.kind, velocity_estimator,
                                   VELOCITY_ESTIMATORS.names(), VELOCITY_ESTIMATORS.fix,
                                   source="argument velocity_estimator of "
                                   "SensorModel.from_setup")
        try:
            return cls(counts_per_rev=setup.counts_per_rev,
                       velocity_cutoff_hz=setup.velocity_cutoff_hz,
                       velocity_estimator=setup.velocity_estimator if velocity_estimator is None
                       else velocity_estimator, noise_std=noise_std,
                       seed=seed, observer_accel_std=setup.observer_accel_std)
        except ParameterError:
            raise
        except KeyError as exc:  # unknown estimator: say which file and key
            raise ParameterError("sensors.velocity_estimator", setup.velocity_estimator,
                                 str(exc), setup.file) from None

    @property
    def resolution(self) -> float:
        """Encoder step [rad] (0 for an ideal encoder)."""
        return 0.0 if self.counts_per_rev is None else 2.0 * np.pi / self.counts_per_rev

    def to_dict(self) -> dict:
        return asdict(self)


class Sensors:
    """Stateful measurement: ``reset(q0)``, then ``measure(q_true)`` once per period."""

    def __init__(self, model: SensorModel, dt: float):
        self.model = model
        self.dt = float(dt)
        self.rng = np.random.default_rng(model.seed)
        self.estimator = VELOCITY_ESTIMATORS.get(model.velocity_estimator)(
            dt, model.velocity_cutoff_hz, model)

    def _quantise(self, q: np.ndarray) -> np.ndarray:
        res = self.model.resolution
        if self.model.noise_std > 0:
            q = q + self.rng.normal(0.0, self.model.noise_std, size=q.shape)
        return q if res == 0 else np.round(q / res) * res

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.rng = np.random.default_rng(self.model.seed)
        self.estimator.reset(self._quantise(np.asarray(q0, dtype=float)), qd0)

    def measure(self, q_true: np.ndarray, qd_true: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """(q_meas [rad], q̇_est [rad/s]) from the true angles (and velocity, for the oracle)."""
        q_true = np.asarray(q_true, dtype=float)
        est = self.estimator
        # The built-in difference estimators (not a subclass: it may override update or
        # _filter) on Python floats: the array path's element operations in its order, so the
        # same bits (tests/test_sensors_floats.py), and the estimator's state (q_prev, qd) as
        # the array path leaves it. The array path decides a state of another shape than the
        # angles, a period that is not > 0, and a non-finite reading (numpy's rint keeps it).
        kind = type(est)
        lowpass = kind is LowPassDifference
        if (lowpass or kind is VelocityEstimator) and q_true.ndim == 1 and est.dt > 0 and (
                est.q_prev is not None and est.q_prev.shape == q_true.shape) and (
                not lowpass or (est.qd is not None and est.qd.shape == q_true.shape)):
            model = self.model
            if model.noise_std > 0:  # the array path's draws, added as it adds them
                q_true = q_true + self.rng.normal(0.0, model.noise_std, size=q_true.shape)
            ql = q_true.tolist()
            res = model.resolution
            if res != 0:
                try:
                    ql = quantise_floats(ql, res)
                except (OverflowError, ValueError):  # inf or nan: numpy's rint keeps them
                    ql = (np.round(q_true / res) * res).tolist()
            dt = est.dt
            if lowpass:  # (q - q_prev) / dt, then LowPassDifference._filter: qd + α (raw - qd)
                alpha = float(est.alpha)
                qd = [d + alpha * ((a - b) / dt - d)
                      for a, b, d in zip(ql, est.q_prev.tolist(), est.qd.tolist(), strict=False)]
            else:
                qd = [(a - b) / dt for a, b in zip(ql, est.q_prev.tolist(), strict=False)]
            q = est.q_prev = np.array(ql)
            est.qd = np.array(qd)
            return q, est.qd.copy()
        q = self._quantise(q_true)
        return q, est.update(q, qd_true)
