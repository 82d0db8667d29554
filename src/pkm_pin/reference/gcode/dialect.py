"""The G-code dialect: the words and codes accepted, those refused by name, and the constants of
their meaning (units, LinuxCNC's arc tolerances, the default G64 tolerance)."""

from __future__ import annotations

import math

from ...exceptions import GCodeError
from .lexer import Word

INCH = 25.4e-3
#: G-codes accepted (x 10: G92.1 is 921).
_SUPPORTED_G10 = {0, 10, 20, 30, 40, 170, 180, 190, 200, 210, 280, 300, 400, 410, 411, 420, 421,
                  430, 490, 530, 540,
                  550, 560, 570, 580, 590, 591, 592, 593, 610, 611, 640, 730, 800, 810, 820, 830,
                  900, 910, 911, 920, 921, 940, 980, 990}
_SUPPORTED_G_TEXT = ", ".join(f"G{c // 10}" if c % 10 == 0 else f"G{c / 10:g}"
                              for c in sorted(_SUPPORTED_G10))
_AXES = "XYZ"
_PLANES = {  # plane G-code -> (first axis, second axis, normal axis) indices, and IJK letters
    17: ((0, 1, 2), ("I", "J")),
    18: ((2, 0, 1), ("K", "I")),
    19: ((1, 2, 0), ("J", "K")),
}


#: G-codes refused with the feature they belong to (codes x 10: G38.2 is 382).
_UNSUPPORTED_G = {
    **{c: "canned cycles G74, G76, G84-G89 (G73, G81-G83 are supported)"
       for c in (740, 760, 840, 850, 860, 870, 880, 890)},
    150: "polar coordinates G15/G16", 160: "polar coordinates G15/G16",
    930: "inverse-time feed G93 (only G94 units per minute)",
    950: "feed per revolution G95 (only G94 units per minute)",
    330: "spindle-synchronised motion G33", 331: "rigid tapping G33.1",
    **{c: "probing G38.x" for c in (382, 383, 384, 385)},
    **{c: "splines G5.x" for c in (50, 51, 52, 53)},
    70: "lathe diameter mode G7/G8", 80: "lathe radius mode G7/G8",
    100: "G10 data setting (offsets are arguments here)",
    431: "dynamic tool length G43.1", 432: "additional tool length G43.2",
    520: "local offset G52", 680: "coordinate rotation G68/G69", 690: "coordinate rotation "
    "G68/G69", 500: "scaling G50/G51", 510: "scaling G50/G51", 901: "absolute arc centres G90.1",
    922: "G92.2/G92.3 offset suspension",
    923: "G92.2/G92.3 offset suspension", 960: "constant surface speed G96/G97",
    970: "constant surface speed G96/G97", 281: "storing the G28 position (G28.1: pass "
    "g28_position)", 301: "storing the G30 position (G30.1: pass g30_position)",
}
_UNSUPPORTED_M = {98: "subprogram calls M98/M99", 99: "subprogram calls M98/M99",
                  48: "override switches M48-M53", 49: "override switches M48-M53",
                  50: "override switches M48-M53", 51: "override switches M48-M53",
                  52: "override switches M48-M53", 53: "override switches M48-M53",
                  60: "pallet change M60", 61: "tool number set M61",
                  70: "modal state save M70-M73",
                  71: "modal state save M70-M73", 72: "modal state save M70-M73",
                  73: "modal state save M70-M73"}
_ROTARY = {"A", "B", "C"}
#: M-codes accepted: kind of the event each records.
_M_EVENTS = {0: "pause", 1: "optional_pause", 3: "spindle_cw", 4: "spindle_ccw",
             5: "spindle_off", 6: "tool_change", 7: "coolant_mist", 8: "coolant_flood",
             9: "coolant_off", 2: "end", 30: "end"}
#: M-codes accepted: the events above, I/O M62-M68 and the user's M100-M199 (events too).
_SUPPORTED_M = frozenset(_M_EVENTS) | frozenset(range(62, 69)) | frozenset(range(100, 200))
_SUPPORTED_M_TEXT = "M0-M9, M30, M62-M68, M100-M199"
_WORK_SYSTEMS = (540, 550, 560, 570, 580, 590, 591, 592, 593)
#: Default G64 tolerance when no P is programmed [m].
BLEND_TOLERANCE = 1e-5
#: LinuxCNC's arc end-radius tolerances (interp: CENTER_ARC_RADIUS_TOLERANCE_INCH/_MM =
#: 2 * 0.001 * sqrt 2 in and 2 * 0.01 * sqrt 2 mm absolute, SPIRAL_RELATIVE_TOLERANCE = 0.1 %),
#: the absolute one by the program's units; an arc is refused beyond 100 x the absolute one, or
#: beyond both. None as ``arc_tolerance`` selects these.
ARC_TOLERANCE_INCH = (2 * 0.001 * math.sqrt(2.0) * INCH, 1e-3)
ARC_TOLERANCE_MM = (2 * 0.01 * math.sqrt(2.0) * 1e-3, 1e-3)
ARC_TOLERANCE = None


def _gcode_name(code10: int) -> str:
    return f"G{code10 // 10}" if code10 % 10 == 0 else f"G{code10 // 10}.{code10 % 10}"


def _unsupported(file, lineno, w: Word, feature: str) -> GCodeError:
    return GCodeError(file, lineno, w.column, w.text, f"unsupported: {feature}")


#: Modal groups of the accepted G-codes (codes x 10), LinuxCNC's ``gees`` table: two codes of
#: one group on a line are refused, except G80 beside another motion code (ignored).
_G_GROUP = {0: 1, 10: 1, 20: 1, 30: 1, 800: 1, 40: 0, 280: 0, 300: 0, 530: 0, 920: 0, 921: 16,
            170: 2, 180: 2, 190: 2, 900: 3, 910: 3, 911: 4, 940: 5, 200: 6, 210: 6, 400: 7,
            410: 7, 411: 7, 420: 7, 421: 7,
            430: 8, 490: 8, 610: 13, 611: 13, 640: 13, 730: 1, 810: 1, 820: 1, 830: 1,
            980: 10, 990: 10, **dict.fromkeys(_WORK_SYSTEMS, 12)}
_G_GROUP_NAME = {0: "non-modal (G4, G28, G30, G53, G92)", 1: "motion", 2: "plane",
                 3: "distance mode", 4: "arc distance mode", 5: "feed mode", 6: "units",
                 7: "cutter compensation", 8: "tool length offset", 10: "canned-cycle return",
                 12: "work coordinate system", 13: "path control", 16: "G92 offset"}
#: Modal groups of the accepted M-codes, LinuxCNC's ``ems`` table; at most MAX_M_CODES on a line
#: (its MAX_EMS).
_M_GROUP = {0: 4, 1: 4, 2: 4, 30: 4, 6: 6, 3: 7, 4: 7, 5: 7, 7: 8, 8: 8, 9: 8,
            **dict.fromkeys(range(62, 69), 5), **dict.fromkeys(range(100, 200), 10)}
_M_GROUP_NAME = {4: "stopping", 5: "input/output", 6: "tool change", 7: "spindle", 8: "coolant",
                 10: "user-defined"}
MAX_M_CODES = 4
#: Smallest programmed feed [m/s] (6e-6 mm/min): 17 x below F0.0001 mm/min, the smallest feed a
#: CAM post with 4 decimals writes; a 1 mm move at it lasts 116 days. Below it F is a typo, and
#: its plan (1e30 s for F1e-31) could only be refused later by the sampling's memory budget.
MIN_FEED = 1e-10


def _repeated(file, lineno, w: Word, first: Word) -> GCodeError:
    """LinuxCNC's "Multiple x words on one line", located at the second."""
    return GCodeError(file, lineno, w.column, w.text, f"multiple {w.letter} words on one line "
                      f"(the first at column {first.column})")
