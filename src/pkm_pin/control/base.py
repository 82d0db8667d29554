"""The controller interface: ``reset(reference, dt)`` then ``torque(k, q, qd)`` at each period.

Conventions (paper eq. 15): e = q_d - q, s = ė + Λ e. The feedforward depends only on the desired
trajectory: :meth:`Controller.reset` precomputes it for the whole run (the paper's efficiency
argument), or takes it precomputed (e.g. averaged over each hold period); the integrators (∫e, w)
are discrete, forward Euler at the controller period.

Anti-windup (``anti_windup``): ``"off"`` (the paper's laws as written) or ``"clamp"``
(conditional integration, as Simulink's "clamping": a joint's integrator does not move in a period
where that joint's output exceeds the torque limit and the increment has the output's sign).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..exceptions import ParameterError
from ..models.simplified import SimplifiedModel
from .gains import Gains

#: The anti-windup schemes (see the module docstring).
ANTI_WINDUP = ("off", "clamp")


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
    #: Whether the law adds the model's feedforward on the reference (then ``reset`` may take
    #: it precomputed).
    has_feedforward: bool = False

    def __init__(self, model: SimplifiedModel, gains: Gains, anti_windup: str = "off"):
        if not isinstance(gains, self.gains_type):
            raise ParameterError(f"{self.name} gains", type(gains).__name__,
                                 f"needs a {self.gains_type.__name__}")
        if anti_windup not in ANTI_WINDUP:
            raise ParameterError("anti_windup", anti_windup, f"allowed: {list(ANTI_WINDUP)}")
        self.anti_windup = anti_windup
        #: The torque limit the anti-windup clamps at [N m] (set by :meth:`reset`).
        self.torque_limit = np.inf
        self._ff_given: np.ndarray | None = None
        self.model = model
        self.gains = gains
        self.g = gains.for_joints(model.kin.n)
        self.ref: JointReference | None = None
        #: The precomputed feedforward (N, n) [N m], or None for a law without one.
        self.ff: np.ndarray | None = None
        self.dt = 0.0

    def reset(self, ref: JointReference, dt: float, feedforward: np.ndarray | None = None,
              torque_limit: float = np.inf) -> None:
        """Start a run on ``ref`` sampled every ``dt`` [s]: clears the integral states and
        precomputes what depends only on the reference.

        Args:
            feedforward: the model torque per sample (N, n) [N m] to use instead of the
                inverse dynamics at the samples (laws with a feedforward only).
            torque_limit: the drives' limit [N m], for the anti-windup.
        """
        if not dt > 0:
            raise ParameterError("dt", dt, "must be > 0 [s]")
        if feedforward is not None:
            feedforward = np.asarray(feedforward, dtype=float)
            if feedforward.shape != np.shape(ref.q) or not np.all(np.isfinite(feedforward)):
                raise ParameterError("feedforward", f"array of shape {feedforward.shape}",
                                     f"needs finite values of the reference's shape "
                                     f"{np.shape(ref.q)} [N m]")
        if not torque_limit > 0:
            raise ParameterError("torque_limit", torque_limit, "must be > 0 [N m] (inf: none)")
        self.ref, self.dt = ref, float(dt)
        self._ff_given = feedforward
        self.torque_limit = float(torque_limit)
        self._reset_states()

    def _model_feedforward(self) -> np.ndarray:
        """The feedforward of this run: the one given to :meth:`reset`, else computed."""
        return self._feedforward(self.ref) if self._ff_given is None else self._ff_given

    def _windup(self, out: np.ndarray, increment: np.ndarray) -> np.ndarray:
        """The mask of joints whose integrator increment must be undone (anti-windup)."""
        if self.anti_windup == "off":
            return np.zeros(out.shape, dtype=bool)
        return (np.abs(out) > self.torque_limit) & (np.sign(increment) == np.sign(out))

    def _feedforward(self, ref: JointReference) -> np.ndarray:
        """M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d) for every sample, (N, n) [N m]."""
        return self.model.inverse_dynamics_many(ref.q, ref.qd, ref.qdd)

    @abstractmethod
    def _reset_states(self) -> None: ...

    @abstractmethod
    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque [N m] at sample k from the measured q [rad] and q̇ [rad/s]."""
