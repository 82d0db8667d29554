"""Evaluation of NGC values and expressions (the trees of :mod:`.ngc_grammar`) as LinuxCNC's
``execute_binary1``/``execute_binary2``/``execute_unary``/``read_atan`` compute them:

* ``/`` by zero is an error; ``MOD`` is ``fmod`` made non-negative (``[-7 MOD 3]`` is 2);
  ``**`` of a negative number to a non-integer power is an error;
* comparisons give 1.0 or 0.0, ``EQ``/``NE``/``LE``/``GE`` with LinuxCNC's ``TOLERANCE_EQUAL``
  1e-6 (``[0.1+0.2 EQ 0.3]`` is 1); ``AND OR XOR`` take any non-zero number for true;
* ``SIN COS TAN`` take degrees, ``ASIN ACOS ATAN`` give degrees; ``ATAN[y]/[x]`` is ``atan2``;
  ``ACOS``/``ASIN`` outside [-1, 1], ``LN`` of a number <= 0 and ``SQRT`` of a negative one are
  errors; ``FIX`` is ``floor``, ``FUP`` is ``ceil``, ``ROUND`` rounds half away from zero;
* ``EXISTS[#n]`` is 1 if ``n`` (a value within 0.0001 of an integer) is a parameter number,
  1 to 5601, and 0 otherwise; ``EXISTS[#<name>]`` 1 if the name is set in the scope it is read
  in (``_`` names: global or predefined);
* every value read that is not a finite number is an error ("not a number" / "infinity", as
  ``read_real_value``'s checks).

Errors are located :class:`~pkm_pin.exceptions.GCodeError` at the operator or function.
"""

from __future__ import annotations

import math

from ...exceptions import GCodeError
from .parameters import MAX_PARAMETERS

#: LinuxCNC's TOLERANCE_EQUAL (interp_internal.hh): two numbers within it are EQ.
TOLERANCE_EQUAL = 1e-6
_DEG = 180.0 / math.pi


class Evaluator:
    """Values of trees; ``params`` answers ``numbered(index, col)``, ``named(name, col)`` and
    ``exists(name)``."""

    def __init__(self, params, file: str, lineno: int, raw: str):
        self.params, self.file, self.lineno, self.raw = params, file, lineno, raw

    def error(self, col: int, message: str) -> GCodeError:
        text = self.raw[col - 1:].strip() if 0 < col <= len(self.raw) else self.raw.strip()
        if len(text) > 40:
            text = text[:37] + "..."
        return GCodeError(self.file, self.lineno, col, text or self.raw.strip(), message)

    def integer(self, tree, col: int, what: str) -> int:
        """LinuxCNC's ``read_integer_value``: a value within 0.0001 of an integer."""
        v = self.value(tree, col)
        n = math.floor(v)
        if v - n > 0.9999:
            n = math.ceil(v)
        elif v - n > 0.0001:
            raise self.error(col, f"{what} must be an integer (within 0.0001): {v:.17g}")
        return int(n)

    def value(self, t, col: int = 1) -> float:
        kind = t[0]
        if kind == "n":
            v = t[1]
        elif kind == "b":
            v = self._binary(t[1], self.value(t[2], col), self.value(t[3], t[4]), t[4])
        elif kind == "#":
            index = self.integer(t[1], t[2], "a parameter number")
            v = self.params.numbered(index, t[2])
        elif kind == "<":
            v = self.params.named(t[1], t[2])
        elif kind == "-":
            v = -self.value(t[1], col)
        elif kind == "f":
            v = self._unary(t[1], self.value(t[2], t[3]), t[3])
        elif kind == "atan":
            v = math.atan2(self.value(t[1], t[3]), self.value(t[2], t[3])) * _DEG
        elif kind == "?":
            return 1.0 if self.params.exists(t[1]) else 0.0
        elif kind == "?#":  # LinuxCNC's read_parameter: a number in range, not its value
            index = self.integer(t[1], t[2], "a parameter number")
            return 1.0 if 1 <= index < MAX_PARAMETERS else 0.0
        else:  # pragma: no cover - the grammar makes no other node
            raise self.error(col, f"bad expression node {kind!r}")
        if not math.isfinite(v):
            raise self.error(col, "calculation resulted in 'not a number'" if math.isnan(v)
                             else "calculation resulted in 'infinity'")
        return v

    def _binary(self, op: str, a: float, b: float, col: int) -> float:
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            if b == 0.0:
                raise self.error(col, "attempt to divide by zero")
            return a / b
        if op == "mod":
            if b == 0.0:  # C's fmod(x, 0) is NaN: read_real_value refuses it
                raise self.error(col, "calculation resulted in 'not a number' (MOD by zero)")
            r = math.fmod(a, b)
            return r + abs(b) if r < 0.0 else r
        if op == "**":
            if a < 0.0 and math.floor(b) != b:
                raise self.error(col, "attempt to raise a negative number to a non-integer "
                                 "power")
            try:
                return math.pow(a, b)
            except (OverflowError, ValueError):  # C's pow: inf (0 ** -1, overflow)
                raise self.error(col, "calculation resulted in 'infinity'") from None
        if op == "and":
            return 0.0 if a == 0.0 or b == 0.0 else 1.0
        if op == "or":
            return 1.0 if a != 0.0 or b != 0.0 else 0.0
        if op == "xor":
            return 1.0 if (a == 0.0) != (b == 0.0) else 0.0
        d = abs(a - b)
        if op == "eq":
            return 1.0 if d < TOLERANCE_EQUAL else 0.0
        if op == "ne":
            return 1.0 if d >= TOLERANCE_EQUAL else 0.0
        if op == "lt":
            return 1.0 if a < b else 0.0
        if op == "gt":
            return 1.0 if a > b else 0.0
        if op == "le":
            return 1.0 if d < TOLERANCE_EQUAL or a <= b else 0.0
        if op == "ge":
            return 1.0 if d < TOLERANCE_EQUAL or a >= b else 0.0
        raise self.error(col, f"unknown operation {op!r}")  # pragma: no cover

    def _unary(self, name: str, x: float, col: int) -> float:
        if name == "abs":
            return abs(x)
        if name in ("acos", "asin"):
            if not -1.0 <= x <= 1.0:
                raise self.error(col, f"argument to {name.upper()} out of range (-1 to 1): "
                                 f"{x:g}")
            return (math.acos(x) if name == "acos" else math.asin(x)) * _DEG
        if name == "cos":
            return math.cos(x / _DEG)
        if name == "sin":
            return math.sin(x / _DEG)
        if name == "tan":
            return math.tan(x / _DEG)
        if name == "exp":
            try:
                return math.exp(x)
            except OverflowError:
                raise self.error(col, "calculation resulted in 'infinity'") from None
        if name == "fix":
            return float(math.floor(x))
        if name == "fup":
            return float(math.ceil(x))
        if name == "ln":
            if x <= 0.0:
                raise self.error(col, f"zero or negative argument to LN: {x:g}")
            return math.log(x)
        if name == "round":
            return float(math.trunc(x + (-0.5 if x < 0.0 else 0.5)))
        if name == "sqrt":
            if x < 0.0:
                raise self.error(col, f"negative argument to SQRT: {x:g}")
            return math.sqrt(x)
        raise self.error(col, f"unknown function {name.upper()}")  # pragma: no cover
