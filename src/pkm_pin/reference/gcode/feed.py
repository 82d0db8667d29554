"""Feed planning along an interpreted program.

Consecutive segments that continue each other with the same point, tangent and curvature (G²)
and the same feed are one chunk, timed by one rest-to-rest jerk-limited law; at every other
junction (a corner, or a G1→G3 curvature jump) the tool stops, so the acceleration stays
continuous everywhere. Within a chunk the speed is the programmed feed, lowered where the
curvature would make the centripetal acceleration or jerk exceed the machine's limits; the limits
are then verified on the sampled Cartesian motion (and tightened if needed; straight chunks need
no verification: their Cartesian acceleration and jerk are the law's). Under G64 a corner between
two G1 lines is rounded by a pair of clothoids (:mod:`.blending`) when the pair can be run at the
feed within the limits (κ v² <= a/2, |p_sss| v³ <= j/3, the shares of :func:`plan_chunk`, with
the law's tangential limits min(a/√2, j/(9 κ v)) and j/3): the lines and blends are then one
chunk at the feed; a sharper corner stops exactly.
"""

from __future__ import annotations

import numpy as np

from ...exceptions import NoMotionError, ParameterError, PkmError
from ..paths import Chunk, Line, g2_continuous
from ..timelaw import DoubleS
from ..trajectory import Plan, peak_cartesian
from .blending import _BlendedChunk, _blends
from .limits import MachineLimits
from .plan import _Pieces, _ProgramPlan
from .program import Block, _Program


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


def _check_limits(limits: MachineLimits) -> None:
    for name in ("speed", "accel", "jerk"):
        val = getattr(limits, name)
        if not (isinstance(val, (int, float, np.floating)) and np.isfinite(val) and val > 0):
            raise ParameterError(f"limits.{name}", val, "must be a finite number > 0")


def _plan(prog: _Program, limits: MachineLimits, spec: dict | None) -> Plan:
    _check_limits(limits)
    if prog.n == 0:  # what it did is kept for pkm-pin gcode: an empty path is no trajectory
        raise NoMotionError(prog.file, 1, 1, prog.source_line(1).strip(),
                            "the program has no motion",
                            _event_times(prog, np.zeros(0, dtype=int), np.zeros(0)),
                            prog.warnings)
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
    events = _event_times(prog, starts, t0 + durations, pieces)
    prog.text = prog._lines_cache = None  # the plan needs the blocks, not the source
    out = _ProgramPlan(pieces, dict(spec or {}), chunk_lengths, durations, tail, events)
    if events:
        out.spec["events"] = events
    out.warnings = list(prog.warnings)
    if out.warnings:
        out.spec["warnings"] = out.warnings
    return out


def _event_times(prog: _Program, starts: np.ndarray, t1: np.ndarray,
                 pieces: _Pieces | None = None) -> list[dict]:
    """Events with their time [s]: at the stop after the blocks before them (a dwell starts
    there and the events after it come when it ends). An event that does not stop the tool
    (T, M62/M63/M67) inside a chunk comes when the tool passes the start of its next block."""
    out = []
    extra: dict[int, float] = {}
    for kind, line, k, details in prog.events:
        c = int(np.searchsorted(starts, k, side="right") - 1) if 0 < k < prog.n else -1
        if pieces is not None and c >= 0 and starts[c] != k:  # inside chunk c
            t = pieces._t0[c] + _time_at(pieces[c].law, _boundary_s(prog, pieces, c, k))
        else:
            base = 0.0 if k == 0 else float(t1[np.searchsorted(starts, k - 1, side="right") - 1])
            t = base + extra.get(k, 0.0)
        out.append({"kind": kind, "line": line, "time_s": float(t), **details})
        if kind == "dwell":
            extra[k] = extra.get(k, 0.0) + details["seconds"]
    return out


def _boundary_s(prog: _Program, pieces: _Pieces, c: int, k: int) -> float:
    """Arc length [m] along chunk c where block k starts (a G64 junction: its blend's middle)."""
    k0 = int(pieces._starts[c])
    chunk = pieces.chunk(c)
    if isinstance(chunk, _BlendedChunk):
        e = chunk._edges
        i = k - k0
        return float(0.5 * (e[2 * i - 1] + e[2 * i]))
    return float(sum(seg.length for seg in chunk.segments[:k - k0]))


def _time_at(law: DoubleS, s: float) -> float:
    """The time [s] the law reaches arc length s (bisection: s(t) is non-decreasing)."""
    lo, hi = 0.0, law.duration
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if law.sample(mid)[0][0] < s:
            lo = mid
        else:
            hi = mid
    return hi


def plan_program(blocks: list[Block], limits: MachineLimits, spec: dict | None = None,
                 file: str = "<gcode>", text: str | None = None) -> Plan:
    """The time-parametrised :class:`~pkm_pin.reference.trajectory.Plan` of a parsed program.

    ``file`` (and the program's ``text``) locate the errors.

    Raises:
        NoMotionError: no motion (a GCodeError that keeps the program's events).
        GCodeError: a move the time law cannot plan (names its line).
    """
    return _plan(_Program.from_blocks(blocks, file, text), limits, spec)
