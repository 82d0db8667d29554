"""The plan of a G-code program: its pieces built on access from compact arrays, its length and
sampling over the arrays (linear in the program's size)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..paths import Chunk
from ..timelaw import DoubleS
from ..trajectory import Piece, Plan
from .blending import _BlendedChunk
from .program import _Program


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
        #: What ``machine="fresh"`` assumed ({"line", "message"}), in program order.
        self.warnings: list[dict] = []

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
