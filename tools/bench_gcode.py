#!/usr/bin/env python3
"""Benchmark of the G-code reader (run on demand; figures go in the README, never in a test).

For programs of 1e3, 1e4, 1e5 and 1e6 lines generated in memory (a random walk of 0.2-1 mm G1
segments in a 60 mm square of the Delta's working plane, z = -450 mm, every junction a corner),
reports side by side the time to parse (``parse_program``, the Block list), to check against the
Delta's workspace (``check_workspace``, 32 points per block) and to plan (``plan_program``), and
the peak memory. The path a file takes (``load_gcode``: parse, check and plan without the Block
list) is timed too. Each size runs in its own process, so that the peak resident memory
(``ru_maxrss``) is that size's; it includes the interpreter, numpy, pinocchio and the program
text (the baseline column is the process before the program is generated).

A second table (``--cam``) is the CAM case: circles of radius 20 mm cut into 1.3 mm G1 segments
at F6000 (the polylines CAM writes), under G61 (stop at every corner) and G64 P0.01 (blend
within 0.01 mm): load_gcode time without and with the Delta's workspace check, blocks per
second, peak memory, and the planned time against length/feed.

Usage: python tools/bench_gcode.py [--sizes 1000 10000 100000 1000000] [--cam] [--json OUT]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def program(n: int, seed: int = 0) -> str:
    """n G1 lines (plus a 3-line header), mm, in the Delta's working plane."""
    import numpy as np

    rng = np.random.default_rng(seed)
    ang = rng.uniform(0.0, 2.0 * np.pi, n)
    step = rng.uniform(0.2, 1.0, n)
    pts = np.cumsum(np.column_stack([step * np.cos(ang), step * np.sin(ang)]), axis=0)
    pts = 30.0 * np.tanh(pts / 30.0)
    return "G21 G90 G17\nG0 X0 Y0 Z-450\nF3000\n" + "".join(
        f"G1 X{x:.4f} Y{y:.4f}\n" for x, y in pts)


def cam_program(n: int, mode: str) -> str:
    """n G1 lines: circles of radius 20 mm in 1.3 mm chords at F6000, z = -450 mm."""
    import numpy as np

    per = int(round(2 * np.pi * 20.0 / 1.3))
    th = 2 * np.pi * np.arange(1, n + 1) / per
    x, y = 20.0 * np.cos(th), 20.0 * np.sin(th)
    return f"G21 G90 G17 {mode}\nG0 X20 Y0 Z-450\nF6000\n" + "".join(
        f"G1 X{a:.4f} Y{b:.4f}\n" for a, b in zip(x, y, strict=True))


def run_cam(n: int, mode: str) -> dict:
    """The CAM case of one size and mode, in this process."""
    import pkm_pin
    from pkm_pin.reference.gcode import MachineLimits, load_gcode

    robot = pkm_pin.load_robot("delta")
    limits = MachineLimits.from_setup(robot.setup)
    text = cam_program(n, mode)
    out = {"lines": n, "mode": mode, "baseline_mb": _rss_mb()}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "cam.ngc")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        del text
        t = time.perf_counter()
        plan = load_gcode(path, limits)
        out["plan_s"] = time.perf_counter() - t
        out["blocks_per_s"] = n / out["plan_s"]
        st = plan.program_stats()
        out["pieces"] = st["pieces"]
        out["time_over_length_feed"] = st["duration_over_length_feed"]
        del plan
        out["peak_mb"] = _rss_mb()
        if n <= 100_000:
            t = time.perf_counter()
            load_gcode(path, limits, robot=robot)
            out["with_check_s"] = time.perf_counter() - t
    return out


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def run_one(n: int) -> dict:
    """One size, in this process: times [s] and peak memory [MB]."""
    import pkm_pin
    from pkm_pin.reference.gcode import (
        MachineLimits,
        check_workspace,
        load_gcode,
        parse_program,
        plan_program,
    )

    robot = pkm_pin.load_robot("delta")
    limits = MachineLimits.from_setup(robot.setup)
    base = _rss_mb()
    text = program(n)
    out = {"lines": n, "baseline_mb": base}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench.ngc")
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
        t = time.perf_counter()
        plan = load_gcode(path, limits, robot=robot)
        out["load_gcode_s"] = time.perf_counter() - t
        out["load_gcode_peak_mb"] = _rss_mb()
        out["pieces"] = len(plan.pieces)
        out["length_m"] = plan.length
        out["duration_s"] = plan.duration
        del plan
    t = time.perf_counter()
    blocks = parse_program(text, "bench.ngc")
    out["parse_s"] = time.perf_counter() - t
    t = time.perf_counter()
    check_workspace(blocks, robot, "bench.ngc", text)
    out["check_s"] = time.perf_counter() - t
    t = time.perf_counter()
    plan = plan_program(blocks, limits, file="bench.ngc", text=text)
    out["plan_s"] = time.perf_counter() - t
    out["blocks_peak_mb"] = _rss_mb()
    assert len(plan.pieces) == out["pieces"] and plan.length == out["length_m"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000, 1_000_000])
    ap.add_argument("--json", help="also write the figures to this JSON file")
    ap.add_argument("--cam", action="store_true", help="the CAM table (G61 vs G64) only")
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)  # child process: one size
    ap.add_argument("--mode", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.one is not None:
        print(json.dumps(run_one(args.one) if args.mode is None else
                         run_cam(args.one, args.mode)))
        return 0
    if args.cam:
        return _cam_table(args)
    rows = []
    for n in args.sizes:
        res = subprocess.run([sys.executable, __file__, "--one", str(n)], capture_output=True,
                             text=True, check=False)
        if res.returncode != 0:
            print(res.stderr, file=sys.stderr)
            return 1
        rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    head = (f"{'lines':>9} {'load_gcode':>11} {'peak':>8} | {'parse':>8} {'check':>8} "
            f"{'plan':>8} {'peak':>8} | {'base':>7} {'pieces':>8}")
    print("load_gcode = parse + check + plan of a file, arrays only; then the Block-list API")
    print("(parse_program, check_workspace, plan_program); times [s], peak RSS [MB]")
    print(head)
    for r in rows:
        print(f"{r['lines']:>9} {r['load_gcode_s']:>11.2f} {r['load_gcode_peak_mb']:>8.0f} | "
              f"{r['parse_s']:>8.2f} {r['check_s']:>8.2f} {r['plan_s']:>8.2f} "
              f"{r['blocks_peak_mb']:>8.0f} | {r['baseline_mb']:>7.0f} {r['pieces']:>8}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


def _cam_table(args) -> int:
    rows = []
    for n in args.sizes:
        for mode in ("G61", "G64 P0.01"):
            res = subprocess.run([sys.executable, __file__, "--one", str(n), "--mode", mode],
                                 capture_output=True, text=True, check=False)
            if res.returncode != 0:
                print(res.stderr, file=sys.stderr)
                return 1
            rows.append(json.loads(res.stdout.strip().splitlines()[-1]))
    print("CAM polylines (1.3 mm chords of R20 circles, F6000): load_gcode without the workspace "
          "check [s], blocks/s, peak RSS [MB], planned time / (length/feed); with the check [s]")
    print(f"{'lines':>9} {'mode':>10} {'plan':>8} {'blocks/s':>10} {'peak':>7} {'T/(L/F)':>8} "
          f"{'pieces':>8} {'+check':>8}")
    for r in rows:
        chk = f"{r['with_check_s']:>8.2f}" if "with_check_s" in r else f"{'-':>8}"
        print(f"{r['lines']:>9} {r['mode']:>10} {r['plan_s']:>8.2f} {r['blocks_per_s']:>10.0f} "
              f"{r['peak_mb']:>7.0f} {r['time_over_length_feed']:>8.3f} {r['pieces']:>8} {chk}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
