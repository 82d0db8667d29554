#!/usr/bin/env python3
"""Table X (paper §VI-C5), the rigid-plant answer: aluminium against carbon-fibre rear arms at
2.5 G and 30 G (no payload), PIDFF and FF-ST-SMC, at the default reading and over the readings of
the studies ``tablex-delta`` and ``tablex-delta_carbon`` (one factor at a time).

The two robots differ only in the rear arm's mass (0.0653 -> 0.062 kg, same inertia, as the
paper states): this is what masses alone produce in a rigid-body plant.

Usage: python tools/table_x.py [--out DIR] [--workers N] [--markdown]
(the cases are cached in DIR, shared with ``pkm-pin study``/``reproduce`` runs there).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from pkm_pin.studies.executor import CaseCache, default_workers, run_cases
from pkm_pin.studies.reproduce import STUDY_DIR
from pkm_pin.studies.robustness import _reading_of
from pkm_pin.studies.study import load_study, write_table

#: Table X of the paper: RMSE_T [mm] per (material, acceleration, controller).
PAPER = {("aluminium", 2.5, "pidff"): 0.1392, ("aluminium", 2.5, "ff-st-smc"): 0.1031,
         ("aluminium", 30.0, "pidff"): 1.0732, ("aluminium", 30.0, "ff-st-smc"): 0.8058,
         ("carbon", 2.5, "pidff"): 0.126, ("carbon", 2.5, "ff-st-smc"): 0.1001,
         ("carbon", 30.0, "pidff"): 0.5667, ("carbon", 30.0, "ff-st-smc"): 0.4047}
#: Which scenario of each robot is which Table X cell [G].
CELLS = {"delta": {1: 2.5, 3: 30.0}, "delta_carbon": {1: 2.5, 2: 30.0}}
MATERIAL = {"delta": "aluminium", "delta_carbon": "carbon"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="pkm-pin-tablex", help="cache and tables")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    cache = CaseCache(Path(args.out))
    runs: dict[tuple, float] = {}  # (material, accel, controller, reading) -> RMSE_T
    for robot in ("delta", "delta_carbon"):
        st = load_study(STUDY_DIR / f"tablex-{robot}.toml")
        rows = run_cases(st.cases, cache=cache, workers=default_workers()
                         if args.workers is None else args.workers)
        Path(args.out).mkdir(parents=True, exist_ok=True)
        write_table(rows, Path(args.out) / f"{st.name}.parquet")
        for r in rows:
            if r["status"] == "ok":
                key = (MATERIAL[robot], CELLS[robot][r["scenario"]], r["controller"],
                       _reading_of(r))
                runs[key] = r["rmse_T_mm"]
    readings = sorted({k[3] for k in runs}, key=lambda rd: rd.label())
    default = next(rd for rd in readings if rd.label() == "default")
    sep = " | " if args.markdown else "  "
    head = ["cell", "controller", "aluminium [mm]", "carbon [mm]", "change", "paper Al",
            "paper C", "paper change", f"change over {len(readings)} readings: median [min, max]"]
    lines = [sep.join(head)]
    if args.markdown:
        lines = ["| " + lines[0] + " |", "|" + "---|" * len(head)]
    for accel in (2.5, 30.0):
        for ctl in ("pidff", "ff-st-smc"):
            al = runs.get(("aluminium", accel, ctl, default), math.nan)
            c = runs.get(("carbon", accel, ctl, default), math.nan)
            pa, pc = PAPER[("aluminium", accel, ctl)], PAPER[("carbon", accel, ctl)]
            ch = [100 * (runs[("carbon", accel, ctl, rd)] - runs[("aluminium", accel, ctl, rd)])
                  / runs[("aluminium", accel, ctl, rd)] for rd in readings
                  if ("carbon", accel, ctl, rd) in runs and ("aluminium", accel, ctl, rd) in runs]
            cells = [f"{accel:g} G", ctl, f"{al:.4f}", f"{c:.4f}", f"{100 * (c - al) / al:+.2f} %",
                     f"{pa:.4f}", f"{pc:.4f}", f"{100 * (pc - pa) / pa:+.1f} %",
                     f"{np.median(ch):+.2f} % [{min(ch):+.2f}, {max(ch):+.2f}]"]
            line = sep.join(cells)
            lines.append("| " + line + " |" if args.markdown else line)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
