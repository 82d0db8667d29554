"""A G-code interpreter for reference paths, and the feed planning along them.

The supported subset is in ``docs/gcode.md``: in short, G0-G3 (IJK or R, helices, end-radius
tolerance as LinuxCNC's: a mismatched arc is a spiral ending at the programmed point), G4,
G17-G21, G28/G30 (stored positions as arguments), G40/G49/G80 (off), G43 H (``tool_lengths``),
G53, G54-G59.3 (``work_offsets``), G61/G61.1/G64 [P], G90/G91, G92/G92.1, G94, F, S, T, N, M0,
M1, M2, M3-M9, M30, comments, ``%`` lines; the words of a line execute in RS274NGC's order
(units before the feed, ...). Spindle, tool, coolant, pause and dwell are events of the plan
(``plan.events``, with line and time). The NGC macro language (O-words, #, [...]), cutter
compensation, canned cycles, polar coordinates and rotary axes are refused by name. Anything
else is an error that names the file, the line, the column and the offending text.

The lexer is ours (30 lines) rather than a package's: the one maintained lexer on the index
(``gcodeparser``) does not report columns, and the errors must name them.

Feed planning (:func:`plan_program`): consecutive segments that continue each other with the
same point, tangent and curvature (G²) and the same feed are one chunk, timed by one rest-to-rest
jerk-limited law; at every other junction (a corner, or a G1→G3 curvature jump) the tool stops, so
the acceleration stays continuous everywhere. Within a chunk the speed is the programmed feed,
lowered where the curvature would make the centripetal acceleration or jerk exceed the machine's
limits; the limits are then verified on the sampled Cartesian motion (and tightened if needed;
straight chunks need no verification: their Cartesian acceleration and jerk are the law's).
Under G64 a corner between two G1 lines is rounded by a pair of clothoids (G², deviation <= P)
when the pair can be run at the feed within the limits (κ v² <= a/2, |p_sss| v³ <= j/3, the
shares of :func:`plan_chunk`, with the law's tangential limits min(a/√2, j/(9 κ v)) and j/3):
the lines and blends are then one chunk at the feed; a sharper corner stops exactly.

Hostile input: lines end at \\n, \\r\\n or \\r only (form feeds and the other Unicode line
breaks of ``str.splitlines`` are blanks, so line numbers stay right); a number, coordinate, arc
or time law that is not finite is a located error; a file that is not UTF-8 is read as latin-1
and a byte >= 0x80 outside a comment names its line and column. Size: blocks are kept in arrays,
the workspace check is vectorised over all samples (one ``ik`` call only to word the error),
and the plan's pieces are built on access, so parse + check + plan are linear (1e6 lines: see
``tools/bench_gcode.py``).
"""

from __future__ import annotations

import math
import re
from array import array
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..description.setup import RobotSetup
from ..exceptions import GCodeError, KinematicsError, ParameterError, PkmError, UnknownNameError
from ..models.kinematics import SINGULAR_TOL, DeltaKinematics
from .paths import Arc, Chunk, ClothoidBlend, Line, Segment, Spiral, clothoid_xy, g2_continuous
from .timelaw import DoubleS
from .trajectory import Piece, Plan, peak_cartesian

INCH = 25.4e-3
#: Largest arc radius [m] whose end-point check the round-off still resolves (16 ulp of r
#: within 2 µm: ~5.6e8 m); beyond, any end point would pass.
_ARC_RADIUS_MAX = 2e-6 / (16 * np.finfo(float).eps)

#: Numbers: one way only to match digits (no backtracking blow-up on long digit strings).
_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+))")
#: A line made only of words separated by blanks (the common case: no regex loop per character).
_PLAIN_LINE = re.compile(r"(?:[ \t]*[A-Za-z][ \t]*[+-]?(?:\d+(?:\.\d*)?|\.\d+))*[ \t\r]*")
#: G-code line ends: \n, \r\n, \r (not the other Unicode line breaks of ``str.splitlines``).
_LINE_END = re.compile(r"\r\n|\r|\n")
#: Blanks: the other characters that ``str.splitlines`` takes for line breaks are blanks here.
_BLANKS = frozenset(" \t\r\n\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029\ufeff")  # + BOM
#: G-codes accepted (x 10: G92.1 is 921).
_SUPPORTED_G10 = {0, 10, 20, 30, 40, 170, 180, 190, 200, 210, 280, 300, 400, 430, 490, 530, 540,
                  550, 560, 570, 580, 590, 591, 592, 593, 610, 611, 640, 800, 900, 910, 911, 920,
                  921, 940}
_SUPPORTED_G_TEXT = ", ".join(f"G{c // 10}" if c % 10 == 0 else f"G{c / 10:g}"
                              for c in sorted(_SUPPORTED_G10))
_AXES = "XYZ"
_PLANES = {  # plane G-code -> (first axis, second axis, normal axis) indices, and IJK letters
    17: ((0, 1, 2), ("I", "J")),
    18: ((2, 0, 1), ("K", "I")),
    19: ((1, 2, 0), ("J", "K")),
}
#: Blocks sampled at once by the vectorised workspace check (bounds its memory: ~10 MB).
_CHECK_BATCH = 4000
#: Junctions examined at once for G64 blends (bounds the temporaries: ~40 MB).
_BLEND_BATCH = 100_000


#: The NGC macro language, refused with its name.
_MACRO = {"o": "O-word subroutines (NGC macro language)",
          "O": "O-word subroutines (NGC macro language)",
          "#": "# parameters (NGC macro language)",
          "[": "[...] expressions (NGC macro language)"}


class Word(NamedTuple):
    letter: str
    value: float
    column: int  # 1-based
    text: str


@dataclass(frozen=True, slots=True)
class Block:
    """One programmed motion: a segment, its feed [m/s] (None for G0 rapid) and its source."""

    segment: Segment
    feed: float | None
    line: int
    rapid: bool
    tolerance: float = math.nan  # G64 path tolerance [m]; nan: exact stop (G61)


def _split_lines(text: str) -> list[str]:
    """Lines of a program: only \\n, \\r\\n and \\r end a line (line numbers stay right)."""
    return _LINE_END.split(text)


def _iter_lines(text: str):
    """:func:`_split_lines`, one line at a time (no list of a million strings)."""
    pos = 0
    for m in _LINE_END.finditer(text):
        yield text[pos:m.start()]
        pos = m.end()
    yield text[pos:]


def _word(m: re.Match, file: str, lineno: int) -> Word:
    value = float(m.group(2))
    if not math.isfinite(value):
        raise GCodeError(file, lineno, m.start() + 1, m.group(0),
                         "number out of range (not a finite number)")
    return Word(m.group(1).upper(), value, m.start() + 1, m.group(0))


def lex_line(raw: str, file: str, lineno: int) -> list[Word]:
    """Words of one line, comments removed; errors name the column."""
    if _PLAIN_LINE.fullmatch(raw):
        return [_word(m, file, lineno) for m in _WORD.finditer(raw)]
    words: list[Word] = []
    i, n = 0, len(raw)
    while i < n:
        ch = raw[i]
        if ch in _BLANKS:
            i += 1
        elif ch == ";":
            break
        elif ch == "(":
            j = raw.find(")", i)
            if j < 0:
                raise GCodeError(file, lineno, i + 1, raw[i:].rstrip(), "unclosed comment")
            if "(" in raw[i + 1:j]:
                raise GCodeError(file, lineno, i + 1, raw[i:j + 1], "nested comment")
            i = j + 1
        else:
            m = _WORD.match(raw, i)
            if ch in "oO":
                raise GCodeError(file, lineno, i + 1, raw.strip(), f"unsupported: {_MACRO[ch]}")
            nxt = raw[i + 1:].lstrip(" \t")[:1]
            if not m and (ch in "#[" or (ch.isalpha() and nxt and nxt in "#[")):
                end = i + 1
                while end < n and raw[end] not in " \t;(":
                    end += 1
                raise GCodeError(file, lineno, i + 1, raw[i:end],
                                 f"unsupported: {_MACRO[ch if ch in '#[' else nxt]}")
            if not m:
                end = i + 1
                while end < n and raw[end] not in " \t;(":
                    end += 1
                raise GCodeError(file, lineno, i + 1, raw[i:end], "not a G-code word")
            words.append(_word(m, file, lineno))
            i = m.end()
    return words


@dataclass
class _State:
    pos: list[float] | None
    units: float = 1e-3  # G21 mm
    absolute: bool = True
    plane: int = 17
    motion: int | None = None
    feed: float | None = None  # [m/s]
    system: int = 540  # G54 (codes x 10: G59.1 is 591)
    work: list[float] | None = None  # offset of the active work system [m]
    g92: list[float] | None = None  # G92 offset [m]
    tlo: float = 0.0  # G43 tool length offset along Z [m]
    tool: int | None = None  # T selected
    blend: float = math.nan  # G61: nan; G64: the path tolerance [m]
    off: list[float] | None = None  # work + G92 + tool length: program zero in the base frame

    def update_offset(self) -> None:
        w, g = self.work, self.g92
        self.off = [w[0] + g[0], w[1] + g[1], w[2] + g[2] + self.tlo]


#: G-codes refused with the feature they belong to (codes x 10: G38.2 is 382).
_UNSUPPORTED_G = {
    **{c: "cutter radius compensation G41/G42 (no tool radius here)" for c in (410, 411, 420,
                                                                              421)},
    **{c: "canned cycles (G73, G76, G81-G89)" for c in (730, 740, 760, 810, 820, 830, 840,
                                                        850, 860, 870, 880, 890)},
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
    970: "constant surface speed G96/G97", 980: "canned-cycle return G98/G99",
    990: "canned-cycle return G98/G99", 281: "storing the G28 position (G28.1: pass "
    "g28_position)", 301: "storing the G30 position (G30.1: pass g30_position)",
}
_UNSUPPORTED_M = {98: "subprogram calls M98/M99", 99: "subprogram calls M98/M99",
                  48: "override switches M48-M53", 49: "override switches M48-M53",
                  50: "override switches M48-M53", 51: "override switches M48-M53",
                  52: "override switches M48-M53", 53: "override switches M48-M53",
                  60: "pallet change M60", 61: "tool number set M61",
                  62: "digital outputs M62-M68", 63: "digital outputs M62-M68",
                  64: "digital outputs M62-M68", 65: "digital outputs M62-M68",
                  66: "digital inputs M66", 67: "analog outputs M67/M68",
                  68: "analog outputs M67/M68", 70: "modal state save M70-M73",
                  71: "modal state save M70-M73", 72: "modal state save M70-M73",
                  73: "modal state save M70-M73"}
_ROTARY = {"A", "B", "C"}
#: M-codes accepted: kind of the event each records.
_M_EVENTS = {0: "pause", 1: "optional_pause", 3: "spindle_cw", 4: "spindle_ccw",
             5: "spindle_off", 6: "tool_change", 7: "coolant_mist", 8: "coolant_flood",
             9: "coolant_off", 2: "end", 30: "end"}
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


class _Program:
    """Motion blocks in compact form (arrays), so that 1e6-line programs fit in memory: lines
    are two points; other segments (arcs) are kept as objects in ``special``."""

    def __init__(self, file: str = "<gcode>", text: str | None = None):
        self.file, self.text = file, text
        self._ab = array("d")  # 6 per block: start, end [m]
        self._feed = array("d")  # [m/s], nan for rapid
        self._line = array("q")
        self._col = array("q")  # column of the block's first coordinate word
        self._tol = array("d")  # G64 tolerance [m] at the block, nan under G61
        self.special: dict[int, Segment] = {}
        self.n = 0
        self._lines_cache: list[str] | None = None
        #: (kind, line, boundary: blocks before it, details) in program order.
        self.events: list[tuple[str, int, int, dict]] = []
        self.breaks: set[int] = set()  # boundaries where the tool stops (events)
        self.dwell: dict[int, float] = {}  # boundary -> dwell [s]

    def add(self, a, b, feed, line, col, rapid, segment: Segment | None = None,
            tol: float = math.nan):
        if segment is not None:
            self.special[self.n] = segment
        self._ab.extend(a)
        self._ab.extend(b)
        self._feed.append(float("nan") if rapid else feed)
        self._line.append(line)
        self._col.append(col)
        self._tol.append(tol)
        self.n += 1

    def event(self, kind: str, line: int, stop: bool = True, **details) -> None:
        self.events.append((kind, line, self.n, details))
        if stop:
            self.breaks.add(self.n)

    def freeze(self) -> _Program:
        self.ab = np.frombuffer(self._ab, dtype=float).reshape(-1, 2, 3) if self.n else \
            np.zeros((0, 2, 3))
        self.feed = np.frombuffer(self._feed, dtype=float)
        self.line = np.frombuffer(self._line, dtype=np.int64)
        self.col = np.frombuffer(self._col, dtype=np.int64)
        self.tol = np.frombuffer(self._tol, dtype=float)
        self.rapid = np.isnan(self.feed)
        d = self.ab[:, 1] - self.ab[:, 0]
        self.length = np.sqrt(np.einsum("ij,ij->i", d, d))
        for k, seg in self.special.items():
            self.length[k] = seg.length
        return self

    @classmethod
    def from_blocks(cls, blocks: Sequence[Block], file: str = "<gcode>",
                    text: str | None = None) -> _Program:
        prog = cls(file, text)
        for blk in blocks:
            seg = blk.segment
            if isinstance(seg, Line):
                prog.add(seg.a.tolist(), seg.b.tolist(), blk.feed, blk.line, 0, blk.rapid,
                         tol=blk.tolerance)
            else:
                prog.add(seg.start().tolist(), seg.end().tolist(), blk.feed, blk.line, 0,
                         blk.rapid, seg)
        prog.freeze()
        for blk, k in zip(blocks, range(prog.n), strict=True):  # exact lengths of the objects
            prog.length[k] = blk.segment.length
        return prog

    def segment(self, k: int) -> Segment:
        seg = self.special.get(k)
        return seg if seg is not None else Line(self.ab[k, 0], self.ab[k, 1])

    def block(self, k: int) -> Block:
        rapid = bool(self.rapid[k])
        return Block(self.segment(k), None if rapid else float(self.feed[k]),
                     int(self.line[k]), rapid, float(self.tol[k]))

    def source_line(self, lineno: int) -> str:
        if self.text is None:
            return ""
        if self._lines_cache is None:
            self._lines_cache = _split_lines(self.text)
        lines = self._lines_cache
        return lines[lineno - 1] if 0 < lineno <= len(lines) else ""

    def error(self, k: int, message: str) -> GCodeError:
        """A located error about block k (its line, first coordinate word)."""
        lineno = int(self.line[k])
        raw = self.source_line(lineno)
        col = int(self.col[k])
        if col <= 0:  # not recorded: the first coordinate word of the source line
            col = 1
            try:
                for w in lex_line(raw, self.file, lineno):
                    if w.letter in _AXES:
                        col = w.column
                        break
            except GCodeError:
                pass
        return GCodeError(self.file, lineno, col, raw.strip() or f"block {k + 1}", message)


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


def _settings(origin, work_offsets, g28_position, g30_position, tool_lengths,
              blend_tolerance, arc_tolerance, latin1=False) -> _Settings:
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
                     arc_tol, latin1)


def _lex(raw, file, lineno, cfg: _Settings) -> list[Word]:
    try:
        return lex_line(raw, file, lineno)
    except GCodeError as exc:
        if cfg.latin1 and 0 < exc.column <= len(raw):
            for col in range(exc.column, exc.column + max(len(exc.text), 1)):
                if col <= len(raw) and ord(raw[col - 1]) >= 0x80:
                    bad = raw[col - 1].encode("latin-1").hex()
                    raise GCodeError(file, lineno, col, bad, "not UTF-8 text: byte outside a "
                                     "comment (only comments may hold other bytes)") from None
        raise


def _parse(text: str, file: str, start, origin, feed_override, work_offsets=None,
           g28_position=None, g30_position=None, tool_lengths=None,
           blend_tolerance=BLEND_TOLERANCE, arc_tolerance=ARC_TOLERANCE,
           latin1: bool = False) -> _Program:
    cfg = _settings(origin, work_offsets, g28_position, g30_position, tool_lengths,
                    blend_tolerance, arc_tolerance, latin1)
    start = _finite_vector("start", start)
    start = None if start is None else start.tolist()
    try:
        override_ok = bool(np.isfinite(feed_override) and feed_override > 0)
    except TypeError:
        override_ok = False
    if not override_ok:
        raise ParameterError("feed_override", feed_override, "must be a finite number > 0")
    st = _State(pos=start, work=cfg.work[540], g92=[0.0, 0.0, 0.0])
    st.update_offset()
    prog = _Program(file, text)
    prog.arc_tol = cfg.arc_tol
    if text.startswith("\ufeff"):  # a UTF-8 byte-order mark: a blank
        text = " " + text[1:]
    for lineno, raw in enumerate(_iter_lines(text), start=1):
        if not raw:
            continue
        head = raw.lstrip(" \t")
        if head.startswith("%"):  # tape delimiter, with or without text after it
            continue
        if _PLAIN_LINE.fullmatch(raw):
            words = [_word(m, file, lineno) for m in _WORD.finditer(raw)]
        else:
            words = _lex(raw, file, lineno, cfg)
        if not words:
            continue
        if _block(st, words, raw, file, lineno, prog, cfg, feed_override):
            prog.event("end", lineno, stop=False)
            break
    return prog.freeze()


def _block(st: _State, words: list[Word], raw: str, file: str, lineno: int, prog: _Program,
           cfg: _Settings, feed_override: float) -> bool:
    """One line, executed in RS274NGC's order whatever the order of its words; True at the
    end of the program (M2/M30)."""
    axes: dict[int, Word] = {}
    params: dict[str, Word] = {}
    gs: list[tuple[int, Word]] = []
    ms: list[tuple[int, Word]] = []
    fw = sw = tw = pw = hw = None
    for w in words:
        L = w.letter
        if L == "N":
            continue
        if L in _AXES:
            axes[_AXES.index(L)] = w
        elif L == "G":
            code10 = round(w.value * 10)
            if abs(w.value * 10 - code10) > 1e-6:
                raise GCodeError(file, lineno, w.column, w.text, "unsupported G-code")
            feature = _UNSUPPORTED_G.get(code10)
            if feature is not None:
                raise _unsupported(file, lineno, w, feature)
            if code10 not in _SUPPORTED_G10:
                raise GCodeError(file, lineno, w.column, w.text, "unsupported G-code; "
                                 f"supported: {_SUPPORTED_G_TEXT}")
            gs.append((code10, w))
        elif L == "M":
            code = int(w.value) if w.value == int(w.value) else -1
            if code in _UNSUPPORTED_M:
                raise _unsupported(file, lineno, w, _UNSUPPORTED_M[code])
            if code not in _M_EVENTS:
                raise GCodeError(file, lineno, w.column, w.text,
                                 f"unsupported M-code; supported: {sorted(_M_EVENTS)}")
            ms.append((code, w))
        elif L in "IJKR":
            params[L] = w
        elif L == "F":
            fw = w
        elif L == "S":
            sw = w
        elif L == "T":
            tw = w
        elif L == "P":
            pw = w
        elif L == "H":
            hw = w
        elif L == "O":
            raise GCodeError(file, lineno, w.column, raw.strip(),
                             "unsupported: O-word subroutines (NGC macro language)")
        elif L in _ROTARY:
            raise _unsupported(file, lineno, w, f"rotary axis {L} (axes: X, Y, Z only)")
        else:
            raise GCodeError(file, lineno, w.column, w.text, f"unknown word '{L}'")
    codes = {c for c, _ in gs}
    gword = dict((c, w) for c, w in gs)
    # 1. units before the feed (the F number is in the units of its line)
    for c in (200, 210):
        if c in codes:
            st.units = INCH if c == 200 else 1e-3
    if fw is not None:
        if not fw.value > 0:
            raise GCodeError(file, lineno, fw.column, fw.text,
                             "feed must be > 0 (units per minute, G94)")
        feed = feed_override * fw.value * st.units / 60.0
        if not (math.isfinite(feed) and feed > 0):
            raise GCodeError(file, lineno, fw.column, fw.text,
                             f"feed out of range: {feed!r} m/s (with the override)")
        st.feed = feed
    if sw is not None:
        if not sw.value >= 0:
            raise GCodeError(file, lineno, sw.column, sw.text, "spindle speed must be >= 0")
        prog.event("spindle_speed", lineno, stop=True, rpm=sw.value)
    if tw is not None:
        if not (tw.value >= 0 and tw.value == int(tw.value)):
            raise GCodeError(file, lineno, tw.column, tw.text, "tool number must be an "
                             "integer >= 0")
        st.tool = int(tw.value)
        prog.event("tool_select", lineno, stop=False, tool=st.tool)
    mset = {c for c, _ in ms}
    if 6 in mset:
        prog.event("tool_change", lineno, tool=st.tool)
    for c in (3, 4, 5, 7, 8, 9):  # spindle, then coolant
        if c in mset:
            prog.event(_M_EVENTS[c], lineno)
    # 2. dwell
    if 40 in codes:
        if pw is None or not (pw.value >= 0):
            w = pw or gword[40]
            raise GCodeError(file, lineno, w.column, w.text, "G4 needs P: the dwell [s] >= 0")
        prog.event("dwell", lineno, seconds=pw.value)
        prog.dwell[prog.n] = prog.dwell.get(prog.n, 0.0) + pw.value
    # 3. plane, cutter compensation (off only), tool length
    for c in (170, 180, 190):
        if c in codes:
            st.plane = c // 10
    if 430 in codes:
        w = gword[430]
        if cfg.tools is None:
            raise GCodeError(file, lineno, w.column, w.text, "unsupported: tool length offset "
                             "G43 (no tool table: pass tool_lengths)")
        h = int(hw.value) if hw is not None and hw.value == int(hw.value) else st.tool
        if hw is not None and hw.value != int(hw.value):
            raise GCodeError(file, lineno, hw.column, hw.text, "H must be an integer")
        if h is None or h not in cfg.tools:
            ww = hw or w
            raise GCodeError(file, lineno, ww.column, ww.text, f"no tool length for H{h} "
                             f"(tool_lengths has {sorted(cfg.tools)})" if h is not None else
                             "G43 with no H and no tool selected (T)")
        st.tlo = cfg.tools[h]
        st.update_offset()
    elif hw is not None:
        raise GCodeError(file, lineno, hw.column, hw.text, "'H' is only allowed with G43")
    if 490 in codes:
        st.tlo = 0.0
        st.update_offset()
    # 4. work coordinate system
    for c in _WORK_SYSTEMS:
        if c in codes:
            if c not in cfg.work:
                w = gword[c]
                raise GCodeError(file, lineno, w.column, w.text, f"work offset {_gcode_name(c)}"
                                 " is not given (pass work_offsets)")
            st.system, st.work = c, cfg.work[c]
            st.update_offset()
    # 5. path control, distance mode
    if 610 in codes or 611 in codes:
        st.blend = math.nan
    if 640 in codes:
        if pw is not None:
            if not pw.value > 0:
                raise GCodeError(file, lineno, pw.column, pw.text, "G64 P must be > 0")
            st.blend = pw.value * st.units
        else:
            st.blend = cfg.blend
    elif pw is not None and 40 not in codes:
        raise GCodeError(file, lineno, pw.column, pw.text, "'P' is only allowed with G4 or "
                         "G64")
    for c in (900, 910):
        if c in codes:
            st.absolute = c == 900
    # 6. non-modal: G53, G28/G30, G92/G92.1
    if 921 in codes:
        st.g92 = [0.0, 0.0, 0.0]
        st.update_offset()
    if 920 in codes:
        w = gword[920]
        if not axes:
            raise GCodeError(file, lineno, w.column, w.text, "G92 needs axis words")
        if st.pos is None:
            raise GCodeError(file, lineno, w.column, w.text, "G92 before the first move: the "
                             "position is unknown (give a start position)")
        g = list(st.g92)
        for k, aw in axes.items():
            g[k] = st.pos[k] - st.work[k] - (st.tlo if k == 2 else 0.0) - aw.value * st.units
        st.g92 = g
        st.update_offset()
        axes = {}
    for c, pos in ((280, cfg.g28), (300, cfg.g30)):
        if c in codes:
            w = gword[c]
            if pos is None:
                raise GCodeError(file, lineno, w.column, w.text, f"unsupported: "
                                 f"{_gcode_name(c)} return with no stored position (pass "
                                 f"g{c // 10}_position)")
            if axes:  # through the intermediate point, in program coordinates
                _motion(st, axes, {}, file, lineno, prog, motion=0)
            _move_to(st, list(pos), file, lineno, prog, w, motion=0)
            axes = {}
    # 7. motion
    for c in (0, 10, 20, 30):
        if c in codes:
            st.motion = c // 10
    if 800 in codes:
        st.motion = None
    if axes or params:
        if 530 in codes:
            w = gword[530]
            if st.motion not in (0, 1) or not st.absolute or params:
                raise GCodeError(file, lineno, w.column, w.text, "G53 needs G0 or G1 in G90 "
                                 "(absolute), with no arc words")
            target = list(st.pos if st.pos is not None else st.off)
            for k, aw in axes.items():
                target[k] = aw.value * st.units
            _move_to(st, target, file, lineno, prog, next(iter(axes.values())))
        else:
            _motion(st, axes, params, file, lineno, prog)
    # 8. stops and the end
    for c in (0, 1):
        if c in mset:
            prog.event(_M_EVENTS[c], lineno)
    return 2 in mset or 30 in mset


def parse_program(text: str, file: str = "<gcode>", start: np.ndarray | None = None,
                  origin: np.ndarray | None = None, feed_override: float = 1.0,
                  **settings) -> list[Block]:
    """Interpret a program into motion blocks (SI, robot base frame).

    Args:
        text: the program; lines end with \\n, \\r\\n or \\r (other Unicode line breaks, such
            as form feeds, are blanks).
        file: its name, for messages.
        start: tool position before the program [m]; None: the first move's target (the
            trajectory then starts there; the axes it does not program are the work zero's).
        origin: position of the program's zero in the robot base frame [m] (the G54 offset).
        feed_override: factor on every programmed feed (a CNC's feed override; 1 = 100 %).
        settings: ``work_offsets``, ``g28_position``, ``g30_position``, ``tool_lengths``,
            ``blend_tolerance``, ``arc_tolerance`` (see :func:`load_gcode`).

    Raises:
        GCodeError: unknown or unsupported word, number out of range, arc with no centre, arc
            endpoints that disagree with the radius, zero or negative feed, motion with no
            feed, ...
        ParameterError: ``start``/``origin`` not 3 finite numbers, bad ``feed_override``.
    """
    prog = _parse(text, file, start, origin, feed_override, **settings)
    return [prog.block(k) for k in range(prog.n)]


def _move_to(st: _State, target: list[float], file, lineno, prog: _Program, w: Word,
             motion: int | None = None) -> None:
    """A straight move (G0, or G1 when ``motion`` is 1) to ``target`` in the base frame."""
    motion = st.motion if motion is None else motion
    if st.pos is None:
        st.pos = target
        return
    if motion == 1 and st.feed is None:
        raise GCodeError(file, lineno, w.column, w.text,
                         "motion with no feed: program F (units per minute) first")
    _add_line(st, target, file, lineno, prog, w, w.column, motion)


def _add_line(st: _State, target: list[float], file, lineno, prog: _Program, w: Word,
              column: int, motion: int) -> None:
    """Append the straight move from the current position to ``target`` (nothing if it has no
    length; a located error if its length overflows) and move there."""
    a, b = st.pos, target
    st.pos = target
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length < 1e-12:
        return
    if not math.isfinite(length):
        raise GCodeError(file, lineno, w.column, w.text,
                         "move length out of range (not a finite number)")
    prog.add(a, b, st.feed, lineno, column, motion == 0,
             tol=st.blend if motion == 1 else math.nan)


def _motion(st: _State, axes, params, file, lineno, prog: _Program,
            motion: int | None = None) -> None:
    first = (list(axes.values()) + list(params.values()))[0]
    motion = st.motion if motion is None else motion
    if motion is None:
        raise GCodeError(file, lineno, first.column, first.text, "coordinates with no motion "
                         "mode (G0/G1/G2/G3) programmed")
    # Python floats on the line path (numpy scalars cost ~10x more per block).
    origin = st.off
    target = list(st.pos if st.pos is not None else origin)
    for k, w in axes.items():
        val = w.value * st.units
        target[k] = origin[k] + val if st.absolute else target[k] + val
        if not math.isfinite(target[k]):
            raise GCodeError(file, lineno, w.column, w.text,
                             "coordinate out of range (not a finite number)")
    col = next(iter(axes.values())).column if axes else first.column
    if st.pos is None:  # first move defines where the trajectory starts
        st.pos = target
        return
    if motion in (1, 2, 3) and st.feed is None:
        raise GCodeError(file, lineno, first.column, first.text,
                         "motion with no feed: program F (units per minute) first")
    a, b = st.pos, target
    if motion in (0, 1):
        if params:
            w = next(iter(params.values()))
            raise GCodeError(file, lineno, w.column, w.text, f"'{w.letter}' is not allowed "
                             f"with G{motion}")
        _add_line(st, target, file, lineno, prog, first, col, motion)
        return
    with np.errstate(all="ignore"):  # overflows are reported as out-of-range errors
        seg = _arc(st, np.array(a), np.array(b), params, first, file, lineno, prog.arc_tol)
    st.pos = target
    prog.add(a, b, st.feed, lineno, col, False, seg)


def _arc(st: _State, a, b, params, first, file, lineno, tol) -> Segment:
    if tol is None:  # LinuxCNC's, by the program's units
        tol = ARC_TOLERANCE_INCH if st.units == INCH else ARC_TOLERANCE_MM
    (i1, i2, i3), (c1, c2) = _PLANES[st.plane]
    if "R" in params:
        seg = _arc_radius(st, a, b, params["R"], (i1, i2, i3), file, lineno, tol)
    else:
        if c1 not in params and c2 not in params:
            raise GCodeError(file, lineno, first.column, first.text,
                             f"arc with no centre: G{st.motion} in G{st.plane} needs {c1}/{c2} "
                             "or R")
        off = np.zeros(3)
        for letter, idx in ((c1, i1), (c2, i2)):
            if letter in params:
                off[idx] = params[letter].value * st.units
        for letter in "IJK":
            if letter in params and letter not in (c1, c2):
                w = params[letter]
                raise GCodeError(file, lineno, w.column, w.text,
                                 f"'{letter}' is not in the G{st.plane} plane")
        seg = _arc_center(st, a, b, a + off, (i1, i2, i3), file, lineno, first, tol)
    return seg


def _plane_basis(idx):
    i1, i2, i3 = idx
    e1, e2, n = np.zeros(3), np.zeros(3), np.zeros(3)
    e1[i1], e2[i2], n[i3] = 1.0, 1.0, 1.0
    return e1, e2, n


def _arc_center(st, a, b, c, idx, file, lineno, first, tol) -> Segment:
    _, _, n = _plane_basis(idx)
    if not np.all(np.isfinite(c)):
        raise GCodeError(file, lineno, first.column, first.text,
                         "arc centre out of range (not a finite number)")
    ra = a - c
    ra -= (ra @ n) * n
    rb = b - c
    rb -= (rb @ n) * n
    r0, r1 = np.linalg.norm(ra), np.linalg.norm(rb)
    if not (np.isfinite(r0) and np.isfinite(r1)):
        raise GCodeError(file, lineno, first.column, first.text,
                         "arc radius out of range (not a finite number)")
    if r0 < 1e-12:
        raise GCodeError(file, lineno, first.column, first.text, "arc centre at the start point")
    if r0 > _ARC_RADIUS_MAX:
        raise GCodeError(file, lineno, first.column, first.text,
                         f"arc radius {r0:.3g} m is too large to check its end point "
                         f"(largest {_ARC_RADIUS_MAX:.3g} m)")
    abs_tol, rel_tol = tol
    err = abs(r1 - r0)
    rel = err / max(r0, r1)
    # LinuxCNC's rule: refused beyond 100 x the absolute tolerance, or beyond both tolerances.
    if not (err <= abs_tol or (rel <= rel_tol and err <= 100.0 * abs_tol)):
        raise GCodeError(file, lineno, first.column, first.text,
                         f"arc end is {r1 * 1e3:.4f} mm from the centre but the start is "
                         f"{r0 * 1e3:.4f} mm (tolerance {abs_tol * 1e3:.4f} mm or "
                         f"{rel_tol * 100:g} % up to {100 * abs_tol * 1e3:.3f} mm)")
    e1 = ra / r0
    e2 = np.cross(n, e1)
    th = np.arctan2(rb @ e2, rb @ e1)
    ccw = st.motion == 3
    if ccw:
        ang = th if th > 1e-12 else th + 2 * np.pi
    else:
        ang = th if th < -1e-12 else th - 2 * np.pi
    rise = (b - a) @ n
    try:
        if err <= 8 * np.finfo(float).eps * r0:  # a circle, to round-off
            arc = Arc(c - ((c - a) @ n) * n, r0, e1, e2, float(ang), float(rise))
        else:  # end radius differs: a spiral that ends at the programmed point
            arc = Spiral(c - ((c - a) @ n) * n, float(r0), float(r1), e1, e2, float(ang),
                         float(rise))
    except ParameterError as exc:
        raise GCodeError(file, lineno, first.column, first.text, f"degenerate arc: {exc}") \
            from exc
    centre = arc.center
    if not (np.isfinite(arc.length) and arc.length > 0 and np.all(np.isfinite(centre))
            and np.all(np.isfinite(e1)) and np.isfinite(arc.angle / arc.length)):
        raise GCodeError(file, lineno, first.column, first.text,
                         "arc out of range (not finite)")
    return arc


def _arc_radius(st, a, b, wr, idx, file, lineno, tol) -> Segment:
    _, _, n = _plane_basis(idx)
    R = wr.value * st.units
    chord = (b - a) - ((b - a) @ n) * n
    d = np.linalg.norm(chord)
    if not np.isfinite(d):
        raise GCodeError(file, lineno, wr.column, wr.text,
                         "arc chord out of range (not a finite number)")
    if d < 1e-12:
        raise GCodeError(file, lineno, wr.column, wr.text,
                         "R-form arc cannot make a full circle: use I/J/K")
    if abs(R) < d / 2 - tol[0]:
        raise GCodeError(file, lineno, wr.column, wr.text,
                         f"radius {abs(R) * 1e3:.4f} mm is smaller than half the chord "
                         f"{d * 500:.4f} mm (tolerance {tol[0] * 1e3:.4f} mm)")
    h = np.sqrt(max(R * R - d * d / 4, 0.0))
    if not np.isfinite(h):
        raise GCodeError(file, lineno, wr.column, wr.text,
                         "radius out of range (not a finite number)")
    mid = a + chord / 2
    perp = np.cross(n, chord / d)
    ccw = st.motion == 3
    # Minor arc for R > 0: the centre lies to the left of the chord for CCW, right for CW.
    sgn = (1.0 if ccw else -1.0) * (1.0 if R > 0 else -1.0)
    c = mid + sgn * h * perp
    first = wr
    return _arc_center(st, a, b, c, idx, file, lineno, first, tol)


def _joins(prog: _Program, tol: float = 1e-9) -> np.ndarray:
    """joins[k]: block k continues block k-1 in the same chunk (same feed, not rapid, and
    :func:`~pkm_pin.reference.paths.g2_continuous`); vectorised for two lines (same end point and
    tangent, no curvature), the function itself where an arc is involved."""
    n = prog.n
    joins = np.zeros(n, dtype=bool)
    if n < 2:
        return joins
    a, b, length = prog.ab[:, 0], prog.ab[:, 1], prog.length
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (b - a) / length[:, None]
        # Line.eval(length) is a + length u, Line.eval(0) is a.
        gap = np.linalg.norm(a[:-1] + length[:-1, None] * u[:-1] - a[1:], axis=1)
        turn = np.linalg.norm(u[:-1] - u[1:], axis=1)
    joins[1:] = (prog.feed[1:] == prog.feed[:-1]) & ~prog.rapid[1:] & (gap < tol) & (turn < tol)
    for k in {j for i in prog.special for j in (i, i + 1) if 0 < j < n}:
        joins[k] = bool(prog.feed[k] == prog.feed[k - 1] and not prog.rapid[k]
                        and g2_continuous(prog.segment(k - 1), prog.segment(k), tol))
    return joins


@dataclass(frozen=True)
class MachineLimits:
    """Cartesian limits of the feed planner.

    Attributes:
        speed: top speed, also the G0 rapid speed [m/s].
        accel: acceleration limit (tangential and centripetal together) [m/s²].
        jerk: jerk limit [m/s³].
    """

    speed: float
    accel: float
    jerk: float

    @classmethod
    def from_setup(cls, setup: RobotSetup) -> MachineLimits:
        """The feed planner's limits of a robot (``[gcode]`` of its setup file)."""
        lim = setup.gcode_limits
        return cls(speed=lim["speed"], accel=lim["accel"], jerk=lim["jerk"])


def plan_chunk(chunk: Chunk, feed: float | None, limits: MachineLimits) -> DoubleS:
    """Rest-to-rest law along ``chunk`` within the feed and the machine's Cartesian limits."""
    v = limits.speed if feed is None else min(feed, limits.speed)
    kappa = chunk.max_curvature()
    a_t, j_t = limits.accel, limits.jerk
    if kappa > 0:
        # Share the budgets: centripetal <= a/2 and jerk terms κ²v³, 3κ v a_t <= j/3 each.
        v = min(v, np.sqrt(0.5 * limits.accel / kappa),
                (limits.jerk / (3.0 * kappa**2)) ** (1.0 / 3.0))
        a_t = min(limits.accel / np.sqrt(2.0), limits.jerk / (9.0 * kappa * v))
        j_t = limits.jerk / 3.0
    elif all(isinstance(seg, Line) for seg in chunk.segments):
        # Straight: |Ẍ| = |s̈| <= a_t and |X⃛| = |s⃛| <= j_t exactly; nothing to verify.
        return DoubleS.plan(chunk.length, v, a_t, j_t)
    for _ in range(30):
        law = DoubleS.plan(chunk.length, v, a_t, j_t)
        _, acc, jerk = peak_cartesian(chunk, law, n=1200)
        if acc <= limits.accel * (1 + 1e-9) and jerk <= limits.jerk * (1 + 1e-9):
            return law
        v, a_t, j_t = 0.95 * v, 0.9 * a_t, 0.9 * j_t
    raise PkmError(f"feed planning did not converge on a {chunk.length * 1e3:.1f} mm chunk")


_LAW_FIELDS = ("length", "v_max", "a_max", "j_max", "T_j", "T_a", "T_v", "v_peak", "a_peak")


def _double_s_many(L: np.ndarray, v: np.ndarray, a: float, j: float) -> np.ndarray:
    """:meth:`DoubleS.plan` over arrays (same formulas): the (N, 9) fields of the laws."""
    L, v = np.asarray(L, dtype=float), np.asarray(v, dtype=float)
    a_arr = np.broadcast_to(np.asarray(a, dtype=float), L.shape).copy()
    j_arr = np.broadcast_to(np.asarray(j, dtype=float), L.shape).copy()
    a, j = a_arr, j_arr
    full = v * j >= a * a
    T_j = np.where(full, a / j, np.sqrt(v / j))
    T_a = np.where(full, T_j + v / a, 2.0 * T_j)
    T_v = L / v - T_a
    short = T_v < 0.0
    T_v = np.where(short, 0.0, T_v)
    T_j2 = np.full_like(L, a / j)
    T_a2 = 0.5 * T_j2 + np.sqrt(0.25 * T_j2**2 + L / a)
    tiny = short & (T_a2 < 2.0 * T_j2)
    T_j3 = (L / (2.0 * j)) ** (1.0 / 3.0)
    T_j = np.where(tiny, T_j3, np.where(short, T_j2, T_j))
    T_a = np.where(tiny, 2.0 * T_j3, np.where(short, T_a2, T_a))
    a_peak = j * T_j
    v_peak = a_peak * (T_a - T_j)
    return np.stack([L, v, a_arr, j_arr, T_j, T_a, T_v, v_peak, a_peak], axis=1)


class _Pieces(Sequence):
    """The pieces of a planned program, built on access from compact arrays (a 1e6-block
    program would need ~1 GB as objects)."""

    def __init__(self, prog: _Program, starts: np.ndarray, stops: np.ndarray,
                 laws: np.ndarray, t0: np.ndarray, objects: dict[int, tuple[Chunk, DoubleS]]):
        self._prog, self._starts, self._stops = prog, starts, stops
        self._laws, self._t0, self._objects = laws, t0, objects

    def __len__(self) -> int:
        return len(self._starts)

    def chunk(self, c: int) -> Chunk:
        if c in self._objects:
            return self._objects[c][0]
        bl = getattr(self, "_blend", None)
        if bl is not None and bl.chunk_blended[c]:
            return _BlendedChunk(self._prog, bl, int(self._starts[c]), int(self._stops[c]))
        return Chunk([self._prog.segment(k) for k in range(self._starts[c], self._stops[c])])

    def __getitem__(self, c):
        if isinstance(c, slice):
            return [self[i] for i in range(*c.indices(len(self)))]
        n = len(self)
        c = int(c)
        if c < 0:
            c += n
        if not 0 <= c < n:
            raise IndexError("piece index out of range")
        if c in self._objects:
            chunk, law = self._objects[c]
        else:
            chunk, law = self.chunk(c), DoubleS(*self._laws[c].tolist())
        return Piece(chunk, law, float(self._t0[c]))


class _Blends(NamedTuple):
    """G64 corner blends: junction k is between blocks k-1 and k (arrays of n + 1)."""

    T: np.ndarray  # tangent length [m] (0: no blend)
    ell: np.ndarray  # half length of the blend [m]
    delta: np.ndarray  # turning angle [rad]
    chunk_blended: np.ndarray  # per chunk: has a blend


def _blends(prog: _Program, limits: MachineLimits) -> tuple[np.ndarray, _Blends] | None:
    """Junctions of G1 lines under G64 that a clothoid pair rounds within the tolerance and at
    the programmed feed: the pair's peak curvature κ = δ/ℓ and |p_sss| <= sqrt((δ/ℓ²)² + κ⁴)
    must give κ v² <= a/2 and |p_sss| v³ <= j/3 (the shares of :func:`plan_chunk`); other
    corners stop exactly. Returns (join mask, blends) or None when nothing is blended."""
    n = prog.n
    tol = prog.tol
    if n < 2 or not np.any(np.isfinite(tol)):
        return None
    special = np.zeros(n, dtype=bool)
    if prog.special:
        special[np.fromiter(prog.special, dtype=np.int64)] = True
    brk = np.zeros(n, dtype=bool)
    if prog.breaks:
        bk = np.fromiter(prog.breaks, dtype=np.int64)
        brk[bk[(bk > 0) & (bk < n)]] = True
    # Junction k (1..n-1) between blocks k-1 and k, stored at k; batches bound the temporaries.
    T, ELL, D = np.zeros(n + 1), np.zeros(n + 1), np.zeros(n + 1)
    joins = np.zeros(n, dtype=bool)
    for lo in range(1, n, _BLEND_BATCH):
        hi = min(lo + _BLEND_BATCH, n)
        i0, i1 = slice(lo - 1, hi - 1), slice(lo, hi)  # blocks before / after each junction
        a0, b0, a1, b1 = prog.ab[i0, 0], prog.ab[i0, 1], prog.ab[i1, 0], prog.ab[i1, 1]
        L0, L1 = prog.length[i0], prog.length[i1]
        P = np.fmin(tol[i0], tol[i1])  # nan if either is G61
        cand = (np.isfinite(tol[i0]) & np.isfinite(tol[i1]) & ~prog.rapid[i0]
                & ~prog.rapid[i1] & ~special[i0] & ~special[i1] & ~brk[i1]
                & (prog.feed[i0] == prog.feed[i1]) & np.all(a1 == b0, axis=1))
        if not np.any(cand):
            continue
        with np.errstate(all="ignore"):
            u0 = (b0 - a0) / L0[:, None]
            u1 = (b1 - a1) / L1[:, None]
            delta = np.arctan2(np.linalg.norm(np.cross(u0, u1), axis=1),
                               np.einsum("ij,ij->i", u0, u1))
            cand &= (delta > 1e-9) & (delta < 0.9 * np.pi)
            d = np.where(cand, delta, 1.0)
            xh, yh = clothoid_xy(np.ones_like(d), d)  # unit-length half (ℓ = 1, c = δ)
            half = 0.5 * d
            ell = np.minimum(P * np.cos(half) / yh,
                             0.49 * np.minimum(L0, L1) / (xh + yh * np.tan(half)))
            ell = np.where(cand, ell, 1.0)
            kap = d / ell
            p3 = np.sqrt((d / ell**2) ** 2 + kap**4)
            v = np.fmin(prog.feed[i1], limits.speed)
            cand &= (kap * v * v <= 0.5 * limits.accel * (1 - 1e-9)) & \
                (p3 * v**3 <= limits.jerk / 3.0 * (1 - 1e-9)) & np.isfinite(ell) & (ell > 0)
            x, y = clothoid_xy(ell, d / ell**2)
            tl = x + y * np.tan(half)
        joins[i1] = cand
        T[i1] = np.where(cand, tl, 0.0)
        ELL[i1] = np.where(cand, ell, 0.0)
        D[i1] = np.where(cand, d, 0.0)
    if not np.any(joins):
        return None
    return joins, _Blends(T, ELL, D, np.zeros(0, dtype=bool))


class _BlendedChunk(Chunk):
    """A G64 chunk: trimmed lines and clothoid blends, built on access (only the segments a
    sampling needs)."""

    def __init__(self, prog: _Program, bl: _Blends, k0: int, k1: int):
        self._prog, self._bl, self._k0, self._k1 = prog, bl, k0, k1
        T = bl.T
        lines = prog.length[k0:k1] - T[k0:k1] - T[k0 + 1:k1 + 1]
        lens = np.empty(2 * (k1 - k0) - 1)
        lens[0::2] = lines
        lens[1::2] = 2.0 * bl.ell[k0 + 1:k1]
        self._edges = np.concatenate([[0.0], np.cumsum(lens)])

    @property
    def segments(self) -> list[Segment]:
        """The segments in order (a collinear junction has no blend: skipped)."""
        e = self._edges
        return [self._segment(i) for i in range(len(e) - 1) if e[i + 1] > e[i]]

    @property
    def length(self) -> float:
        return float(self._edges[-1])

    def _unit(self, k: int) -> np.ndarray:
        a, b = self._prog.ab[k]
        return (b - a) / self._prog.length[k]

    def _segment(self, i: int) -> Segment:
        prog, T = self._prog, self._bl.T
        if i % 2 == 0:
            k = self._k0 + i // 2
            a, b = prog.ab[k]
            u = self._unit(k)
            return Line(a + T[k] * u, b - T[k + 1] * u)
        k = self._k0 + (i + 1) // 2
        return ClothoidBlend(prog.ab[k, 0], self._unit(k - 1), self._unit(k),
                             float(self._bl.delta[k]), float(self._bl.ell[k]))

    def eval_many(self, s: np.ndarray):
        s = np.asarray(s, dtype=float)
        edges = self._edges
        idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(edges) - 2)
        out = [np.zeros((len(s), 3)) for _ in range(4)]
        order = np.argsort(idx, kind="stable")
        segs, first = np.unique(idx[order], return_index=True)
        for i, sel in zip(segs.tolist(), np.split(order, first[1:]), strict=True):
            seg = self._segment(i)
            vals = seg.eval_many(np.clip(s[sel] - edges[i], 0.0, seg.length))
            for o, val in zip(out, vals, strict=True):
                o[sel] = val
        return tuple(out)

    def max_curvature(self) -> float:
        bl = self._bl
        ell = bl.ell[self._k0 + 1:self._k1]
        m = ell > 0
        return float(np.max(bl.delta[self._k0 + 1:self._k1][m] / ell[m])) if np.any(m) else 0.0


class _ProgramPlan(Plan):
    """A :class:`Plan` of a G-code program whose pieces are built on access; its length and
    sampling work on the arrays (linear in the program's size)."""

    def __init__(self, pieces: _Pieces, spec: dict, chunk_lengths: list[float],
                 durations: np.ndarray, tail: float = 0.0, events: list | None = None):
        super().__init__(pieces, spec)
        self._chunk_lengths = chunk_lengths
        self._t1 = pieces._t0 + durations
        self._tail = tail
        self.events = [] if events is None else events

    @property
    def duration(self) -> float:
        return super().duration + self._tail if self._tail else super().duration

    def program_stats(self) -> dict:
        """Blocks, programmed length [m], length/feed [s] (rapids at the top speed, feeds
        capped by it), planned duration [s] and the bounding box of the programmed points
        [m] (SI)."""
        prog = self.pieces._prog
        speed = self.spec.get("limits", {}).get("speed_m_s", math.inf)
        v = np.where(prog.rapid, speed, np.fmin(prog.feed, speed))
        pts = prog.ab.reshape(-1, 3)
        if prog.special:  # arcs: their sampled points too
            pts = np.concatenate([pts] + [seg.eval_many(np.linspace(0.0, seg.length, 65))[0]
                                          for seg in prog.special.values()])
        nominal = float(np.sum(prog.length / v)) + sum(prog.dwell.values())
        return {"blocks": int(prog.n), "path_length_m": float(np.sum(prog.length)),
                "planned_length_m": self.length, "duration_s": self.duration,
                "length_over_feed_s": nominal,
                "duration_over_length_feed": self.duration / nominal if nominal > 0 else None,
                "bbox_m": [pts.min(axis=0).tolist(), pts.max(axis=0).tolist()],
                "pieces": len(self.pieces)}

    @property
    def length(self) -> float:
        return float(sum(self._chunk_lengths))

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        t = np.asarray(t, dtype=float)
        pieces = self.pieces
        out = [np.zeros((len(t), 3)) for _ in range(4)]
        # Same rule as Plan.sample_many: the last piece with t0 <= t <= t1 gives the motion;
        # at rest at the start before, at the end after.
        idx = np.searchsorted(pieces._t0, t, side="right") - 1
        before = idx < 0
        idx_c = np.maximum(idx, 0)
        after = ~before & (t > self._t1[idx_c])
        if np.any(before):
            out[0][before] = pieces[0].chunk.eval(0.0)[0]
        if np.any(after):  # at rest at the end of the piece before (a dwell, or the end)
            for c in np.unique(idx_c[after]).tolist():
                ch = pieces[c].chunk
                out[0][after & (idx_c == c)] = ch.eval(ch.length)[0]
        moving = np.flatnonzero(~before & ~after)
        if len(moving):
            order = moving[np.argsort(idx[moving], kind="stable")]
            cs, first = np.unique(idx[order], return_index=True)
            for c, sel in zip(cs.tolist(), np.split(order, first[1:]), strict=True):
                p = pieces[c]
                for o, val in zip(out, p.chunk.motion(p.law, t[sel] - p.t0), strict=True):
                    o[sel] = val
        return tuple(out)


def _check_limits(limits: MachineLimits) -> None:
    for name in ("speed", "accel", "jerk"):
        val = getattr(limits, name)
        if not (isinstance(val, (int, float, np.floating)) and np.isfinite(val) and val > 0):
            raise ParameterError(f"limits.{name}", val, "must be a finite number > 0")


def _plan(prog: _Program, limits: MachineLimits, spec: dict | None) -> Plan:
    _check_limits(limits)
    if prog.n == 0:
        raise GCodeError(prog.file, 1, 1, prog.source_line(1).strip(),
                         "the program has no motion")
    joins = _joins(prog)
    for k in prog.breaks:  # events stop the tool
        if 0 < k < prog.n:
            joins[k] = False
    blended = _blends(prog, limits)
    if blended is not None:
        joins |= blended[0]
    starts = np.flatnonzero(~joins)
    stops = np.append(starts[1:], prog.n)
    feed = prog.feed[starts]
    v = np.where(np.isnan(feed), limits.speed, np.minimum(feed, limits.speed))
    a_t = np.full(len(starts), float(limits.accel))
    j_t = np.full(len(starts), float(limits.jerk))
    bl = None
    if blended is not None:
        bl0 = blended[1]
        kap = np.zeros(prog.n + 1)
        m = bl0.ell > 0
        kap[m] = bl0.delta[m] / bl0.ell[m]
        # junction k belongs to the chunk of block k; the chunk's largest blend curvature
        kmax = np.maximum.reduceat(kap[:prog.n], starts)
        bl = bl0._replace(chunk_blended=kmax > 0)
        cb = bl.chunk_blended
        # plan_chunk's shares: tangential a <= a/√2 and 3κ v a_t <= j/3, jerk j/3
        a_t[cb] = np.minimum(limits.accel / np.sqrt(2.0),
                             limits.jerk / (9.0 * kmax[cb] * v[cb]))
        j_t[cb] = limits.jerk / 3.0
    # Straight single-segment chunks (the bulk of CAM programs): laws over arrays.
    single = stops - starts == 1
    has_special = np.zeros(len(starts), dtype=bool)
    if prog.special:
        spec_idx = np.fromiter(prog.special, dtype=np.int64)
        has_special[np.searchsorted(starts, spec_idx, side="right") - 1] = True
    fast = ~has_special  # straight chunks: kappa = 0, nothing to verify (see plan_chunk)
    chunk_lengths = prog.length[starts].tolist()
    for c in np.flatnonzero(fast & ~single).tolist():  # Chunk.length: the sum in order
        chunk_lengths[c] = float(sum(prog.length[starts[c]:stops[c]].tolist()))
    if bl is not None:
        for c in np.flatnonzero(bl.chunk_blended).tolist():
            chunk_lengths[c] = _BlendedChunk(prog, bl, int(starts[c]), int(stops[c])).length
    laws = np.zeros((len(starts), len(_LAW_FIELDS)))
    lengths = np.asarray(chunk_lengths)
    fast_idx = np.flatnonzero(fast)
    with np.errstate(all="ignore"):
        for lo in range(0, len(fast_idx), 100_000):  # bounds the temporaries
            sel = fast_idx[lo:lo + 100_000]
            if bl is None:
                laws[sel] = _double_s_many(lengths[sel], v[sel], float(limits.accel),
                                           float(limits.jerk))
            else:
                laws[sel] = _double_s_many(lengths[sel], v[sel], a_t[sel], j_t[sel])
    del lengths
    objects: dict[int, tuple[Chunk, DoubleS]] = {}
    pieces = _Pieces(prog, starts, stops, laws, np.zeros(len(starts)), objects)
    pieces._blend = bl
    for c in np.flatnonzero(~fast).tolist():
        chunk = pieces.chunk(c)
        chunk_lengths[c] = chunk.length
        k = int(starts[c])
        try:
            with np.errstate(all="ignore"):
                law = plan_chunk(chunk, None if prog.rapid[k] else float(prog.feed[k]), limits)
        except PkmError as exc:
            raise prog.error(k, f"cannot plan the feed: {exc}") from exc
        objects[c] = (chunk, law)
        laws[c] = [getattr(law, f) for f in _LAW_FIELDS]
    durations = 2.0 * laws[:, 5] + laws[:, 6]
    bad = ~(np.isfinite(laws).all(axis=1) & (durations > 0) & np.isfinite(durations))
    if np.any(bad):
        c = int(np.argmax(bad))
        raise prog.error(int(starts[c]), "cannot plan the feed: the move is out of range "
                         f"(time law {dict(zip(_LAW_FIELDS, laws[c].tolist(), strict=True))})")
    # Plan.chain's t0 += duration, in the same order (cumsum is sequential); G4 dwells between.
    steps = durations
    tail = 0.0
    if prog.dwell:
        steps = durations.copy()
        lead = 0.0
        for k, sec in prog.dwell.items():
            if k == 0:
                lead += sec
            elif k >= prog.n:
                tail += sec
            else:  # a dwell always starts a chunk (it is an event)
                steps[np.searchsorted(starts, k) - 1] += sec
        t0 = lead + np.concatenate([[0.0], np.cumsum(steps)[:-1]])
    else:
        t0 = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    pieces._t0 = t0
    events = _event_times(prog, starts, t0 + durations)
    prog.text = prog._lines_cache = None  # the plan needs the blocks, not the source
    out = _ProgramPlan(pieces, dict(spec or {}), chunk_lengths, durations, tail, events)
    if events:
        out.spec["events"] = events
    return out


def _event_times(prog: _Program, starts: np.ndarray, t1: np.ndarray) -> list[dict]:
    """Events with their time [s]: at the stop after the blocks before them (a dwell starts
    there and the events after it come when it ends)."""
    out = []
    extra: dict[int, float] = {}
    for kind, line, k, details in prog.events:
        base = 0.0 if k == 0 else float(t1[np.searchsorted(starts, k - 1, side="right") - 1])
        t = base + extra.get(k, 0.0)
        out.append({"kind": kind, "line": line, "time_s": t, **details})
        if kind == "dwell":
            extra[k] = extra.get(k, 0.0) + details["seconds"]
    return out


def plan_program(blocks: list[Block], limits: MachineLimits, spec: dict | None = None,
                 file: str = "<gcode>", text: str | None = None) -> Plan:
    """The time-parametrised :class:`~pkm_pin.reference.trajectory.Plan` of a parsed program.

    ``file`` (and the program's ``text``) locate the errors.

    Raises:
        GCodeError: no motion, or a move the time law cannot plan (names its line).
    """
    return _plan(_Program.from_blocks(blocks, file, text), limits, spec)


def _reach_failures(kin: DeltaKinematics, X: np.ndarray) -> np.ndarray:
    """Points (M, 3) where :meth:`DeltaKinematics.ik` may fail, vectorised over points, one leg
    at a time. Leg i closes where A cos q + B sin q = K; it is reachable iff ρ² - K² > 0 (ρ =
    hypot(A, B)), and its serial measure is |s·E'|/(L l) = sqrt(ρ² - K²)/(2 L l) (checked
    against ``ik`` to 1e-14). Points below twice the singularity tolerance are flagged (the
    cancellation error of ρ² - K² is ~1e-16 K², far below), then confirmed one by one."""
    lim = (2.0 * SINGULAR_TOL * 2.0 * kin.L * kin.l) ** 2
    with np.errstate(all="ignore"):
        bad = ~np.all(np.isfinite(X), axis=1)
        z = X[:, 2]
        for i in range(kin.n):
            a = X @ kin.u[i] + (kin.r - kin.R)
            b = X @ kin.t[i]
            K = kin.l**2 - kin.L**2 - a * a - b * b - z * z
            disc = 4.0 * kin.L**2 * (a * a + z * z) - K * K
            bad |= ~(disc >= lim)
    return bad


def _samples(prog: _Program, ks: np.ndarray, n: int) -> np.ndarray:
    """Points (len(ks), n, 3) at np.linspace(0, length, n) along blocks ks."""
    s = np.linspace(0.0, prog.length[ks], n, axis=1)  # (m, n)
    a, b = prog.ab[ks, 0], prog.ab[ks, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (b - a) / prog.length[ks][:, None]
    X = a[:, None, :] + s[:, :, None] * u[:, None, :]
    for j, k in enumerate(ks.tolist()):
        seg = prog.special.get(k)
        if seg is not None:
            X[j] = seg.eval_many(s[j])[0]
    return X


def _check(prog: _Program, robot, n: int = 32) -> None:
    kin = robot.kin
    vectorised = isinstance(kin, DeltaKinematics)
    for lo in range(0, prog.n, _CHECK_BATCH):
        ks = np.arange(lo, min(lo + _CHECK_BATCH, prog.n))
        X = _samples(prog, ks, n).reshape(-1, 3)
        cand = np.flatnonzero(_reach_failures(kin, X)) if vectorised else range(len(X))
        for p in cand:
            x = X[p]
            where = f"({x[0] * 1e3:.1f}, {x[1] * 1e3:.1f}, {x[2] * 1e3:.1f}) mm"
            try:
                q = kin.ik(x)
            except KinematicsError as exc:
                raise prog.error(int(ks[p // n]), f"target outside the workspace at {where}: "
                                 f"{exc}") from exc
            if not np.all(np.isfinite(q)):  # ik of far-out points can overflow to NaN
                raise prog.error(int(ks[p // n]), f"target outside the workspace at {where}: "
                                 "no finite joint angles")


def check_workspace(blocks: list[Block], robot, file: str, text: str, n: int = 32) -> None:
    """Every programmed segment reachable by ``robot`` (``n`` points per block); the error
    names the line and the column of its first coordinate."""
    _check(_Program.from_blocks(blocks, file, text), robot, n)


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
    interpreter stops at the first). Context-free features only (macro language, G/M-codes,
    rotary axes); a missing work offset or tool table is the interpreter's error."""
    found: dict[str, dict] = {}

    def note(feature, lineno, col, txt):
        if feature not in found:
            found[feature] = {"feature": feature, "line": lineno, "column": col, "text": txt,
                              "where": f"{file}:{lineno}:{col}"}

    # Blank lines lex to no words; '%' tape marks are not words (a lexer error that is not an
    # unsupported feature, skipped below): neither needs a case of its own.
    for lineno, raw in enumerate(_iter_lines(text.lstrip("\ufeff")), start=1):
        try:
            words = lex_line(raw, file, lineno)
        except GCodeError as exc:
            msg = str(exc)[len(f"{file}:{lineno}:{exc.column}: "):]
            if msg.startswith("unsupported: "):
                note(msg[len("unsupported: "):].rsplit(": '", 1)[0], lineno, exc.column,
                     exc.text)
            continue
        for w in words:
            if w.letter == "G":
                feature = _UNSUPPORTED_G.get(round(w.value * 10))
            elif w.letter == "M":
                feature = _UNSUPPORTED_M.get(int(w.value)) if w.value == int(w.value) else None
            elif w.letter == "O":
                feature = _MACRO["O"]
            elif w.letter in _ROTARY:
                feature = f"rotary axis {w.letter} (axes: X, Y, Z only)"
            else:
                feature = None
            if feature is not None:
                note(feature, lineno, w.column, raw.strip() if w.letter == "O" else w.text)
    return sorted(found.values(), key=lambda d: (d["line"], d["column"]))


def load_gcode(path: str | Path, limits: MachineLimits, robot=None,
               origin: np.ndarray | None = None, start: np.ndarray | None = None,
               feed_override: float = 1.0, *, work_offsets: dict | None = None,
               g28_position=None, g30_position=None, tool_lengths: dict | None = None,
               blend_tolerance: float = BLEND_TOLERANCE,
               arc_tolerance: tuple[float, float] | None = ARC_TOLERANCE) -> Plan:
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
        blend_tolerance: G64 path tolerance when no P is programmed [m].
        arc_tolerance: (absolute [m], relative) end-radius tolerance of G2/G3; None: LinuxCNC's
            (0.0028 in or 0.028 mm absolute by the program's units, 0.1 % relative).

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
                  g30_position, tool_lengths, blend_tolerance, arc_tolerance, latin1)
    if robot is not None:
        _check(prog, robot)
    return _plan(prog, limits, {"name": path.name, "source": str(path),
                                "feed_override": feed_override,
                                "limits": {"speed_m_s": limits.speed,
                                           "accel_m_s2": limits.accel,
                                           "jerk_m_s3": limits.jerk}})


PROGRAMS_DIR = Path(__file__).resolve().parent / "programs"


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
