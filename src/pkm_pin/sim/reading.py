"""A *reading* of what the paper leaves unsaid: the settings of a simulated experiment that the
paper does not state, each with the levels a study may give it.

The default reading is the project's historical one (``pkm-pin reproduce`` before the studies):

============== ========================== ==========================================================
field          default                    levels
============== ========================== ==========================================================
torque_limit   ``"paper"``                ``"paper"`` (the robot file's motor limit), ``"unlimited"``
payload_known  ``False``                  whether the controllers' model carries the scenario payload
velocity       ``"lowpass-difference"``   ``"lowpass-difference"`` (the setup's 200 Hz filter),
                                          ``"difference"`` (raw backward difference),
                                          ``"alpha-beta"`` (steady-state Kalman of the encoder),
                                          ``"exact"`` (oracle)
feedforward    ``"sample"``               when the feedforward is taken within the zero-order hold:
                                          ``"sample"`` (at t_k), ``"hold-mean"`` (its mean over
                                          [t_k, t_k+1), 3-point Gauss–Legendre), ``"hold-mid"`` (at
                                          t_k + T/2)
delay          ``0``                      computation delay [periods]: 0 or 1 (Γ_k applied on
                                          [t_k+1, t_k+2))
anti_windup    ``"off"``                  ``"off"``, ``"clamp"`` (conditional integration of w and
                                          of the PID integral, :mod:`pkm_pin.control.base`)
split          ``None``                   forearm split of the controllers' model: None (the setup's
                                          ``model_split``), ``"1/2"``, ``"2/3"``
cycle          ``"widened"``              pick-and-place cycle: ``"widened"`` (the setup's points),
                                          ``"fig8"`` (the setup's ``paper_picks``/``paper_places``
                                          at the fastest speed they reach within the peak, at most
                                          the scenario's), ``"1s"`` (the leading pick-and-place
                                          pairs whose cycle lasts closest to 1 s, so that 10 cycles
                                          last about 10 s)
encoder_noise  ``0.0``                    Gaussian encoder noise std [counts] (0: quantisation only)
noise_seed     ``0``                      its seed (an integer >= 0)
============== ========================== ==========================================================
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ..exceptions import ParameterError

#: The allowed levels of each categorical field (the numeric ones are checked in __post_init__).
LEVELS: dict[str, tuple] = {
    "torque_limit": ("paper", "unlimited"),
    "payload_known": (False, True),
    "velocity": ("lowpass-difference", "difference", "alpha-beta", "exact"),
    "feedforward": ("sample", "hold-mean", "hold-mid"),
    "delay": (0, 1),
    "anti_windup": ("off", "clamp"),
    "split": (None, "1/2", "2/3"),
    "cycle": ("widened", "fig8", "1s"),
}
#: The numeric fields: what is allowed.
NUMERIC = {"encoder_noise": "a finite number >= 0 [counts]",
           "noise_seed": "an integer in [0, 2**63)"}
SPLITS = {"1/2": 0.5, "2/3": 2.0 / 3.0}


@dataclass(frozen=True)
class Reading:
    """One reading of the unstated settings (see the module docstring); validated."""

    torque_limit: str = "paper"
    payload_known: bool = False
    velocity: str = "lowpass-difference"
    feedforward: str = "sample"
    delay: int = 0
    anti_windup: str = "off"
    split: str | None = None
    cycle: str = "widened"
    encoder_noise: float = 0.0
    noise_seed: int = 0

    def __post_init__(self):
        for name, allowed in LEVELS.items():
            value = getattr(self, name)
            # bool is an int: True must not pass for delay = 1, nor 1 for payload_known = True.
            if not any(value == a and type(value) is type(a) for a in allowed):
                raise ParameterError(f"reading.{name}", value,
                                     f"allowed: {[a for a in allowed]}")
        n = self.encoder_noise
        if isinstance(n, bool) or not isinstance(n, int | float) or not math.isfinite(n) or n < 0:
            raise ParameterError("reading.encoder_noise", n, f"allowed: {NUMERIC['encoder_noise']}")
        object.__setattr__(self, "encoder_noise", float(n))  # 1 and 1.0: one reading, one key
        s = self.noise_seed
        # Below 2**63: the table stores it as int64.
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**63:
            raise ParameterError("reading.noise_seed", s, f"allowed: {NUMERIC['noise_seed']}")

    @classmethod
    def from_dict(cls, data: Any, source: str | None = None, key: str = "reading") -> Reading:
        """A reading from ``{field: level}`` (missing fields: the default).

        Raises:
            ParameterError: not a table, an unknown field (lists the fields), or a bad level
                (lists the levels); names ``source``.
        """
        if not isinstance(data, dict):
            raise ParameterError(key, data, "must be a table of reading fields", source)
        names = [f.name for f in fields(cls)]
        for k in data:
            if k not in names:
                raise ParameterError(f"{key}.{k}", data[k], f"unknown field: allowed {names}",
                                     source)
        try:
            return cls(**data)
        except ParameterError as exc:
            raise ParameterError(key + exc.key[len("reading"):], exc.value, exc.allowed,
                                 source) from None

    def to_dict(self) -> dict:
        return asdict(self)

    def changes(self) -> dict:
        """The fields that differ from the default reading (``__post_init__`` has fixed each
        field's type, so equal values are the same level)."""
        default = Reading()
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) != getattr(default, f.name)}

    def label(self) -> str:
        """``field=level`` of the changes, or ``default``."""
        ch = self.changes()
        return "default" if not ch else ", ".join(f"{k}={v}" for k, v in ch.items())

    def split_value(self, setup_split: float) -> float:
        """The controllers' forearm split: this reading's, else the setup's."""
        return setup_split if self.split is None else SPLITS[self.split]
