"""The interpreted program: motion blocks in compact arrays, its events and dwells, and the
located errors about a block."""

from __future__ import annotations

import math
from array import array
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ...exceptions import GCodeError
from ..paths import Line, Segment
from .dialect import _AXES
from .lexer import _split_lines, lex_line


@dataclass(frozen=True, slots=True)
class Block:
    """One programmed motion: a segment, its feed [m/s] (None for G0 rapid) and its source."""

    segment: Segment
    feed: float | None
    line: int
    rapid: bool
    tolerance: float = math.nan  # G64 path tolerance [m]; nan: exact stop (G61)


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
        #: What ``machine="fresh"`` assumed: {"line", "message"}, once per assumption.
        self.warnings: list[dict] = []
        self._warned: set[str] = set()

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

    def set_end(self, k: int, b, line: int, col: int) -> None:
        """Move block k's end to ``b`` (a G64 Q merge), now from ``line``."""
        self._ab[6 * k + 3:6 * k + 6] = array("d", b)
        self._line[k] = line
        self._col[k] = col

    def ab_of(self, k: int) -> tuple[list[float], list[float]]:
        """Block k's start and end [m] (copies), before :meth:`freeze`."""
        return list(self._ab[6 * k:6 * k + 3]), list(self._ab[6 * k + 3:6 * k + 6])

    def line_of(self, k: int) -> int:
        return self._line[k]

    def replace_block(self, k: int, a, b, segment: Segment | None) -> None:
        """Block k now goes from ``a`` to ``b`` (a cutter-compensation trim), along ``segment``
        (None: a line)."""
        self._ab[6 * k:6 * k + 6] = array("d", list(a) + list(b))
        if segment is None:
            self.special.pop(k, None)
        else:
            self.special[k] = segment

    def drop_block(self, k: int) -> None:
        """Remove block k (a compensated move trimmed to no length): the later blocks, events,
        stops and dwells move down by one."""
        del self._ab[6 * k:6 * k + 6]
        for arr in (self._feed, self._line, self._col, self._tol):
            del arr[k]
        self.special = {(j - 1 if j > k else j): s for j, s in self.special.items() if j != k}
        self.events = [(kind, line, b - 1 if b > k else b, d) for kind, line, b, d in self.events]
        self.breaks = {b - 1 if b > k else b for b in self.breaks}
        dwell: dict[int, float] = {}
        for b, sec in self.dwell.items():
            b = b - 1 if b > k else b
            dwell[b] = dwell.get(b, 0.0) + sec
        self.dwell = dwell
        self.n -= 1

    def warn(self, key: str, line: int, message: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.warnings.append({"line": line, "message": message})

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
