"""Workspace analysis: over a grid of plate positions, reachability, the condition number of
A = ∂q/∂X (the inverse Jacobian, n x 3) and the distance to the parallel singularity; the
largest axis-aligned box where cond(A) stays below a bound, and where a G-code program fits in
it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import KinematicsError, ParameterError
from ..io import atomic_write_text
from ..robot import Robot

#: Default bound on cond(A) of the "good" box: the joint speeds needed for a Cartesian speed
#: differ by at most this factor between directions (the median over the Delta's and the
#: SPIDER4's reachable grids is ~1.9; at 2.5 the Delta's box holds its pick plane).
DEFAULT_COND_BOUND = 2.5


@dataclass
class WorkspaceReport:
    """A grid of the workspace and what the kinematics say at each point.

    Attributes:
        robot: robot name.
        axes: the grid's x, y, z coordinates [m].
        reachable: (nx, ny, nz) booleans.
        cond: cond(A) (nx, ny, nz), inf where unreachable or singular.
        parallel: σ_min/σ_max of the loop Jacobian (nx, ny, nz), 0 where unreachable.
        bound: the cond(A) bound of the box.
        box_low, box_high: the largest axis-aligned box of grid points with cond(A) <= bound [m]
            (None if no point qualifies).
        path_low, path_high: bounding box of the program's path in the base frame [m], if any.
        path_fits: whether it lies in the box; offsets: the range of work offsets [m] that keep
            it in the box ({"low": [...], "high": [...]}), if it fits at all.
    """

    robot: str
    axes: list[np.ndarray]
    reachable: np.ndarray
    cond: np.ndarray
    parallel: np.ndarray
    bound: float
    box_low: np.ndarray | None
    box_high: np.ndarray | None
    path_low: np.ndarray | None = None
    path_high: np.ndarray | None = None
    path_fits: bool | None = None
    offsets: dict | None = field(default=None)

    def summary(self) -> dict:
        """JSON-ready figures (SI)."""
        ok = self.reachable

        def lst(a):
            return None if a is None else np.asarray(a, dtype=float).tolist()
        return {
            "robot": self.robot, "units": {"position": "m"},
            "grid": {"x": lst(self.axes[0]), "y": lst(self.axes[1]), "z": lst(self.axes[2])},
            "reachable_fraction": float(np.mean(ok)),
            "cond_A": {"min": float(np.min(self.cond[ok])) if ok.any() else None,
                       "median": float(np.median(self.cond[ok])) if ok.any() else None},
            "parallel_measure_min": float(np.min(self.parallel[ok])) if ok.any() else None,
            "bound": self.bound, "box_low": lst(self.box_low), "box_high": lst(self.box_high),
            "box_size": None if self.box_low is None else lst(self.box_high - self.box_low),
            "path_low": lst(self.path_low), "path_high": lst(self.path_high),
            "path_fits": self.path_fits, "offsets": self.offsets,
        }

    def write_json(self, path: str | Path) -> Path:
        data = {**self.summary(),
                "cond_A_grid": np.where(np.isfinite(self.cond), self.cond, -1.0).tolist()}
        return atomic_write_text(path, json.dumps(data, indent=1) + "\n")

    def plot(self, path: str | Path | None = None):
        """cond(A) on z-slices with the box and the path; see :func:`pkm_pin.ui.plots`."""
        from ..ui.plots import plot_workspace

        return plot_workspace(self, path)


def _largest_rectangle(mask: np.ndarray) -> tuple[int, int, int, int, int]:
    """(area, i0, i1, j0, j1) of the largest all-True rectangle of a 2-D mask (inclusive
    indices), by the histogram method, row by row."""
    nx, ny = mask.shape
    heights = np.zeros(ny, dtype=int)
    best = (0, 0, -1, 0, -1)
    for i in range(nx):
        heights = np.where(mask[i], heights + 1, 0)
        stack: list[int] = []
        for j in range(ny + 1):
            h = heights[j] if j < ny else 0
            while stack and heights[stack[-1]] >= h:
                top = stack.pop()
                left = stack[-1] + 1 if stack else 0
                area = int(heights[top]) * (j - left)
                if area > best[0]:
                    best = (area, i - int(heights[top]) + 1, i, left, j - 1)
            stack.append(j)
    return best


def largest_box(good: np.ndarray) -> tuple[tuple[int, int], ...] | None:
    """Index ranges ((i0, i1), (j0, j1), (k0, k1)) of the largest-volume all-True box of a 3-D
    mask (over every contiguous range of z-levels, the largest rectangle of their AND)."""
    nz = good.shape[2]
    best, out = 0, None
    for k0 in range(nz):
        mask = np.ones(good.shape[:2], dtype=bool)
        for k1 in range(k0, nz):
            mask &= good[:, :, k1]
            area, i0, i1, j0, j1 = _largest_rectangle(mask)
            if area * (k1 - k0 + 1) > best:
                best = area * (k1 - k0 + 1)
                out = ((i0, i1), (j0, j1), (k0, k1))
            if area == 0:
                break
    return out


def analyse_workspace(robot: Robot, low=None, high=None, counts=(21, 21, 15),
                      bound: float = DEFAULT_COND_BOUND, path_points: np.ndarray | None = None
                      ) -> WorkspaceReport:
    """Grid the box [low, high] (default: the setup's workspace box, doubled about its centre)
    and find the largest sub-box with cond(A) <= bound.

    Args:
        path_points: points of a path in the base frame [m] (e.g. a G-code program at its work
            offset): the report says whether it fits in the box and which offsets keep it in.
    """
    if not (np.isfinite(bound) and bound >= 1):
        raise ParameterError("bound", bound, "must be a finite number >= 1 (a condition number)")
    if any(isinstance(c, bool) or not isinstance(c, int) or c < 2 for c in counts) or \
            int(np.prod(counts)) > 200_000:
        raise ParameterError("counts", list(counts), "needs 3 integers >= 2, at most 200000 "
                             "points in all")
    if low is None or high is None:
        setup = robot.require_setup("the default workspace box")
        c = 0.5 * (setup.workspace_low + setup.workspace_high)
        half = setup.workspace_high - setup.workspace_low
        low = c - half if low is None else low
        high = c + half if high is None else high
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    if low.shape != (3,) or high.shape != (3,) or not np.all(np.isfinite(low)) or \
            not np.all(np.isfinite(high)) or not np.all(high > low):
        raise ParameterError("box", (low.tolist(), high.tolist()), "needs finite low < high "
                             "in x, y and z [m]")
    axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(low, high, counts, strict=True)]
    shape = tuple(counts)
    reach = np.zeros(shape, dtype=bool)
    cond = np.full(shape, np.inf)
    par = np.zeros(shape)
    kin = robot.kin
    for i, x in enumerate(axes[0]):
        for j, y in enumerate(axes[1]):
            for k, z in enumerate(axes[2]):
                X = np.array([x, y, z])
                try:
                    q = kin.ik(X)
                    meas = kin.singularity_measures(q, X)
                    sv = np.linalg.svd(kin.inverse_jacobian(q, X), compute_uv=False)
                except KinematicsError:
                    continue
                reach[i, j, k] = True
                par[i, j, k] = meas.parallel
                cond[i, j, k] = sv[0] / sv[-1]
    good = reach & (cond <= bound)
    idx = largest_box(good) if good.any() else None
    box_low = box_high = None
    if idx is not None:
        box_low = np.array([axes[a][idx[a][0]] for a in range(3)])
        box_high = np.array([axes[a][idx[a][1]] for a in range(3)])
    rep = WorkspaceReport(robot.name, axes, reach, cond, par, float(bound), box_low, box_high)
    if path_points is not None and len(path_points):
        P = np.asarray(path_points, dtype=float)
        rep.path_low, rep.path_high = P.min(axis=0), P.max(axis=0)
        if box_low is not None:
            rep.path_fits = bool(np.all(rep.path_low >= box_low - 1e-12)
                                 and np.all(rep.path_high <= box_high + 1e-12))
            # Shifts d with box_low <= path + d <= box_high.
            lo_shift, hi_shift = box_low - rep.path_low, box_high - rep.path_high
            if np.all(lo_shift <= hi_shift):
                rep.offsets = {"shift_low_m": lo_shift.tolist(), "shift_high_m": hi_shift.tolist()}
    return rep

