"""Closed-form kinematics of a Delta-like PKM with n >= 3 legs (pure plate translation).

Conventions (base frame, SI): leg i has the radial unit vector u_i = (cos φ_i, sin φ_i, 0) and the
motor axis t_i = (-sin φ_i, cos φ_i, 0) through R u_i. The actuated angle q_i = 0 has the rear arm
horizontal and pointing outward; q_i > 0 rotates the arm downward. The elbow (centre of the rod
pair) is E_i = (R + L cos q_i) u_i - L sin q_i e_z; the plate centre X carries its attachment
centres at X + r u_i, and each leg closes with |X + r u_i - E_i| = l.

The loop equations φ_i(X, q) = |s_i|² - l² with s_i = X + r u_i - E_i(q_i) give, by
differentiation, A Ẋ = B q̇ with A = [s_i^T] (n x 3) and B = diag(s_i · E_i'(q_i)): the forward
Jacobian is J = A⁺ B (3 x n, Ẋ = J q̇) and the inverse Jacobian J⁻¹ = B⁻¹ A (n x 3). A singular A is
a parallel (type II) singularity, a zero B_ii a serial (type I) one of leg i.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from ..checks import as_real_array
from ..description.params import RobotParams, leg_frames
from ..exceptions import KinematicsError, SingularityError, UnreachableError

#: Loop-consistency tolerance of the FK of *measured* angles of a redundant robot [m]: encoder
#: quantisation (4.8e-5 rad on 0.24 m arms ~ 1e-5 m) makes 4 measured angles slightly
#: inconsistent; the least-squares plate position is then the estimate.
MEASURED_FK_TOL = 1e-4

#: Coordinates beyond this magnitude [m] are out of any robot's reach (and would overflow).
MAX_COORDINATE = 1e6

#: Smallest accepted ratio σ_min/σ_max of A (parallel singularity) and |B_ii|/(L l) (serial).
SINGULAR_TOL = 1e-6

#: Relative round-off allowed on the IK's reach condition |K| <= ρ: at the boundary itself the
#: leg is at its serial singularity (and reported as such), not out of reach by -l.
REACH_TOL = 1e-12


try:  # numpy's own SVD kernels, without np.linalg.svd's ~7 us of Python around a 4 x 3 matrix
    from numpy.linalg import _umath_linalg as _npla

    _SVD_FULL, _SVD_REDUCED, _SVD_VALUES = _npla.svd_f, _npla.svd_s, _npla.svd
except (ImportError, AttributeError):  # another numpy: np.linalg.svd below
    _SVD_FULL = _SVD_REDUCED = _SVD_VALUES = None


def left_singular_vectors(a: np.ndarray) -> np.ndarray:
    """U (m x m) of the SVD of a small float matrix, as ``np.linalg.svd(a)[0]`` gives it (the
    same LAPACK call, bit for bit); raises LinAlgError where that does."""
    if _SVD_FULL is not None:
        u = _SVD_FULL(a, signature="d->ddd")[0]
        if np.isfinite(u).all():
            return u
    return np.linalg.svd(a, full_matrices=True)[0]


def gram_ratio_bound(rows: list[tuple[float, float, float]]) -> float:
    """A lower bound of (sigma_min/sigma_max)² of the matrix with these rows (m x 3, Python
    floats), without an SVD: with G = AᵀA (eigenvalues l1 >= l2 >= l3 = sigma_i²),
    l3/l1 >= l1 l2 l3 / l1³ >= det G / (tr G)³. Its round-off (relative, ~eps l1³ / det G) is
    <= 1e-4 where the bound is compared with 2 SINGULAR_TOL² (the 2 covers it). 0 for
    non-finite rows (an SVD then decides)."""
    g11 = g12 = g13 = g22 = g23 = g33 = 0.0
    for s1, s2, s3 in rows:
        g11 += s1 * s1
        g12 += s1 * s2
        g13 += s1 * s3
        g22 += s2 * s2
        g23 += s2 * s3
        g33 += s3 * s3
    det = (g11 * (g22 * g33 - g23 * g23) - g12 * (g12 * g33 - g23 * g13)
           + g13 * (g12 * g23 - g22 * g13))
    tr = g11 + g22 + g33
    return det / tr**3 if tr > 0.0 else 0.0


def left_null_space(a: np.ndarray) -> np.ndarray:
    """Orthonormal basis N (m x (m - k)) of the left null space of a full-rank m x k float
    matrix (Nᵀa = 0): the last m - k columns of :func:`left_singular_vectors`.

    For m x k = 4 x 3 (the SPIDER4's J⁻¹, once a period) without the SVD: the cofactor vector
    c_i = (-1)^i det(a without row i), normalised (Laplace: cᵀ a_j = det[a_j a] = 0). It is the
    SVD's column to round-off; its sign, a convention either way, is the cofactor's, a smooth
    function of a (LAPACK's sign agreed with it at every pose tried: scenarios 1 and 2 and 20000
    random poses of the SPIDER4, docs/speed.md). Elsewhere (a zero or non-finite cofactor
    vector, other shapes): the SVD.
    """
    if a.shape == (4, 3):
        (a1, a2, a3), (b1, b2, b3), (c1, c2, c3), (d1, d2, d3) = a.tolist()
        # 2 x 2 minors of the pairs of rows, columns (2, 3), (1, 3), (1, 2)
        bc = (b2 * c3 - b3 * c2, b1 * c3 - b3 * c1, b1 * c2 - b2 * c1)
        cd = (c2 * d3 - c3 * d2, c1 * d3 - c3 * d1, c1 * d2 - c2 * d1)
        ab = (a2 * b3 - a3 * b2, a1 * b3 - a3 * b1, a1 * b2 - a2 * b1)
        n0 = b1 * cd[0] - b2 * cd[1] + b3 * cd[2]  # det(b, c, d)
        n1 = -(a1 * cd[0] - a2 * cd[1] + a3 * cd[2])  # -det(a, c, d)
        n2 = d1 * ab[0] - d2 * ab[1] + d3 * ab[2]  # det(a, b, d) = det(d, a, b)
        n3 = -(a1 * bc[0] - a2 * bc[1] + a3 * bc[2])  # -det(a, b, c)
        norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2 + n3 * n3)
        if norm > 0.0 and math.isfinite(norm):
            return np.array([[n0 / norm], [n1 / norm], [n2 / norm], [n3 / norm]])
    return left_singular_vectors(a)[:, a.shape[1]:]


def reduced_svd(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.linalg.svd(a, full_matrices=False)`` of a small float matrix, the same LAPACK call
    (bit for bit) without its Python around; raises LinAlgError where that does."""
    if _SVD_REDUCED is not None:
        u, sv, vt = _SVD_REDUCED(a, signature="d->ddd")
        if np.isfinite(sv).all():
            return u, sv, vt
    return np.linalg.svd(a, full_matrices=False)


def singular_values(a: np.ndarray) -> np.ndarray:
    """``np.linalg.svd(a, compute_uv=False)``, the same LAPACK call without its Python around."""
    if _SVD_VALUES is not None:
        sv = _SVD_VALUES(a, signature="d->d")
        if np.isfinite(sv).all():
            return sv
    return np.linalg.svd(a, compute_uv=False)


@dataclass(frozen=True)
class SingularityMeasures:
    """Distance to singularity, both dimensionless in [0, 1].

    Attributes:
        parallel: σ_min(A)/σ_max(A) of the loop Jacobian wrt X (0: type II singularity).
        serial: min_i |s_i · E_i'| / (L l) (0: a leg's arm and forearm are aligned, type I).
    """

    parallel: float
    serial: float


class DeltaKinematics:
    """Analytic IK, FK, Jacobian and J̇q̇ of a Delta-like robot with ``params.n_legs`` legs."""

    #: Degrees of freedom of the platform: three translations.
    dof = 3

    def __init__(self, params: RobotParams):
        self.params = params
        self.n = params.n_legs
        frames = [leg_frames(params, i) for i in range(self.n)]
        self.u = np.array([f[0] for f in frames])  # (n, 3)
        self.t = np.array([f[1] for f in frames])  # (n, 3)
        self.ez = np.array([0.0, 0.0, 1.0])
        self.R = params.base_radius
        self.r = params.plate_radius
        self.L = params.arm_length
        self.l = params.forearm_length
        # The legs' unit vectors and e_z as Python floats, for the once-a-period paths (fk,
        # inverse_jacobian) written on floats: numpy costs ~1 us an operation on 3-vectors.
        self._u_f = [tuple(row) for row in self.u.tolist()]
        self._ez_f = tuple(self.ez.tolist())

    # -- leg geometry -------------------------------------------------------------------------
    def elbows(self, q: np.ndarray) -> np.ndarray:
        """Elbow centres E_i(q_i) [m], shape (n, 3)."""
        q = np.asarray(q, dtype=float)
        c, s = np.cos(q)[:, None], np.sin(q)[:, None]
        return (self.R + self.L * c) * self.u - self.L * s * self.ez

    def elbow_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dE_i/dq_i and d²E_i/dq_i² [m/rad, m/rad²], each (n, 3)."""
        q = np.asarray(q, dtype=float)
        c, s = np.cos(q)[:, None], np.sin(q)[:, None]
        d1 = -self.L * s * self.u - self.L * c * self.ez
        d2 = -self.L * c * self.u + self.L * s * self.ez
        return d1, d2

    def arm_axes(self, q: np.ndarray) -> np.ndarray:
        """Rotation of each arm frame in the base frame (x along the arm, y the motor axis), (n,3,3)."""
        q = np.asarray(q, dtype=float)
        c, s = np.cos(q)[:, None], np.sin(q)[:, None]
        x = c * self.u - s * self.ez
        z = s * self.u + c * self.ez
        return np.stack([x, self.t, z], axis=2)

    def _check_q(self, q: np.ndarray) -> np.ndarray:
        real = as_real_array(q)  # a float64 array as is; None: str, bool, complex, None
        if real is None:
            raise KinematicsError(f"q = {q!r}: needs {self.n} finite joint angles [rad] (real "
                                  "numbers)")
        q = real.reshape(-1)
        # The sum is finite only if every element is (the element test when it overflows).
        if q.shape != (self.n,) or (not math.isfinite(q.sum()) and not np.all(np.isfinite(q))):
            raise KinematicsError(f"q = {q!r}: needs {self.n} finite joint angles [rad]")
        return q

    def _check_X(self, X: np.ndarray) -> np.ndarray:
        real = as_real_array(X)
        if real is None:
            raise KinematicsError(f"X = {X!r}: needs 3 finite coordinates [m] (real numbers)")
        X = real.reshape(-1)
        if X.shape != (3,) or not np.all(np.isfinite(X)):
            raise KinematicsError(f"X = {X!r}: needs 3 finite coordinates [m]")
        if np.max(np.abs(X)) > MAX_COORDINATE:
            # Far beyond any reach; squaring it would overflow.
            raise KinematicsError(f"X = {X.tolist()} m is unreachable: beyond {MAX_COORDINATE:g} m")
        return X

    def _elbows_f(self, q: list[float]) -> tuple[tuple, ...]:
        """Per leg, on Python floats: the elbow E_i, cos q_i and sin q_i — the element
        operations of :meth:`elbows` (``(R + L cos q) u - (L sin q) e_z``) in the same order, so
        the same numbers (math.cos/sin: the libm numpy's float64 cos/sin call on this build;
        tests/test_speed.py checks the results bit for bit)."""
        key = struct.pack(f"{len(q)}d", *q)  # the exact values (a closed loop period asks
        last = self.__dict__.get("_elbows_last")  # twice at the same q: fk, then J⁻¹)
        if last is not None and last[0] == key:
            return last[1]
        R, L = self.R, self.L
        e1, e2, e3 = self._ez_f
        out = []
        for qi, (u1, u2, u3) in zip(q, self._u_f, strict=True):
            c, s = math.cos(qi), math.sin(qi)
            a, b = R + L * c, L * s
            out.append(((a * u1 - b * e1, a * u2 - b * e2, a * u3 - b * e3), c, s))
        out = tuple(out)  # shared by the callers: immutable
        self._elbows_last = (key, out)
        return out

    # -- inverse kinematics -------------------------------------------------------------------
    def ik(self, X: np.ndarray) -> np.ndarray:
        """Joint angles q [rad] that put the plate centre at X [m] (elbows-out branch).

        Raises:
            UnreachableError: a leg cannot reach (names the leg and the missing distance).
            SingularityError: a leg is at its serial singularity (arm and forearm aligned).
        """
        X = self._check_X(X)
        q = np.zeros(self.n)
        unreachable = None  # legs are reported in order: a serial singularity of an earlier leg
        for i in range(self.n):  # comes before the reach failure of a later one
            D = X + self.r * self.u[i] - self.R * self.u[i]
            a, b, c = D @ self.u[i], D @ self.t[i], D @ self.ez
            A, B = -2.0 * self.L * a, 2.0 * self.L * c
            K = self.l**2 - self.L**2 - a * a - b * b - c * c
            rho = np.hypot(A, B)
            # |K| = rho is the reach boundary (arm and forearm aligned: a serial singularity,
            # reported below); only beyond it by more than round-off is the point unreachable.
            if rho == 0.0 or abs(K) > rho * (1.0 + REACH_TOL):
                rp = np.hypot(a, c)
                dmax, dmin = np.hypot(rp + self.L, b), np.hypot(rp - self.L, b)
                if self.l > dmax:
                    unreachable = UnreachableError(i, self.l - dmax, X, f"attachment {dmax:.6f} "
                                                   f"m from the farthest elbow point, forearm "
                                                   f"{self.l} m")
                else:
                    unreachable = UnreachableError(i, dmin - self.l, X, f"attachment {dmin:.6f} "
                                                   f"m from the nearest elbow point, forearm "
                                                   f"{self.l} m")
                break
            q[i] = np.arctan2(B, A) + np.arccos(np.clip(K / rho, -1.0, 1.0))
            q[i] = (q[i] + np.pi) % (2.0 * np.pi) - np.pi
        solved = self.n if unreachable is None else unreachable.leg
        dE, _ = self.elbow_derivatives(q)
        s = X + self.r * self.u - self.elbows(q)
        serial = np.abs(np.einsum("ij,ij->i", s, dE))[:solved] / (self.L * self.l)
        if np.any(serial < SINGULAR_TOL):
            i = int(np.argmax(serial < SINGULAR_TOL))
            raise SingularityError(f"inverse kinematics of leg {i} (serial: arm and forearm "
                                   "aligned)", serial[i], SINGULAR_TOL, f"X = {X.tolist()} m")
        if unreachable is not None:
            raise self._units_hint(unreachable)
        return q

    def _units_hint(self, err: UnreachableError) -> UnreachableError:
        """``err`` with a hint when X looks like millimetres: ~1000 times beyond the robot's
        size (base radius + arm + forearm), and X / 1000 within it."""
        size = self.R + self.L + self.l
        dist = float(np.linalg.norm(err.X))
        if not (dist > 100.0 * size and dist * 1e-3 <= 2.0 * size):
            return err
        mm = [round(float(x) * 1e-3, 9) for x in err.X]
        return UnreachableError(err.leg, err.excess, err.X, err.detail,
                                f"X is in metres: {dist:.4g} m from the base, for a reach of "
                                f"about {size:.3g} m; if it was given in mm, pass X / 1000 = "
                                f"{mm} m")

    # -- forward kinematics -------------------------------------------------------------------
    def fk(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """Plate centre X [m] for joint angles q [rad] (the solution below the base, z < centres).

        Three legs give the closed-form intersection of three spheres; with more legs, the
        first three give the guess and Gauss-Newton over all legs refines it.

        Raises:
            KinematicsError: no assembly exists (spheres do not meet) or, with n > 3, the joint
                angles are inconsistent (loop residual > ``tol`` [m]; use
                :data:`MEASURED_FK_TOL` for encoder readings).
            SingularityError: the three sphere centres are collinear.
        """
        q = self._check_q(q)
        # The last result, for the very same angles and tolerance (a closed loop with CT-ST-SMC
        # asks twice a period: the controller's model, then the measured pose).
        key = (q.tobytes(), tol)
        last = self.__dict__.get("_fk_last")
        if last is not None and last[0] == key:
            return last[1].copy()
        X = self._fk(q, tol)
        self._fk_last = (key, X.copy())
        return X

    def _fk(self, q: np.ndarray, tol: float) -> np.ndarray:
        """:meth:`fk` of checked angles q (no memo)."""
        # The virtual sphere centres E_i - r u_i and the closed form on Python floats (numpy
        # costs ~1 us per operation on 3-vectors): the element operations of elbows(q) - r u.
        r = self.r
        centres = [(E1 - r * u1, E2 - r * u2, E3 - r * u3) for ((E1, E2, E3), _, _), (u1, u2, u3)
                   in zip(self._elbows_f(q.tolist()), self._u_f, strict=True)]
        (a1, a2, a3), (b1, b2, b3), (c1, c2, c3) = centres[:3]
        e1, e2, e3 = b1 - a1, b2 - a2, b3 - a3
        d = math.sqrt(e1 * e1 + e2 * e2 + e3 * e3)
        e1, e2, e3 = e1 / d, e2 / d, e3 / d
        w1, w2, w3 = c1 - a1, c2 - a2, c3 - a3
        i_ = e1 * w1 + e2 * w2 + e3 * w3
        f1, f2, f3 = w1 - i_ * e1, w2 - i_ * e2, w3 - i_ * e3
        j_ = math.sqrt(f1 * f1 + f2 * f2 + f3 * f3)
        if j_ < SINGULAR_TOL * self.L:
            raise SingularityError("forward kinematics (collinear elbows)", j_ / self.L,
                                   SINGULAR_TOL, f"q = {q.tolist()} rad")
        f1, f2, f3 = f1 / j_, f2 / j_, f3 / j_
        g1, g2, g3 = e2 * f3 - e3 * f2, e3 * f1 - e1 * f3, e1 * f2 - e2 * f1  # ex × ey
        x = d / 2.0
        y = (i_**2 + j_**2 - 2.0 * i_ * x) / (2.0 * j_)
        z2 = self.l**2 - x * x - y * y
        if z2 < 0.0:
            raise KinematicsError(f"q = {q.tolist()} rad: no assembly (forearm spheres do not "
                                  f"meet, short by {np.sqrt(-z2) * 1e3:.3f} mm)")
        z = math.sqrt(z2)
        o1, o2, o3 = a1 + x * e1 + y * f1, a2 + x * e2 + y * f2, a3 + x * e3 + y * f3
        if z * g3 <= 0.0:  # the candidate of lower z, o ± z ez (the + one on a tie)
            X = np.array([o1 + z * g1, o2 + z * g2, o3 + z * g3])
        else:
            X = np.array([o1 - z * g1, o2 - z * g2, o3 - z * g3])
        if self.n > 3:
            # Gauss-Newton on the n sphere equations (normal equations of the n x 3 system), on
            # Python floats as above.
            x1, x2, x3 = X.tolist()
            l2 = self.l**2
            for _ in range(20):
                n11 = n12 = n13 = n22 = n23 = n33 = g1 = g2 = g3 = 0.0
                for c1, c2, c3 in centres:
                    s1, s2, s3 = x1 - c1, x2 - c2, x3 - c3
                    r = s1 * s1 + s2 * s2 + s3 * s3 - l2
                    n11 += s1 * s1
                    n12 += s1 * s2
                    n13 += s1 * s3
                    n22 += s2 * s2
                    n23 += s2 * s3
                    n33 += s3 * s3
                    g1 += s1 * r
                    g2 += s2 * r
                    g3 += s3 * r
                k1, k2, k3 = n22 * n33 - n23 * n23, n23 * n13 - n12 * n33, n12 * n23 - n22 * n13
                det = n11 * k1 + n12 * k2 + n13 * k3
                g1, g2, g3 = -0.5 * g1 / det, -0.5 * g2 / det, -0.5 * g3 / det
                d1 = k1 * g1 + k2 * g2 + k3 * g3  # the symmetric adjugate times g
                d2 = k2 * g1 + (n11 * n33 - n13 * n13) * g2 + (n13 * n12 - n11 * n23) * g3
                d3 = k3 * g1 + (n13 * n12 - n11 * n23) * g2 + (n11 * n22 - n12 * n12) * g3
                x1, x2, x3 = x1 + d1, x2 + d2, x3 + d3
                if d1 * d1 + d2 * d2 + d3 * d3 < 1e-26:  # below 1e-13 m: closed-form round-off
                    break
            X = np.array([x1, x2, x3])
            err = max(abs(math.sqrt((x1 - c1)**2 + (x2 - c2)**2 + (x3 - c3)**2) - self.l)
                      for c1, c2, c3 in centres)  # |X + r u - E_i| - l
            if not err <= tol:
                raise KinematicsError(f"q = {q.tolist()} rad is inconsistent for {self.n} legs: "
                                      f"loop error {err:.3e} m")
        return X

    # -- first and second order -----------------------------------------------------------------
    def _AB(self, q: np.ndarray, X: np.ndarray):
        """s = X + r u - E, B = s·E', E' and E'' at checked q and X (arrays), from the one code
        of :meth:`_AB_f`."""
        rows, B, d1, d2 = self._AB_f(q, self._float_X(X))
        return np.array(rows), np.array(B), np.array(d1), np.array(d2)

    def _float_X(self, X) -> np.ndarray:
        """A float64 X of shape (3,) as is (the loops' calls); any other X (a list, a row,
        ints) through :meth:`_check_X`: one float code for every caller."""
        if type(X) is np.ndarray and X.shape == (3,) and X.dtype == np.float64:
            return X
        return self._check_X(X)

    def _AB_f(self, q: np.ndarray, X: np.ndarray) -> tuple[list, list, list, list]:
        """:meth:`_AB` on Python floats (rows as tuples), the one code of s, B, E', E'' for one
        sample: the element operations of the batched array forms (:meth:`_context_many`) in
        their order, so the same numbers (to the bit with numpy 2.4 here: s·E' summed as einsum
        sums 3 terms, (1st + 3rd) + 2nd; tests/test_speed.py, tests/test_twins.py)."""
        x1, x2, x3 = X.tolist()
        r, L, mL = self.r, self.L, -self.L
        e1, e2, e3 = self._ez_f
        rows, B, d1s, d2s = [], [], [], []
        for ((E1, E2, E3), c, sn), (u1, u2, u3) in zip(self._elbows_f(q.tolist()), self._u_f,
                                                       strict=True):
            s1, s2, s3 = x1 + r * u1 - E1, x2 + r * u2 - E2, x3 + r * u3 - E3
            # E' = -(L sin q) u - (L cos q) e_z, E'' = -(L cos q) u + (L sin q) e_z
            a, b = mL * sn, L * c
            d1 = (a * u1 - b * e1, a * u2 - b * e2, a * u3 - b * e3)
            a2, b2 = mL * c, L * sn
            d2s.append((a2 * u1 + b2 * e1, a2 * u2 + b2 * e2, a2 * u3 + b2 * e3))
            rows.append((s1, s2, s3))
            d1s.append(d1)
            B.append(s1 * d1[0] + s3 * d1[2] + s2 * d1[1])
        return rows, B, d1s, d2s

    def singularity_measures(self, q: np.ndarray, X: np.ndarray | None = None
                             ) -> SingularityMeasures:
        """Dimensionless distances to the parallel and serial singularities at q (and X)."""
        q = self._check_q(q)
        X = self.fk(q) if X is None else X
        s, B, _, _ = self._AB(q, X)
        sv = np.linalg.svd(s, compute_uv=False)
        return SingularityMeasures(parallel=float(sv[-1] / sv[0]),
                                   serial=float(np.min(np.abs(B)) / (self.L * self.l)))

    def _context(self, q: np.ndarray, X: np.ndarray | None, pinv: bool = True):
        """s, B, dE, d²E and A⁺ (None unless ``pinv``) at (q, X), with the singularity checks
        (one SVD of A; its singular values alone without ``pinv``)."""
        q = self._check_q(q)
        X = self.fk(q) if X is None else X
        s, B, d1, d2 = self._AB(q, X)
        if pinv:
            U, sv, Vt = reduced_svd(s)
        else:
            sv = singular_values(s)
        if sv[-1] / sv[0] < SINGULAR_TOL:
            raise SingularityError("Jacobian (parallel singularity)", sv[-1] / sv[0],
                                   SINGULAR_TOL, f"q = {q.tolist()} rad")
        serial = np.min(np.abs(B)) / (self.L * self.l)
        if serial < SINGULAR_TOL:
            raise SingularityError("Jacobian (serial singularity)", serial, SINGULAR_TOL,
                                   f"q = {q.tolist()} rad")
        Ainv = (Vt.T / sv) @ U.T if pinv else None
        return q, X, s, B, d1, d2, Ainv

    def jacobian(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """J (3 x n) with Ẋ = J q̇ [m/rad] (for n > 3, valid on consistent q̇).

        Raises:
            SingularityError: at a parallel or serial singularity.
        """
        _, _, _, B, _, _, Ainv = self._context(q, X)
        return Ainv * B[None, :]

    def inverse_jacobian(self, q: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """J⁻¹ (n x 3) with q̇ = J⁻¹ Ẋ [rad/m], defined for any n.

        Raises:
            SingularityError: at a parallel or serial singularity (as :meth:`jacobian`).
        """
        q = self._check_q(q)
        if X is None:
            X = self.fk(q)
        elif type(X) is not np.ndarray or X.shape != (3,) or X.dtype != np.float64:
            X = self._check_X(X)  # (_float_X inline: this runs once a SPIDER4 period)
        # Once a period in the SPIDER4's closed loop: on Python floats (s = X + r u - E,
        # E' = -(L sin q) u - (L cos q) e_z, B = s·E'), every X on this one code.
        rows, B, _, _ = self._AB_f(q, X)
        L = self.L
        # The parallel-singularity test needs sigma_min/sigma_max of A = [s_i] (an SVD) only
        # where it could be below SINGULAR_TOL (see gram_ratio_bound).
        if not gram_ratio_bound(rows) > 2.0 * SINGULAR_TOL**2:
            sv = singular_values(np.array(rows))
            if sv[-1] / sv[0] < SINGULAR_TOL:
                raise SingularityError("Jacobian (parallel singularity)", sv[-1] / sv[0],
                                       SINGULAR_TOL, f"q = {q.tolist()} rad")
        serial = min(abs(b) for b in B) / (L * self.l)
        if serial < SINGULAR_TOL:
            raise SingularityError("Jacobian (serial singularity)", serial, SINGULAR_TOL,
                                   f"q = {q.tolist()} rad")
        return np.array([(s1 / b, s2 / b, s3 / b) for (s1, s2, s3), b in zip(rows, B,
                                                                               strict=True)])

    def jacobian_and_jdot(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None
                          ) -> tuple[np.ndarray, np.ndarray]:
        """(J, dJ/dt) at q along q̇ [rad/s], from one factorisation."""
        _, _, s, B, d1, d2, Ainv = self._context(q, X)
        qd = self._check_qd(qd)
        J = Ainv * B[None, :]
        Xd = J @ qd
        # ṡ_i = Ẋ - E_i' q̇_i and Ḃ = ṡ·E' + (s·E'') q̇ on Python floats (a few joints).
        y1, y2, y3 = Xd.tolist()
        sdot, Bdot = [], []
        for (s1, s2, s3), (a1, a2, a3), (b1, b2, b3), w in zip(
                s.tolist(), d1.tolist(), d2.tolist(), qd.tolist(), strict=True):
            t1, t2, t3 = y1 - a1 * w, y2 - a2 * w, y3 - a3 * w
            sdot.append((t1, t2, t3))
            Bdot.append(t1 * a1 + t3 * a3 + t2 * a2 + (s1 * b1 + s3 * b3 + s2 * b2) * w)
        sdot, Bdot = np.array(sdot), np.array(Bdot)
        return J, Ainv @ (np.diag(Bdot) - sdot @ J)

    def _check_qd(self, qd) -> np.ndarray:
        """A joint velocity [rad/s]: a float64 (n,) array as is, else n real numbers (any
        nesting, as :meth:`_check_q`) or a KinematicsError naming it."""
        if type(qd) is np.ndarray and qd.shape == (self.n,) and qd.dtype == np.float64:
            return qd
        real = as_real_array(qd)
        if real is None or real.size != self.n:
            raise KinematicsError(f"qd = {qd!r}: needs {self.n} joint velocities [rad/s] (real "
                                  "numbers)")
        return real.reshape(-1)

    def jdot(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """dJ/dt (3 x n) along the joint velocity qd [rad/s]."""
        return self.jacobian_and_jdot(q, qd, X)[1]

    def jdot_qdot(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray | None = None) -> np.ndarray:
        """J̇ q̇ [m/s²]: the Cartesian acceleration at zero joint acceleration (a (3,) vector
        for every q̇ :meth:`jdot` accepts: q̇ checked once, by :meth:`_check_qd`)."""
        qd = self._check_qd(qd)
        return self.jdot(q, qd, X) @ qd

    def joint_motion(self, X: np.ndarray, Xd: np.ndarray, Xdd: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q, q̇ = J⁻¹Ẋ, q̈ = J⁻¹(Ẍ - J̇q̇) for a Cartesian motion (X [m], Ẋ [m/s], Ẍ [m/s²])."""
        q = self.ik(X)
        _, _, s, B, d1, d2, _ = self._context(q, X, pinv=False)
        Xd = np.asarray(Xd, dtype=float)
        qd = (s @ Xd) / B
        # Differentiate A Ẋ = B q̇: A Ẍ + Ȧ Ẋ = B q̈ + Ḃ q̇, the rows of Ȧ being ṡ_i = Ẋ - E_i' q̇_i.
        sdot = Xd[None, :] - d1 * qd[:, None]
        Bdot = np.einsum("ij,ij->i", sdot, d1) + np.einsum("ij,ij->i", s, d2) * qd
        qdd = (s @ np.asarray(Xdd, dtype=float) + np.einsum("ij,j->i", sdot, Xd) - Bdot * qd) / B
        return q, qd, qdd

    # -- tree assembly --------------------------------------------------------------------------
    def rod_angles(self, q: np.ndarray, X: np.ndarray) -> np.ndarray:
        """Universal-joint angles (θ1 about the motor-axis direction, θ2 about the cross axis) of
        each leg's rods, shape (n, 2) [rad]; both rods of a parallelogram share them."""
        s = X + self.r * self.u - self.elbows(q)
        d = s / np.linalg.norm(s, axis=1)[:, None]
        Rarm = self.arm_axes(q)
        dl = np.einsum("nji,nj->ni", Rarm, d)  # rod direction in each arm frame
        th2 = np.arcsin(np.clip(dl[:, 1], -1.0, 1.0))
        th1 = np.arctan2(-dl[:, 0], -dl[:, 2])
        return np.stack([th1, th2], axis=1)

    # -- batched (N samples at once) ------------------------------------------------------------
    # The reference of a run has 10^4-10^5 samples: one call per sample costs ~160 us of Python
    # overhead, the batched forms below a few us per sample. Each validates all samples and, on a
    # failure, re-runs the scalar method on the first failing sample so that the error (and its
    # message) is exactly the scalar one.

    def ik_many(self, X: np.ndarray) -> np.ndarray:
        """:meth:`ik` of each row of X (N, 3) [m]: q (N, n) [rad]."""
        X = np.asarray(X, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(X)) or np.max(np.abs(X), initial=0.0) > MAX_COORDINATE:
            bad = int(np.argmax(~np.all(np.isfinite(X), axis=1)
                                | (np.max(np.abs(np.nan_to_num(X)), axis=1) > MAX_COORDINATE)))
            self.ik(X[bad])
        D = X[:, None, :] + (self.r - self.R) * self.u[None]  # (N, n, 3)
        a = np.einsum("kij,ij->ki", D, self.u)
        b = np.einsum("kij,ij->ki", D, self.t)
        c = D[..., 2]
        A, B = -2.0 * self.L * a, 2.0 * self.L * c
        K = self.l**2 - self.L**2 - a * a - b * b - c * c
        rho = np.hypot(A, B)
        ok = (rho > 0.0) & (np.abs(K) <= rho * (1.0 + REACH_TOL))
        with np.errstate(invalid="ignore", divide="ignore"):
            q = np.arctan2(B, A) + np.arccos(np.clip(K / rho, -1.0, 1.0))
        q = (q + np.pi) % (2.0 * np.pi) - np.pi
        dE, _ = self.elbow_derivatives_many(q)
        s = X[:, None, :] + self.r * self.u[None] - self.elbows_many(q)
        serial = np.abs(np.einsum("kij,kij->ki", s, dE)) / (self.L * self.l)
        bad = ~np.all(ok, axis=1) | np.any(~(serial >= SINGULAR_TOL), axis=1)
        if np.any(bad):
            self.ik(X[int(np.argmax(bad))])  # raises the scalar error
        return q

    def elbows_many(self, q: np.ndarray) -> np.ndarray:
        """:meth:`elbows` of each row of q (N, n): (N, n, 3) [m]."""
        c, s = np.cos(q)[..., None], np.sin(q)[..., None]
        return (self.R + self.L * c) * self.u[None] - self.L * s * self.ez

    def elbow_derivatives_many(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`elbow_derivatives` of each row of q (N, n): two (N, n, 3) arrays."""
        c, s = np.cos(q)[..., None], np.sin(q)[..., None]
        u = self.u[None]
        return -self.L * s * u - self.L * c * self.ez, -self.L * c * u + self.L * s * self.ez

    def _context_many(self, q: np.ndarray, X: np.ndarray):
        """Batched :meth:`_context`: s, B, dE, d²E, A⁺ and σ_min/σ_max, with its checks."""
        s = X[:, None, :] + self.r * self.u[None] - self.elbows_many(q)
        d1, d2 = self.elbow_derivatives_many(q)
        B = np.einsum("kij,kij->ki", s, d1)
        U, sv, Vt = np.linalg.svd(s, full_matrices=False)
        parallel = sv[:, -1] / sv[:, 0]
        serial = np.min(np.abs(B), axis=1) / (self.L * self.l)
        bad = ~(parallel >= SINGULAR_TOL) | ~(serial >= SINGULAR_TOL)
        if np.any(bad):
            k = int(np.argmax(bad))
            self._context(q[k], X[k])  # raises the scalar error
        Ainv = np.einsum("kji,kj,klj->kil", Vt, 1.0 / sv, U)
        return s, B, d1, d2, Ainv, parallel, serial

    def fk_many(self, q: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """:meth:`fk` of each row of q (N, n) [rad]: X (N, 3) [m] (same closed form and
        Gauss-Newton refinement, all samples at once)."""
        q = np.asarray(q, dtype=float).reshape(-1, self.n)
        if not np.all(np.isfinite(q)):
            self.fk(q[int(np.argmax(~np.all(np.isfinite(q), axis=1)))])
        C = self.elbows_many(q) - self.r * self.u[None]
        p1, p2, p3 = C[:, 0], C[:, 1], C[:, 2]
        ex = p2 - p1
        d = np.linalg.norm(ex, axis=1)
        ex = ex / d[:, None]
        i_ = np.einsum("ki,ki->k", ex, p3 - p1)
        ey = p3 - p1 - i_[:, None] * ex
        j_ = np.linalg.norm(ey, axis=1)
        x = d / 2.0
        with np.errstate(invalid="ignore", divide="ignore"):
            ey = ey / j_[:, None]
            y = (i_**2 + j_**2 - 2.0 * i_ * x) / (2.0 * j_)
        ez = np.cross(ex, ey)
        z2 = self.l**2 - x * x - y * y
        bad = ~(j_ >= SINGULAR_TOL * self.L) | ~(z2 >= 0.0)
        if np.any(bad):
            self.fk(q[int(np.argmax(bad))], tol)  # raises the scalar error
        z = np.sqrt(z2)
        base = p1 + x[:, None] * ex + y[:, None] * ey
        c1, c2 = base + z[:, None] * ez, base - z[:, None] * ez
        X = np.where((c1[:, 2] <= c2[:, 2])[:, None], c1, c2)
        if self.n > 3:
            active = np.ones(len(q), dtype=bool)
            for _ in range(20):
                s = X[:, None, :] - C
                res = np.einsum("kij,kij->ki", s, s) - self.l**2
                N = np.einsum("kij,kil->kjl", s, s)
                step = np.linalg.solve(N, -0.5 * np.einsum("kij,ki->kj", s, res)[..., None])[..., 0]
                step[~active] = 0.0
                X = X + step
                active &= np.einsum("ki,ki->k", step, step) >= 1e-26
                if not np.any(active):
                    break
            s = X[:, None, :] + self.r * self.u[None] - self.elbows_many(q)
            err = np.max(np.abs(np.linalg.norm(s, axis=2) - self.l), axis=1)
            if np.any(~(err <= tol)):
                self.fk(q[int(np.argmax(~(err <= tol)))], tol)
        return X

    def joint_motion_many(self, X: np.ndarray, Xd: np.ndarray, Xdd: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`joint_motion` of each row of X, Ẋ, Ẍ (N, 3): q, q̇, q̈ (N, n)."""
        X, Xd, Xdd = (np.asarray(a, dtype=float).reshape(-1, 3) for a in (X, Xd, Xdd))
        q = self.ik_many(X)
        s, B, d1, d2, _, _, _ = self._context_many(q, X)
        qd = np.einsum("kij,kj->ki", s, Xd) / B
        sdot = Xd[:, None, :] - d1 * qd[..., None]
        Bdot = np.einsum("kij,kij->ki", sdot, d1) + np.einsum("kij,kij->ki", s, d2) * qd
        qdd = (np.einsum("kij,kj->ki", s, Xdd) + np.einsum("kij,kj->ki", sdot, Xd)
               - Bdot * qd) / B
        return q, qd, qdd

    def jacobian_and_jdot_many(self, q: np.ndarray, qd: np.ndarray, X: np.ndarray
                               ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`jacobian_and_jdot` of each sample: J and J̇, each (N, 3, n)."""
        s, B, d1, d2, Ainv, _, _ = self._context_many(q, X)
        J = Ainv * B[:, None, :]
        Xd = np.einsum("kij,kj->ki", J, qd)
        sdot = Xd[:, None, :] - d1 * qd[..., None]
        Bdot = np.einsum("kij,kij->ki", sdot, d1) + np.einsum("kij,kij->ki", s, d2) * qd
        inner = -np.einsum("kij,kjl->kil", sdot, J)
        idx = np.arange(self.n)
        inner[:, idx, idx] += Bdot
        return J, np.einsum("kij,kjl->kil", Ainv, inner)

    def singularity_measures_many(self, q: np.ndarray, X: np.ndarray
                                  ) -> tuple[np.ndarray, np.ndarray]:
        """(parallel, serial) measures of :meth:`singularity_measures` per sample, each (N,)."""
        s = X[:, None, :] + self.r * self.u[None] - self.elbows_many(q)
        d1, _ = self.elbow_derivatives_many(q)
        B = np.einsum("kij,kij->ki", s, d1)
        sv = np.linalg.svd(s, compute_uv=False)
        return sv[:, -1] / sv[:, 0], np.min(np.abs(B), axis=1) / (self.L * self.l)
