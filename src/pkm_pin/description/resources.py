"""Where the robot files are, and the registry of robots.

A robot ``<name>`` is a set of files in one directory: ``<name>.toml`` (the mechanism's
parameters), ``<name>.urdf`` and ``<name>.closures.toml`` (generated from them),
``<name>.setup.toml`` (drives, control, gains, friction, sensors, workspace, cycles, the paper's
scenarios, the replay camera). The directories searched, in order: those of the environment
variable ``PKM_PIN_ROBOT_PATH`` (``os.pathsep``-separated), then the shipped ones (``urdf/`` at
the top of a checkout, ``pkm_pin/urdf`` in a wheel).
"""

from __future__ import annotations

import os
from pathlib import Path

from ..exceptions import UnknownNameError

_HERE = Path(__file__).resolve().parent.parent
ROBOT_PATH_ENV = "PKM_PIN_ROBOT_PATH"
#: The files of a robot: kind -> file-name suffix.
ROBOT_FILES = {"toml": ".toml", "urdf": ".urdf", "closures": ".closures.toml",
               "setup": ".setup.toml"}


def robots_dir() -> Path:
    """The shipped directory of robot files."""
    for cand in (_HERE / "urdf", _HERE.parent.parent / "urdf"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"robot files not found next to {_HERE} (looked for urdf/)")


def search_path() -> list[Path]:
    """Directories searched for robots, first match wins."""
    extra = [Path(p) for p in os.environ.get(ROBOT_PATH_ENV, "").split(os.pathsep) if p]
    return [*extra, robots_dir()]


def _robots() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for d in search_path():
        if not d.is_dir():
            continue
        for p in sorted(d.glob("*.toml")):
            name = p.name[: -len(".toml")]
            if "." not in name:  # <name>.toml, not <name>.closures.toml / .setup.toml
                found.setdefault(name, d)
    return found


def available_robots() -> list[str]:
    """Names of the robots that have a parameter file on the search path."""
    return sorted(_robots())


def robot_file(name: str, kind: str) -> Path:
    """Path of one robot file; ``kind`` in :data:`ROBOT_FILES`.

    Raises:
        UnknownNameError: unknown robot name (lists the nearest and the known ones).
    """
    robots = _robots()
    if name not in robots:
        raise UnknownNameError(
            "robot", name, robots,
            f"a robot is a set of files <name>.toml, .urdf, .closures.toml, .setup.toml in "
            f"{robots_dir()} or a directory of ${ROBOT_PATH_ENV}")
    return robots[name] / f"{name}{ROBOT_FILES[kind]}"


def example_robot_data_dir() -> Path:
    """The ``robots/`` directory of the example-robot-data package (third-party URDFs)."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError as exc:  # pragma: no cover - it is a hard dependency
        raise FileNotFoundError("example-robot-data is not installed") from exc
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if not path.is_dir():  # pragma: no cover
        raise FileNotFoundError(f"example-robot-data robots not found at {path}")
    return path
