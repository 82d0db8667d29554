#!/usr/bin/env python3
"""Cost of the argument checks (pkm_pin.checks) at the entry points the closed loop calls once
per period: ``plant.step``, ``kin.fk`` and ``simplified.M_C_G`` (run on demand; never a test).

CPU time per call (``time.process_time``, best of 7), so that a loaded machine's waiting does not
count. To compare with the source before the checks, run it twice:

    PYTHONPATH=src python tools/bench_checks.py
    git archive 502da98 src urdf | tar -x -C /tmp/base && PYTHONPATH=/tmp/base/src \
        python tools/bench_checks.py

Usage: python tools/bench_checks.py [--repeat 7]
"""

from __future__ import annotations

import argparse
import os
import time
import timeit

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

import pkm_pin


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    robot = pkm_pin.load_robot("delta")
    plant = robot.plant
    q0 = robot.ik(np.array([0.0, 0.0, -0.45]))
    plant.reset_actuated(q0)
    tau, qd = np.zeros(3), np.zeros(3)
    calls = {"plant.step": (lambda: plant.step(tau, 1e-3), 200),
             "kin.fk": (lambda: robot.kin.fk(q0), 2000),
             "simplified.M_C_G": (lambda: robot.simplified.M_C_G(q0, qd), 2000)}
    for name, (fn, n) in calls.items():
        t = timeit.Timer(fn, timer=time.process_time)
        print(f"{name}: {min(t.repeat(args.repeat, n)) / n * 1e6:.2f} us CPU per call")


if __name__ == "__main__":
    main()
