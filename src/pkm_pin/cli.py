"""The ``pkm-pin`` command line.

Every subcommand prints an example in its help; user errors print one line on stderr and exit 2.
Heavy imports (matplotlib) happen only inside the command that needs them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from .exceptions import PkmError

EPILOG_MAIN = """examples:
  pkm-pin info
  pkm-pin model-error delta --json model_error.json --plot model_error.png
"""


class _UserError(Exception):
    pass


def _cmd_info(args: argparse.Namespace) -> int:
    import numpy as np
    import pinocchio as pin

    from . import __version__
    from .resources import available_robots, robots_dir

    print(f"pkm_pin {__version__}")
    print(f"pinocchio {pin.__version__}, numpy {np.__version__}")
    print(f"robot files: {robots_dir()}")
    for name in available_robots():
        print(f"  {name}: {name}.toml, {name}.urdf, {name}.closures.toml")
    return 0


def _cmd_model_error(args: argparse.Namespace) -> int:
    from .model_error import DEFAULT_ACCELS_G, model_error, workspace_grid

    accels = tuple(args.accel) if args.accel else DEFAULT_ACCELS_G
    grid = workspace_grid(n_xy=3, z_levels=(-0.45,)) if args.quick else None

    def progress(k, n, label):
        if args.verbose:
            print(f"[{k}/{n}] {label}", file=sys.stderr)

    rep = model_error(args.robot, accels_g=accels, grid=grid, progress=progress)
    if not args.quiet:
        print(rep.markdown() if args.markdown else rep.table())
    if args.json:
        rep.write_json(args.json)
        if not args.quiet:
            print(f"wrote {args.json}")
    if args.plot:
        rep.plot(args.plot)
        if not args.quiet:
            print(f"wrote {args.plot}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(
        prog="pkm-pin", description="Pinocchio reference plant and simplified model of PKMs.",
        epilog=EPILOG_MAIN, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    parser.add_argument("-v", "--verbose", action="store_true", help="print progress")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("info", help="versions and where the robot files are",
                       epilog="example:\n  pkm-pin info",
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser(
        "model-error", help="cross-check the simplified model against the plant",
        description="Torque error of the paper's simplified model (eqs. 42-51) against the "
        "constrained plant, along a point-to-point cycle and over a workspace grid.",
        epilog="example:\n  pkm-pin model-error delta --json me.json --plot me.png",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("robot", help="robot name (see 'pkm-pin info')")
    p.add_argument("--accel", type=float, nargs="+", metavar="G",
                   help="peak accelerations in G (default 2.5 10 20 30)")
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    p.add_argument("--plot", metavar="PATH", help="write a PNG plot")
    p.add_argument("--quick", action="store_true", help="coarse workspace grid (for tests)")
    p.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    p.set_defaults(func=_cmd_model_error)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``pkm-pin``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    # Options given before or after the subcommand both count.
    args.quiet = getattr(args, "quiet", False)
    args.verbose = getattr(args, "verbose", False)
    try:
        return int(args.func(args) or 0)
    except (PkmError, _UserError, OSError) as exc:
        print(f"pkm-pin {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
