#!/usr/bin/env python3
"""One-factor runs for the SPIDER4's Table IV: which assumption of urdf/spider4*.toml changes
the controllers' ranking, and by how much.

Each variant changes one assumption and runs CT-ST-SMC, PIDFF and FF-ST-SMC on the first
``--seconds`` of scenario 1 (F2540 mm/min), with eq. 52 as the paper applies it.

Usage: python tools/spider4_assumptions.py [--seconds 10] [--scenario 1]
"""

from __future__ import annotations

import argparse
import time

import pkm_pin
from pkm_pin.control import SensorModel, controller_for
from pkm_pin.dynamics.plant import Friction
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--scenario", type=int, default=1)
    args = ap.parse_args(argv)
    base = pkm_pin.load_robot("spider4")
    setup = base.setup
    fr = setup_friction(setup)
    sens = SensorModel.from_setup(setup)
    variants = {
        "as the files say": {},
        "no friction": {"friction": None},
        "Coulomb 12 -> 3 N m": {"friction": Friction(fr.viscous, fr.coulomb / 4, fr.smoothing)},
        "viscous 5 -> 0 N m s/rad": {"friction": Friction(fr.viscous * 0, fr.coulomb,
                                                           fr.smoothing)},
        "encoder noise 1e-5 rad": {"sensors": SensorModel.from_setup(setup, noise_std=1e-5,
                                                                     seed=7)},
        "arm-side encoder 2^17": {"sensors": SensorModel(2**17, sens.velocity_cutoff_hz,
                                                         sens.velocity_estimator)},
        "model split 2/3": {"split": 2.0 / 3.0},
    }
    sc = setup.scenarios[args.scenario]
    ctls = ("ct-st-smc", "pidff", "ff-st-smc")
    print(f"SPIDER4 scenario {sc.id}, first {args.seconds:g} s, eq. 52 on; RMSE_T [mm] / "
          "RMSE_J [deg]")
    print(f"{'variant':28} " + " ".join(f"{c:>20}" for c in ctls) + "  ranking (best first)")
    for label, v in variants.items():
        t0 = time.perf_counter()
        robot = pkm_pin.load_robot("spider4", friction=v.get("friction", fr))
        tr = scenario_plan(robot, setup, sc).discretize(setup.control_period)
        k = int(round(args.seconds / setup.control_period))
        tr.t, tr.X, tr.Xd, tr.Xdd = (a[:k] for a in (tr.t, tr.X, tr.Xd, tr.Xdd))
        tr.to_joint_space(robot)
        model = SimplifiedModel(robot.params, robot.kin, split=v.get("split", 0.5))
        res = {}
        for c in ctls:
            run = pkm_pin.simulate(robot, controller_for(robot, c, model), tr,
                                   sensors=v.get("sensors", sens))
            m = run.metrics()
            res[c] = (m.rmse_T_mm, m.rmse_J_deg)
        rank = " < ".join(sorted(ctls, key=lambda c: res[c][0]))
        print(f"{label:28} " + " ".join(f"{res[c][0]:9.4f} / {res[c][1]:8.4f}" for c in ctls)
              + f"  {rank}  ({time.perf_counter() - t0:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
