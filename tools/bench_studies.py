#!/usr/bin/env python3
"""Benchmark of the study engine (run on demand; the figures go in the README, never in a test).

Measured side by side in one run (the machine is noisy):

1. set-up: ``pkm-pin simulate delta --scenario 1`` from the process launch, and from the
   command's start, to the first control step (the robot, the reference, the feedforward);
2. ``pkm-pin reproduce delta --default-only`` (table + sweep) at 1 and at 2 workers;
3. a benchmark study (``--study``, default the shipped delta-oat restricted to the scenarios and
   sweep points given) at 1 and 2 workers, fresh caches;
4. Dask's overhead per task on a LocalCluster (trivial tasks), and a projection for a 64-core
   cluster from the measured per-case costs: max(Σ case / 64, longest case) + cases x overhead.

Usage: python tools/bench_studies.py [--skip-reproduce] [--study FILE]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

REPO = Path(__file__).resolve().parent.parent
FIRST_STEP = r"""
import sys, time
t_main = time.perf_counter()
import pkm_pin.sim.closed_loop as cl
orig = cl.simulate
def timed(*a, **k):
    prog = k.get("progress")
    def first(done, total):
        if done == 1:
            print(f"FIRST_STEP {time.time():.6f} {time.perf_counter() - t_main:.4f}", flush=True)
            raise SystemExit(0)
        if prog: prog(done, total)
    k["progress"] = first
    return orig(*a, **k)
cl.simulate = timed
import pkm_pin.studies.scenarios as sc
sc.simulate = timed
from pkm_pin.ui.cli import main
main(["-q", "simulate", "delta", "--scenario", "1", "--controller", "ff-st-smc", "--out",
      sys.argv[1]])
"""


def setup_time(tmp: Path, repeat: int = 3) -> tuple[float, float]:
    """(from launch, from the command's start) to the first step [s], best of ``repeat``."""
    best_launch, best_cmd = float("inf"), float("inf")
    for _ in range(repeat):
        t0 = time.time()
        out = subprocess.run([sys.executable, "-c", FIRST_STEP, str(tmp / "r.npz")],
                             capture_output=True, text=True, check=False).stdout
        line = next(x for x in out.splitlines() if x.startswith("FIRST_STEP"))
        _, t_abs, t_cmd = line.split()
        best_launch = min(best_launch, float(t_abs) - t0)
        best_cmd = min(best_cmd, float(t_cmd))
    return best_launch, best_cmd


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def dask_overhead(n: int = 400) -> float:
    """Seconds per trivial task through a 2-worker LocalCluster (submit to result)."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, silence_logs=50) as cluster, Client(cluster) as c:
        c.gather(c.map(abs, range(10)))  # warm
        t0 = time.perf_counter()
        c.gather(c.map(abs, range(-n, 0), pure=False))
        return (time.perf_counter() - t0) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-reproduce", action="store_true")
    ap.add_argument("--study", default=str(REPO / "tools" / "bench_study.toml"))
    args = ap.parse_args()
    exe = [sys.executable, "-m", "pkm_pin.ui.cli", "-q"]
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        launch, cmd = setup_time(tmp)
        print(f"simulate --scenario 1: first step {launch:.2f} s after launch, {cmd:.2f} s after "
              "the command's start (best of 3)")
        if not args.skip_reproduce:
            for w in (1, 2):
                t = timed([*exe, "reproduce", "delta", "--default-only", "--workers", str(w)])
                print(f"reproduce delta --default-only, {w} worker(s): {t:.1f} s")
        walls = {}
        for w in (1, 2):
            out = tmp / f"study{w}"
            walls[w] = timed([*exe, "study", args.study, "--out", str(out), "--workers", str(w)])
        from pkm_pin.studies.study import load_study, read_table

        st = load_study(args.study)
        rows = read_table(tmp / "study2" / f"{st.name}.parquet")
        cost = [r["wall_s"] for r in rows]
        print(f"study {st.name}: {len(rows)} cases; 1 worker {walls[1]:.1f} s, 2 workers "
              f"{walls[2]:.1f} s (speed-up {walls[1] / walls[2]:.2f}); per case mean "
              f"{sum(cost) / len(cost):.2f} s, longest {max(cost):.2f} s")
        ovh = dask_overhead()
        t64 = max(sum(cost) / 64, max(cost)) + len(cost) * ovh
        print(f"Dask overhead per task: {ovh * 1e3:.1f} ms; projected on 64 cores: {t64:.1f} s "
              f"(max(sum/64, longest) + cases x overhead)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
