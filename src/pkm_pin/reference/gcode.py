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
limits; the limits are then verified on the sampled Cartesian motion (and tightened if needed).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..description.setup import RobotSetup
from ..exceptions import GCodeError, KinematicsError, ParameterError, PkmError, UnknownNameError
from .paths import Arc, Chunk, Line, Segment, g2_continuous
from .timelaw import DoubleS
from .trajectory import Plan, peak_cartesian

#: Endpoint radius mismatch accepted for arcs [m] (LinuxCNC accepts 0.002 mm... we state ours).
ARC_RADIUS_TOL = 2e-6
INCH = 25.4e-3

_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:\d+\.?\d*|\.\d+))")
_SUPPORTED_G = {0, 1, 2, 3, 17, 18, 19, 20, 21, 90, 91, 94}
_SUPPORTED_M = {2, 30}
_AXES = "XYZ"
_PLANES = {  # plane G-code -> (first axis, second axis, normal axis) indices, and IJK letters
    17: ((0, 1, 2), ("I", "J")),
    18: ((2, 0, 1), ("K", "I")),
    19: ((1, 2, 0), ("J", "K")),
}


@dataclass(frozen=True)
class Word:
    letter: str
    value: float
    column: int  # 1-based
    text: str


@dataclass(frozen=True)
class Block:
    """One programmed motion: a segment, its feed [m/s] (None for G0 rapid) and its source."""

    segment: Segment
    feed: float | None
    line: int
    rapid: bool


def lex_line(raw: str, file: str, lineno: int) -> list[Word]:
    """Words of one line, comments removed; errors name the column."""
    words: list[Word] = []
    i, n = 0, len(raw)
    while i < n:
        ch = raw[i]
        if ch in " \t\r\n":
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
            words.append(Word(m.group(1).upper(), float(m.group(2)), i + 1, m.group(0)))
            i = m.end()
    return words


@dataclass
class _State:
    pos: np.ndarray
    units: float = 1e-3  # G21 mm
    absolute: bool = True
    plane: int = 17
    motion: int | None = None
    feed: float | None = None  # [m/s]


def parse_program(text: str, file: str = "<gcode>", start: np.ndarray | None = None,
                  origin: np.ndarray | None = None, feed_override: float = 1.0) -> list[Block]:
    """Interpret a program into motion blocks (SI, robot base frame).

    Args:
        text: the program.
        file: its name, for messages.
        start: tool position before the program [m]; None: the first move's target (the
            trajectory then starts there).
        origin: position of the program's zero in the robot base frame [m] (work offset).
        feed_override: factor on every programmed feed (a CNC's feed override; 1 = 100 %).

    Raises:
        GCodeError: unknown or unsupported word, arc with no centre, arc endpoints that disagree
            with the radius, zero or negative feed, motion with no feed, ...
    """
    origin = np.zeros(3) if origin is None else np.asarray(origin, dtype=float)
    if not (np.isfinite(feed_override) and feed_override > 0):
        raise ParameterError("feed_override", feed_override, "must be a finite number > 0")
    st = _State(pos=None if start is None else np.asarray(start, dtype=float))
    blocks: list[Block] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        if raw.strip() == "%":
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
            if L == "G":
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
            elif L in _AXES:
                axes[_AXES.index(L)] = w
            elif L in "IJKR":
                params[L] = w
            elif L == "F":
                if not w.value > 0:
                    raise GCodeError(file, lineno, w.column, w.text,
                                     "feed must be > 0 (units per minute, G94)")
                st.feed = feed_override * w.value * st.units / 60.0
            else:
                raise GCodeError(file, lineno, w.column, w.text, f"unknown word '{L}'")
        if axes or params:
            blocks.extend(_motion(st, axes, params, origin, file, lineno, words))
        if end_program:
            break
    return blocks


def _motion(st: _State, axes, params, origin, file, lineno, words) -> list[Block]:
    first = (list(axes.values()) + list(params.values()))[0]
    if st.motion is None:
        raise GCodeError(file, lineno, first.column, first.text, "coordinates with no motion "
                         "mode (G0/G1/G2/G3) programmed")
    target = st.pos.copy() if st.pos is not None else origin.copy()
    for k, w in axes.items():
        val = w.value * st.units
        target[k] = origin[k] + val if st.absolute else target[k] + val
    if st.pos is None:  # first move defines where the trajectory starts
        st.pos = target
        return []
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
        if np.linalg.norm(b - a) < 1e-12:
            return []
        return [Block(Line(a, b), None if st.motion == 0 else st.feed, lineno, st.motion == 0)]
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
    st.pos = target
    return [Block(seg, st.feed, lineno, False)]


def _plane_basis(idx):
    i1, i2, i3 = idx
    e1, e2, n = np.zeros(3), np.zeros(3), np.zeros(3)
    e1[i1], e2[i2], n[i3] = 1.0, 1.0, 1.0
    return e1, e2, n


def _arc_center(st, a, b, c, idx, file, lineno, first) -> Arc:
    _, _, n = _plane_basis(idx)
    ra = a - c
    ra -= (ra @ n) * n
    rb = b - c
    rb -= (rb @ n) * n
    r0, r1 = np.linalg.norm(ra), np.linalg.norm(rb)
    if r0 < 1e-12:
        raise GCodeError(file, lineno, first.column, first.text, "arc centre at the start point")
    if abs(r1 - r0) > ARC_RADIUS_TOL:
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
    return Arc(c - ((c - a) @ n) * n, r0, e1, e2, float(ang), float(rise))


def _arc_radius(st, a, b, wr, idx, file, lineno) -> Arc:
    _, _, n = _plane_basis(idx)
    R = wr.value * st.units
    chord = (b - a) - ((b - a) @ n) * n
    d = np.linalg.norm(chord)
    if d < 1e-12:
        raise GCodeError(file, lineno, wr.column, wr.text,
                         "R-form arc cannot make a full circle: use I/J/K")
    if abs(R) < d / 2 - ARC_RADIUS_TOL:
        raise GCodeError(file, lineno, wr.column, wr.text,
                         f"radius {abs(R) * 1e3:.4f} mm is smaller than half the chord "
                         f"{d * 500:.4f} mm (tolerance {ARC_RADIUS_TOL * 1e3:.3f} mm)")
    h = np.sqrt(max(R * R - d * d / 4, 0.0))
    mid = a + chord / 2
    perp = np.cross(n, chord / d)
    ccw = st.motion == 3
    # Minor arc for R > 0: the centre lies to the left of the chord for CCW, right for CW.
    sgn = (1.0 if ccw else -1.0) * (1.0 if R > 0 else -1.0)
    c = mid + sgn * h * perp
    first = wr
    return _arc_center(st, a, b, c, idx, file, lineno, first)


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
    for _ in range(30):
        law = DoubleS.plan(chunk.length, v, a_t, j_t)
        _, acc, jerk = peak_cartesian(chunk, law, n=1200)
        if acc <= limits.accel * (1 + 1e-9) and jerk <= limits.jerk * (1 + 1e-9):
            return law
        v, a_t, j_t = 0.95 * v, 0.9 * a_t, 0.9 * j_t
    raise PkmError(f"feed planning did not converge on a {chunk.length * 1e3:.1f} mm chunk")


def plan_program(blocks: list[Block], limits: MachineLimits, spec: dict | None = None) -> Plan:
    """The time-parametrised :class:`~pkm_pin.trajectory.Plan` of a parsed program."""
    grouped = blocks_to_chunks(blocks)
    if not grouped:
        raise PkmError("the program has no motion")
    chunks = [chunk for chunk, _ in grouped]
    return Plan.chain(chunks, [plan_chunk(chunk, feed, limits) for chunk, feed in grouped],
                      spec=spec)


def check_workspace(blocks: list[Block], robot, file: str, text: str, n: int = 32) -> None:
    """Every programmed segment reachable by ``robot``; the error names the line and column."""
    lines = text.splitlines()
    for blk in blocks:
        for s in np.linspace(0.0, blk.segment.length, n):
            X = blk.segment.eval(s)[0]
            try:
                robot.kin.ik(X)
            except KinematicsError as exc:
                raw = lines[blk.line - 1]
                m = re.search(r"[XYZxyz]\s*[+-]?[\d.]", raw)
                col = m.start() + 1 if m else 1
                raise GCodeError(file, blk.line, col, raw.strip(),
                                 f"target outside the workspace at "
                                 f"({X[0] * 1e3:.1f}, {X[1] * 1e3:.1f}, {X[2] * 1e3:.1f}) mm: "
                                 f"{exc}") from exc


def load_gcode(path: str | Path, limits: MachineLimits, robot=None,
               origin: np.ndarray | None = None, start: np.ndarray | None = None,
               feed_override: float = 1.0) -> Plan:
    """Parse, check against the robot's workspace (if given) and plan a G-code file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise PkmError(f"G-code file {path}: cannot be read ({exc.strerror})") from exc
    blocks = parse_program(text, str(path), start=start, origin=origin,
                           feed_override=feed_override)
    if robot is not None:
        check_workspace(blocks, robot, str(path), text)
    return plan_program(blocks, limits, {"name": path.name, "source": str(path),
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
