"""Loading: a G-code file or text parsed, checked against the robot's workspace and planned;
the checker's report of unsupported features; the shipped programs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...exceptions import GCodeError, PkmError, UnknownNameError
from ..trajectory import Plan
from .dialect import _ROTARY, _UNSUPPORTED_G, _UNSUPPORTED_M, ARC_TOLERANCE, BLEND_TOLERANCE
from .feed import _plan
from .interpreter import _parse
from .lexer import _iter_lines, lex_line
from .limits import MachineLimits
from .workspace import _check


def _decode(data: bytes, path: Path) -> tuple[str, bool]:
    """The text and whether it was read as latin-1 (not UTF-8: then only comments may hold
    bytes >= 0x80; the parser names the line and column of one outside a comment)."""
    try:
        return data.decode("utf-8"), False
    except UnicodeDecodeError:
        return data.decode("latin-1"), True


def plan_text(text: str, limits: MachineLimits, file: str = "<gcode>", robot=None,
              origin: np.ndarray | None = None, start: np.ndarray | None = None,
              feed_override: float = 1.0, **settings) -> Plan:
    """:func:`load_gcode` on a program given as text (events, dwells and G64 included)."""
    prog = _parse(text, file, start, origin, feed_override, **settings)
    if robot is not None:
        _check(prog, robot)
    return _plan(prog, limits, {"name": file, "feed_override": feed_override,
                                "limits": {"speed_m_s": limits.speed,
                                           "accel_m_s2": limits.accel,
                                           "jerk_m_s3": limits.jerk}})


def scan_unsupported(text: str, file: str = "<gcode>") -> list[dict]:
    """Each unsupported feature of a program with its first location (a checker's report: the
    interpreter stops at the first). Context-free features only (G/M-codes, rotary axes); a
    missing work offset or tool table is the interpreter's error, and the lines of the NGC
    language (parameters, expressions, O-words: supported) are the interpreter's to read."""
    found: dict[str, dict] = {}

    def note(feature, lineno, col, txt):
        if feature not in found:
            found[feature] = {"feature": feature, "line": lineno, "column": col, "text": txt,
                              "where": f"{file}:{lineno}:{col}"}

    # Blank lines lex to no words; '%' tape marks are not words (a lexer error, skipped below):
    # neither needs a case of its own.
    for lineno, raw in enumerate(_iter_lines(text.lstrip("\ufeff")), start=1):
        try:
            words = lex_line(raw, file, lineno)
        except GCodeError:  # an NGC line (the interpreter's to read) or a lexer error
            continue
        for w in words:
            if w.letter == "G":
                feature = _UNSUPPORTED_G.get(round(w.value * 10))
            elif w.letter == "M":
                feature = _UNSUPPORTED_M.get(int(w.value)) if w.value == int(w.value) else None
            elif w.letter in _ROTARY:
                feature = f"rotary axis {w.letter} (axes: X, Y, Z only)"
            else:
                feature = None
            if feature is not None:
                note(feature, lineno, w.column, w.text)
    return sorted(found.values(), key=lambda d: (d["line"], d["column"]))


def load_gcode(path: str | Path, limits: MachineLimits, robot=None,
               origin: np.ndarray | None = None, start: np.ndarray | None = None,
               feed_override: float = 1.0, *, work_offsets: dict | None = None,
               g28_position=None, g30_position=None, tool_lengths: dict | None = None,
               blend_tolerance: float = BLEND_TOLERANCE,
               arc_tolerance: tuple[float, float] | None = ARC_TOLERANCE,
               machine: str | None = None, tool_table=None) -> Plan:
    """Parse, check against the robot's workspace (if given) and plan a G-code file (UTF-8;
    else read as latin-1, non-ASCII bytes being allowed in comments only).

    Args:
        origin: the G54 work offset [m] (program zero in the robot base frame).
        start: the tool's position before the program [m] (e.g. the robot's home): the first
            move then starts there. None: the first move only sets the start (its unprogrammed
            axes are the work zero's) - the behaviour the paper's scenarios rely on.
        work_offsets: {"G55": xyz, 59.1: xyz, ...} [m], base frame (G54: ``origin``).
        g28_position, g30_position: the stored G28/G30 positions [m], base frame.
        tool_lengths: {H: length [m]} for G43 (added along Z).
        tool_table: a LinuxCNC tool table (:func:`~pkm_pin.reference.gcode.read_tool_table`):
            the radii of G41/G42 (D / 2) and the lengths of G43 (Z); not with ``tool_lengths``.
        blend_tolerance: G64 path tolerance when no P is programmed [m].
        arc_tolerance: (absolute [m], relative) end-radius tolerance of G2/G3; None: LinuxCNC's
            (0.0028 in or 0.028 mm absolute by the program's units, 0.1 % relative).
        machine: None (strict: a work offset, tool length or G28/G30 position the program uses
            must be given) or "fresh": what is not given is a fresh LinuxCNC configuration's
            (work offsets 0, tool lengths 0, G28/G30 at machine zero, the base frame's origin),
            each assumption listed in ``plan.warnings`` (and ``spec["warnings"]``).

    The returned plan has ``events`` (also ``spec["events"]``): dicts with ``kind``, ``line``
    and ``time_s``.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise PkmError(f"G-code file {path}: cannot be read ({exc.strerror})") from exc
    text, latin1 = _decode(data, path)
    del data
    prog = _parse(text, str(path), start, origin, feed_override, work_offsets, g28_position,
                  g30_position, tool_lengths, blend_tolerance, arc_tolerance, latin1, machine,
                  tool_table)
    if robot is not None:
        _check(prog, robot)
    return _plan(prog, limits, {"name": path.name, "source": str(path),
                                "feed_override": feed_override,
                                "limits": {"speed_m_s": limits.speed,
                                           "accel_m_s2": limits.accel,
                                           "jerk_m_s3": limits.jerk}})


PROGRAMS_DIR = Path(__file__).resolve().parent.parent / "programs"


def shipped_programs() -> list[str]:
    """Names of the G-code programs shipped with pkm_pin."""
    return sorted(p.name for p in PROGRAMS_DIR.glob("*.ngc"))


def program_path(name: str) -> Path:
    """Path of a G-code program shipped with pkm_pin (``programs/<name>``): only a plain file
    name of that folder is accepted.

    Raises:
        UnknownNameError: not a shipped program (lists the nearest and the shipped ones).
    """
    known = shipped_programs()
    if name not in known:
        raise UnknownNameError("shipped G-code program", name, known,
                               "give a path to use another file")
    return PROGRAMS_DIR / name
