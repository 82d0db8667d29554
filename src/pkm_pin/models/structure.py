"""Structure analysis of a closed-loop robot, as ``pkm-pin check`` prints it.

At an assembled configuration (the actuated joints at their neutral values, the passive ones
closed by :meth:`~pkm_pin.models.generic.ClosedLoopKinematics.assemble`):

* the tree's DOF (nv), the closure rows and their rank; the rows that add no rank (redundant,
  e.g. the out-of-plane rows of a planar loop closed in 6d) are named;
* the mobility m = nv - rank(J_c);
* whether the actuated joints parameterise the closed-loop motion: rank(Sᵀ W) = m, with W the
  null space of J_c, and the smallest singular value of Sᵀ W (0 at an actuation singularity);
* the degree of actuation redundancy, n_act - m;
* the assembly residual;
* a torque-free swing under gravity from rest: the energy drift against the kinetic energy's peak
  and the largest closure drift.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import pinocchio as pin

from ..dynamics.plant import Plant
from ..exceptions import KinematicsError
from .generic import ClosedLoopKinematics

_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: Relative singular-value threshold of the rank decisions.
RANK_RCOND = 1e-9


@dataclass
class StructureReport:
    """The figures of :func:`analyse` (SI units)."""

    robot: str
    format: str
    tree_dof: int
    closures: int
    closure_rows: int
    closure_rank: int
    redundant_rows: list[str]
    mobility: int
    actuated: int
    parameterised: bool
    actuation_sigma_min: float
    actuation_redundancy: int
    assembled: bool
    assembly_error: str
    assembly_residual_m: float
    assembly_residual_rad: float
    swing_s: float = 0.0
    swing_energy_drift_rel: float = float("nan")
    swing_kinetic_peak_J: float = float("nan")
    swing_closure_drift_m: float = float("nan")
    swing_error: str = ""
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)

    def format_text(self) -> str:
        """The report as a few aligned lines for the terminal."""
        lines = [f"{self.robot} ({self.format})",
                 f"  tree DOF                 {self.tree_dof}",
                 f"  closures                 {self.closures} ({self.closure_rows} rows, rank "
                 f"{self.closure_rank})"]
        if self.redundant_rows:
            shown = ", ".join(self.redundant_rows[:8])
            more = f" ... ({len(self.redundant_rows)} in all)" if len(self.redundant_rows) > 8 \
                else ""
            lines.append(f"  redundant rows           {shown}{more}")
        lines += [f"  mobility                 {self.mobility}",
                  f"  actuated joints          {self.actuated}: "
                  + ("parameterise the motion" if self.parameterised
                     else "do NOT parameterise the motion")
                  + f" (smallest singular value of S^T W {self.actuation_sigma_min:.3g})",
                  f"  actuation redundancy     {self.actuation_redundancy}"]
        if self.assembled:
            lines.append(f"  assembly residual        {self.assembly_residual_m:.2e} m, "
                         f"{self.assembly_residual_rad:.2e} rad")
        else:
            lines.append(f"  assembly                 FAILED: {self.assembly_error}")
        if self.swing_error:
            lines.append(f"  {self.swing_s:g} s torque-free swing  FAILED: {self.swing_error}")
        elif self.swing_s > 0:
            lines.append(f"  {self.swing_s:g} s torque-free swing  energy drift "
                         f"{self.swing_energy_drift_rel:.2e} of the kinetic peak "
                         f"({self.swing_kinetic_peak_J:.3g} J), closure drift "
                         f"{self.swing_closure_drift_m:.2e} m")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)


def _row_names(mech) -> list[str]:
    names = []
    for c, rows in zip(mech.closures, mech.closure_rows, strict=True):
        names += [f"{c.name}.{a}" for a in _AXES[:rows]]
    return names


def redundant_rows(Jc: np.ndarray, names: list[str], rcond: float = RANK_RCOND) -> list[str]:
    """The rows of Jc that add no rank to the rows before them (in order)."""
    out, basis = [], np.zeros((0, Jc.shape[1]))
    scale = max(float(np.linalg.norm(Jc, 2)), 1e-300)
    for name, row in zip(names, Jc, strict=True):
        resid = row - basis.T @ (basis @ row) if basis.size else row
        if np.linalg.norm(resid) <= rcond * scale:
            out.append(name)
        else:
            basis = np.vstack([basis, resid / np.linalg.norm(resid)])
    return out


def analyse(robot, swing_s: float = 1.0, swing_step: float = 2.5e-4,
            q_act: np.ndarray | None = None) -> StructureReport:
    """The structure figures of a :class:`~pkm_pin.robot.ClosedLoopRobot`.

    Args:
        robot: the loaded robot.
        swing_s: length of the torque-free swing [s] (0: none).
        swing_step: the plant's integration step in the swing [s].
        q_act: actuated angles of the analysed configuration [rad] (default: neutral).
    """
    mech = robot.mechanism
    kin: ClosedLoopKinematics = robot.kin
    q_neutral = pin.neutral(mech.model)
    qa = q_neutral[mech.idx_q_act] if q_act is None else np.asarray(q_act, dtype=float)
    notes: list[str] = []
    try:
        q = kin.assemble(qa, q_start=q_neutral)
        assembled, err = True, ""
    except KinematicsError as exc:
        q, assembled, err = q_neutral, False, str(exc)
        notes.append("figures below are at the neutral configuration, which does not close")
    Jc = mech.closure_jacobian(q)
    sv = np.linalg.svd(Jc, compute_uv=False) if Jc.size else np.zeros(0)
    rank = int(np.sum(sv > RANK_RCOND * sv[0])) if sv.size else 0
    mobility = mech.model.nv - rank
    W = mech.null_space(Jc, RANK_RCOND)
    sa = np.linalg.svd(mech.S.T @ W, compute_uv=False) if W.size else np.zeros(0)
    ra = int(np.sum(sa > RANK_RCOND * max(sa[0], 1e-300))) if sa.size else 0
    parameterised = ra == mobility
    if not parameterised:
        notes.append(f"{mobility - ra} closed-loop freedom(s) that no actuated joint moves "
                     "(e.g. a rod spinning about its own axis, a free foot): the exact model "
                     "in actuated coordinates is not defined")
    rep = StructureReport(
        robot=robot.name, format=robot.files.format, tree_dof=mech.model.nv,
        closures=len(mech.closures), closure_rows=mech.n_rows, closure_rank=rank,
        redundant_rows=redundant_rows(Jc, _row_names(mech)) if Jc.size else [],
        mobility=mobility, actuated=mech.n_act, parameterised=parameterised,
        actuation_sigma_min=float(sa[min(mobility, sa.size) - 1]) if mobility and sa.size
        else 0.0,
        actuation_redundancy=mech.n_act - mobility if parameterised else 0,
        assembled=assembled, assembly_error=err,
        assembly_residual_m=mech.residual_norm(q),
        assembly_residual_rad=mech.angle_residual_norm(q), notes=notes)
    if swing_s > 0 and assembled:
        _swing(robot, q, rep, swing_s, swing_step)
    return rep


def free_swing(robot, q: np.ndarray, duration: float, h: float = 2.5e-4
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A torque-free swing of the plant under gravity from rest at the closed configuration q.

    Returns:
        t [s] (N+1,), q (N+1, nq), v (N+1, nv) and the closure drift [m] (N+1,) of every step.

    Raises:
        DivergenceError: the plant's (with the time and the last finite state).
    """
    plant: Plant = robot.plant
    n = max(1, int(round(duration / h)))
    tau = np.zeros(robot.n)
    plant.reset(q, np.zeros(plant.model.nv))
    ts, qs, vs, drift = [0.0], [plant.q.copy()], [plant.v.copy()], \
        [plant.mech.residual_norm(plant.q)]
    for _ in range(n):
        rpt = plant.step(tau, h)
        ts.append(plant.t)
        qs.append(plant.q.copy())
        vs.append(plant.v.copy())
        drift.append(rpt.drift)
    return np.array(ts), np.array(qs), np.array(vs), np.array(drift)


def _swing(robot, q: np.ndarray, rep: StructureReport, duration: float, h: float) -> None:
    rep.swing_s = float(duration)
    try:
        _t, qs, vs, drift = free_swing(robot, q, duration, h)
    except Exception as exc:  # reported, not raised: the check goes on
        rep.swing_error = str(exc).splitlines()[0]
        return
    mech, springs = robot.plant.mech, robot.plant.springs
    energy = np.array([mech.energy(a, b) for a, b in zip(qs, vs, strict=True)])
    total = energy.sum(axis=1)
    if springs is not None:
        total = total + np.array([springs.energy(a) for a in qs])
    kin_peak = float(energy[:, 0].max())
    rep.swing_kinetic_peak_J = kin_peak
    rep.swing_energy_drift_rel = float(np.max(np.abs(total - total[0]))) / kin_peak \
        if kin_peak > 0 else 0.0
    rep.swing_closure_drift_m = float(drift.max())
