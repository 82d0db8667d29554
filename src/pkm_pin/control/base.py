"""The controller protocol, its context, and :class:`Controller`, an optional helper base.

**The protocol** (what the closed loop, ``pkm-pin simulate``, ``reproduce`` and the studies call;
see ``docs/controllers.md``). A controller is any object with:

* ``reset(ctx)``: start a run; ``ctx`` is a :class:`ControlContext` (the robot, the controllers'
  simplified model, the reference, the period, the torque limit, the model's feedforward);
* ``torque(k, q, qd) -> (n,)``: the torque [N m] at sample ``k`` from the measured angles ``q``
  [rad] and the estimated velocities ``qd`` [rad/s] (both (n,)).

Optional attributes the loop records when present: ``name`` (default: the class name) and
``gains`` (a :class:`~pkm_pin.control.gains.Gains` or a dict of numbers / lists). Nothing else is
needed: no base class, no registration, no private hook.

:class:`Controller` is a helper for such classes (the paper's laws use it): it validates the
gains, broadcasts them per joint (``self.g``), keeps ``self.ref``, ``self.dt``, ``self.model``,
``self.torque_limit`` and, with ``has_feedforward = True``, the feedforward ``self.ff`` (N, n)
from the context. A subclass overrides ``reset`` (calling ``super().reset(ctx)``) to clear its
states, and ``torque``.

Conventions of the paper's laws (eq. 15): e = q_d - q, s = ė + Λ e. The feedforward depends only
on the desired trajectory (the paper's efficiency argument): it is computed once per run, on
first use of ``ctx.feedforward``; the integrators (∫e, w) are discrete, forward Euler at the
controller period.

Anti-windup (``anti_windup``): ``"off"`` (the paper's laws as written) or ``"clamp"``
(conditional integration, as Simulink's "clamping": a joint's integrator does not move in a period
where that joint's output exceeds the torque limit and the increment has the output's sign).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..checks import Shown, as_real_array
from ..exceptions import ControllerError, ParameterError, PkmError
from ..models.simplified import SimplifiedModel
from .gains import Gains

#: The anti-windup schemes (see the module docstring).
ANTI_WINDUP = ("off", "clamp")


@dataclass(frozen=True)
class JointReference:
    """Desired trajectory sampled at the control period: q_d, q̇_d, q̈_d (N, n) [rad, rad/s,
    rad/s²], and (when the loop builds it) the sample times t (N,) [s] and the desired plate
    positions X (N, 3) [m]."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    t: np.ndarray | None = None
    X: np.ndarray | None = None


class ControlContext:
    """What ``reset(ctx)`` receives (see the module docstring).

    Attributes:
        robot: the :class:`~pkm_pin.robot.Robot` being controlled (its plant is the truth; a
            controller should use ``model``), or None outside a closed loop.
        model: the controllers' :class:`~pkm_pin.models.simplified.SimplifiedModel` (no payload,
            no rod inertia, no friction unless the reading says otherwise).
        reference: the :class:`JointReference` (``t``, ``q``, ``qd``, ``qdd``, ``X``).
        period: the control period [s].
        torque_limit: the drives' limit [N m] (inf: none); the loop saturates at it after
            ``torque`` (and after eq. 52 on a redundant robot).
        feedforward: the model's torque along the reference under the reading's timing of the
            feedforward (N, n) [N m], computed on first access (None without a model).
    """

    def __init__(self, robot: Any, model: SimplifiedModel | None, reference: JointReference,
                 period: float, torque_limit: float = np.inf,
                 feedforward: np.ndarray | Callable[[], np.ndarray] | None = None):
        if not (isinstance(period, int | float) and period > 0):
            raise ParameterError("period", period, "must be > 0 [s]")
        if not torque_limit > 0:
            raise ParameterError("torque_limit", torque_limit, "must be > 0 [N m] (inf: none)")
        self.robot = robot
        self.model = model
        self.reference = reference
        self.period = float(period)
        self.torque_limit = float(torque_limit)
        self._ff_source = feedforward
        self._ff: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of actuated joints."""
        return int(np.shape(self.reference.q)[1])

    @property
    def feedforward_computed(self) -> bool:
        """Whether :attr:`feedforward` has been computed (read) in this run."""
        return self._ff is not None

    @property
    def feedforward(self) -> np.ndarray | None:
        if self._ff is None:
            src = self._ff_source
            if src is None:
                if self.model is None:
                    return None
                ref = self.reference
                ff = self.model.inverse_dynamics_many(ref.q, ref.qd, ref.qdd)
            else:
                ff = np.asarray(src() if callable(src) else src, dtype=float)
                if ff.shape != np.shape(self.reference.q) or not np.all(np.isfinite(ff)):
                    raise ParameterError("feedforward", f"array of shape {ff.shape}",
                                         f"needs finite values of the reference's shape "
                                         f"{np.shape(self.reference.q)} [N m]")
            self._ff = ff
        return self._ff


class Controller:
    """Optional helper base of a controller (see the module docstring).

    Args:
        model: the simplified model the controller uses; None: the context's, at ``reset``.
        gains: the gain set (an instance of ``gains_type`` when the class sets one).
        anti_windup: ``"off"`` or ``"clamp"``.
    """

    name: str = "controller"
    #: The gain class this law takes (None: any gains, or none).
    gains_type: ClassVar[type[Gains] | None] = None
    #: Whether the law adds the model's feedforward on the reference: then ``reset`` sets
    #: ``self.ff`` to ``ctx.feedforward``.
    has_feedforward: bool = False
    #: Exponents p of the gear ratio N that turn the law's motor-side gains into joint-side
    #: ones (x N**p, :func:`~pkm_pin.control.gains.joint_side_gains`); None: not derived.
    MOTOR_TO_JOINT: ClassVar[dict[str, float] | None] = None

    def __init__(self, model: SimplifiedModel | None = None, gains: Any = None,
                 anti_windup: str = "off"):
        if self.gains_type is not None and not isinstance(gains, self.gains_type):
            raise ParameterError(f"{self.name} gains", type(gains).__name__,
                                 f"needs a {self.gains_type.__name__}")
        if anti_windup not in ANTI_WINDUP:
            raise ParameterError("anti_windup", anti_windup, f"allowed: {list(ANTI_WINDUP)}")
        self.anti_windup = anti_windup
        #: The torque limit the anti-windup clamps at [N m] (set by :meth:`reset`).
        self.torque_limit = np.inf
        self.model = model
        self.gains = gains
        #: The gains per joint (name -> (n,)), when they are a Gains and the model is known.
        self.g: dict[str, np.ndarray] | None = None
        if isinstance(gains, Gains) and model is not None:
            self.g = gains.for_joints(model.kin.n)
        self.ctx: ControlContext | None = None
        self.ref: JointReference | None = None
        #: The feedforward of the run (N, n) [N m], or None for a law without one.
        self.ff: np.ndarray | None = None
        self.dt = 0.0

    def reset(self, ctx: ControlContext | JointReference, dt: float | None = None,
              feedforward: np.ndarray | None = None, torque_limit: float = np.inf) -> None:
        """Start a run (the protocol's ``reset(ctx)``).

        The former form ``reset(ref, dt, feedforward=None, torque_limit=inf)`` is accepted: a
        :class:`JointReference` and its period [s] make a context on ``self.model``.
        """
        if not isinstance(ctx, ControlContext):
            if dt is None or not dt > 0:
                raise ParameterError("dt", dt, "must be > 0 [s]")
            ctx = ControlContext(None, self.model, ctx, dt, torque_limit, feedforward)
        if self.model is None:
            self.model = ctx.model
        if self.g is None and isinstance(self.gains, Gains) and self.model is not None:
            self.g = self.gains.for_joints(self.model.kin.n)
        self.ctx = ctx
        self.ref, self.dt, self.torque_limit = ctx.reference, ctx.period, ctx.torque_limit
        self.ff = ctx.feedforward if self.has_feedforward else None

    def _windup(self, out: np.ndarray, increment: np.ndarray) -> np.ndarray:
        """The mask of joints whose integrator increment must be undone (anti-windup)."""
        if self.anti_windup == "off":
            return np.zeros(out.shape, dtype=bool)
        return (np.abs(out) > self.torque_limit) & (np.sign(increment) == np.sign(out))

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Torque [N m] at sample k from the measured q [rad] and q̇ [rad/s]."""
        raise NotImplementedError(f"{type(self).__name__} must define torque(k, q, qd)")


def controller_name(controller: Any) -> str:
    """The name a run records for a controller: its ``name``, else its class name."""
    name = getattr(controller, "name", None)
    name = name if isinstance(name, str) and name else type(controller).__name__
    # A run file's names match [A-Za-z0-9_.+-]{1,64} (they reach URDFs, HTML and figures).
    return re.sub(r"[^A-Za-z0-9_.+-]", "-", name)[:64]


def controller_label(controller: Any) -> str:
    """The controller as an error names it: its run name, and ``module:Class`` when the class
    is not one of pkm_pin's (a user's subclass inherits a shipped ``name``)."""
    cls = type(controller)
    name = controller_name(controller)
    if cls.__module__.split(".", 1)[0] == "pkm_pin":
        return name
    return f"{name} ({cls.__module__}:{cls.__qualname__})"


def reset_controller(controller: Any, ctx: ControlContext) -> None:
    """``controller.reset(ctx)``; an exception of the controller's own code (not a pkm_pin
    error) becomes one :class:`~pkm_pin.exceptions.ControllerError` line, never a traceback."""
    try:
        controller.reset(ctx)
    except PkmError:
        raise
    except Exception as exc:
        raise ControllerError(controller_label(controller), "reset(ctx)", exc) from None


def controller_torque(controller: Any, k: int, q, qd, t: float) -> np.ndarray:
    """``controller.torque(k, q, qd)`` at sample k (time t [s]) as a float array of q's shape
    [N m]. An exception of the controller's own code (e.g. a gain list of the wrong length)
    becomes one :class:`~pkm_pin.exceptions.ControllerError` line naming the call and the time;
    a torque that is not an array of ``len(q)`` real numbers (None entries, strings, the wrong
    length) one :class:`~pkm_pin.exceptions.ParameterError` line naming the controller, the call
    and the value. (numpy would turn None into NaN and a string into a ValueError from inside
    the loop.)"""
    try:
        out = controller.torque(k, q, qd)
    except PkmError:
        raise
    except Exception as exc:
        raise ControllerError(controller_label(controller),
                              f"torque({k}, q, qd) at t = {t:.6f} s", exc) from None
    tau = as_real_array(out)
    n = len(q)
    if tau is None or tau.shape != (n,):
        raise ParameterError(f"controller {controller_label(controller)}: torque({k}, q, qd)",
                             Shown(repr(out)[:80]) if tau is None else tau.shape,
                             f"must return an array of shape ({n},) of real numbers [N m]")
    return tau


def gains_dict(controller: Any) -> dict:
    """The controller's gains as a JSON object (a Gains' lists, a dict's numbers and lists;
    anything else: {})."""
    g = getattr(controller, "gains", None)
    if isinstance(g, Gains):
        return g.to_dict()
    if isinstance(g, dict):
        out = {}
        for k, v in g.items():
            try:
                arr = np.asarray(v, dtype=float)
            except (TypeError, ValueError):
                continue
            out[str(k)] = arr.tolist()
        return out
    return {}
