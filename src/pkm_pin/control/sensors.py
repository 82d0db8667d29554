"""Sensor model of the closed loop: what the controller measures.

* Encoder quantisation of the actuated angles: ``counts_per_rev`` counts per revolution (None:
  ideal). The robot's value is in its setup file (``[sensors]``; the Delta's 2^17 is assumed).
* Optional Gaussian position noise ``noise_std`` [rad], from a seeded generator.
* Velocity: an estimator of :data:`VELOCITY_ESTIMATORS` on the measured angles —
  ``"lowpass-difference"``: backward difference through a first-order low-pass filter of cut-off
  ``velocity_cutoff_hz``, discretised exactly (exponential smoothing with
  α = 1 − exp(−2π f_c dt)); ``"difference"``: the raw backward difference.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..description.setup import RobotSetup
from ..exceptions import ParameterError
from ..registry import Registry


class VelocityEstimator:
    """Velocity from successive measured angles: ``reset(q0, qd0)``, then ``update(q)``."""

    def __init__(self, dt: float, cutoff_hz: float | None):
        self.dt = float(dt)
        self.q_prev: np.ndarray | None = None
        self.qd: np.ndarray | None = None

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.q_prev = np.array(q0, dtype=float)
        self.qd = np.zeros_like(self.q_prev) if qd0 is None else np.array(qd0, dtype=float)

    def update(self, q: np.ndarray) -> np.ndarray:
        """The estimate [rad/s] after the measured angles q [rad]."""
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

    def __init__(self, dt: float, cutoff_hz: float | None):
        super().__init__(dt, cutoff_hz)
        self.alpha = 1.0 if cutoff_hz is None else 1.0 - np.exp(-2.0 * np.pi * cutoff_hz * dt)

    def _filter(self, raw: np.ndarray) -> np.ndarray:
        return self.qd + self.alpha * (raw - self.qd)


@dataclass(frozen=True)
class SensorModel:
    """Encoder + velocity estimation settings (see module docstring).

    Attributes:
        counts_per_rev: encoder counts per revolution (None: ideal encoder).
        velocity_cutoff_hz: cut-off of the velocity filter [Hz] (None: no filter).
        velocity_estimator: a name of :data:`VELOCITY_ESTIMATORS`.
        noise_std: Gaussian position noise [rad].
        seed: seed of the noise.
    """

    counts_per_rev: int | None
    velocity_cutoff_hz: float | None
    velocity_estimator: str = "lowpass-difference"
    noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self):
        if self.counts_per_rev is not None and not (
                isinstance(self.counts_per_rev, int) and not isinstance(self.counts_per_rev, bool)
                and self.counts_per_rev > 0):
            raise ParameterError("counts_per_rev", self.counts_per_rev,
                                 "must be a positive integer or None (ideal encoder)")
        if not (isinstance(self.noise_std, int | float) and np.isfinite(self.noise_std)
                and self.noise_std >= 0):
            raise ParameterError("noise_std", self.noise_std, "must be a finite number >= 0 [rad]")
        if self.velocity_cutoff_hz is not None and not (
                isinstance(self.velocity_cutoff_hz, int | float) and self.velocity_cutoff_hz > 0
                and np.isfinite(self.velocity_cutoff_hz)):
            raise ParameterError("velocity_cutoff_hz", self.velocity_cutoff_hz,
                                 "must be a finite number > 0 [Hz] or None (no filter)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "must be an integer >= 0")
        VELOCITY_ESTIMATORS.get(self.velocity_estimator)

    @classmethod
    def from_setup(cls, setup: RobotSetup, noise_std: float = 0.0, seed: int = 0) -> SensorModel:
        """The robot's sensors (``[sensors]`` of its setup file), with optional noise."""
        try:
            return cls(counts_per_rev=setup.counts_per_rev,
                       velocity_cutoff_hz=setup.velocity_cutoff_hz,
                       velocity_estimator=setup.velocity_estimator, noise_std=noise_std,
                       seed=seed)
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
            dt, model.velocity_cutoff_hz)

    def _quantise(self, q: np.ndarray) -> np.ndarray:
        res = self.model.resolution
        if self.model.noise_std > 0:
            q = q + self.rng.normal(0.0, self.model.noise_std, size=q.shape)
        return q if res == 0 else np.round(q / res) * res

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.rng = np.random.default_rng(self.model.seed)
        self.estimator.reset(self._quantise(np.asarray(q0, dtype=float)), qd0)

    def measure(self, q_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_meas [rad], q̇_est [rad/s]) from the true angles."""
        q = self._quantise(np.asarray(q_true, dtype=float))
        return q, self.estimator.update(q)
