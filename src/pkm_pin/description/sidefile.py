"""The loop-closure side file: which frames of the URDF tree close which loop, which joints are
actuated, and the end-effector frame (URDF has no loop tag)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import ClosureFileError

CLOSURE_TYPES = ("point",)


@dataclass(frozen=True)
class ClosureSpec:
    """One loop closure: the origins of two frames of the tree coincide (a ball joint).

    Attributes:
        name: closure name.
        frame1: frame on one side of the loop (e.g. a rod end).
        frame2: frame on the other side (e.g. a plate attachment).
        type: "point" (3 constraint rows).
    """

    name: str
    frame1: str
    frame2: str
    type: str = "point"


@dataclass(frozen=True)
class SideFile:
    """Content of a closure side file: closures, actuated joints, end-effector frame."""

    closures: tuple[ClosureSpec, ...]
    actuated: tuple[str, ...]
    end_effector: str | None
    urdf: str | None


def read_side_file(path: str | Path) -> SideFile:
    """Parse a closure side file (TOML).

    Raises:
        ClosureFileError: unreadable file, missing or malformed entries (names the file).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ClosureFileError(f"closure file {path}: cannot be read ({exc.strerror})") from exc
    return parse_side_file(text, str(path))


def parse_side_file(text: str, path: str = "<closures>") -> SideFile:
    """Parse the text of a closure side file; ``path`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ClosureFileError(f"closure file {path}: not valid TOML ({exc})") from exc
    closures = []
    for k, entry in enumerate(data.get("closure", [])):
        for key in ("name", "type", "frame1", "frame2"):
            if not isinstance(entry.get(key), str):
                raise ClosureFileError(f"closure file {path}: closure #{k} needs a string "
                                       f"'{key}', got {entry.get(key)!r}")
        if entry["type"] not in CLOSURE_TYPES:
            raise ClosureFileError(f"closure file {path}: closure '{entry['name']}' has type "
                                   f"{entry['type']!r}; allowed: {list(CLOSURE_TYPES)}")
        closures.append(ClosureSpec(entry["name"], entry["frame1"], entry["frame2"],
                                    entry["type"]))
    actuated = data.get("actuated")
    if not isinstance(actuated, list) or not all(isinstance(a, str) for a in actuated):
        raise ClosureFileError(f"closure file {path}: 'actuated' must be a list of joint names, "
                               f"got {actuated!r}")
    return SideFile(tuple(closures), tuple(actuated), data.get("end_effector"), data.get("urdf"))
