"""The loop-closure side file: which frames of the URDF tree close which loop, which joints are
actuated, and the end-effector frame (URDF has no loop tag)."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..exceptions import ClosureFileError

#: Closure types: "point" (the origins of two frames coincide: a ball joint, 3 rows) and "6d"
#: (the two frames coincide in position and orientation: a weld, 6 rows).
CLOSURE_TYPES = ("point", "6d")
#: Constraint rows of each closure type.
CLOSURE_ROWS = {"point": 3, "6d": 6}


@dataclass(frozen=True)
class ClosureSpec:
    """One loop closure: two frames of the tree coincide (origins for "point", whole poses for
    "6d").

    Attributes:
        name: closure name.
        frame1: frame on one side of the loop (e.g. a rod end).
        frame2: frame on the other side (e.g. a plate attachment).
        type: "point" (3 constraint rows) or "6d" (6 rows).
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
    except UnicodeDecodeError as exc:
        raise ClosureFileError(f"closure file {path}: not UTF-8 text ({exc.reason} at byte "
                               f"{exc.start})") from exc
    return parse_side_file(text, str(path))


def parse_side_file(text: str, path: str = "<closures>") -> SideFile:
    """Parse the text of a closure side file; ``path`` names it in errors."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ClosureFileError(f"closure file {path}: not valid TOML ({exc})") from exc
    closures = []
    raw = data.get("closure", [])
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise ClosureFileError(f"closure file {path}: 'closure' must be an array of tables "
                               f"[[closure]], got {raw!r}")
    if not raw:
        raise ClosureFileError(f"closure file {path}: no [[closure]]: a PKM needs its loops "
                               "closed (the plate would fall free)")
    for k, entry in enumerate(raw):
        for key in ("name", "type", "frame1", "frame2"):
            if not isinstance(entry.get(key), str):
                raise ClosureFileError(f"closure file {path}: closure #{k} needs a string "
                                       f"'{key}', got {entry.get(key)!r}")
        if entry["type"] not in CLOSURE_TYPES:
            raise ClosureFileError(f"closure file {path}: closure '{entry['name']}' has type "
                                   f"{entry['type']!r}; allowed: {list(CLOSURE_TYPES)}")
        if entry["frame1"] == entry["frame2"]:
            raise ClosureFileError(f"closure file {path}: closure '{entry['name']}' closes frame "
                                   f"'{entry['frame1']}' on itself (frame1 == frame2)")
        if any(c.name == entry["name"] for c in closures):
            raise ClosureFileError(f"closure file {path}: closure name '{entry['name']}' is "
                                   "used twice")
        closures.append(ClosureSpec(entry["name"], entry["frame1"], entry["frame2"],
                                    entry["type"]))
    actuated = data.get("actuated")
    if not isinstance(actuated, list) or not actuated or \
            not all(isinstance(a, str) for a in actuated):
        raise ClosureFileError(f"closure file {path}: 'actuated' must be a non-empty list of "
                               f"joint names, got {actuated!r}")
    dup = sorted({a for a in actuated if actuated.count(a) > 1})
    if dup:
        raise ClosureFileError(f"closure file {path}: actuated joints {dup} are listed twice")
    for key in ("end_effector", "urdf"):
        if key in data and not isinstance(data[key], str):
            raise ClosureFileError(f"closure file {path}: '{key}' must be a string, got "
                                   f"{data[key]!r}")
    return SideFile(tuple(closures), tuple(actuated), data.get("end_effector"), data.get("urdf"))
