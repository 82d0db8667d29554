"""The workspace check: every programmed segment reachable by the robot, vectorised over all
samples (one ``ik`` call only to word the error)."""

from __future__ import annotations

import numpy as np

from ...exceptions import KinematicsError
from ...models.kinematics import SINGULAR_TOL, DeltaKinematics
from .program import Block, _Program

#: Blocks sampled at once by the vectorised workspace check (bounds its memory: ~10 MB).
_CHECK_BATCH = 4000


def _reach_failures(kin: DeltaKinematics, X: np.ndarray) -> np.ndarray:
    """Points (M, 3) where :meth:`DeltaKinematics.ik` may fail, vectorised over points, one leg
    at a time. Leg i closes where A cos q + B sin q = K; it is reachable iff ρ² - K² > 0 (ρ =
    hypot(A, B)), and its serial measure is |s·E'|/(L l) = sqrt(ρ² - K²)/(2 L l) (checked
    against ``ik`` to 1e-14). Points below twice the singularity tolerance are flagged (the
    cancellation error of ρ² - K² is ~1e-16 K², far below), then confirmed one by one."""
    lim = (2.0 * SINGULAR_TOL * 2.0 * kin.L * kin.l) ** 2
    with np.errstate(all="ignore"):
        bad = ~np.all(np.isfinite(X), axis=1)
        z = X[:, 2]
        for i in range(kin.n):
            a = X @ kin.u[i] + (kin.r - kin.R)
            b = X @ kin.t[i]
            K = kin.l**2 - kin.L**2 - a * a - b * b - z * z
            disc = 4.0 * kin.L**2 * (a * a + z * z) - K * K
            bad |= ~(disc >= lim)
    return bad


def _samples(prog: _Program, ks: np.ndarray, n: int) -> np.ndarray:
    """Points (len(ks), n, 3) at np.linspace(0, length, n) along blocks ks."""
    s = np.linspace(0.0, prog.length[ks], n, axis=1)  # (m, n)
    a, b = prog.ab[ks, 0], prog.ab[ks, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (b - a) / prog.length[ks][:, None]
    X = a[:, None, :] + s[:, :, None] * u[:, None, :]
    for j, k in enumerate(ks.tolist()):
        seg = prog.special.get(k)
        if seg is not None:
            X[j] = seg.eval_many(s[j])[0]
    return X


def _check(prog: _Program, robot, n: int = 32) -> None:
    kin = robot.kin
    vectorised = isinstance(kin, DeltaKinematics)
    for lo in range(0, prog.n, _CHECK_BATCH):
        ks = np.arange(lo, min(lo + _CHECK_BATCH, prog.n))
        X = _samples(prog, ks, n).reshape(-1, 3)
        cand = np.flatnonzero(_reach_failures(kin, X)) if vectorised else range(len(X))
        for p in cand:
            x = X[p]
            where = f"({x[0] * 1e3:.1f}, {x[1] * 1e3:.1f}, {x[2] * 1e3:.1f}) mm"
            try:
                q = kin.ik(x)
            except KinematicsError as exc:
                raise prog.error(int(ks[p // n]), f"target outside the workspace at {where}: "
                                 f"{exc}") from exc
            if not np.all(np.isfinite(q)):  # ik of far-out points can overflow to NaN
                raise prog.error(int(ks[p // n]), f"target outside the workspace at {where}: "
                                 "no finite joint angles")


def check_workspace(blocks: list[Block], robot, file: str, text: str, n: int = 32) -> None:
    """Every programmed segment reachable by ``robot`` (``n`` points per block); the error
    names the line and the column of its first coordinate."""
    _check(_Program.from_blocks(blocks, file, text), robot, n)
