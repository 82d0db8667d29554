"""The controller interface: ``reset(reference, dt)`` then ``torque(k, q, qd)`` at each period.

Conventions (paper eq. 15): e = q_d - q, s = ė + Λ e. The feedforward depends only on the desired
trajectory: :meth:`Controller.reset` precomputes it for the whole run (the paper's efficiency
argument); the integrators (∫e, w) are discrete, forward Euler at the controller period.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..exceptions import ParameterError
from ..models.simplified import SimplifiedModel
from .gains import Gains


@dataclass(frozen=True)
class JointReference:
    """Desired joint trajectory sampled at the control period: q_d, q̇_d, q̈_d, (N, n)."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray


class Controller(ABC):
    """Common interface: ``reset(reference, dt)`` then ``torque(k, q, qd)`` at each period.

    Args:
        model: the simplified model the controller uses (it knows no payload, no rod inertia,
            no friction).
        gains: the gain set.
    """

    name: str = "controller"
    #: The gain class this law takes.
    gains_type: ClassVar[type[Gains]] = Gains

    def __init__(self, model: SimplifiedModel, gains: Gains):
        if not isinstance(gains, self.gains_type):
            raise ParameterError(f"{self.name} gains", type(gains).__name__,
                                 f"needs a {self.gains_type.__name__}")
        self.model = model
        self.gains = gains
        self.g = gains.for_joints(model.kin.n)
        self.ref: JointReference | None = None
        #: The precomputed feedforward (N, n) [N m], or None for a law without one.
        self.ff: np.ndarray | None = None
        self.dt = 0.0

    def reset(self, ref: JointReference, dt: float) -> None:
        """Start a run on ``ref`` sampled every ``dt`` [s]: clears the integral states and
        precomputes what depends only on the reference."""
        if not dt > 0:
            raise ParameterError("dt", dt, "must be > 0 [s]")
        self.ref, self.dt = ref, float(dt)
        self._reset_states()

    def _feedforward(self, ref: JointReference) -> np.ndarray:
        """M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) for every sample, (N, n) [N m]."""
        return np.array([self.model.inverse_dynamics(q, qd, qdd)
                         for q, qd, qdd in zip(ref.q, ref.qd, ref.qdd, strict=True)])

    @abstractmethod
    def _reset_states(self) -> None: ...

    @abstractmethod
    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque [N m] at sample k from the measured q [rad] and q̇ [rad/s]."""
