#!/usr/bin/env python3
"""Profile of a closed loop (default: the SPIDER4, PIDFF, eq. 52, rod forces recorded) on the
first seconds of scenario 1: the top entries by own time, cProfile on the process clock (run on
demand).

Usage: python tools/bench_profile.py [--robot spider4] [--controller pidff] [--seconds 0.4]
                                     [--top 10]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pkm_pin
from pkm_pin.control import controller_for
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=0.4)
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--robot", default="spider4")
    ap.add_argument("--controller", default="pidff")
    args = ap.parse_args(argv)
    setup = pkm_pin.load_robot(args.robot).setup
    robot = pkm_pin.load_robot(args.robot, friction=setup_friction(setup))
    dt = setup.control_period
    n = int(round(args.seconds / dt))
    tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(dt).head(n)
    tr.to_joint_space(robot)
    ctl = controller_for(robot, args.controller)
    pr = cProfile.Profile(timer=time.process_time)
    pr.enable()
    pkm_pin.simulate(robot, ctl, tr)
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(args.top)
    root = os.path.dirname(os.path.dirname(pkm_pin.__file__)) + os.sep
    print(out.getvalue().replace(root, ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
