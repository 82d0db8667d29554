"""How wrong is the simplified model? Cross-check of eqs. 42–51 against the constrained plant.

For each payload and forearm-mass split, the actuator torques of the plant's closed-loop inverse
dynamics τ_plant and of the simplified model τ_simp are compared

* along a C³ point-to-point cycle (``[model_error] cycle`` of the robot's setup file) timed for
  each peak acceleration (``accelerations_g``; the Delta's 2.5, 10, 20, 30 G), sampled at 1 kHz;
* over a grid of the workspace box (``[workspace]``, ``[model_error] grid``), at rest and with a
  Cartesian acceleration of each magnitude along ±x, ±y, ±z (zero velocity): where in the
  workspace, and in which direction, the model is worst.

Both models are given the same payload: the figures measure the modelling assumptions (rod
inertia, forearm-mass split), not a parameter error.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..control.redundancy import redundancy_projection
from ..exceptions import ParameterError
from ..io import atomic_write_text
from ..models.simplified import SimplifiedModel
from ..progress import ProgressOption, resolve_progress
from ..reference.motion import G0, PointToPointCycle
from ..robot import Robot, load_robot

#: Forearm splits compared: the paper's 1/2 and the literature's 2/3 at the elbow.
DEFAULT_SPLITS = (0.5, 2.0 / 3.0)


@dataclass
class ModelErrorRow:
    """Torque error statistics of one case, per joint.

    Attributes:
        case: "cycle" (the point-to-point cycle), "path" (the setup's G-code program) or "grid".
        accel_g: peak (cycle, path) or applied (grid) Cartesian acceleration [G].
        payload: payload on the plate [kg].
        split: elbow fraction of the forearm mass in the simplified model.
        rms_err: RMS of τ_plant - τ_simp per joint [N m].
        max_err: max |τ_plant - τ_simp| per joint [N m].
        rms_plant: RMS of τ_plant per joint [N m].
        rel_rms: rms_err / rms_plant per joint [-].
        rel_max: max_err / rms_plant per joint [-].
        worst: where the largest error occurs: time [s] (cycle) or X [m] and acceleration
            direction (grid).
        peak_speed: peak Cartesian speed of the cycle or path [m/s] (not for the grid).
        feed_override: the program's feed override (path only).
    """

    case: str
    accel_g: float
    payload: float
    split: float
    rms_err: list[float]
    max_err: list[float]
    rms_plant: list[float]
    rel_rms: list[float]
    rel_max: list[float]
    worst: dict = field(default_factory=dict)
    peak_speed: float | None = None
    feed_override: float | None = None

    @property
    def label(self) -> str:
        """The case as reports print it ("path" rows carry their feed override)."""
        return self.case if self.feed_override is None else f"{self.case} F×{self.feed_override:g}"

    def worst_text(self) -> str:
        """Where the largest error occurs, for reports (mm, s)."""
        if self.case in ("cycle", "path"):
            return f"t = {self.worst['t']:.3f} s, q{self.worst['joint']}"
        X = np.array(self.worst["X"]) * 1e3
        return (f"({X[0]:.0f}, {X[1]:.0f}, {X[2]:.0f}) mm, Ẍ {self.worst['direction']}, "
                f"q{self.worst['joint']}")


@dataclass
class ModelErrorReport:
    """All rows of a cross-check, with the plot data of the 30 G cycle.

    Attributes:
        robot: robot name.
        rows: the statistics.
        series: time series {"t", "tau_plant", "tau_simp"} of the fastest cycle per payload
            (of the fastest G-code path on a robot without a cycle, as the SPIDER4).
    """

    robot: str
    rows: list[ModelErrorRow]
    series: dict = field(default_factory=dict, repr=False)

    def table(self) -> str:
        """Plain-text table (one line per case): max over joints of the relative/abs errors."""
        head = (f"{'case':6} {'accel':>6} {'payload':>8} {'split':>6} {'RMS err':>9} "
                f"{'max err':>9} {'RMS tau':>9} {'rel RMS':>8} {'rel max':>8}  worst")
        lines = [f"Simplified model (eqs. 42-51) vs constrained plant, {self.robot}: "
                 "tau_plant - tau_simp, worst joint", head, "-" * len(head)]
        for r in self.rows:
            worst = r.worst_text()
            lines.append(
                f"{r.label:6} {r.accel_g:5.1f}G {r.payload * 1e3:6.0f} g {r.split:6.3f} "
                f"{max(r.rms_err):7.4f}Nm {max(r.max_err):7.4f}Nm {max(r.rms_plant):7.3f}Nm "
                f"{100 * max(r.rel_rms):7.2f}% {100 * max(r.rel_max):7.2f}%  {worst}")
        return "\n".join(lines)

    def markdown(self) -> str:
        """Markdown table (the README's): per case, worst joint, relative errors in %."""
        lines = ["| case | peak accel | payload | split | RMS err [N m] | max err [N m] "
                 "| RMS τ_plant [N m] | rel RMS | rel max | worst at |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
        for r in self.rows:
            worst = r.worst_text()
            lines.append(
                f"| {r.label} | {r.accel_g:.3g} G | {r.payload * 1e3:.0f} g | {r.split:.3g} "
                f"| {max(r.rms_err):.3f} | {max(r.max_err):.3f} | {max(r.rms_plant):.2f} "
                f"| {100 * max(r.rel_rms):.1f} % | {100 * max(r.rel_max):.1f} % | {worst} |")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-ready dict (rows only; SI units, relative errors as fractions)."""
        return {"robot": self.robot, "units": {"torque": "N m", "accel_g": "G (9.81 m/s^2)",
                                               "payload": "kg", "X": "m"},
                "rows": [asdict(r) for r in self.rows]}

    def write_json(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` atomically."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def plot(self, path: str | Path | None = None):
        """Bars of the relative RMS error vs acceleration, and the fastest cycle's torques; see
        :func:`pkm_pin.ui.plots.plot_model_error`."""
        from ..ui.plots import plot_model_error

        return plot_model_error(self, path)


def _stats(case, accel_g, payload, split, tp, ts, worst_fn, peak_speed=None) -> ModelErrorRow:
    err = tp - ts
    rms_err = np.sqrt(np.mean(err**2, axis=0))
    max_err = np.max(np.abs(err), axis=0)
    rms_p = np.sqrt(np.mean(tp**2, axis=0))
    k, j = np.unravel_index(np.argmax(np.abs(err)), err.shape)
    return ModelErrorRow(case, float(accel_g), float(payload), float(split), rms_err.tolist(),
                         max_err.tolist(), rms_p.tolist(), (rms_err / rms_p).tolist(),
                         (max_err / rms_p).tolist(), {**worst_fn(k), "joint": int(j) + 1},
                         peak_speed)


def _torques(rob: Robot, simp: list[SimplifiedModel], motions) -> tuple[np.ndarray, list]:
    """τ_plant (N, n) and, per simplified model, τ_simp (N, n) for Cartesian (X, Ẋ, Ẍ) samples.

    With actuation redundancy both are minimum-norm torques: the plant's inverse dynamics is, and
    the model's torque is projected by eq. 52 (its internal part moves nothing, and would
    otherwise count as model error)."""
    tp, ts = [], [[] for _ in simp]
    redundant = rob.n > rob.kin.dof
    for X, Xd, Xdd in motions:
        q, qd, qdd = rob.kin.joint_motion(X, Xd, Xdd)
        tp.append(rob.plant.inverse_dynamics(q, qd, qdd))
        R = redundancy_projection(rob.kin.inverse_jacobian(q, X)) if redundant else None
        for k, sm in enumerate(simp):
            tau = sm.inverse_dynamics(q, qd, qdd)
            ts[k].append(tau if R is None else R @ tau)
    return np.array(tp), [np.array(x) for x in ts]


_DIRECTIONS = {"rest": np.zeros(3), "+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0]),
               "+y": np.array([0, 1.0, 0]), "-y": np.array([0, -1.0, 0]),
               "+z": np.array([0, 0, 1.0]), "-z": np.array([0, 0, -1.0])}


def _grid_rows(rob, simp, splits, grid, a_g, payload, rows) -> None:
    """Rows of the workspace grid at rest and with an acceleration of a_g [G] along ±x, ±y, ±z."""
    samples = [(X, name, a_g * G0 * d) for X in grid for name, d in _DIRECTIONS.items()]
    tp, ts = _torques(rob, simp, [(X, np.zeros(3), Xdd) for X, _, Xdd in samples])
    for k, s in enumerate(splits):
        rows.append(_stats("grid", a_g, payload, s, tp, ts[k],
                           lambda i, smp=samples: {"X": smp[i][0].tolist(),
                                                   "direction": smp[i][1]}))


def model_error(robot: str = "delta", accels_g=None, payloads=None,
                splits=DEFAULT_SPLITS, grid: np.ndarray | None = None, dt: float = 1e-3,
                progress: ProgressOption = "auto") -> ModelErrorReport:
    """Run the cross-check.

    Args:
        robot: robot name.
        accels_g: peak accelerations [G] (default: the setup's ``model_error.accelerations_g``).
        payloads: payload masses [kg]; default (0, the paper's payload).
        splits: elbow fractions of the forearm mass in the simplified model.
        grid: plate positions of the workspace grid [m] (default: the setup's workspace grid).
        dt: sampling period of the cycle [s].
        progress: ``"auto"`` (a bar in a terminal or a notebook), ``True``, ``False``/``None``
            or a callable ``progress(n_done, n_total, label)``; see :mod:`pkm_pin.progress`.
    """
    base = load_robot(robot)
    setup = base.require_setup("the model-error cross-check")
    accels_g = setup.model_error_accels_g if accels_g is None else accels_g
    for a in accels_g:
        if not (np.isfinite(a) and a > 0):
            raise ParameterError("accels_g", list(accels_g), "every acceleration must be > 0 [G]")
    if payloads is None:
        payloads = tuple(dict.fromkeys((0.0, base.params.payload_mass)))
    grid = setup.workspace_grid() if grid is None else np.asarray(grid, dtype=float)
    progress = resolve_progress(progress, f"model error, {robot}", "case")
    rows: list[ModelErrorRow] = []
    series: dict = {}
    paths = []
    if setup.model_error_program is not None:
        from ..reference.gcode import MachineLimits, load_gcode, program_path

        for ov in setup.model_error_feed_overrides:
            plan = load_gcode(program_path(setup.model_error_program),
                              MachineLimits.from_setup(setup), robot=base,
                              origin=setup.model_error_origin, feed_override=ov)
            # At most ~5000 samples along a long program (the path's accelerations are smooth).
            t = np.arange(0.0, plan.duration, max(dt, plan.duration / 5000))
            X, Xd, Xdd, _ = plan.sample_many(t)
            paths.append((ov, t, list(zip(X, Xd, Xdd, strict=True)),
                          float(np.max(np.linalg.norm(Xdd, axis=1))) / G0,
                          float(np.max(np.linalg.norm(Xd, axis=1)))))
    n_cycle = len(accels_g) if setup.model_error_points is not None else 0
    total = len(payloads) * (n_cycle + len(accels_g) + len(paths))
    done = 0
    for payload in payloads:
        rob: Robot = load_robot(robot, payload=payload)
        simp = [SimplifiedModel(rob.params, rob.kin, split=s, payload=payload) for s in splits]
        for ov, t, motions, peak_g, peak_v in paths:
            tp, ts = _torques(rob, simp, motions)
            for k, s in enumerate(splits):
                row = _stats("path", peak_g, payload, s, tp, ts[k],
                             lambda i, t=t: {"t": float(t[i])}, peak_v)
                row.feed_override = float(ov)
                rows.append(row)
            if setup.model_error_points is None and ov == max(o for o, *_ in paths):
                # No cycle on this robot: the plot's torques are those of the fastest path.
                series[f"path F×{ov:g}, payload {payload * 1e3:.0f} g"] = {
                    "t": t.tolist(), "tau_plant": tp.tolist(), "tau_simp": ts[0].tolist()}
            done += 1
            if progress:
                progress(done, total, f"path x{ov:g}, payload {payload:g} kg")
        for a_g in accels_g:
            if setup.model_error_points is None:
                _grid_rows(rob, simp, splits, grid, a_g, payload, rows)
                done += 1
                if progress:
                    progress(done, total, f"grid {a_g:g} G, payload {payload:g} kg")
                continue
            cyc = PointToPointCycle(setup.model_error_points, a_g * G0)
            t = np.arange(0.0, cyc.period, dt)
            tp, ts = _torques(rob, simp, [cyc.sample(tk) for tk in t])
            for k, s in enumerate(splits):
                rows.append(_stats("cycle", a_g, payload, s, tp, ts[k],
                                   lambda i, t=t: {"t": float(t[i])}, cyc.peak_speed))
            if a_g == max(accels_g):
                series[f"{a_g:g} G, payload {payload * 1e3:.0f} g"] = {
                    "t": t.tolist(), "tau_plant": tp.tolist(), "tau_simp": ts[0].tolist()}
            done += 1
            if progress:
                progress(done, total, f"cycle {a_g:g} G, payload {payload:g} kg")
            _grid_rows(rob, simp, splits, grid, a_g, payload, rows)
            done += 1
            if progress:
                progress(done, total, f"grid {a_g:g} G, payload {payload:g} kg")
    order = {"cycle": 0, "path": 1, "grid": 2}
    rows.sort(key=lambda r: (order[r.case], r.payload, r.split, r.feed_override or 0.0,
                             r.accel_g))
    return ModelErrorReport(base.params.name, rows, series)
