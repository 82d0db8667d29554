"""NGC parameters as LinuxCNC keeps them: numbered ``#1``-``#5601`` (``RS274NGC_MAX_PARAMETERS``
5602), ``#1``-``#30`` local to a subroutine call (its arguments), named local ``#<x>`` (one scope
per call level) and global ``#<_x>``; the parameter file's standard entries and the predefined
named parameters read the interpreter's state.

Units: LinuxCNC stores offsets in the machine's units; here the machine's length unit is the
millimetre, so ``#5221`` (G54 X), ``#5161`` (G28 X), ``#5211`` (G92 X), ``#5081``-``#5083``
(applied tool length), ``#5403`` and ``#5021``-``#5023`` (machine position) are in mm, and the
current position ``#5420``-``#5422`` (``#<_x>``...) is in the program's units, as LinuxCNC's.

Read-only, as LinuxCNC's ``readonly_parameters``: ``#5021``-``#5029``, ``#5400``-``#5413``,
``#5420``-``#5428`` and every predefined named parameter. Also read-only here: ``#5081``-``#5089``
and ``#5161``-``#5390`` (G28/G30, G92, the work systems): they are the interpreter's state, set
by the arguments (``work_offsets``, ``g28_position``...) and by G-codes (G92, G54...), which
LinuxCNC's G10 would also set (G10 is refused here).
"""

from __future__ import annotations

from ...exceptions import GCodeError
from .compensation import LEFT, RIGHT
from .dialect import _WORK_SYSTEMS, _gcode_name

#: LinuxCNC's RS274NGC_MAX_PARAMETERS (interp_parameter_def.hh): #1 to #5601.
MAX_PARAMETERS = 5602
#: Arguments of a call (LinuxCNC's INTERP_SUB_PARAMS): #1-#30, local to the call.
SUB_PARAMS = 30
_LINUXCNC_READONLY = frozenset([*range(5021, 5030), *range(5400, 5414), *range(5420, 5429)])
_STATE = frozenset([*range(5081, 5090), *range(5161, 5391)])
MM = 1e-3


class Parameters:
    """The parameters of one program run, reading the interpreter's state ``st``, the machine
    data ``cfg`` and the program ``prog`` (its events and warnings)."""

    def __init__(self, st, cfg, prog, file: str):
        self.st, self.cfg, self.prog, self.file = st, cfg, prog, file
        self.num = [0.0] * MAX_PARAMETERS
        self.num[5599] = 1.0  # (DEBUG,) output on, as LinuxCNC's default
        self.globals: dict[str, float] = {}
        self.frames: list[dict[str, float]] = [{}]  # named locals per call level
        self.saved: list[list[float]] = []  # #1-#30 of each caller
        self.value = 0.0  # #<_value>: the last return/endsub's value
        self.value_returned = 0.0
        self.lineno = 0
        self.raw = ""

    # -- errors -------------------------------------------------------------------------------
    def error(self, col: int, message: str) -> GCodeError:
        raw = self.raw
        text = raw[col - 1:].strip() if 0 < col <= len(raw) else raw.strip()
        if len(text) > 40:
            text = text[:37] + "..."
        return GCodeError(self.file, self.lineno, col, text or raw.strip(), message)

    # -- calls --------------------------------------------------------------------------------
    @property
    def call_level(self) -> int:
        return len(self.saved)

    def enter(self, args: list[float]) -> None:
        """A call: #1-#30 saved, set to the arguments and 0 after them (LinuxCNC's read_o
        fills the unused ones with 0 and execute_call copies all 30), a new local scope."""
        self.saved.append(self.num[1:SUB_PARAMS + 1])
        self.num[1:SUB_PARAMS + 1] = list(args) + [0.0] * (SUB_PARAMS - len(args))
        self.frames.append({})
        self.value_returned = 0.0

    def leave(self) -> None:
        self.num[1:SUB_PARAMS + 1] = self.saved.pop()
        self.frames.pop()

    # -- reading ------------------------------------------------------------------------------
    def numbered(self, index: int, col: int) -> float:
        if not 1 <= index < MAX_PARAMETERS:
            raise self.error(col, f"parameter number out of range: #{index} (1 to "
                             f"{MAX_PARAMETERS - 1})")
        if index in _STATE or index in _LINUXCNC_READONLY:
            return self._state(index, col)
        return self.num[index]

    def named(self, name: str, col: int) -> float:
        if name.startswith("_"):
            pre = self._predefined(name, col)
            if pre is not None:
                return pre
            v = self.globals.get(name)
        else:
            v = self.frames[-1].get(name)
        if v is None:
            raise self.error(col, f"named parameter #<{name}> not defined")
        return v

    def exists(self, name: str) -> bool:
        if name.startswith("_"):
            return name in self.globals or name in _PREDEFINED
        return name in self.frames[-1]

    # -- setting (after the whole line is read) -------------------------------------------------
    def check_numbered(self, index: int, col: int) -> None:
        if not 1 <= index < MAX_PARAMETERS:
            raise self.error(col, f"parameter number out of range: #{index} (1 to "
                             f"{MAX_PARAMETERS - 1})")
        if index in _LINUXCNC_READONLY:
            raise self.error(col, f"parameter #{index} is read-only (as LinuxCNC's)")
        if index in _STATE:
            raise self.error(col, f"parameter #{index} is read-only here: it is the machine's "
                             "data (set by the arguments work_offsets, g28_position, "
                             "g30_position, tool_lengths and by G92/G43; G10 is refused)")

    def check_named(self, name: str, col: int) -> None:
        if name in _PREDEFINED:
            raise self.error(col, f"parameter #<{name}> is read-only (predefined)")

    def set_numbered(self, index: int, value: float) -> None:
        self.num[index] = value

    def set_named(self, name: str, value: float) -> None:
        (self.globals if name.startswith("_") else self.frames[-1])[name] = value

    # -- the interpreter's state ----------------------------------------------------------------
    def _position(self, col: int) -> list[float]:
        if self.st.pos is None:
            raise self.error(col, "the current position is unknown before the first move "
                             "(give a start position)")
        return self.st.pos

    def _stored(self, data, what: str, arg: str, index: int, col: int):
        if data is not None:
            return data
        if not self.cfg.fresh:
            raise self.error(col, f"#{index} reads {what}, which is not given (pass {arg}, "
                             "or machine='fresh')")
        self.prog.warn(f"#{what}", self.lineno, f"#{index}: {what} 0 (a fresh "
                       "configuration's)")
        return [0.0, 0.0, 0.0]

    def _loaded_tool(self) -> int:
        for kind, _line, _n, details in reversed(self.prog.events):
            if kind == "tool_change":
                return details.get("tool") or 0
        return 0

    def _state(self, index: int, col: int) -> float:
        st, cfg = self.st, self.cfg
        if 5021 <= index <= 5023:
            return self._position(col)[index - 5021] / MM
        if 5420 <= index <= 5422:
            k = index - 5420
            return (self._position(col)[k] - st.off[k]) / st.units
        if index == 5083:
            return st.tlo / MM
        if 5161 <= index <= 5163:
            return self._stored(cfg.g28, "the G28 position", "g28_position", index,
                                col)[index - 5161] / MM
        if 5181 <= index <= 5183:
            return self._stored(cfg.g30, "the G30 position", "g30_position", index,
                                col)[index - 5181] / MM
        if index == 5210:
            return 1.0 if any(st.g92) else 0.0
        if 5211 <= index <= 5213:
            return st.g92[index - 5211] / MM
        if index == 5220:
            return float(_WORK_SYSTEMS.index(st.system) + 1)
        if 5221 <= index <= 5390:
            k, axis = divmod(index - 5221, 20)
            if axis < 3:
                code = _WORK_SYSTEMS[k]
                work = cfg.work.get(code)
                name = _gcode_name(code)
                return self._stored(work, f"the {name} work offset", "work_offsets", index,
                                    col)[axis] / MM
            return 0.0
        if index == 5400:
            return float(self._loaded_tool())
        if index == 5403:
            return (cfg.tools or {}).get(self._loaded_tool(), 0.0) / MM
        return 0.0  # A, B, C, U, V, W, the tool's other data: 0 here

    def _predefined(self, name: str, col: int) -> float | None:
        st = self.st
        if name not in _PREDEFINED:
            return None
        if name in ("_x", "_y", "_z"):
            return self._state(5420 + "xyz".index(name[1]), col)
        if name in ("_abs_x", "_abs_y", "_abs_z"):
            return self._state(5021 + "xyz".index(name[5]), col)
        if name == "_value":
            return self.value
        if name == "_value_returned":
            return self.value_returned
        if name == "_call_level":
            return float(self.call_level)
        if name == "_line":
            return float(self.lineno)
        if name == "_metric":
            return 1.0 if st.units == MM else 0.0
        if name == "_imperial":
            return 0.0 if st.units == MM else 1.0
        if name == "_absolute":
            return 1.0 if st.absolute else 0.0
        if name == "_incremental":
            return 0.0 if st.absolute else 1.0
        if name == "_coord_system":
            return float(st.system)
        if name == "_plane":
            return float(st.plane * 10)
        if name == "_motion_mode":
            return 800.0 if st.motion is None else float(st.motion * 10)
        if name == "_feed":  # the F word, in program units per minute (LinuxCNC's feed_rate:
            # a feed override acts in its motion controller, not on the interpreter's value)
            return 0.0 if st.programmed_feed is None else st.programmed_feed * 60.0 / st.units
        if name == "_tool_offset":
            return 1.0 if st.tlo != 0.0 else 0.0
        if name == "_selected_tool":
            return -1.0 if st.tool is None else float(st.tool)
        if name == "_current_tool":
            return float(self._loaded_tool())
        if name == "_units_per_minute":
            return 1.0
        if name == "_retract_r_plane":  # LinuxCNC's source: retract_mode == R_PLANE (G99)
            return 1.0 if st.retract_r_plane else 0.0
        if name == "_retract_old_z":  # LinuxCNC's source: retract_mode == OLD_Z (G98)
            return 0.0 if st.retract_r_plane else 1.0
        if name == "_ccomp":  # LinuxCNC's: 400 (G40), 410 (G41), 420 (G42), by the side in force
            side = 0 if st.comp is None else st.comp.side
            return 410.0 if side == LEFT else 420.0 if side == RIGHT else 400.0
        return 0.0  # _inverse_time, _units_per_rev, _spindle_*, _mist, _flood, ...


#: The predefined named parameters (read-only) that exist here.
_PREDEFINED = frozenset([
    "_x", "_y", "_z", "_abs_x", "_abs_y", "_abs_z", "_value", "_value_returned", "_call_level",
    "_line", "_metric", "_imperial", "_absolute", "_incremental", "_coord_system", "_plane",
    "_motion_mode", "_feed", "_tool_offset", "_selected_tool", "_current_tool",
    "_units_per_minute", "_inverse_time", "_units_per_rev", "_retract_r_plane",
    "_retract_old_z", "_ccomp"])
