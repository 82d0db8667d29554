"""Where the robot files are: ``urdf/`` at the top of a checkout, ``pkm_pin/urdf`` in a wheel."""

from __future__ import annotations

from pathlib import Path

from .exceptions import ParameterError

_HERE = Path(__file__).resolve().parent


def robots_dir() -> Path:
    """The directory holding ``<robot>.toml``, ``<robot>.urdf`` and ``<robot>.closures.toml``."""
    for cand in (_HERE / "urdf", _HERE.parent.parent / "urdf"):
        if cand.is_dir():
            return cand
    raise FileNotFoundError(f"robot files not found next to {_HERE} (looked for urdf/)")


def available_robots() -> list[str]:
    """Names of the robots that have a parameter file."""
    return sorted(p.stem for p in robots_dir().glob("*.toml") if ".closures" not in p.name)


def robot_file(name: str, kind: str) -> Path:
    """Path of one robot file; ``kind`` in {"toml", "urdf", "closures"}.

    Raises:
        ParameterError: unknown robot name.
    """
    robots = available_robots()
    if name not in robots:
        raise ParameterError("robot", name, f"unknown robot; available: {robots}")
    suffix = {"toml": ".toml", "urdf": ".urdf", "closures": ".closures.toml"}[kind]
    return robots_dir() / f"{name}{suffix}"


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
