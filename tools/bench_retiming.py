#!/usr/bin/env python3
"""Benchmark: retiming one Delta pick-and-place cycle (8 moves) to its time-optimal motion, with
the simplified model and with the plant's inverse dynamics (best of --repeat; toppra's import
excluded). Figures go in the README, never in a test.

Usage: python tools/bench_retiming.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import toppra  # noqa: F401  (imported once, outside the timing)

import pkm_pin
from pkm_pin.reference.trajectory import pick_and_place


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    d = pkm_pin.load_robot("delta")
    path = pick_and_place(1.0, 0.3, d.setup)
    for model in ("simplified", "plant"):
        best, dur = float("inf"), None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            plan, _ = path.retime_time_optimal(d, model=model)
            best = min(best, time.perf_counter() - t0)
            dur = plan.duration
        print(f"{model:10} model: retimed the 8-move cycle in {best:.2f} s (cycle {dur:.3f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
