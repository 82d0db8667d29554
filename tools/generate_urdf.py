#!/usr/bin/env python3
"""Regenerate urdf/<robot>.urdf and urdf/<robot>.closures.toml from urdf/<robot>.toml.

Usage: python tools/generate_urdf.py [ROBOT ...]   (default: every robot with a parameter file)
The files are committed; tests/test_urdf.py checks that they do not drift from this generator.
"""

from __future__ import annotations

import sys
from pathlib import Path

from pkm_pin.description.params import load_params
from pkm_pin.description.urdfgen import generate_closures, generate_urdf
from pkm_pin.io import atomic_write_text

# Always the checkout's urdf/ (never an installed copy of the package).
URDF_DIR = Path(__file__).resolve().parent.parent / "urdf"


def main(argv: list[str] | None = None) -> int:
    # <name>.toml is a robot's parameter file (not <name>.closures.toml or <name>.setup.toml).
    names = (argv if argv is not None else sys.argv[1:]) or sorted(
        p.stem for p in URDF_DIR.glob("*.toml") if "." not in p.stem)
    for name in names:
        p = load_params(URDF_DIR / f"{name}.toml")
        atomic_write_text(URDF_DIR / f"{name}.urdf", generate_urdf(p))
        atomic_write_text(URDF_DIR / f"{name}.closures.toml", generate_closures(p))
        print(f"wrote {name}.urdf and {name}.closures.toml in {URDF_DIR}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
