#!/usr/bin/env python3
"""How much internal force (prestress) each controller injects into the SPIDER4, with and
without eq. 52, encoder noise on and off, on the first ``--seconds`` of both scenarios.

Columns: RMS of the applied torque's internal part (null space of Aᵀ) [N m], RMS and peak of
the rod forces it alone causes [N], RMSE_T [mm]; and, per scenario, the internal part of the
feedforward alone (the simplified model on the reference, before any feedback).

Usage: python tools/spider4_internal_forces.py [--seconds 5] [--noise 2e-5]
"""

from __future__ import annotations

import argparse

import numpy as np

import pkm_pin
from pkm_pin.control import JointReference, SensorModel, controller_for
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--noise", type=float, default=2e-5, help="encoder noise std [rad]")
    args = ap.parse_args(argv)
    setup = pkm_pin.load_robot("spider4").setup
    robot = pkm_pin.load_robot("spider4", friction=setup_friction(setup))
    print("| scenario | controller | encoder noise [rad] | eq. 52 | internal torque RMS [N m] "
          "| prestress RMS [N] | prestress peak [N] | RMSE_T [mm] |")
    print("|---|---|---|---|---|---|---|---|")
    for sc_id, sc in sorted(setup.scenarios.items()):
        tr = scenario_plan(robot, setup, sc).discretize(setup.control_period)
        k = int(round(args.seconds / setup.control_period))
        tr.t, tr.X, tr.Xd, tr.Xdd = (a[:k] for a in (tr.t, tr.X, tr.Xd, tr.Xdd))
        tr.to_joint_space(robot)
        ff = controller_for(robot, "pidff")
        ff.reset(JointReference(tr.q, tr.qd, tr.qdd), setup.control_period)
        ff_int = np.array([robot.internal_basis(q, X).T @ f
                           for q, X, f in zip(tr.q, tr.X, ff.ff, strict=True)])
        print(f"| {sc_id} | feedforward alone | — | off | {np.sqrt(np.mean(ff_int**2)):.3g} "
              "| | | |")
        for noise in (0.0, args.noise):
            sensors = SensorModel.from_setup(setup, noise_std=noise, seed=1)
            for ctl in setup.scenario_controllers:
                for proj in (False, True):
                    run = pkm_pin.simulate(robot, controller_for(robot, ctl), tr,
                                           sensors=sensors, project_redundancy=proj)
                    m = run.metrics()
                    print(f"| {sc_id} | {ctl} | {noise:g} | {'on' if proj else 'off'} "
                          f"| {m.internal_torque_rms:.3g} | {m.internal_rod_force_rms:.3g} "
                          f"| {m.internal_rod_force_max:.3g} | {m.rmse_T_mm:.4f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
