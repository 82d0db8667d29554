"""How long one change of the Delta explorer takes (run on demand; not a test): one cycle re-run,
its two figures and the replay page, per kind of change (the notebook's budget: 2 s).

    PYTHONPATH=src python tools/bench_explorer.py

Prints, per change, the wall and CPU time of ``DeltaExplorer.update`` plus the replay page
(what a slider's release costs before the browser draws), best of 3, and the machine's load
average (on a busy machine the wall time is the CPU time times the contention).
"""

from __future__ import annotations

import os
import time

from pkm_pin.ui.explorer import DeltaExplorer
from pkm_pin.ui.viz import jupyter_replay

CHANGES = [("start: ff-st-smc, 5 G", {}),
           ("peak 30 G", {"accel_g": 30.0}),
           ("peak 2.5 G (the longest cycle, 1.86 s)", {"accel_g": 2.5}),
           ("controller pidff", {"controller": "pidff"}),
           ("payload 210 g", {"payload_kg": 0.21}),
           ("velocity exact", {"reading": {"velocity": "exact"}}),
           ("Kp x 2", {"gains": {"Kp": 1440.0, "Kd": 2.0, "Ki": 3600.0}})]


def main() -> None:
    e = DeltaExplorer()
    e.update()  # loads the robot once, as the notebook's first cell does
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    worst = 0.0
    for label, change in CHANGES:
        best, cpu = float("inf"), float("inf")
        for _ in range(3):
            t0, c0 = time.perf_counter(), time.process_time()
            e.update(**change)
            jupyter_replay(e.run, height=360)
            best = min(best, time.perf_counter() - t0)
            cpu = min(cpu, time.process_time() - c0)
        worst = max(worst, best)
        print(f"{label:40s} wall {best:5.2f} s  CPU {cpu:5.2f} s   {e.summary()}")
    print(f"slowest change: {worst:.2f} s of wall time (budget 2 s; the CPU time is what a "
          "quiet core would take)")


if __name__ == "__main__":
    main()
