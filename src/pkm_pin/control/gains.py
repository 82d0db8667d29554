"""Gain sets of the controllers: per-joint vectors (or one value for every joint), validated and
immutable. A robot's gains live in its setup file (``[gains.<controller>]``, with their source)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar

import numpy as np

from ..exceptions import ParameterError


def _gain(name: str, value, allow_zero: bool = False) -> np.ndarray:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number or a list of numbers") from None
    if arr.ndim != 1:  # the count per joint is checked by Gains.for_joints
        raise ParameterError(name, np.asarray(value).tolist(),
                             "must be a scalar or a vector of per-joint gains")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (not allow_zero and np.any(arr == 0)):
        raise ParameterError(name, arr.tolist(),
                             "gains must be finite and " + (">= 0" if allow_zero else "> 0"))
    return arr


@dataclass(frozen=True)
class Gains:
    """Base of the gain sets: every field is a per-joint vector (or a scalar for all joints)."""

    def __post_init__(self):
        for f in fields(self):
            object.__setattr__(self, f.name, _gain(f"{type(self).__name__}.{f.name}",
                                                   getattr(self, f.name),
                                                   allow_zero=f.name in self._zero_ok))

    _zero_ok: ClassVar[tuple[str, ...]] = ()

    def for_joints(self, n: int) -> dict[str, np.ndarray]:
        """The gains broadcast to n joints (checks the vector sizes)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v.size not in (1, n):
                raise ParameterError(f"{type(self).__name__}.{f.name}", v.tolist(),
                                     f"needs 1 or {n} values for a {n}-actuator robot")
            out[f.name] = np.broadcast_to(v, (n,)).copy()
        return out

    def to_dict(self) -> dict[str, list[float]]:
        return {f.name: getattr(self, f.name).tolist() for f in fields(self)}


@dataclass(frozen=True)
class PIDGains(Gains):
    """Kp [N m/rad], Kd [N m s/rad], Ki [N m/(rad s)]."""

    Kp: np.ndarray
    Kd: np.ndarray
    Ki: np.ndarray
    _zero_ok: ClassVar[tuple[str, ...]] = ("Kd", "Ki")


@dataclass(frozen=True)
class STSMCGains(Gains):
    """Λ [1/s], K1, K2, K3 (torque units for FF-ST-SMC, acceleration units for CT-ST-SMC)."""

    Lambda: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    _zero_ok: ClassVar[tuple[str, ...]] = ("K1",)


def joint_side_gains(motor_to_joint: dict[str, float], values: dict, ratio: float) -> dict:
    """Gains given on the motor side of a gearbox of ratio N (motor angle θ = N q, joint torque
    Γ = N Γ_m) as the joint-side gains of the same law: each gain times N**p, with ``p`` the
    law's exponent (``motor_to_joint``, e.g. PIDFF: Kp, Kd, Ki x N²; see
    :mod:`pkm_pin.control.laws`). Lists stay lists."""
    out = {}
    for k, v in values.items():
        f = float(ratio) ** motor_to_joint[k]
        out[k] = [x * f for x in v] if isinstance(v, list) else v * f
    return out
