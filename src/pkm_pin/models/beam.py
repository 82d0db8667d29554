"""A compliant rear arm as a chain of rigid segments: Euler–Bernoulli stiffness of a tube, lumped
into spring-damper hinges.

The arm (length L, bending stiffness EI about the axis parallel to the motor axis, mass per length
μ = m_r / L) is cut into N segments of length h = L/N; segment k's flexibility is lumped into a
hinge at its middle, x_k = (k − ½) h, of rotational stiffness

    k_N = (EI / h) (4N² − 1) / (4N²)

so that the static deflection of the chain's tip under a tip load P equals the beam's,
δ = P L³ / (3 EI), for every N (with k = EI/h the chain would be 1/(4N²) too soft). Structural
damping with loss factor η is the viscous damper c = η k / ω₁ at each hinge, ω₁ the first bending
frequency of the clamped beam with the tip mass (the mode the arm vibrates in).

:func:`chain_frequency` and :func:`beam_frequency` give the first bending frequency of the chain
and of the continuous beam (clamped, tip mass M); :func:`segments_for` picks the smallest N whose
frequency is within a tolerance of the beam's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.optimize

from ..exceptions import ParameterError


@dataclass(frozen=True)
class TubeArm:
    """The arm's beam: a round tube of a material (all SI).

    Attributes:
        length: L [m]; mass: the arm's mass m_r [kg] (the paper's, fittings included).
        outer_diameter: D [m]; wall: t [m], 0 < t <= D/2 (D/2: a solid rod).
        youngs_modulus: E along the tube [Pa]; density [kg/m³] (for the tube's own mass).
        loss_factor: structural loss factor η [-].
    """

    length: float
    mass: float
    outer_diameter: float
    wall: float
    youngs_modulus: float
    density: float
    loss_factor: float

    def __post_init__(self):
        for key in ("length", "mass", "outer_diameter", "wall", "youngs_modulus", "density"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) \
                    or v <= 0:
                raise ParameterError(f"arm_compliance.{key}", v, "must be a finite number > 0")
        if self.wall > self.outer_diameter / 2:
            raise ParameterError("arm_compliance.wall", self.wall,
                                 f"must be <= half the outer diameter ({self.outer_diameter / 2} "
                                 "m): a tube's wall cannot be thicker than its radius")
        eta = self.loss_factor
        if isinstance(eta, bool) or not isinstance(eta, int | float) or not math.isfinite(eta) \
                or not 0 <= eta < 1:
            raise ParameterError("arm_compliance.loss_factor", eta, "must be in [0, 1)")

    @property
    def second_moment(self) -> float:
        """I = π (D⁴ − d⁴) / 64 [m⁴]."""
        D, d = self.outer_diameter, self.outer_diameter - 2 * self.wall
        return math.pi * (D**4 - d**4) / 64.0

    @property
    def EI(self) -> float:
        """Bending stiffness [N m²]."""
        return self.youngs_modulus * self.second_moment

    @property
    def tube_mass(self) -> float:
        """The bare tube's mass ρ A L [kg] (against the arm's mass: the rest is fittings)."""
        D, d = self.outer_diameter, self.outer_diameter - 2 * self.wall
        return self.density * math.pi * (D**2 - d**2) / 4.0 * self.length

    def tip_stiffness(self) -> float:
        """3 EI / L³ [N/m]: the cantilever's stiffness at its tip."""
        return 3.0 * self.EI / self.length**3


def _check_segments(n: int) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ParameterError("arm_compliance.segments", n, "must be an integer >= 1")
    return int(n)


def hinge_positions(arm: TubeArm, n: int) -> np.ndarray:
    """x_k = (k − ½) L/N [m] from the motor axis, k = 1..N."""
    n = _check_segments(n)
    return (np.arange(1, n + 1) - 0.5) * arm.length / n


def hinge_stiffness(arm: TubeArm, n: int) -> float:
    """k_N = (EI/h)(4N² − 1)/(4N²) [N m/rad] (module docstring)."""
    n = _check_segments(n)
    h = arm.length / n
    return arm.EI / h * (4.0 * n * n - 1.0) / (4.0 * n * n)


def chain_tip_deflection(arm: TubeArm, n: int, load: float) -> float:
    """Tip deflection of the hinge chain under a tip load [N]: Σ P (L − x_k)² / k_N [m]."""
    x = hinge_positions(arm, n)
    return float(np.sum(load * (arm.length - x) ** 2 / hinge_stiffness(arm, n)))


def beam_tip_deflection(arm: TubeArm, load: float) -> float:
    """Euler–Bernoulli: P L³ / (3 EI) [m]."""
    return load * arm.length**3 / (3.0 * arm.EI)


def chain_matrices(arm: TubeArm, n: int, tip_mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Mass and stiffness matrices of the chain's small bending motion in the hinge angles θ:
    w(x) = Σ θ_k (x − x_k)₊, T = ½ ∫ μ ẇ² dx + ½ M ẇ(L)², V = ½ k_N Σ θ_k²."""
    x = hinge_positions(arm, n)
    L, mu = arm.length, arm.mass / arm.length
    lo = np.maximum.outer(x, x)
    # ∫_{max(xi,xj)}^{L} (s − xi)(s − xj) ds, written out.
    a, b = x[:, None], x[None, :]
    integral = ((L**3 - lo**3) / 3.0 - (a + b) * (L**2 - lo**2) / 2.0 + a * b * (L - lo))
    M = mu * integral + tip_mass * np.outer(L - x, L - x)
    K = hinge_stiffness(arm, n) * np.eye(n)
    return M, K


def chain_frequency(arm: TubeArm, n: int, tip_mass: float) -> float:
    """First bending frequency of the chain, clamped, with a tip mass [Hz]."""
    M, K = chain_matrices(arm, n, tip_mass)
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    return float(np.sqrt(w2[0]) / (2.0 * np.pi))


def beam_frequency(arm: TubeArm, tip_mass: float) -> float:
    """First bending frequency of the clamped Euler–Bernoulli beam with a tip mass M [Hz]: the
    root β of 1 + cos β cosh β + r β (cos β sinh β − sin β cosh β) = 0, r = M/(μL), then
    ω = β² √(EI / (μ L⁴))."""
    mu = arm.mass / arm.length
    r = tip_mass / (mu * arm.length)

    def f(b):
        return 1 + np.cos(b) * np.cosh(b) + r * b * (np.cos(b) * np.sinh(b) - np.sin(b) * np.cosh(b))

    # The first root lies in (0, 1.8752] (1.8751 without tip mass, lower with it).
    beta = scipy.optimize.brentq(f, 1e-6, 1.8752)
    return float(beta**2 * np.sqrt(arm.EI / (mu * arm.length**4)) / (2.0 * np.pi))


def segments_for(arm: TubeArm, tip_mass: float, tol: float = 0.02, n_max: int = 64) -> int:
    """The smallest N whose chain frequency is within ``tol`` of the beam's (the tip deflection
    matches for every N by construction).

    Raises:
        ParameterError: no N up to ``n_max`` converges.
    """
    fb = beam_frequency(arm, tip_mass)
    for n in range(1, n_max + 1):
        if abs(chain_frequency(arm, n, tip_mass) - fb) <= tol * fb:
            return n
    raise ParameterError("arm_compliance.segments", n_max, f"no segment count up to {n_max} "
                         f"is within {tol:.0%} of the beam's first frequency {fb:.4g} Hz")


def hinge_damping(arm: TubeArm, n: int, tip_mass: float) -> float:
    """c = η k_N / ω₁ [N m s/rad], ω₁ the beam's first bending frequency with the tip mass."""
    return arm.loss_factor * hinge_stiffness(arm, n) / (2.0 * np.pi * beam_frequency(arm, tip_mass))
