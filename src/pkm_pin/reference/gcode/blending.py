"""G64 corner blending: junctions of G1 lines rounded by a pair of clothoids (G², deviation <= P)
when the pair can be run at the feed within the limits, and the chunks made of trimmed lines and
blends (built on access)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..paths import Chunk, ClothoidBlend, Line, Segment, clothoid_xy
from .limits import MachineLimits
from .program import _Program

#: Junctions examined at once for G64 blends (bounds the temporaries: ~40 MB).
_BLEND_BATCH = 100_000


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
