"""The machine's data a program may refer to (work offsets, stored G28/G30 positions, tool
lengths, tolerances), checked once before the program runs (SI, robot base frame)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...exceptions import ParameterError
from .dialect import _WORK_SYSTEMS
from .tooltable import ToolTable


def _finite_vector(name: str, value) -> np.ndarray | None:
    if value is None:
        return None
    shown = value.tolist() if isinstance(value, np.ndarray) else value
    try:
        vec = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ParameterError(name, shown, "must be 3 finite numbers [m]") from exc
    if vec.shape != (3,) or not np.all(np.isfinite(vec)):
        raise ParameterError(name, shown, "must be 3 finite numbers [m]")
    return vec.copy()


def _system_key(key) -> int:
    """A work system named 54, 59.1, 'G55' or 'g59.2' as its code x 10 (540, 591, ...)."""
    text = str(key).strip().upper().removeprefix("G")
    try:
        code10 = round(float(text) * 10)
        if code10 in _WORK_SYSTEMS:
            return code10
    except (ValueError, OverflowError):  # not a number, NaN; infinite
        pass
    raise ParameterError("work_offsets", key, "keys: G54-G59, G59.1-G59.3 (54, 'G55', ...)")


@dataclass(frozen=True)
class _Settings:
    """The machine's data the program may refer to (SI, robot base frame)."""

    work: dict[int, list[float]]
    g28: list[float] | None
    g30: list[float] | None
    tools: dict[int, float] | None
    blend: float
    arc_tol: tuple[float, float] | None
    latin1: bool = False
    #: ``machine="fresh"``: what is not given is a fresh LinuxCNC configuration's (work
    #: offsets 0, tool lengths 0, G28/G30 at machine zero), each use a warning.
    fresh: bool = False
    #: The tool table (:class:`~pkm_pin.reference.gcode.tooltable.ToolTable`): G41/G42 radii
    #: and G43 lengths; None: none given.
    table: ToolTable | None = None


#: ``machine`` values: None (strict: what the program uses must be given) or "fresh".
MACHINES = (None, "fresh")


def _settings(origin, work_offsets, g28_position, g30_position, tool_lengths,
              blend_tolerance, arc_tolerance, latin1=False, machine=None,
              tool_table=None) -> _Settings:
    if not (machine is None or (isinstance(machine, str) and machine in MACHINES)):
        raise ParameterError("machine", machine, "None (strict: every offset, tool length and "
                             "stored position the program uses must be given) or 'fresh' (a "
                             "fresh LinuxCNC configuration's zeros, with warnings)")
    origin = _finite_vector("origin", origin)
    work: dict[int, list[float]] = {}
    for key, vec in (work_offsets or {}).items():
        work[_system_key(key)] = _finite_vector(f"work_offsets[{key!r}]", vec).tolist()
    if origin is not None and 540 in work:
        raise ParameterError("origin", origin.tolist(), "is the G54 offset: give it once "
                             "(origin or work_offsets['G54'])")
    work.setdefault(540, [0.0, 0.0, 0.0] if origin is None else origin.tolist())
    g28 = _finite_vector("g28_position", g28_position)
    g30 = _finite_vector("g30_position", g30_position)
    tools = None
    if tool_lengths is not None:
        tools = {}
        for h, val in dict(tool_lengths).items():
            if isinstance(h, bool) or not isinstance(h, int | np.integer) or h < 0 or not \
                    (isinstance(val, int | float | np.floating) and math.isfinite(val)):
                raise ParameterError("tool_lengths", {h: val}, "H number (int >= 0) -> length "
                                     "[m] (finite)")
            tools[int(h)] = float(val)
    if tool_table is not None:
        if not isinstance(tool_table, ToolTable):
            raise ParameterError("tool_table", type(tool_table).__name__, "a ToolTable (from "
                                 "read_tool_table or parse_tool_table), or None")
        if tools is not None:
            raise ParameterError("tool_lengths", tool_lengths, "give the tool lengths once: "
                                 "tool_lengths or the tool table's Z (tool_table)")
        tools = tool_table.lengths()
    try:
        blend_ok = bool(math.isfinite(blend_tolerance) and blend_tolerance > 0)
    except TypeError:
        blend_ok = False
    if not blend_ok:
        raise ParameterError("blend_tolerance", blend_tolerance, "must be a finite number > 0 "
                             "[m]")
    arc_tol = None
    if arc_tolerance is not None:
        try:
            a_tol, r_tol = (float(x) for x in arc_tolerance)
            arc_ok = math.isfinite(a_tol) and math.isfinite(r_tol) and a_tol >= 0 and r_tol >= 0
        except (TypeError, ValueError):
            arc_ok = False
        if not arc_ok:
            raise ParameterError("arc_tolerance", arc_tolerance, "must be (absolute [m], "
                                 "relative) finite numbers >= 0, or None (LinuxCNC's)")
        arc_tol = (a_tol, r_tol)
    return _Settings(work, None if g28 is None else g28.tolist(),
                     None if g30 is None else g30.tolist(), tools, float(blend_tolerance),
                     arc_tol, latin1, machine == "fresh", tool_table)
