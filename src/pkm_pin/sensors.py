"""Sensor model of the closed loop: what the controller measures.

* Encoder quantisation of the actuated angles: ``counts_per_rev`` (default 2^17 = 131072, i.e.
  4.8e-5 rad; assumed: the paper does not give the encoders' resolution; a 17-bit absolute
  encoder is typical for direct-drive motors of this size).
* Optional Gaussian position noise ``noise_std`` [rad], from a seeded generator.
* Velocity: backward difference of the measured angle, through a first-order low-pass filter of
  cut-off ``velocity_cutoff_hz`` (default 200 Hz, assumed), discretised exactly (exponential
  smoothing with α = 1 − exp(−2π f_c dt)).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .exceptions import ParameterError


@dataclass(frozen=True)
class SensorModel:
    """Encoder + velocity estimation settings (see module docstring)."""

    counts_per_rev: int | None = 2**17
    noise_std: float = 0.0
    velocity_cutoff_hz: float | None = 200.0
    seed: int = 0

    def __post_init__(self):
        if self.counts_per_rev is not None and not (isinstance(self.counts_per_rev, int)
                                                    and self.counts_per_rev > 0):
            raise ParameterError("counts_per_rev", self.counts_per_rev,
                                 "must be a positive integer or None (ideal encoder)")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ParameterError("noise_std", self.noise_std, "must be >= 0 [rad]")
        if self.velocity_cutoff_hz is not None and not self.velocity_cutoff_hz > 0:
            raise ParameterError("velocity_cutoff_hz", self.velocity_cutoff_hz,
                                 "must be > 0 [Hz] or None (no filter)")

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
        fc = model.velocity_cutoff_hz
        self.alpha = 1.0 if fc is None else 1.0 - np.exp(-2.0 * np.pi * fc * dt)
        self.q_prev: np.ndarray | None = None
        self.qd = None

    def _quantise(self, q: np.ndarray) -> np.ndarray:
        res = self.model.resolution
        if self.model.noise_std > 0:
            q = q + self.rng.normal(0.0, self.model.noise_std, size=q.shape)
        return q if res == 0 else np.round(q / res) * res

    def reset(self, q0: np.ndarray, qd0: np.ndarray | None = None) -> None:
        self.rng = np.random.default_rng(self.model.seed)
        self.q_prev = self._quantise(np.asarray(q0, dtype=float))
        self.qd = np.zeros_like(self.q_prev) if qd0 is None else np.array(qd0, dtype=float)

    def measure(self, q_true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_meas [rad], q̇_est [rad/s]) from the true angles."""
        q = self._quantise(np.asarray(q_true, dtype=float))
        raw = (q - self.q_prev) / self.dt
        self.qd = self.qd + self.alpha * (raw - self.qd)
        self.q_prev = q
        return q, self.qd.copy()
