"""Time integrators of the plant, behind a registry (``Plant(integrator=NAME)``).

An integrator advances (q, v) by one step h under a torque held constant (zero-order hold):
``step(acceleration, integrate, q, v, tau, h) -> (q, v)`` where ``acceleration(q, v, tau)`` is
the constrained forward dynamics and ``integrate(q, dq)`` the configuration update.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..registry import Registry

Acceleration = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
Integrate = Callable[[np.ndarray, np.ndarray], np.ndarray]
Step = Callable[[Acceleration, Integrate, np.ndarray, np.ndarray, np.ndarray, float],
                tuple[np.ndarray, np.ndarray]]

INTEGRATORS: Registry[Step] = Registry(
    "integrator", "add one with pkm_pin.dynamics.integrators.INTEGRATORS.register(name, step)")


@INTEGRATORS.register("rk4")
def rk4(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
        h: float) -> tuple[np.ndarray, np.ndarray]:
    """Classic 4th-order Runge-Kutta on (q, v) (exactly order 4 on Euclidean trees)."""
    if integ is np.add:  # a Euclidean tree: the same sums on y = (q, v) stacked, half the calls
        return _rk4_stacked(acc, q, v, tau, h)
    a1 = acc(q, v, tau)
    v2 = v + 0.5 * h * a1
    q2 = integ(q, 0.5 * h * v)
    a2 = acc(q2, v2, tau)
    v3 = v + 0.5 * h * a2
    q3 = integ(q, 0.5 * h * v2)
    a3 = acc(q3, v3, tau)
    v4 = v + h * a3
    q4 = integ(q, h * v3)
    a4 = acc(q4, v4, tau)
    qn = integ(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
    vn = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return qn, vn


def _rk4_stacked(acc: Acceleration, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                 h: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rk4` with q + dq on y = (q, v): every element sees the same operations in the same
    order, so the result is the same to the bit, in 18 array operations instead of 26."""
    n = len(q)
    y = np.concatenate((q, v))
    k1 = np.concatenate((v, acc(q, v, tau)))
    y2 = y + 0.5 * h * k1
    k2 = np.concatenate((y2[n:], acc(y2[:n], y2[n:], tau)))
    y3 = y + 0.5 * h * k2
    k3 = np.concatenate((y3[n:], acc(y3[:n], y3[n:], tau)))
    y4 = y + h * k3
    k4 = np.concatenate((y4[n:], acc(y4[:n], y4[n:], tau)))
    yn = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return yn[:n], yn[n:]


@INTEGRATORS.register("rk2")
def rk2(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
        h: float) -> tuple[np.ndarray, np.ndarray]:
    """Explicit midpoint rule on (q, v): order 2, two dynamics calls per step (half of RK4's).
    Cheaper when the step is short compared with the motion (tools/bench_spider4.py compares
    its error with RK4's)."""
    a1 = acc(q, v, tau)
    vm = v + 0.5 * h * a1
    qm = integ(q, 0.5 * h * v)
    am = acc(qm, vm, tau)
    return integ(q, h * vm), v + h * am


@INTEGRATORS.register("ralston3")
def ralston3(acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray,
             tau: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Ralston's third-order Runge-Kutta (nodes 0, 1/2, 3/4; weights 2/9, 3/9, 4/9, the
    three-stage scheme of least error bound) on (q, v): order 3, three dynamics calls per step.
    Where RK4's error is far below the need (the SPIDER4's 0.4 ms steps:
    tools/bench_spider4.py), it saves a quarter of the calls."""
    if integ is np.add:  # a Euclidean tree: on y = (q, v) stacked, as rk4
        return _ralston3_stacked(acc, q, v, tau, h)
    a1 = acc(q, v, tau)
    v2 = v + 0.5 * h * a1
    q2 = integ(q, 0.5 * h * v)
    a2 = acc(q2, v2, tau)
    v3 = v + 0.75 * h * a2
    q3 = integ(q, 0.75 * h * v2)
    a3 = acc(q3, v3, tau)
    qn = integ(q, (h / 9.0) * (2.0 * v + 3.0 * v2 + 4.0 * v3))
    vn = v + (h / 9.0) * (2.0 * a1 + 3.0 * a2 + 4.0 * a3)
    return qn, vn


def _ralston3_stacked(acc: Acceleration, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                      h: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`ralston3` with q + dq on y = (q, v): every element sees the same operations in
    the same order (the bit-identical result), in 15 array operations instead of 22."""
    n = len(q)
    y = np.concatenate((q, v))
    k1 = np.concatenate((v, acc(q, v, tau)))
    y2 = y + 0.5 * h * k1
    k2 = np.concatenate((y2[n:], acc(y2[:n], y2[n:], tau)))
    y3 = y + 0.75 * h * k2
    k3 = np.concatenate((y3[n:], acc(y3[:n], y3[n:], tau)))
    yn = y + (h / 9.0) * (2.0 * k1 + 3.0 * k2 + 4.0 * k3)
    return yn[:n], yn[n:]


def phi_functions(A: np.ndarray, kmax: int = 3) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The exponential integrators' functions φ₀ = exp, φ₁, ..., φ_kmax of a square matrix A
    (φ_k(z) = Σ_j z^j / (j + k)!), and the same of A/2.

    Balanced (a diagonal similarity: the plant's q- and v-blocks differ by ω² in scale), scaled
    by 2^-s to a norm <= 1, Taylor to 18 terms there (Horner on φ_kmax, then φ_k = z φ_(k+1)
    + 1/k!), squared back with φ_k(2z) = 2^-k (φ₀(z) φ_k(z) + Σ_(j=1..k) φ_j(z) / (k - j)!);
    the last square's input is A/2's. Agrees with ``scipy.linalg.expm`` of the augmented
    block matrix to ~1e-12 relative on the compliant Delta's linearisation (tests)."""
    import scipy.linalg

    n = len(A)
    bal, T = scipy.linalg.matrix_balance(A, permute=False)
    t = np.diag(T)
    nrm = float(np.abs(bal).sum(axis=1).max())
    s = max(1, math.ceil(math.log2(nrm))) if nrm > 1.0 else 1
    B = bal / 2.0**s
    terms = 18  # at norm <= 1 the next term of φ_0 is below 1/19! = 8e-18
    diag = slice(None, None, n + 1)
    top = np.zeros((n, n))
    top.flat[diag] = 1.0 / math.factorial(terms + kmax)
    for j in range(terms - 1, -1, -1):
        top = B @ top
        top.flat[diag] += 1.0 / math.factorial(j + kmax)
    P = [top]
    for k in range(kmax - 1, -1, -1):
        low = B @ P[0]
        low.flat[diag] += 1.0 / math.factorial(k)
        P.insert(0, low)
    half = P
    inv_fact = [1.0 / math.factorial(i) for i in range(kmax + 1)]
    for level in range(s):
        if level == s - 1:
            half = P
        e = P[0]
        new = [e @ e]
        for k in range(1, kmax + 1):
            acc = e @ P[k]
            for j in range(1, k + 1):
                acc += inv_fact[k - j] * P[j]
            new.append(acc * 2.0**-k)
        P = new

    def back(M: np.ndarray) -> np.ndarray:
        return (M * t[:, None]) / t[None, :]
    return [back(p) for p in P], [back(p) for p in half]


@dataclass(frozen=True)
class SpringLinearisation:
    """The stiff linear part of a second-order system with springs and dampers on m of its
    coordinates: y = (q, v), q' = v, v' = G (-k q[idx] - c v[idx]), G (nv x m) the response
    of the accelerations to torques on those coordinates (∂a/∂τ). Its matrix functions come
    from the 2m x 2m system of the sprung coordinates alone (z = q[idx], w = v[idx]:
    (z, w)' = A (z, w), A = [[0, I], [-G[idx] k, -G[idx] c]]), because
    φ_k(hL) = [[I/k!, h I/(k+1)!], [0, I/k!]] + [[h² G R φ_(k+2)(hA)], [h G R φ_(k+1)(hA)]] S
    with R = [-k, -c] and S y = (q[idx], v[idx]) (the flow's two integrations of G R (z, w))."""

    G: np.ndarray
    idx: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray

    def _parts(self):
        nv, m = self.G.shape
        R = np.hstack((-np.diag(self.stiffness), -np.diag(self.damping)))
        A = np.zeros((2 * m, 2 * m))
        A[:m, m:] = np.eye(m)
        A[m:] = self.G[self.idx] @ R
        return nv, m, R, A

    def matrix(self) -> np.ndarray:
        """L (2 nv x 2 nv)."""
        nv, m, R, _ = self._parts()
        L = np.zeros((2 * nv, 2 * nv))
        L[:nv, nv:] = np.eye(nv)
        GR = self.G @ R
        L[nv:, self.idx] = GR[:, :m]
        L[nv:, nv + self.idx] = GR[:, m:]
        return L

    def phi(self, h: float, kmax: int = 3) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """φ₀..φ_kmax of hL and of hL/2 (as :func:`phi_functions`), from the 2m x 2m system."""
        return self._phi(h, range(kmax + 1), range(kmax + 1), kmax)

    def _phi(self, h, full, half, kmax=3):
        nv, _, R, A = self._parts()
        Pa, Ha = phi_functions(h * A, kmax + 2)
        GR = self.G @ R
        cols = np.concatenate((self.idx, nv + self.idx))
        eye = np.eye(nv)

        def assemble(t, F, k):
            M = np.zeros((2 * nv, 2 * nv))
            M[:nv, :nv] = M[nv:, nv:] = eye / math.factorial(k)
            M[:nv, nv:] = (t / math.factorial(k + 1)) * eye
            M[:nv, cols] += (t * t) * (GR @ F[k + 2])
            M[nv:, cols] += t * (GR @ F[k + 1])
            return M
        return ([assemble(h, Pa, k) if k in full else None for k in range(kmax + 1)],
                [assemble(0.5 * h, Ha, k) if k in half else None for k in range(kmax + 1)])

    def etd_phi(self, h: float) -> tuple[list, list]:
        """What :class:`ExponentialRK4` uses: φ₁..φ₃ of hL, φ₀ and φ₁ of hL/2."""
        return self._phi(h, (1, 2, 3), (0, 1))


class ExponentialRK4:
    """Cox and Matthews' exponential Runge-Kutta of order 4 (ETDRK4, J. Comput. Phys. 176, 2002)
    on y = (q, v) for y' = F(y) = L y + N(y), N = F - L y, with L a linearisation of the plant
    made at the step's start and kept for ``refresh`` [s] of substeps: ``linearise(q, v, tau)``
    gives the Jacobian of (v, a(q, v, τ)) (2 nv x 2 nv) or, on a compliant plant, its springs'
    part as a :class:`SpringLinearisation` (which ages more slowly, docs/speed.md).

    The linear part, the hinge springs' stiff modes above all, is integrated exactly by the
    matrix functions φ_k(hL) (:func:`phi_functions`, made once per linearisation and step
    size); the four evaluations of F per step see only the remainder N. With any fixed L the
    scheme is of classical order 4 (a smooth N); its stability does not depend on h ω of the
    modes L holds. Needs a Euclidean tree (q + dq); the plant builds one per plant
    (``Plant(integrator="etd4")``) and resets it with the plant, so runs are deterministic.

    ``rough(v, v_a, v_b, v_c, v_next)``: whether the step's stage velocities cross a feature
    the linearisation cannot carry (the plant's: an actuated joint inside its Coulomb
    friction's tanh band); such a step is redone by RK4 in substeps of at most ``fine_step``.
    """

    #: the plant hands its linearisation to the constructor
    needs_linearisation = True

    def __init__(self, linearise: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                 rough: Callable[..., bool] | None = None, refresh: float = 5e-3,
                 fine_step: float = 50e-6):
        self.linearise = linearise
        self.rough = rough
        self.refresh = float(refresh)
        self.fine_step = float(fine_step)
        self.reset()

    def reset(self) -> None:
        """Forget the linearisation (the next step makes one)."""
        self._count = 0
        self._every = 1
        #: since the reset: steps, linearisations made, steps redone in RK4 substeps (the
        #: calls of the dynamics: 4 a step, 1 a linearisation, 4 a substep of a redone step)
        self.stats = {"steps": 0, "linearisations": 0, "redone": 0, "substeps_redone": 0}
        self._L: np.ndarray | None = None
        self._h: float | None = None

    def __call__(self, acc: Acceleration, integ: Integrate, q: np.ndarray, v: np.ndarray,
                 tau: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        if self._L is None or self._count >= self._every or h != self._h:
            if self._L is None or self._count >= self._every:
                lin = self.linearise(q, v, tau)
                self._lin = lin
                self._L = lin.matrix() if isinstance(lin, SpringLinearisation) else \
                    np.asarray(lin, dtype=float)
                self._count = 0
                self.stats["linearisations"] += 1
            self._every = max(1, round(self.refresh / h))
            P, half = self._lin.etd_phi(h) if isinstance(self._lin, SpringLinearisation) \
                else phi_functions(h * self._L)
            _, p1, p2, p3 = P
            self._h = h
            self._E2, self._H = half[0], (0.5 * h) * half[1]
            self._f1 = h * (p1 - 3.0 * p2 + 4.0 * p3)
            self._f2 = (2.0 * h) * (p2 - 2.0 * p3)
            self._f3 = h * (4.0 * p3 - p2)
        self._count += 1
        self.stats["steps"] += 1
        # In the deviation u = y - y_n from the step's start (u(0) = 0): the same scheme (it is
        # invariant under the shift), but N(u) = F(y_n + u) - L u is formed from small numbers
        # (with y itself, L y ~ 1e9 cancels against F and its round-off drives the motors).
        n = len(q)
        L, E2, H = self._L, self._E2, self._H
        y = np.concatenate((q, v))

        def rest(u):
            w = y + u
            return np.concatenate((w[n:], acc(w[:n], w[n:], tau))) - L @ u
        N0 = np.concatenate((v, acc(q, v, tau)))
        a = H @ N0
        Na = rest(a)
        b = H @ Na
        Nb = rest(b)
        c = E2 @ a + H @ (2.0 * Nb - N0)
        Nc = rest(c)
        yn = y + (self._f1 @ N0 + self._f2 @ (Na + Nb) + self._f3 @ Nc)
        if self.rough is not None and self.rough(v, v + a[n:], v + b[n:], v + c[n:], yn[n:]):
            # A feature no linearisation carries over the step (the friction's tanh turning,
            # ~50 us at 0.05 rad/s): the step again in RK4 substeps (by default the compliant
            # Delta's own RK4 step, 0.05 ms).
            m = max(1, math.ceil(h / self.fine_step - 1e-9))
            self.stats["redone"] += 1
            self.stats["substeps_redone"] += m
            for _ in range(m):
                q, v = rk4(acc, integ, q, v, tau, h / m)
            return q, v
        return yn[:n], yn[n:]


INTEGRATORS.register("etd4", ExponentialRK4)
