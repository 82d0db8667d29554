"""``pkm-pin check`` on every vendored closed-loop robot (urdf/collection), as a Markdown table.

    python tools/check_collection.py [--swing S]

The table of docs/robots.md is this command's output (1 s swings: about a minute on one core).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pkm_pin.exceptions import PkmError
from pkm_pin.models.structure import analyse
from pkm_pin.robot import load_closed_loop

ROOT = Path(__file__).resolve().parent.parent
COLLECTION = ROOT / "urdf" / "collection"


def robots() -> list[Path]:
    """The vendored robot files: each Gepetto robot.urdf, then the MJCF files."""
    return sorted((COLLECTION / "gepetto").glob("*/robot.urdf")) + \
        sorted((COLLECTION / "mjcf").glob("*.xml"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--swing", type=float, default=1.0, help="swing length [s] (default 1)")
    args = ap.parse_args(argv)
    print("| robot | format | tree DOF | rows (rank) | mobility | actuated | parameterised "
          "(σ_min) | redundancy | assembly residual [m] | energy drift / KE peak | "
          "closure drift [m] | note |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in robots():
        name = path.parent.name if path.stem == "robot" else path.stem
        t0 = time.perf_counter()
        try:
            rep = analyse(load_closed_loop(path), swing_s=args.swing)
        except PkmError as exc:
            msg = str(exc).replace(f"{ROOT}/", "")  # paths as in the repository
            print(f"| {name} | | | | | | | | | | | does not load: {msg} |")
            continue
        if not rep.assembled:
            note = "neutral configuration does not assemble: " + rep.assembly_error.split(": ")[-1]
        elif rep.swing_error:
            note = "swing: " + rep.swing_error[:120]
        else:
            note = ""
        swing = (f"{rep.swing_energy_drift_rel:.1e} | {rep.swing_closure_drift_m:.1e}"
                 if rep.assembled and not rep.swing_error else "– | –")
        print(f"| {name} | {rep.format} | {rep.tree_dof} | {rep.closure_rows} ({rep.closure_rank}) "
              f"| {rep.mobility} | {rep.actuated} | {'yes' if rep.parameterised else 'no'} "
              f"({rep.actuation_sigma_min:.2g}) | {rep.actuation_redundancy} | "
              f"{rep.assembly_residual_m:.1e} | {swing} | {note} "
              f"({time.perf_counter() - t0:.1f} s) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
