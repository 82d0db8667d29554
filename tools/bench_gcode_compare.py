#!/usr/bin/env python3
"""Two source trees' G-code reader side by side: ``tools/bench_gcode.py``'s one-size run (a
plain CAM program of N G1 lines: load_gcode with the workspace check, then parse, check and
plan of the Block list) in each tree, alternately, each in its own process; reports the CPU
time of each process (user + system, ``os.wait4``) and the bench's own timings.

Usage: python tools/bench_gcode_compare.py OLD_ROOT NEW_ROOT [--lines 1000000] [--rounds 2]
(a root holds src/ and tools/; e.g. ``git archive 20bdad3 | tar -x -C /tmp/old``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys


def run(root: str, lines: int) -> dict:
    env = dict(os.environ, PYTHONPATH=os.path.join(os.path.abspath(root), "src"),
               OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, os.path.join(root, "tools", "bench_gcode.py"),
                             "--one", str(lines)], stdout=subprocess.PIPE, env=env, text=True)
    out = proc.stdout.read()
    _pid, status, usage = os.wait4(proc.pid, 0)
    if status != 0:
        raise SystemExit(f"{root}: the bench failed ({status})")
    res = json.loads(out.strip().splitlines()[-1])
    res["cpu_s"] = usage.ru_utime + usage.ru_stime
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--lines", type=int, default=1_000_000)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    rows = []
    for r in range(args.rounds):
        for name, root in (("old", args.old), ("new", args.new)):
            res = run(root, args.lines)
            rows.append((name, r, res))
            print(f"{name} round {r}: cpu {res['cpu_s']:.2f} s, load_gcode "
                  f"{res['load_gcode_s']:.2f} s, parse {res['parse_s']:.2f} s, check "
                  f"{res['check_s']:.2f} s, plan {res['plan_s']:.2f} s (wall)", flush=True)
    best = {n: min(res["cpu_s"] for m, _r, res in rows if m == n) for n in ("old", "new")}
    print(f"best CPU time: old {best['old']:.2f} s, new {best['new']:.2f} s, new/old "
          f"{best['new'] / best['old']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
