"""The fastest feasible motion along a planned path: time-optimal retiming (TOPP-RA) under the
motors' torque and speed limits and a Cartesian speed and acceleration cap, then smoothed to a
C² motion with bounded jerk that stays inside every limit.

Per piece (rest to rest), on a grid of the arc length s:

1. The joint path q(s), q'(s), q''(s) through the robot's kinematics, and the torque along it in
   TOPP-RA's canonical form τ = a(s) s̈ + b(s) ṡ² + c(s), from three evaluations of an inverse
   dynamics (the simplified model's, or the plant's without friction: exact, since both are
   M q̈ + C(q, q̇) q̇ + G with C linear in q̇).
2. TOPP-RA (``toppra``, the reachability-analysis algorithm of Pham & Pham 2018) gives the
   largest admissible ṡ(s): bang-bang in s̈.
3. Smoothing (ours): the bang-bang s̈(t) is convolved with a box of width τ_s (a fraction of the
   move's duration), zero outside the move: s̈ becomes continuous and piecewise linear, the jerk
   bounded by Δs̈/τ_s, the motion still rest to rest with s̈ = 0 at both ends, its length kept.
   Because the smoothed motion is at other s at a given time, every limit is then verified on
   the sampled motion; if one is violated, the TOPP-RA velocity profile is scaled down (ṡ·k, so
   s̈ by k²) and smoothed again, k found by bisection. A limit still violated is an error.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import BPoly

from ..exceptions import KinematicsError, ParameterError, TrajectoryInfeasible
from .paths import Chunk

#: The sampled motion must stay within this fraction of every limit: the margin covers the peaks
#: between the verification samples (a 1e-4 s resampling found them 0.01 % above the samples').
VERIFY_TARGET = 0.997

#: Unit directions along which the Cartesian acceleration cap is imposed inside TOPP-RA (faces,
#: edges and vertices of a cube): a polytope around the ball |Ẍ| <= a; the ball itself is
#: verified on the smoothed motion.
_DIRS = np.array([d for d in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 0], [1, 0, 1],
                              [1, 0, -1], [0, 1, 1], [0, 1, -1], [1, 1, 1], [1, 1, -1],
                              [1, -1, 1], [-1, 1, 1])], dtype=float)
_DIRS /= np.linalg.norm(_DIRS, axis=1)[:, None]


@dataclass(frozen=True)
class RetimeLimits:
    """Limits of the time-optimal motion.

    Attributes:
        torque: actuator torque limit [N m] (per joint, same for all).
        joint_speed: joint-speed limit [rad/s].
        speed: Cartesian speed cap [m/s].
        accel: Cartesian acceleration cap [m/s²] (|Ẍ|, tangential and centripetal together).
    """

    torque: float
    joint_speed: float
    speed: float
    accel: float

    def __post_init__(self):
        for name in ("torque", "joint_speed", "speed", "accel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not (np.isfinite(v)
                                                                               and v > 0):
                raise ParameterError(name, v, "must be a finite number > 0")


class SampledLaw:
    """A rest-to-rest time law s(t) given at nodes (t, s, ṡ, s̈): C² quintic Hermite pieces."""

    def __init__(self, t: np.ndarray, s: np.ndarray, sd: np.ndarray, sdd: np.ndarray):
        self._bp = BPoly.from_derivatives(t, np.column_stack([s, sd, sdd])[:, :, None]
                                          .reshape(len(t), 3))
        self._d = [self._bp.derivative(k) for k in (1, 2, 3)]
        self.length = float(s[-1])
        self.t_end = float(t[-1])

    @property
    def duration(self) -> float:
        return self.t_end

    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s [m], ṡ [m/s], s̈ [m/s²], s⃛ [m/s³]) at times t [s] (clipped to [0, duration])."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.t_end)
        return (np.clip(self._bp(t), 0.0, self.length), *(d(t) for d in self._d))


@dataclass
class PieceReport:
    """What the retiming of one piece found: duration, the velocity scale k the verification
    needed, and the peaks (as fractions of their limits, 1 = at the limit)."""

    duration: float
    topp_duration: float
    scale: float
    peaks: dict = field(default_factory=dict)


def _joint_path(robot, chunk: Chunk, s: np.ndarray):
    X, ps, pss, _ = chunk.eval_many(s)
    out = [robot.kin.joint_motion(X[k], ps[k], pss[k]) for k in range(len(s))]
    q, qs, qss = (np.array(v) for v in zip(*out, strict=True))
    return X, ps, pss, q, qs, qss


def _torque_coefficients(inv_dyn, q, qs, qss):
    z = np.zeros(q.shape[1])
    c = np.array([inv_dyn(q[k], z, z) for k in range(len(q))])
    a = np.array([inv_dyn(q[k], z, qs[k]) for k in range(len(q))]) - c
    b = np.array([inv_dyn(q[k], qs[k], qss[k]) for k in range(len(q))]) - c
    return a, b, c


def _topp(s, a_tau, b_tau, c_tau, ps, pss, qs, lim: RetimeLimits) -> np.ndarray:
    """TOPP-RA's ṡ on the grid s (rest at both ends)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as tc
    from toppra.interpolator import AbstractGeometricPath

    ta.setup_logging("WARNING")
    n_pts, n = a_tau.shape
    L = float(s[-1])

    class _Path(AbstractGeometricPath):  # TOPP-RA needs the path's interval only
        @property
        def path_interval(self):
            return np.array([0.0, L])

        @property
        def dof(self):
            return n

        def __call__(self, ss, order=0):  # pragma: no cover - our constraints carry the data
            return np.zeros((np.size(ss), n))

        @property
        def waypoints(self):  # pragma: no cover
            return None

    class _Given(tc.LinearConstraint):
        def __init__(self, params):
            super().__init__()
            self._params = params

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            return self._params

    eye = np.vstack([np.eye(n), -np.eye(n)])
    torque = _Given((a_tau, b_tau, c_tau, np.repeat(eye[None], n_pts, axis=0),
                     np.full((n_pts, 2 * n), lim.torque), None, None))
    a_x, b_x = ps @ _DIRS.T, pss @ _DIRS.T
    m = _DIRS.shape[0]
    eye_m = np.vstack([np.eye(m), -np.eye(m)])
    accel = _Given((a_x, b_x, np.zeros_like(a_x), np.repeat(eye_m[None], n_pts, axis=0),
                    np.full((n_pts, 2 * m), lim.accel), None, None))
    qs_max = np.maximum(np.max(np.abs(qs), axis=1), 1e-12)
    x_max = np.minimum((lim.joint_speed / qs_max) ** 2, lim.speed**2)  # |p_s| = 1
    speed = _Given((None, None, None, None, None, None, np.column_stack([np.zeros(n_pts),
                                                                           x_max])))
    inst = algo.TOPPRA([torque, accel, speed], _Path(), gridpoints=s, solver_wrapper="seidel")
    inst.compute_parameterization(0.0, 0.0)
    sd = inst.problem_data.sd_vec
    if sd is None or not np.all(np.isfinite(sd)):
        raise TrajectoryInfeasible(0.0, "time-optimal parameterisation", float("nan"),
                                   float("nan"), f"TOPP-RA: {inst.problem_data.return_code}")
    sd = np.maximum(np.asarray(sd, dtype=float), 0.0)
    sd[0] = sd[-1] = 0.0
    return sd


def _smooth(s, sd, fraction: float, n_time: int):
    """Rest-to-rest C² law from a ṡ(s) profile: bang-bang s̈(t) convolved with a box."""
    dt_nodes = 2.0 * np.diff(s) / np.maximum(sd[:-1] + sd[1:], 1e-300)
    t_nodes = np.concatenate([[0.0], np.cumsum(dt_nodes)])
    T = float(t_nodes[-1])
    h = T / n_time
    # Cell averages of the bang-bang s̈: ṡ is linear in t between nodes, so the averages are
    # exact differences of ṡ at the cell edges, and they sum to ṡ(T) - ṡ(0) = 0 exactly.
    sdd_u = np.diff(np.interp(np.arange(n_time + 1) * h, t_nodes, sd)) / h
    w = max(1, int(round(fraction * n_time)))
    sdd_c = np.convolve(sdd_u, np.ones(w) / w)  # length n_time + w - 1, zero outside
    # Nodes at the cell edges (one zero cell padded at each end): s̈ continuous, piecewise
    # linear between them, 0 at both ends, and its trapezoid integral exactly that of the cells.
    z = np.concatenate([[0.0], sdd_c, [0.0]])
    acc = np.concatenate([[0.0], 0.5 * (z[1:] + z[:-1]), [0.0]])
    t = np.arange(len(acc)) * h
    vel = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * h)])
    pos = np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * h
                                           + (acc[:-1] - acc[1:]) * h * h / 12.0)])
    scale = s[-1] / pos[-1]  # round-off of the integration: land exactly on the end
    return SampledLaw(t, pos * scale, vel * scale, acc * scale)


def _check(robot, chunk, law, inv_dyn, lim: RetimeLimits, n_check: int) -> dict:
    """Peaks of the sampled motion as fractions of their limits."""
    t = np.linspace(0.0, law.duration, n_check)
    X, Xd, Xdd, Xddd = chunk.motion(law, t)
    tau = np.zeros((n_check, robot.n))
    qdm = 0.0
    for k in range(n_check):
        try:
            q, qd, qdd = robot.kin.joint_motion(X[k], Xd[k], Xdd[k])
        except KinematicsError as exc:
            raise TrajectoryInfeasible(float(t[k]), "reach", float("nan"), float("nan"),
                                       str(exc)) from exc
        tau[k] = inv_dyn(q, qd, qdd)
        qdm = max(qdm, float(np.max(np.abs(qd))))
    return {"torque": float(np.max(np.abs(tau))) / lim.torque,
            "joint_speed": qdm / lim.joint_speed,
            "speed": float(np.max(np.linalg.norm(Xd, axis=1))) / lim.speed,
            "accel": float(np.max(np.linalg.norm(Xdd, axis=1))) / lim.accel,
            "jerk_m_s3": float(np.max(np.linalg.norm(Xddd, axis=1))),
            "torque_per_joint_nm": np.max(np.abs(tau), axis=0).tolist()}


def retime_chunk(robot, chunk: Chunk, lim: RetimeLimits, inv_dyn: Callable, n_grid: int = 200,
                 smoothing: float = 0.1, n_time: int = 400, n_check: int = 400
                 ) -> tuple[SampledLaw, PieceReport]:
    """The fastest smoothed rest-to-rest law along one chunk (module docstring)."""
    s = np.linspace(0.0, chunk.length, n_grid + 1)
    _, ps, pss, q, qs, qss = _joint_path(robot, chunk, s)
    a, b, c = _torque_coefficients(inv_dyn, q, qs, qss)
    sd = _topp(s, a, b, c, ps, pss, qs, lim)
    t_topp = float(np.sum(2.0 * np.diff(s) / np.maximum(sd[:-1] + sd[1:], 1e-300)))

    def fast_peaks(law):
        # The same quantities from the grid's coefficients (τ = a s̈ + b ṡ² + c, q̇ = q' ṡ)
        # interpolated at the samples: no kinematics or dynamics per sample.
        ss, sd_, sdd_, _ = law.sample(np.linspace(0.0, law.duration, n_check))

        def lerp(f):
            return np.column_stack([np.interp(ss, s, f[:, j]) for j in range(f.shape[1])])

        tau = lerp(a) * sdd_[:, None] + lerp(b) * (sd_**2)[:, None] + lerp(c)
        _, ps_, pss_, _ = chunk.eval_many(ss)
        return {"torque": float(np.max(np.abs(tau))) / lim.torque,
                "joint_speed": float(np.max(np.abs(lerp(qs)) * sd_[:, None])) / lim.joint_speed,
                "speed": float(np.max(sd_)) / lim.speed,
                "accel": float(np.max(np.linalg.norm(pss_ * (sd_**2)[:, None]
                                                     + ps_ * sdd_[:, None], axis=1))) / lim.accel}

    def worst_of(peaks):
        return max(peaks[key] for key in ("torque", "joint_speed", "speed", "accel"))

    # The inertial part of every limited quantity scales with k² (speeds with k): shrink k by
    # the square root of the worst overshoot until every limit holds, first on the grid's
    # interpolated coefficients (cheap), then on the exact kinematics and dynamics at every
    # sample (the verification that counts; 1-2 rounds in practice).
    k = 1.0
    for _ in range(12):
        law = _smooth(s, k * sd, smoothing, n_time)
        worst = worst_of(fast_peaks(law))
        if worst > VERIFY_TARGET:
            k *= np.sqrt(0.999 * VERIFY_TARGET / worst)
            continue
        peaks = _check(robot, chunk, law, inv_dyn, lim, n_check)
        worst = worst_of(peaks)
        if worst <= VERIFY_TARGET:
            break
        k *= np.sqrt(0.999 * VERIFY_TARGET / worst)
    else:
        raise TrajectoryInfeasible(0.0, "smoothed time-optimal motion", worst, 1.0,
                                   "no scale of the TOPP-RA profile kept every limit after "
                                   "smoothing")
    return law, PieceReport(law.duration, t_topp, k, peaks)


def inverse_dynamics_of(robot, model: str) -> Callable:
    """The inverse dynamics the limits are imposed through: "simplified" (eqs. 42–51) or
    "plant" (the constrained tree, minimum-norm; the robot should have no friction)."""
    if model == "simplified":
        return robot.simplified.inverse_dynamics
    if model == "plant":
        if robot.plant.friction is not None:
            raise ParameterError("model", model, "the plant's inverse dynamics is used without "
                                 "friction (load the robot without friction=)")
        return robot.plant.inverse_dynamics
    raise ParameterError("model", model, "allowed: 'simplified', 'plant'")


@dataclass
class RetimeReport:
    """The retimed plan's figures.

    Attributes:
        duration: cycle time [s] (dwells included).
        pieces: one :class:`PieceReport` per piece.
        limits: the limits imposed; model: the inverse dynamics they went through.
    """

    duration: float
    pieces: list[PieceReport]
    limits: RetimeLimits
    model: str

    @property
    def peaks(self) -> dict:
        """Worst fraction of each limit over the pieces, and the peak torque per joint [N m]."""
        keys = ("torque", "joint_speed", "speed", "accel")
        out = {k: max(p.peaks[k] for p in self.pieces) for k in keys}
        out["torque_per_joint_nm"] = np.max([p.peaks["torque_per_joint_nm"]
                                             for p in self.pieces], axis=0).tolist()
        out["jerk_m_s3"] = max(p.peaks["jerk_m_s3"] for p in self.pieces)
        return out


def retime_plan(plan, robot, torque_limit: float | None = None,
                joint_speed_limit: float | None = None, speed: float = 10.0,
                accel: float = 100 * 9.81, model: str = "simplified", smoothing: float = 0.1,
                n_grid: int = 200):
    """The plan retimed piece by piece (rest to rest, dwells kept) to the fastest smoothed
    motion within the limits; returns (Plan, :class:`RetimeReport`).

    Args:
        torque_limit: [N m] (default: the robot's motor limit).
        joint_speed_limit: [rad/s] (default: the setup's).
        speed, accel: Cartesian caps [m/s, m/s²] (default: 10 m/s, 100 G: no cap in practice).
        model: "simplified" or "plant" (see :func:`inverse_dynamics_of`).
        smoothing: width of the smoothing box as a fraction of each move's duration.
    """
    from .trajectory import Piece, Plan

    if torque_limit is None:
        torque_limit = robot.params.torque_limit
    if joint_speed_limit is None:
        joint_speed_limit = robot.require_setup("the default joint-speed limit").joint_speed_limit
    if not (isinstance(smoothing, int | float) and 0 < smoothing < 1):
        raise ParameterError("smoothing", smoothing, "must be in (0, 1): a fraction of a move")
    lim = RetimeLimits(float(torque_limit), float(joint_speed_limit), float(speed), float(accel))
    inv_dyn = inverse_dynamics_of(robot, model)
    reports, pieces = [], []
    old = plan.pieces
    # Each piece's own dwell after it (a G-code program's G4 P, not the largest one everywhere).
    gaps = [b.t0 - a.t1 for a, b in itertools.pairwise(old)] + [0.0]
    t0 = old[0].t0 if old else 0.0
    for piece, gap in zip(old, gaps, strict=True):
        law, rep = retime_chunk(robot, piece.chunk, lim, inv_dyn, n_grid=n_grid,
                                smoothing=smoothing)
        pieces.append(Piece(piece.chunk, law, t0))
        t0 += law.duration + gap
        reports.append(rep)
    spec = {**plan.spec, "timing": "time-optimal", "model": model,
            "limits": {"torque_nm": lim.torque, "joint_speed_rad_s": lim.joint_speed,
                       "speed_m_s": lim.speed, "accel_m_s2": lim.accel},
            "smoothing": smoothing}
    if "events" in spec:  # stop points: at the same offset after the end of their move
        spec["events"] = [{**e, "time_s": _retimed(e["time_s"], old, pieces)}
                          for e in spec["events"]]
    new = Plan(pieces, spec)
    return new, RetimeReport(new.duration, reports, lim, model)


def _retimed(t: float, old: list, new: list) -> float:
    """Time ``t`` [s] of the plan ``old`` (an event: a stop, at or after a piece's end, or before
    the first) in the retimed pieces ``new``."""
    ends = [p.t1 for p in old]
    k = int(np.searchsorted(ends, t + 1e-12, side="right")) - 1
    if k < 0:
        return t - old[0].t0 + new[0].t0
    return new[k].t1 + (t - old[k].t1)


def active_constraints(traj, robot, limits: RetimeLimits, model: str = "simplified") -> dict:
    """Per sample of a (joint-space) trajectory, each constraint as a fraction of its limit:
    {"torque", "joint_speed", "speed", "accel"} -> (N,) arrays."""
    inv_dyn = inverse_dynamics_of(robot, model)
    if traj.q is None:
        traj.to_joint_space(robot)
    tau = np.array([inv_dyn(q, qd, qdd) for q, qd, qdd in zip(traj.q, traj.qd, traj.qdd,
                                                              strict=True)])
    return {"torque": np.max(np.abs(tau), axis=1) / limits.torque,
            "joint_speed": np.max(np.abs(traj.qd), axis=1) / limits.joint_speed,
            "speed": np.linalg.norm(traj.Xd, axis=1) / limits.speed,
            "accel": np.linalg.norm(traj.Xdd, axis=1) / limits.accel}
