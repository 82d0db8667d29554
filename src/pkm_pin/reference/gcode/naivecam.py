"""G64 Q: LinuxCNC's naive-CAM detector (``emccanon.cc``: ``see_segment``, ``linkable``).

Consecutive G1 lines at one feed under G64 whose points all lie within Q of the straight line
from the chain's start to its newest point are one line: a chain of CAM points that is straight
to within Q runs as a single move. As LinuxCNC: the distance of each merged point is to the
segment (its projection clamped to the ends), D <= Q merges, at most 101 points are merged, and
a change of feed, of path mode, of an offset, an event or any other motion ends the chain. Q0
switches it off; ``G64 P..`` without Q uses Q = P, plain ``G64`` Q = 0 (LinuxCNC's defaults).
(LinuxCNC also splits a G17 arc within P of its chord into two lines first; not done here.)
"""

from __future__ import annotations

#: Most points one line may merge (LinuxCNC refuses a point once 100 are chained: 101).
MAX_CHAIN = 101


def linkable(chain: list[list[float]], x: list[float], q: float) -> bool:
    """Whether the point ``x`` [m] extends ``chain`` (its start, then the points merged since)
    within ``q`` [m]: every merged point within q of the segment start→x."""
    if len(chain) - 1 >= MAX_CHAIN:
        return False
    ex, ey, ez = chain[0]
    mx, my, mz = x[0] - ex, x[1] - ey, x[2] - ez
    mm = mx * mx + my * my + mz * mz
    if not mm > 0.0:
        return False
    q2 = q * q
    for p in chain[1:]:
        px, py, pz = p[0] - ex, p[1] - ey, p[2] - ez
        t = (mx * px + my * py + mz * pz) / mm
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        dx, dy, dz = px - t * mx, py - t * my, pz - t * mz
        if dx * dx + dy * dy + dz * dz > q2:
            return False
    return True
