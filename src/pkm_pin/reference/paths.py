"""Geometric paths for reference trajectories, parametrised by arc length s [m].

Every segment returns, at arc length s in [0, length], the point p and its derivatives with
respect to s: p_s (unit tangent), p_ss (curvature vector) and p_sss. A time law s(t) then gives
Ẋ = p_s ṡ, Ẍ = p_ss ṡ² + p_s s̈, X⃛ = p_sss ṡ³ + 3 p_ss ṡ s̈ + p_s s⃛.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ..exceptions import ParameterError


class Segment(ABC):
    """A smooth piece of path, parametrised by its arc length."""

    __slots__ = ()  # a G-code program holds a million of them: no per-instance dict
    length: float

    @abstractmethod
    def eval_many(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, p_s, p_ss, p_sss), each (N, 3), at arc lengths s (N,) [m] from the start."""

    def eval(self, s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(p, p_s, p_ss, p_sss) at arc length s [m] from the start."""
        out = self.eval_many(np.array([float(s)]))
        return tuple(x[0] for x in out)

    def start(self) -> np.ndarray:
        return self.eval(0.0)[0]

    def end(self) -> np.ndarray:
        return self.eval(self.length)[0]

    def tangent(self, s: float) -> np.ndarray:
        return self.eval(s)[1]

    def curvature_vector(self, s: float) -> np.ndarray:
        return self.eval(s)[2]

    def max_curvature(self) -> float:
        """Largest curvature along the segment [1/m]."""
        return float(np.max(np.linalg.norm(
            self.eval_many(np.linspace(0.0, self.length, 257))[2], axis=1)))


@dataclass(slots=True)
class Line(Segment):
    """Straight segment from ``a`` to ``b`` [m]."""

    a: np.ndarray
    b: np.ndarray
    length: float = field(init=False)
    _u: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.a = np.asarray(self.a, dtype=float)
        self.b = np.asarray(self.b, dtype=float)
        self.length = float(np.linalg.norm(self.b - self.a))
        if self.length == 0.0:
            raise ParameterError("line", (self.a.tolist(), self.b.tolist()), "zero length")
        self._u = (self.b - self.a) / self.length

    def eval_many(self, s):
        s = np.asarray(s, dtype=float)
        z = np.zeros((len(s), 3))
        return self.a + np.outer(s, self._u), np.tile(self._u, (len(s), 1)), z, z.copy()


@dataclass(slots=True)
class Arc(Segment):
    """Circular (or helical) arc: centre c, radius r, in the plane of orthonormal (e1, e2) with
    the start at c + r e1, sweeping ``angle`` [rad] (> 0 counter-clockwise about e1 × e2), plus
    a linear ``rise`` [m] along e1 × e2 (G2/G3 helices)."""

    center: np.ndarray
    radius: float
    e1: np.ndarray
    e2: np.ndarray
    angle: float
    rise: float = 0.0
    length: float = field(init=False)
    _n: np.ndarray = field(init=False, repr=False)
    _arc: float = field(init=False, repr=False)

    def __post_init__(self):
        self.center = np.asarray(self.center, dtype=float)
        self.e1 = np.asarray(self.e1, dtype=float)
        self.e2 = np.asarray(self.e2, dtype=float)
        if not self.radius > 0 or self.angle == 0:
            raise ParameterError("arc", (self.radius, self.angle), "needs radius > 0 and a sweep")
        self._n = np.cross(self.e1, self.e2)
        self._arc = abs(self.angle) * self.radius
        self.length = float(np.hypot(self._arc, self.rise))

    def eval_many(self, s):
        s = np.asarray(s, dtype=float)[:, None]
        k = self.angle / self.length  # dθ/ds
        th = k * s
        c, sn = np.cos(th), np.sin(th)
        r, e1, e2 = self.radius, self.e1, self.e2
        p = self.center + r * (c * e1 + sn * e2) + self.rise * (s / self.length) * self._n
        ps = r * k * (-sn * e1 + c * e2) + (self.rise / self.length) * self._n
        pss = -r * k * k * (c * e1 + sn * e2)
        psss = r * k**3 * (sn * e1 - c * e2)
        return p, ps, pss, psss


@dataclass
class SemiEllipse(Segment):
    """Half ellipse from ``a`` to ``b`` rising by ``height`` [m] along ``up`` at mid-way: the
    pick-and-place arc (``up`` is the robot's, ``[workspace] up`` of its setup file). Arc length
    is tabulated (Hermite spline, error ~1e-12 m)."""

    a: np.ndarray
    b: np.ndarray
    height: float
    up: np.ndarray
    length: float = field(init=False)

    def __post_init__(self):
        self.a = np.asarray(self.a, dtype=float)
        self.b = np.asarray(self.b, dtype=float)
        self.up = np.asarray(self.up, dtype=float) / np.linalg.norm(self.up)
        d = self.b - self.a
        if not self.height > 0 or np.linalg.norm(d) == 0:
            raise ParameterError("semi_ellipse", (self.a.tolist(), self.b.tolist(), self.height),
                                 "needs distinct ends and height > 0")
        self._c = 0.5 * (self.a + self.b)
        self._A = 0.5 * d  # semi-axis vector toward b; θ runs from π (at a) down to 0 (at b)
        self._B = self.height * self.up
        th = np.linspace(0.0, np.pi, 2049)
        g = self._g(th)
        # Simpson on pairs of intervals for the table, then a Hermite spline in both directions.
        from scipy.integrate import cumulative_simpson

        s_of_th = cumulative_simpson(g, x=th, initial=0.0)
        self.length = float(s_of_th[-1])
        # s measured from a (θ = π): s(θ) = L - S(θ)
        self._th_of_s = CubicHermiteSpline(self.length - s_of_th[::-1], th[::-1],
                                           -1.0 / g[::-1])

    def _derivs(self, th):
        A, B = self._A, self._B
        c, s = np.cos(th), np.sin(th)
        p = self._c + np.multiply.outer(c, A) + np.multiply.outer(s, B)
        d1 = -np.multiply.outer(s, A) + np.multiply.outer(c, B)
        d2 = -np.multiply.outer(c, A) - np.multiply.outer(s, B)
        d3 = np.multiply.outer(s, A) - np.multiply.outer(c, B)
        return p, d1, d2, d3

    def _g(self, th):
        return np.linalg.norm(self._derivs(th)[1], axis=-1)

    def eval_many(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        th = self._th_of_s(s)
        p, d1, d2, d3 = self._derivs(th)
        # θ decreases along s: θ_s = -1/g, θ_ss = (g'/g²) θ_s,
        # θ_sss = (g''/g² - 2 g'²/g³) θ_s² + (g'/g²) θ_ss, with g = |dp/dθ|.
        g = np.linalg.norm(d1, axis=1)
        d12 = np.einsum("ij,ij->i", d1, d2)
        gp = d12 / g
        gpp = ((np.einsum("ij,ij->i", d2, d2) + np.einsum("ij,ij->i", d1, d3)) * g
               - d12 * gp) / g**2
        ts = -1.0 / g
        tss = gp / g**2 * ts
        tsss = (gpp / g**2 - 2.0 * gp**2 / g**3) * ts * ts + gp / g**2 * tss
        ps = d1 * ts[:, None]
        pss = d2 * (ts**2)[:, None] + d1 * tss[:, None]
        psss = d3 * (ts**3)[:, None] + 3.0 * d2 * (ts * tss)[:, None] + d1 * tsss[:, None]
        return p, ps, pss, psss


def g2_continuous(s1: Segment, s2: Segment, tol: float = 1e-9) -> bool:
    """Whether s2 continues s1 with the same point, tangent and curvature vector."""
    p1, t1, k1, _ = s1.eval(s1.length)
    p2, t2, k2, _ = s2.eval(0.0)
    return (np.linalg.norm(p1 - p2) < tol and np.linalg.norm(t1 - t2) < tol
            and np.linalg.norm(k1 - k2) < tol * max(1.0, np.linalg.norm(k1)))


@dataclass
class Chunk:
    """A G²-continuous run of segments: one rest-to-rest time law covers it."""

    segments: list[Segment]

    @property
    def length(self) -> float:
        return float(sum(s.length for s in self.segments))

    def eval_many(self, s: np.ndarray):
        """Vectorised :meth:`eval` over arc lengths s (N,) [m] of the chunk."""
        s = np.asarray(s, dtype=float)
        edges = np.concatenate([[0.0], np.cumsum([g.length for g in self.segments])])
        idx = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, len(self.segments) - 1)
        out = [np.zeros((len(s), 3)) for _ in range(4)]
        for k, seg in enumerate(self.segments):
            m = idx == k
            if np.any(m):
                vals = seg.eval_many(np.clip(s[m] - edges[k], 0.0, seg.length))
                for o, v in zip(out, vals, strict=True):
                    o[m] = v
        return tuple(out)

    def eval(self, s: float):
        """(p, p_s, p_ss, p_sss) at arc length s [m] along the chunk."""
        return tuple(x[0] for x in self.eval_many(np.array([float(s)])))

    def motion(self, law, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """(X, Ẋ, Ẍ, X⃛), each (N, 3), when the arc length follows ``law`` (a time law with
        ``sample(t) -> (s, ṡ, s̈, s⃛)``) at times t (N,) [s] from the start of the chunk: the
        chain rule of the module docstring, in one place."""
        s, sd, sdd, sddd = law.sample(t)
        X, ps, pss, psss = self.eval_many(s)
        sd, sdd, sddd = sd[:, None], sdd[:, None], sddd[:, None]
        return (X, ps * sd, pss * sd**2 + ps * sdd,
                psss * sd**3 + 3.0 * pss * sd * sdd + ps * sddd)

    def max_curvature(self) -> float:
        return max(seg.max_curvature() for seg in self.segments)


@dataclass(eq=False)
class Spiral(Segment):
    """An arc whose radius goes linearly from ``r0`` to ``r1`` with the angle (a G2/G3 whose
    end point is not on the circle of its start, within the controller's tolerance): centre c,
    in the plane of orthonormal (e1, e2), from c + r0 e1 sweeping ``angle`` [rad] (> 0
    counter-clockwise about e1 × e2) to c + r1 (cos angle e1 + sin angle e2), plus a linear
    ``rise`` [m] along e1 × e2. It ends at the programmed point, so the path is continuous.

    Parameter u = θ/angle in [0, 1]; p(u) = c + r(u)(cos θ e1 + sin θ e2) + rise u n. Arc
    length s(u) is tabulated (Simpson, 65 points) and inverted by a Hermite spline with the
    exact derivative 1/|p'(u)| (relative error ~1e-12 for the mismatches a tolerance allows).
    """

    center: np.ndarray
    r0: float
    r1: float
    e1: np.ndarray
    e2: np.ndarray
    angle: float
    rise: float = 0.0
    length: float = field(init=False)

    def __post_init__(self):
        self.center = np.asarray(self.center, dtype=float)
        self.e1 = np.asarray(self.e1, dtype=float)
        self.e2 = np.asarray(self.e2, dtype=float)
        if not (self.r0 > 0 and self.r1 > 0) or self.angle == 0:
            raise ParameterError("spiral", (self.r0, self.r1, self.angle),
                                 "needs radii > 0 and a sweep")
        self._n = np.cross(self.e1, self.e2)
        from scipy.integrate import cumulative_simpson

        u = np.linspace(0.0, 1.0, 65)
        g = np.linalg.norm(self._derivs(u)[1], axis=1)
        s_of_u = cumulative_simpson(g, x=u, initial=0.0)
        self.length = float(s_of_u[-1])
        self._u_of_s = CubicHermiteSpline(s_of_u, u, 1.0 / g)

    def _derivs(self, u):
        A, dr = self.angle, self.r1 - self.r0
        th = A * np.asarray(u, dtype=float)
        c, sn = np.cos(th)[:, None], np.sin(th)[:, None]
        C = c * self.e1 + sn * self.e2
        D = -sn * self.e1 + c * self.e2
        r = (self.r0 + dr * np.asarray(u, dtype=float))[:, None]
        p = self.center + r * C + self.rise * np.asarray(u, dtype=float)[:, None] * self._n
        d1 = dr * C + r * A * D + self.rise * self._n
        d2 = 2.0 * dr * A * D - r * A * A * C
        d3 = -3.0 * dr * A * A * C - r * A**3 * D
        return p, d1, d2, d3

    def eval_many(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        u = np.clip(self._u_of_s(s), 0.0, 1.0)
        u[s >= self.length] = 1.0  # the programmed end point, exactly as tabulated
        p, d1, d2, d3 = self._derivs(u)
        # u increases along s: u_s = 1/g, u_ss = -g'/g³, u_sss = -g''/g⁴ + 3 g'²/g⁵.
        g = np.linalg.norm(d1, axis=1)
        d12 = np.einsum("ij,ij->i", d1, d2)
        gp = d12 / g
        gpp = ((np.einsum("ij,ij->i", d2, d2) + np.einsum("ij,ij->i", d1, d3)) * g
               - d12 * gp) / g**2
        us = 1.0 / g
        uss = -gp / g**3
        usss = -gpp / g**4 + 3.0 * gp**2 / g**5
        ps = d1 * us[:, None]
        pss = d2 * (us**2)[:, None] + d1 * uss[:, None]
        psss = d3 * (us**3)[:, None] + 3.0 * d2 * (us * uss)[:, None] + d1 * usss[:, None]
        return p, ps, pss, psss


@dataclass(eq=False)
class ClothoidBlend(Segment):
    """Corner rounding between two lines (G64): two clothoids, the curvature rising linearly
    from 0 to ``delta/ell`` over ``ell`` and back to 0 over ``ell``, so the path stays G²
    (point, tangent, curvature) with the lines. The corner is ``corner``, the lines' unit
    directions ``u1`` (in) and ``u2`` (out), ``delta`` the angle between them (0 < delta < π).
    The blend leaves the first line at ``corner - T u1`` and joins the second at
    ``corner + T u2`` (T: :meth:`tangent_length`); its largest distance to the corner is
    :meth:`deviation`. Exact in arc length (Fresnel integrals)."""

    corner: np.ndarray
    u1: np.ndarray
    u2: np.ndarray
    delta: float
    ell: float
    length: float = field(init=False)

    def __post_init__(self):
        self.corner = np.asarray(self.corner, dtype=float)
        self.u1 = np.asarray(self.u1, dtype=float)
        self.u2 = np.asarray(self.u2, dtype=float)
        if not (0.0 < self.delta < np.pi and self.ell > 0):
            raise ParameterError("clothoid blend", (self.delta, self.ell),
                                 "needs 0 < delta < pi and ell > 0")
        w1 = self.u2 - (self.u2 @ self.u1) * self.u1
        self._w1 = w1 / np.linalg.norm(w1)
        self._w2 = -np.sin(self.delta) * self.u1 + np.cos(self.delta) * self._w1
        self._c = self.delta / self.ell**2  # dκ/ds on the first half
        x, y = clothoid_xy(np.array([self.ell]), self._c)
        self._T = float(x[0] + y[0] * np.tan(0.5 * self.delta))
        self.length = 2.0 * self.ell

    def tangent_length(self) -> float:
        return self._T

    def deviation(self) -> float:
        """Distance from the corner to the blend's midpoint (its farthest point) [m]."""
        return float(clothoid_xy(np.array([self.ell]), self._c)[1][0]
                     / np.cos(0.5 * self.delta))

    def eval_many(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        first = s <= self.ell
        sig = np.where(first, s, self.length - s)
        x, y = clothoid_xy(sig, self._c)
        th = 0.5 * self._c * sig**2
        k = self._c * sig
        c, sn = np.cos(th)[:, None], np.sin(th)[:, None]
        x, y, k, f = x[:, None], y[:, None], k[:, None], first[:, None]
        T, cr, c3 = self._T, self.corner, self._c
        u1, w1, u2, w2 = self.u1, self._w1, self.u2, self._w2
        a_pt, b_pt = cr - T * u1, cr + T * u2
        p = np.where(f, a_pt + x * u1 + y * w1, b_pt - x * u2 + y * w2)
        ps = np.where(f, c * u1 + sn * w1, c * u2 - sn * w2)
        pss = np.where(f, k * (-sn * u1 + c * w1), k * (sn * u2 + c * w2))
        psss = np.where(f, c3 * (-sn * u1 + c * w1) - k * k * (c * u1 + sn * w1),
                        -(c3 * (sn * u2 + c * w2) + k * k * (c * u2 - sn * w2)))
        return p, ps, pss, psss


def clothoid_xy(s: np.ndarray, c) -> tuple[np.ndarray, np.ndarray]:
    """x(s) = ∫cos(c σ²/2), y(s) = ∫sin(c σ²/2) over [0, s] (c > 0): the clothoid from the
    origin along x with curvature c s; via scipy's Fresnel integrals."""
    from scipy.special import fresnel

    k = np.sqrt(np.pi / np.asarray(c, dtype=float))
    S, C = fresnel(np.asarray(s, dtype=float) / k)
    return k * C, k * S
