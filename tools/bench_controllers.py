#!/usr/bin/env python3
"""Online cost per call of each controller (run on demand; figures go in the README).

The feedforward controllers precompute M(q_d)q̈_d + C q̇_d + G(q_d) once per run (``reset``);
CT-ST-SMC evaluates the model on the measured state at every call (paper §II-C, §III).

Usage: python tools/bench_controllers.py
"""

from __future__ import annotations

import time

import numpy as np

import pkm_pin
from pkm_pin.control import JointReference, controller_for
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.trajectory import pick_and_place


def main() -> int:
    robot = pkm_pin.load_robot("delta")
    model = SimplifiedModel(robot.params, robot.kin)
    tr = pick_and_place(20.0, 2.15, robot.setup).discretize(1e-3, robot)
    ref = JointReference(tr.q, tr.qd, tr.qdd)
    n = len(tr.t)
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 1e-4, size=tr.q.shape)
    print(f"{'controller':12} {'reset (precompute) [ms]':>24} {'per call [µs]':>14}")
    for name in ("pidff", "ct-st-smc", "ff-st-smc"):
        ctl = controller_for(robot, name, model)
        t0 = time.perf_counter()
        ctl.reset(ref, 1e-3)
        t_reset = time.perf_counter() - t0
        best = np.inf
        for _ in range(3):
            ctl.reset(ref, 1e-3)
            t0 = time.perf_counter()
            for k in range(n):
                ctl.torque(k, tr.q[k] + noise[k], tr.qd[k])
            best = min(best, (time.perf_counter() - t0) / n)
        print(f"{name:12} {t_reset * 1e3:24.1f} {best * 1e6:14.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
