"""A G-code interpreter for reference paths, and the feed planning along them.

Supported (RS274/NGC subset): G0, G1, G2, G3 (IJK centre or R radius; helices), G17/G18/G19,
G20/G21, G90/G91, G94 (feed per minute), F, N line numbers, comments ``( ... )`` and ``; ...``,
M2/M30 (end of program), ``%`` delimiter lines. Anything else is an error that names the file,
the line, the column and the offending text.

The lexer is ours (30 lines) rather than a package's: the one maintained lexer on the index
(``gcodeparser``) does not report columns, and the errors must name them.

Feed planning (:func:`plan_program`): consecutive segments that continue each other with the
same point, tangent and curvature (G²) and the same feed are one chunk, timed by one rest-to-rest
jerk-limited law; at every other junction (a corner, or a G1→G3 curvature jump) the tool stops, so
the acceleration stays continuous everywhere. Within a chunk the speed is the programmed feed,
lowered where the curvature would make the centripetal acceleration or jerk exceed the machine's
limits; the limits are then verified on the sampled Cartesian motion (and tightened if needed;
straight chunks need no verification: their Cartesian acceleration and jerk are the law's).

Hostile input: lines end at \\n, \\r\\n or \\r only (form feeds and the other Unicode line
breaks of ``str.splitlines`` are blanks, so line numbers stay right); a number, coordinate, arc
or time law that is not finite is a located error; a file that is not UTF-8 names the line,
column and byte offset of the first bad byte. Size: blocks are kept in arrays, the workspace
check is vectorised over all samples (one ``ik`` call only to word the error), and the plan's
pieces are built on access, so parse + check + plan are linear (1e6 lines: see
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
from .paths import Arc, Chunk, Line, Segment, g2_continuous
from .timelaw import DoubleS
from .trajectory import Piece, Plan, peak_cartesian

#: Endpoint radius mismatch accepted for arcs [m] (LinuxCNC accepts 0.002 mm... we state ours).
ARC_RADIUS_TOL = 2e-6
#: Largest arc radius [m] whose end-point check the round-off still resolves (16 ulp of r
#: within ARC_RADIUS_TOL: ~5.6e8 m); beyond, any end point would pass.
_ARC_RADIUS_MAX = ARC_RADIUS_TOL / (16 * np.finfo(float).eps)
INCH = 25.4e-3

#: Numbers: one way only to match digits (no backtracking blow-up on long digit strings).
_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+(?:\.\d*)?|\.\d+))")
#: A line made only of words separated by blanks (the common case: no regex loop per character).
_PLAIN_LINE = re.compile(r"(?:[ \t]*[A-Za-z][ \t]*[+-]?(?:\d+(?:\.\d*)?|\.\d+))*[ \t\r]*")
#: G-code line ends: \n, \r\n, \r (not the other Unicode line breaks of ``str.splitlines``).
_LINE_END = re.compile(r"\r\n|\r|\n")
#: Blanks: the other characters that ``str.splitlines`` takes for line breaks are blanks here.
_BLANKS = frozenset(" \t\r\n\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029\ufeff")  # + BOM
_SUPPORTED_G = {0, 1, 2, 3, 17, 18, 19, 20, 21, 90, 91, 94}
_SUPPORTED_M = {2, 30}
_AXES = "XYZ"
_PLANES = {  # plane G-code -> (first axis, second axis, normal axis) indices, and IJK letters
    17: ((0, 1, 2), ("I", "J")),
    18: ((2, 0, 1), ("K", "I")),
    19: ((1, 2, 0), ("J", "K")),
}
#: Blocks sampled at once by the vectorised workspace check (bounds its memory: ~10 MB).
_CHECK_BATCH = 4000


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


class _Program:
    """Motion blocks in compact form (arrays), so that 1e6-line programs fit in memory: lines
    are two points; other segments (arcs) are kept as objects in ``special``."""

    def __init__(self, file: str = "<gcode>", text: str | None = None):
        self.file, self.text = file, text
        self._ab = array("d")  # 6 per block: start, end [m]
        self._feed = array("d")  # [m/s], nan for rapid
        self._line = array("q")
        self._col = array("q")  # column of the block's first coordinate word
        self.special: dict[int, Segment] = {}
        self.n = 0
        self._lines_cache: list[str] | None = None

    def add(self, a, b, feed, line, col, rapid, segment: Segment | None = None):
        if segment is not None:
            self.special[self.n] = segment
        self._ab.extend(a)
        self._ab.extend(b)
        self._feed.append(float("nan") if rapid else feed)
        self._line.append(line)
        self._col.append(col)
        self.n += 1

    def freeze(self) -> _Program:
        self.ab = np.frombuffer(self._ab, dtype=float).reshape(-1, 2, 3) if self.n else \
            np.zeros((0, 2, 3))
        self.feed = np.frombuffer(self._feed, dtype=float)
        self.line = np.frombuffer(self._line, dtype=np.int64)
        self.col = np.frombuffer(self._col, dtype=np.int64)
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
                prog.add(seg.a.tolist(), seg.b.tolist(), blk.feed, blk.line, 0, blk.rapid)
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
                     int(self.line[k]), rapid)

    def source_line(self, lineno: int) -> str:
        if self.text is None:
            return ""
        if self._lines_cache is None:
            self._lines_cache = _split_lines(self.text)
        lines = self._lines_cache
        return lines[lineno - 1] if 0 < lineno <= len(lines) else ""

    def error(self, k: int, message: str, column: int | None = None) -> GCodeError:
        """A located error about block k (its line, first coordinate word)."""
        lineno = int(self.line[k])
        raw = self.source_line(lineno)
        col = int(self.col[k]) if column is None else column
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


def _parse(text: str, file: str, start, origin, feed_override) -> _Program:
    origin = _finite_vector("origin", origin)
    origin = [0.0, 0.0, 0.0] if origin is None else origin.tolist()
    start = _finite_vector("start", start)
    start = None if start is None else start.tolist()
    try:
        override_ok = bool(np.isfinite(feed_override) and feed_override > 0)
    except TypeError:
        override_ok = False
    if not override_ok:
        raise ParameterError("feed_override", feed_override, "must be a finite number > 0")
    st = _State(pos=start)
    prog = _Program(file, text)
    for lineno, raw in enumerate(_iter_lines(text), start=1):
        if not raw or raw.strip() == "%":
            continue
        words = lex_line(raw, file, lineno)
        if not words:
            continue
        axes: dict[int, Word] = {}
        params: dict[str, Word] = {}
        end_program = False
        for w in words:
            L = w.letter
            if L == "N":
                continue
            if L in _AXES:
                axes[_AXES.index(L)] = w
            elif L == "G":
                code = w.value
                if code != int(code) or int(code) not in _SUPPORTED_G:
                    raise GCodeError(file, lineno, w.column, w.text, "unsupported G-code; "
                                     f"supported: {sorted(_SUPPORTED_G)}")
                code = int(code)
                if code in (0, 1, 2, 3):
                    st.motion = code
                elif code in (17, 18, 19):
                    st.plane = code
                elif code == 20:
                    st.units = INCH
                elif code == 21:
                    st.units = 1e-3
                elif code in (90, 91):
                    st.absolute = code == 90
            elif L == "M":
                if w.value != int(w.value) or int(w.value) not in _SUPPORTED_M:
                    raise GCodeError(file, lineno, w.column, w.text,
                                     f"unsupported M-code; supported: {sorted(_SUPPORTED_M)}")
                end_program = True
            elif L in "IJKR":
                params[L] = w
            elif L == "F":
                if not w.value > 0:
                    raise GCodeError(file, lineno, w.column, w.text,
                                     "feed must be > 0 (units per minute, G94)")
                feed = feed_override * w.value * st.units / 60.0
                if not (math.isfinite(feed) and feed > 0):
                    raise GCodeError(file, lineno, w.column, w.text,
                                     f"feed out of range: {feed!r} m/s (with the override)")
                st.feed = feed
            else:
                raise GCodeError(file, lineno, w.column, w.text, f"unknown word '{L}'")
        if axes or params:
            _motion(st, axes, params, origin, file, lineno, prog)
        if end_program:
            break
    return prog.freeze()


def parse_program(text: str, file: str = "<gcode>", start: np.ndarray | None = None,
                  origin: np.ndarray | None = None, feed_override: float = 1.0) -> list[Block]:
    """Interpret a program into motion blocks (SI, robot base frame).

    Args:
        text: the program; lines end with \\n, \\r\\n or \\r (other Unicode line breaks, such
            as form feeds, are blanks).
        file: its name, for messages.
        start: tool position before the program [m]; None: the first move's target (the
            trajectory then starts there).
        origin: position of the program's zero in the robot base frame [m] (work offset).
        feed_override: factor on every programmed feed (a CNC's feed override; 1 = 100 %).

    Raises:
        GCodeError: unknown or unsupported word, number out of range, arc with no centre, arc
            endpoints that disagree with the radius, zero or negative feed, motion with no
            feed, ...
        ParameterError: ``start``/``origin`` not 3 finite numbers, bad ``feed_override``.
    """
    prog = _parse(text, file, start, origin, feed_override)
    return [prog.block(k) for k in range(prog.n)]


def _motion(st: _State, axes, params, origin, file, lineno, prog: _Program) -> None:
    first = (list(axes.values()) + list(params.values()))[0]
    if st.motion is None:
        raise GCodeError(file, lineno, first.column, first.text, "coordinates with no motion "
                         "mode (G0/G1/G2/G3) programmed")
    # Python floats on the line path (numpy scalars cost ~10x more per block).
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
    if st.motion in (1, 2, 3) and st.feed is None:
        raise GCodeError(file, lineno, first.column, first.text,
                         "motion with no feed: program F (units per minute) first")
    a, b = st.pos, target
    if st.motion in (0, 1):
        if params:
            w = next(iter(params.values()))
            raise GCodeError(file, lineno, w.column, w.text, f"'{w.letter}' is not allowed "
                             f"with G{st.motion}")
        st.pos = target
        dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length < 1e-12:
            return
        if not math.isfinite(length):
            raise GCodeError(file, lineno, first.column, first.text,
                             "move length out of range (not a finite number)")
        prog.add(a, b, st.feed, lineno, col, st.motion == 0)
        return
    with np.errstate(all="ignore"):  # overflows are reported as out-of-range errors
        seg = _arc(st, np.array(a), np.array(b), params, first, file, lineno)
    st.pos = target
    prog.add(a, b, st.feed, lineno, col, False, seg)


def _arc(st: _State, a, b, params, first, file, lineno) -> Arc:
    (i1, i2, i3), (c1, c2) = _PLANES[st.plane]
    if "R" in params:
        seg = _arc_radius(st, a, b, params["R"], (i1, i2, i3), file, lineno)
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
        seg = _arc_center(st, a, b, a + off, (i1, i2, i3), file, lineno, first)
    return seg


def _plane_basis(idx):
    i1, i2, i3 = idx
    e1, e2, n = np.zeros(3), np.zeros(3), np.zeros(3)
    e1[i1], e2[i2], n[i3] = 1.0, 1.0, 1.0
    return e1, e2, n


def _arc_center(st, a, b, c, idx, file, lineno, first) -> Arc:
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
                         f"arc radius {r0:.3g} m is too large to check its end point to "
                         f"{ARC_RADIUS_TOL * 1e3:.3f} mm (largest {_ARC_RADIUS_MAX:.3g} m)")
    if not abs(r1 - r0) <= ARC_RADIUS_TOL:
        raise GCodeError(file, lineno, first.column, first.text,
                         f"arc end is {r1 * 1e3:.4f} mm from the centre but the start is "
                         f"{r0 * 1e3:.4f} mm (tolerance {ARC_RADIUS_TOL * 1e3:.3f} mm)")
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
        arc = Arc(c - ((c - a) @ n) * n, r0, e1, e2, float(ang), float(rise))
    except ParameterError as exc:
        raise GCodeError(file, lineno, first.column, first.text, f"degenerate arc: {exc}") \
            from exc
    if not (np.isfinite(arc.length) and arc.length > 0 and np.all(np.isfinite(arc.center))
            and np.all(np.isfinite(e1)) and np.isfinite(arc.angle / arc.length)):
        raise GCodeError(file, lineno, first.column, first.text,
                         "arc out of range (not finite)")
    return arc


def _arc_radius(st, a, b, wr, idx, file, lineno) -> Arc:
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
    if abs(R) < d / 2 - ARC_RADIUS_TOL:
        raise GCodeError(file, lineno, wr.column, wr.text,
                         f"radius {abs(R) * 1e3:.4f} mm is smaller than half the chord "
                         f"{d * 500:.4f} mm (tolerance {ARC_RADIUS_TOL * 1e3:.3f} mm)")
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
    return _arc_center(st, a, b, c, idx, file, lineno, first)


def _joins(prog: _Program, tol: float = 1e-9) -> np.ndarray:
    """joins[k]: block k continues block k-1 in the same chunk (same feed, not rapid, and
    :func:`~pkm_pin.paths.g2_continuous`); vectorised for two lines (same end point and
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


def blocks_to_chunks(blocks: list[Block]) -> list[tuple[Chunk, float | None]]:
    """Group blocks into G²-continuous chunks of equal feed (None: rapid)."""
    out: list[tuple[Chunk, float | None]] = []
    for blk in blocks:
        if out and out[-1][1] == blk.feed and not blk.rapid and \
                g2_continuous(out[-1][0].segments[-1], blk.segment):
            out[-1][0].segments.append(blk.segment)
        else:
            out.append((Chunk([blk.segment]), blk.feed))
    return out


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
    a_arr, j_arr = np.full_like(L, a), np.full_like(L, j)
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


class _ProgramPlan(Plan):
    """A :class:`Plan` of a G-code program whose pieces are built on access; its length and
    sampling work on the arrays (linear in the program's size)."""

    def __init__(self, pieces: _Pieces, spec: dict, chunk_lengths: list[float],
                 durations: np.ndarray):
        super().__init__(pieces, spec)
        self._chunk_lengths = chunk_lengths
        self._t1 = pieces._t0 + durations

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
        if np.any(after):
            last = pieces[-1].chunk
            out[0][after] = last.eval(last.length)[0]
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
    starts = np.flatnonzero(~joins)
    stops = np.append(starts[1:], prog.n)
    feed = prog.feed[starts]
    v = np.where(np.isnan(feed), limits.speed, np.minimum(feed, limits.speed))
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
    laws = np.zeros((len(starts), len(_LAW_FIELDS)))
    lengths = np.asarray(chunk_lengths)
    fast_idx = np.flatnonzero(fast)
    with np.errstate(all="ignore"):
        for lo in range(0, len(fast_idx), 100_000):  # bounds the temporaries
            sel = fast_idx[lo:lo + 100_000]
            laws[sel] = _double_s_many(lengths[sel], v[sel], float(limits.accel),
                                       float(limits.jerk))
    del lengths
    objects: dict[int, tuple[Chunk, DoubleS]] = {}
    pieces = _Pieces(prog, starts, stops, laws, np.zeros(len(starts)), objects)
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
    # Plan.chain's t0 += duration, in the same order (cumsum is sequential).
    t0 = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
    pieces._t0 = t0
    prog.text = prog._lines_cache = None  # the plan needs the blocks, not the source
    return _ProgramPlan(pieces, dict(spec or {}), chunk_lengths, durations)


def plan_program(blocks: list[Block], limits: MachineLimits, spec: dict | None = None,
                 file: str = "<gcode>", text: str | None = None) -> Plan:
    """The time-parametrised :class:`~pkm_pin.trajectory.Plan` of a parsed program.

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


def _decode(data: bytes, path: Path) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        head = data[:exc.start].replace(b"\r\n", b"\n").replace(b"\r", b"\n")
        line = head.count(b"\n") + 1
        line_start = head.rfind(b"\n") + 1
        col = len(head[line_start:].decode("utf-8", errors="replace")) + 1
        bad = data[exc.start:exc.end]
        raise GCodeError(str(path), line, col, bad.hex(" "),
                         f"not UTF-8 text: invalid byte at offset {exc.start}") from exc


def load_gcode(path: str | Path, limits: MachineLimits, robot=None,
               origin: np.ndarray | None = None, start: np.ndarray | None = None,
               feed_override: float = 1.0) -> Plan:
    """Parse, check against the robot's workspace (if given) and plan a G-code file (UTF-8)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise PkmError(f"G-code file {path}: cannot be read ({exc.strerror})") from exc
    text = _decode(data, path)
    del data
    prog = _parse(text, str(path), start, origin, feed_override)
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
