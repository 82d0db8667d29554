"""Arc geometry of G2/G3: IJK and R forms, helices, and LinuxCNC's end-radius tolerance (a
mismatched arc within it is a spiral ending at the programmed point)."""

from __future__ import annotations

import numpy as np

from ...exceptions import GCodeError, ParameterError
from ..paths import Arc, Segment, Spiral
from .dialect import _PLANES, ARC_TOLERANCE_INCH, ARC_TOLERANCE_MM, INCH

#: Largest arc radius [m] whose end-point check the round-off still resolves (16 ulp of r
#: within 2 µm: ~5.6e8 m); beyond, any end point would pass.
_ARC_RADIUS_MAX = 2e-6 / (16 * np.finfo(float).eps)


def _arc(st, a, b, params, first, file, lineno, tol) -> Segment:
    """The G2/G3 segment from ``a`` to ``b`` [m] in the interpreter state ``st``'s plane,
    units and motion (``params``: the I/J/K or R words)."""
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
