"""Reference trajectories: a planned Cartesian path + time law, sampled into the joint space.

* :class:`Plan` — pieces (a G²-continuous :class:`~pkm_pin.reference.paths.Chunk` and its rest-to-rest
  :class:`~pkm_pin.reference.timelaw.DoubleS` law), continuous in time: X, Ẋ, Ẍ, X⃛ at any t.
* :class:`Trajectory` — the plan sampled at a period, with q_d, q̇_d = J⁻¹Ẋ, q̈_d = J⁻¹(Ẍ − J̇q̇) and
  a feasibility check against the robot.
* :func:`pick_and_place` — the cycle of Fig. 8 (semi-elliptic arcs through the robot's pick and
  place points), timed so that the peak acceleration and the peak speed are the requested ones;
  :func:`adept_cycle` — the industry's 25-305-25 mm cycle.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..checks import is_real_number
from ..description.setup import RobotSetup
from ..exceptions import KinematicsError, ParameterError, TrajectoryError, TrajectoryInfeasible
from ..io import atomic_write_text
from .motion import G0
from .paths import Chunk, Line, SemiEllipse
from .timelaw import DoubleS

#: Memory budget of one sampled trajectory [bytes], checked before anything is allocated.
MEMORY_BUDGET = 2 * 2**30
#: Bytes per sample: t, X, Ẋ, Ẍ, X⃛ and q, q̇, q̈ of up to 6 joints, float64, with the working
#: copies of the sampling (x 2).
BYTES_PER_SAMPLE = 2 * 8 * (1 + 4 * 3 + 3 * 6)

#: Jerk-phase duration as a fraction of v/a (the time to reach v at constant a): 25 %.
JERK_RATIO = 0.25
@dataclass(frozen=True)
class Piece:
    """One rest-to-rest motion along a chunk, starting at ``t0`` [s]."""

    chunk: Chunk
    law: DoubleS
    t0: float

    @property
    def t1(self) -> float:
        return self.t0 + self.law.duration


@dataclass
class Plan:
    """Continuous-time Cartesian reference: pieces in sequence, with dwells between them."""

    pieces: list[Piece]
    spec: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return self.pieces[-1].t1 if self.pieces else 0.0

    @classmethod
    def chain(cls, chunks: list[Chunk], laws: list[DoubleS], dwell: float = 0.0,
              spec: dict | None = None) -> Plan:
        """Pieces one after the other in time, ``dwell`` [s] apart."""
        pieces, t0 = [], 0.0
        for ch, law in zip(chunks, laws, strict=True):
            pieces.append(Piece(ch, law, t0))
            t0 += law.duration + dwell
        return cls(pieces, dict(spec or {}))

    def retime_time_optimal(self, robot, **options):
        """The fastest smoothed motion along this plan's path within the robot's torque and
        speed limits (TOPP-RA + smoothing): ``(Plan, RetimeReport)``; see
        :func:`pkm_pin.reference.retiming.retime_plan` for the options."""
        from .retiming import retime_plan

        return retime_plan(self, robot, **options)

    @property
    def length(self) -> float:
        """Planned path length [m]."""
        return float(sum(p.chunk.length for p in self.pieces))

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """X [m], Ẋ [m/s], Ẍ [m/s²], X⃛ [m/s³] at time t [s] (at rest in dwells and after)."""
        return tuple(x[0] for x in self.sample_many(np.array([float(t)])))

    def sample_many(self, t: np.ndarray) -> tuple[np.ndarray, ...]:
        """Vectorised :meth:`sample`: (X, Ẋ, Ẍ, X⃛), each (N, 3), at times t (N,) [s]."""
        t = np.asarray(t, dtype=float)
        out = [np.zeros((len(t), 3)) for _ in range(4)]
        # At rest where no piece is running: at the start, in dwells, after the end.
        out[0][:] = self.pieces[0].chunk.eval(0.0)[0]
        for p in self.pieces:
            out[0][t >= p.t1] = p.chunk.eval(p.chunk.length)[0]
        for p in self.pieces:
            m = (t >= p.t0) & (t <= p.t1)
            if not np.any(m):
                continue
            for o, val in zip(out, p.chunk.motion(p.law, t[m] - p.t0), strict=True):
                o[m] = val
        return tuple(out)

    def discretize(self, period: float, robot=None, n_cycles: int = 1,
                   offset: float = 0.0) -> Trajectory:
        """Sample every ``period`` [s] from 0 until at or just past n_cycles x duration (the
        last sample is at rest); with a robot, also the joint-space reference. ``offset`` [s]
        shifts every sample time (the reference at t_k + offset, e.g. within a hold period);
        ``t`` keeps the unshifted times."""
        if isinstance(period, bool) or not isinstance(period, int | float | np.floating) or \
                not (np.isfinite(period) and period > 0):
            raise ParameterError("period", period, "must be a finite number > 0 [s]")
        if isinstance(n_cycles, bool | np.bool_) or not (
                isinstance(n_cycles, numbers.Integral) and n_cycles >= 1):
            raise ParameterError("n_cycles", n_cycles, "must be an integer >= 1")
        n_cycles = int(n_cycles)
        T = self.duration
        # The last sample is at or just after the end (at rest there).
        n_float = n_cycles * T / period
        need = (n_float + 1) * BYTES_PER_SAMPLE
        if not need <= MEMORY_BUDGET:
            # Beyond a float's range the count is no figure to print ("inf GiB").
            size = (f"{n_float + 1:.3g} samples of {n_cycles} x {T:.4g} s need "
                    f"{need / 2**30:.3g} GiB" if np.isfinite(need) else
                    f"{n_cycles} x {T:.4g} s sampled every {period:g} s need over "
                    f"{np.finfo(float).max:.3g} bytes")
            raise ParameterError("period", period,
                                 f"{size}, over the budget of "
                                 f"{MEMORY_BUDGET / 2**30:g} GiB: use a longer period or fewer "
                                 "cycles")
        n = int(np.ceil(n_float - 1e-9)) + 1
        t = np.arange(n) * period
        ts = t + float(offset)
        X, Xd, Xdd, Xddd = self.sample_many(ts - T * np.minimum(np.floor(ts / T), n_cycles - 1))
        traj = Trajectory(t=t, X=X, Xd=Xd, Xdd=Xdd, Xddd=Xddd,
                          spec={**self.spec, "period_s": period, "n_cycles": n_cycles,
                                "cycle_duration_s": T, "path_length_m": self.length},
                          plan=self)
        if robot is not None:
            traj.to_joint_space(robot)
        return traj


@dataclass
class Trajectory:
    """A sampled reference (SI): t [s], X [m], Ẋ [m/s], Ẍ [m/s²], X⃛ [m/s³] as (N, 3) arrays, and
    after :meth:`to_joint_space` q_d [rad], q̇_d [rad/s], q̈_d [rad/s²] as (N, n)."""

    t: np.ndarray
    X: np.ndarray
    Xd: np.ndarray
    Xdd: np.ndarray
    Xddd: np.ndarray
    spec: dict = field(default_factory=dict)
    q: np.ndarray | None = None
    qd: np.ndarray | None = None
    qdd: np.ndarray | None = None
    #: The plan it was sampled from (None: built from arrays).
    plan: Plan | None = field(default=None, repr=False, compare=False)

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    def head(self, n: int) -> Trajectory:
        """The first ``n`` samples (a short run of a long reference; the joint space too, when
        it is filled)."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ParameterError("n", n, "must be an integer >= 2 (samples)")

        def cut(a):
            return None if a is None else a[:n]

        return Trajectory(t=self.t[:n], X=self.X[:n], Xd=self.Xd[:n], Xdd=self.Xdd[:n],
                          Xddd=self.Xddd[:n], spec=dict(self.spec), q=cut(self.q),
                          qd=cut(self.qd), qdd=cut(self.qdd), plan=self.plan)

    @property
    def peak_accel(self) -> float:
        """Largest |Ẍ| [m/s²]."""
        return float(np.max(np.linalg.norm(self.Xdd, axis=1)))

    @property
    def peak_speed(self) -> float:
        """Largest |Ẋ| [m/s]."""
        return float(np.max(np.linalg.norm(self.Xd, axis=1)))

    def to_joint_space(self, robot) -> Trajectory:
        """Fill q, q̇, q̈ through the robot's kinematics.

        Raises:
            TrajectoryInfeasible: a sample is unreachable or singular (names its time).
        """
        try:  # all samples at once; on a failure, the loop below names the first failing time
            self.q, self.qd, self.qdd = robot.kin.joint_motion_many(self.X, self.Xd, self.Xdd)
            return self
        except KinematicsError:
            pass
        for k in range(len(self.t)):
            try:
                robot.kin.joint_motion(self.X[k], self.Xd[k], self.Xdd[k])
            except KinematicsError as exc:
                raise TrajectoryInfeasible(self.t[k], "reach", float("nan"), float("nan"),
                                           str(exc)) from exc
        raise AssertionError("joint_motion_many failed where joint_motion succeeds")  # pragma: no cover

    def check(self, robot, joint_speed_limit: float | None = None,
              parallel_min: float | None = None, torque_limit: float | None = None) -> dict:
        """Feasibility against the robot; returns the margins, raises on the first violation.

        Checks, per sample: reachability, distance to the parallel singularity (σ_min/σ_max of
        the loop Jacobian >= ``parallel_min``), joint speed, and the torque the simplified model
        asks for against the motor limit. The limits default to the robot's files
        (``[limits]`` of the setup, ``rear_arm.torque_limit``).

        Raises:
            TrajectoryInfeasible: with the sample time, the quantity and the limit.
        """
        if joint_speed_limit is None or parallel_min is None:
            setup = robot.require_setup("the feasibility check's default limits")
            joint_speed_limit = setup.joint_speed_limit if joint_speed_limit is None \
                else joint_speed_limit
            parallel_min = setup.parallel_measure_min if parallel_min is None else parallel_min
        if self.q is None:
            self.to_joint_space(robot)
        tau_lim = robot.params.torque_limit if torque_limit is None else torque_limit
        parallel, _ = robot.kin.singularity_measures_many(self.q, self.X)
        vmax = np.max(np.abs(self.qd), axis=1)
        if np.isfinite(tau_lim):
            tau = robot.simplified.inverse_dynamics_many(self.q, self.qd, self.qdd, X=self.X)
            tmax = np.max(np.abs(tau), axis=1)
        else:  # torque not checked
            tau, tmax = None, np.full(len(self.t), np.nan)
        bad = ~(parallel >= parallel_min) | (vmax > joint_speed_limit) | (tmax > tau_lim)
        if np.any(bad):  # the first violating sample, its first violated check
            k = int(np.argmax(bad))
            if not parallel[k] >= parallel_min:
                raise TrajectoryInfeasible(self.t[k], "singularity (parallel measure)",
                                           float(parallel[k]), parallel_min, "below the bound")
            if vmax[k] > joint_speed_limit:
                raise TrajectoryInfeasible(self.t[k], "joint speed [rad/s]", float(vmax[k]),
                                           joint_speed_limit)
            raise TrajectoryInfeasible(self.t[k], "torque [N m]", float(tmax[k]), tau_lim,
                                       f"joint {int(np.argmax(np.abs(tau[k]))) + 1}, simplified "
                                       "model")
        worst = {"parallel_measure_min": float(np.min(parallel)),
                 "joint_speed_max": float(np.max(vmax)),
                 "torque_max": float(np.max(tmax)) if tau is not None else float("nan")}
        return {k: float(v) for k, v in worst.items()}

    def summary(self) -> dict:
        """Duration, peaks and spec (SI), JSON-ready."""
        return {"duration_s": self.duration, "peak_accel_m_s2": self.peak_accel,
                "peak_accel_g": self.peak_accel / G0, "peak_speed_m_s": self.peak_speed,
                "n_samples": len(self.t), "spec": self.spec}

    def write_json(self, path: str | Path, verdict: dict | None = None) -> Path:
        """Summary (+ feasibility verdict) as JSON, atomically."""
        data = self.summary()
        if verdict is not None:
            data["feasibility"] = verdict
        return atomic_write_text(path, json.dumps(data, indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """3D view of the path (mm, as Figs. 7–8) and speed/acceleration against time; see
        :func:`pkm_pin.ui.plots.plot_trajectory`."""
        from ..ui.plots import plot_trajectory

        return plot_trajectory(self, path)


# -- planning ----------------------------------------------------------------------------------

def peak_cartesian(chunk: Chunk, law: DoubleS, n: int = 1500) -> tuple[float, float, float]:
    """Peak |Ẋ| [m/s], |Ẍ| [m/s²] and |X⃛| [m/s³] of a planned piece, on n samples."""
    _, Xd, Xdd, Xddd = chunk.motion(law, np.linspace(0.0, law.duration, n))
    return tuple(float(np.linalg.norm(a, axis=1).max()) for a in (Xd, Xdd, Xddd))


def _positive(**values: tuple[float, str]) -> None:
    """Raise ParameterError for the first value (name=(value, unit)) that is not finite > 0."""
    for name, (val, unit) in values.items():
        if not (is_real_number(val) and np.isfinite(val) and val > 0):
            raise ParameterError(name, val, f"must be a finite number > 0 [{unit}]")


def time_piece(chunk: Chunk, speed: float, accel: float, jerk_ratio: float = JERK_RATIO,
               exact_peak: bool = True) -> DoubleS:
    """Time law along ``chunk`` whose peak speed is ``speed`` and whose peak Cartesian
    acceleration (tangential and centripetal together) is ``accel``.

    The tangential limit is found by bisection so that the Cartesian peak is within 0.1 % of
    ``accel``; the jerk limit is a_t²/(jerk_ratio · speed) (jerk phases last jerk_ratio · v/a_t).

    Raises:
        TrajectoryError: the chunk is too short or too curved to reach ``speed`` under
            ``accel`` (says how long it would need to be).
    """
    def law_for(a_t):
        return DoubleS.plan(chunk.length, speed, a_t, a_t**2 / (jerk_ratio * speed))

    lo, hi = 0.0, accel
    law = law_for(hi)
    peak = peak_cartesian(chunk, law)[1]
    if exact_peak:
        for _ in range(40):
            if abs(peak - accel) <= 1e-3 * accel:
                break
            mid = 0.5 * (lo + hi)
            law = law_for(mid)
            peak = peak_cartesian(chunk, law)[1]
            if peak > accel:
                hi = mid
            else:
                lo = mid
    if law.v_peak < speed * (1 - 1e-9):
        need = speed**2 * (1 + jerk_ratio) / law.a_max
        raise TrajectoryError(
            f"a move of {chunk.length * 1e3:.1f} mm cannot reach {speed * 1e3:.0f} mm/s with a "
            f"{accel / G0:.2f} G peak (tangential limit {law.a_max / G0:.2f} G after the "
            f"curvature share): it reaches {law.v_peak * 1e3:.0f} mm/s; ~{need * 1e3:.0f} mm "
            "of acceleration and deceleration would be needed")
    return law


def plan_moves(chunks: list[Chunk], speed: float, accel: float, dwell: float = 0.0,
               spec: dict | None = None, jerk_ratio: float = JERK_RATIO) -> Plan:
    """Rest-to-rest moves along each chunk, each at the peak speed/acceleration requested."""
    _positive(speed=(speed, "m/s"), accel=(accel, "m/s²"))
    if not dwell >= 0:
        raise ParameterError("dwell", dwell, "must be >= 0 [s]")
    laws = [time_piece(ch, speed, accel, jerk_ratio) for ch in chunks]
    return Plan.chain(chunks, laws, dwell, spec)


def pick_and_place_waypoints(setup: RobotSetup) -> np.ndarray:
    """The waypoints of one cycle [m] (pick_0, place_0, pick_1, ...), from the robot's setup."""
    pts = np.empty((2 * len(setup.picks), 3))
    pts[0::2], pts[1::2] = setup.picks, setup.places
    return pts


def pick_and_place(accel_g: float, speed: float, setup: RobotSetup, dwell: float = 0.0,
                   height: float | None = None) -> Plan:
    """The cycle of Fig. 8 through the robot's pick and place points, with the peak acceleration
    ``accel_g`` [G] and peak speed ``speed`` [m/s]; arcs rise by ``height`` [m] (default: the
    setup's) along the setup's "up" (the paper's Delta scenarios: 2.5 G/1.5, 20 G/2.15,
    30 G/2.65)."""
    _positive(accel_g=(accel_g, "G"), speed=(speed, "m/s"))
    if setup.picks is None:
        raise ParameterError("pick_and_place", None, f"robot '{setup.name}' has no "
                             "[pick_and_place] cycle in its setup file", setup.file)
    height = setup.arc_height if height is None else height
    pts = pick_and_place_waypoints(setup)
    ends = np.roll(pts, -1, axis=0)
    chunks = [Chunk([SemiEllipse(a, b, height, setup.up)]) for a, b in zip(pts, ends, strict=True)]
    return plan_moves(chunks, speed, accel_g * G0, dwell,
                      {"name": "pick-and-place", "accel_g": accel_g, "speed_m_s": speed,
                       "arc_height_m": height, "waypoints_m": pts.tolist()})


def adept_cycle(accel_g: float, speed: float, setup: RobotSetup, dwell: float = 0.0) -> Plan:
    """The industry's 25-305-25 mm cycle at the setup's centre: up 25 mm (along "up"), across
    305 mm (along ``adept.across``), down 25 mm, and back the same way; a stop at each corner
    (rest-to-rest lines)."""
    _positive(accel_g=(accel_g, "G"), speed=(speed, "m/s"))
    if setup.adept_center is None:
        raise ParameterError("adept", None, f"robot '{setup.name}' has no [adept] cycle in its "
                             "setup file", setup.file)
    half = 0.1525 * setup.adept_across
    a, b = setup.adept_center - half, setup.adept_center + half
    up = 0.025 * setup.up
    pts = [a, a + up, b + up, b, b + up, a + up]
    chunks = [Chunk([Line(p, q)]) for p, q in zip(pts, pts[1:] + pts[:1], strict=True)]
    # Short 25 mm lines cannot reach high speeds: their time law takes what fits.
    laws = [DoubleS.plan(ch.length, speed, accel_g * G0, (accel_g * G0) ** 2 / (JERK_RATIO * speed))
            for ch in chunks]
    return Plan.chain(chunks, laws, dwell, {"name": "25-305-25", "accel_g": accel_g,
                                            "speed_m_s": speed})
