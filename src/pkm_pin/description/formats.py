"""Closed-loop robots from the formats the field uses: a kinematic tree and its loop closures.

Three formats give the same result, a :class:`ClosedLoopFiles` (the tree as a ``pin.Model`` and
the closures as a :class:`~pkm_pin.description.sidefile.SideFile`):

* **ours**: ``robot.urdf`` + ``robot.closures.toml`` (:mod:`~pkm_pin.description.sidefile`);
* **Extended URDF** (Gepetto's ``example-parallel-robots``, arXiv 2504.04767): ``robot.urdf`` +
  ``robot.yaml`` with ``closed_loop`` (pairs of frame names), ``type`` (``3d``/``6d`` per loop)
  and ``name_mot`` (the actuated joints), optionally ``joint_name``/``joint_type`` (joints
  replaced by a ``SPHERICAL`` joint or a universal joint ``UJOINT_XY`` ...);
* **MJCF** (MuJoCo's XML): ``<equality><connect>`` (a point closure) and ``<weld>`` (6d), read by
  Pinocchio's own parser; the actuated joints are those named by ``<actuator><motor joint=...>``.

The tree is parsed without geometry: no mesh path in a file is ever opened here. A file is data:
YAML goes through the safe loader, and nothing in a file runs code.
"""

from __future__ import annotations

import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from ..exceptions import ClosureFileError, RobotFileError, did_you_mean
from .sidefile import ClosureSpec, SideFile, read_side_file

#: The formats a closed-loop robot can come in: name -> the file suffixes that select it.
FORMATS = {"closures": (".closures.toml",), "extended-urdf": (".yaml", ".yml"),
           "mjcf": (".xml", ".mjcf")}
#: Extended URDF loop types -> our closure types (the collection also writes them upper-case).
_EXT_TYPES = {"3d": "point", "6d": "6d"}
_UJOINT = re.compile(r"UJOINT_([XYZ])([XYZ])")
#: Largest file read [bytes]: a robot description is kilobytes; this bounds the memory a handed
#: file can take before it is refused.
MAX_FILE_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class ClosedLoopFiles:
    """A closed-loop robot as read from its files.

    Attributes:
        model: the kinematic tree (Pinocchio), joints possibly substituted as the files say.
        side: closures, actuated joints, end-effector frame.
        format: one of :data:`FORMATS`.
        sources: the files read, for messages.
    """

    model: pin.Model
    side: SideFile
    format: str
    sources: tuple[str, ...]


def _read_text(path: Path, what: str) -> str:
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise RobotFileError(f"{what} {path}: {size} bytes, more than the {MAX_FILE_BYTES} "
                                 "a robot file may have")
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RobotFileError(f"{what} {path}: cannot be read ({exc.strerror})") from exc
    except UnicodeDecodeError as exc:
        raise RobotFileError(f"{what} {path}: not UTF-8 text ({exc.reason} at byte "
                             f"{exc.start})") from exc


def _urdf_model(path: Path) -> pin.Model:
    text = _read_text(path, "URDF")
    try:
        return pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotFileError(f"URDF {path}: Pinocchio's parser refuses it ({first})") from None


def detect_format(path: str | Path, closures: str | Path | None = None) -> str:
    """Which format a robot file (and its optional closure file) is in.

    Raises:
        RobotFileError: a suffix no format has (lists the formats).
    """
    name = str(closures if closures is not None else path).lower()
    if closures is None and name.endswith(".urdf"):
        return "closures"
    for fmt, suffixes in FORMATS.items():
        if name.endswith(suffixes):
            return fmt
    allowed = "; ".join(f"{k}: {', '.join(v)}" for k, v in FORMATS.items())
    raise RobotFileError(f"robot file {closures or path}: unknown format (allowed: {allowed}, "
                         "or a .urdf with its closures beside it)")


def _beside(urdf: Path) -> Path:
    """The closure file next to a URDF: ``<stem>.closures.toml``, else ``<stem>.yaml``."""
    for cand in (urdf.with_suffix(".closures.toml"), urdf.with_suffix(".yaml"),
                 urdf.with_suffix(".yml")):
        if cand.is_file():
            return cand
    raise RobotFileError(f"URDF {urdf}: no closure file beside it (looked for "
                         f"{urdf.with_suffix('.closures.toml').name} and "
                         f"{urdf.with_suffix('.yaml').name}); name one with --closures")


def load_closed_loop_files(path: str | Path, closures: str | Path | None = None
                           ) -> ClosedLoopFiles:
    """Read a closed-loop robot in any of :data:`FORMATS`.

    Args:
        path: the URDF (its closures beside it, or named by ``closures``) or the MJCF file.
        closures: a ``.closures.toml`` or Extended-URDF ``.yaml`` for the URDF ``path``.

    Raises:
        RobotFileError, ClosureFileError: unreadable or malformed files, an unknown frame (with the
            nearest names), a loop type other than 3d/6d, an actuated joint not in the tree.
    """
    path = Path(path)
    if str(path).lower().endswith(FORMATS["mjcf"]) and closures is None:
        return _load_mjcf(path)
    if closures is None:
        closures = _beside(path)
    closures = Path(closures)
    fmt = detect_format(path, closures)
    model = _urdf_model(path)
    if fmt == "closures":
        side = read_side_file(closures)
    elif fmt == "extended-urdf":
        model, side = _load_extended_yaml(model, closures)
    else:
        raise RobotFileError(f"closure file {closures}: an MJCF file carries its own closures; "
                             "give it alone")
    _check_names(model, side, str(closures))
    return ClosedLoopFiles(model, side, fmt, (str(path), str(closures)))


def _check_names(model: pin.Model, side: SideFile, source: str) -> None:
    frames = [f.name for f in model.frames]
    for c in side.closures:
        for fname in (c.frame1, c.frame2):
            if not model.existFrame(fname):
                raise ClosureFileError(f"closure file {source}: closure '{c.name}' names frame "
                                       f"'{fname}', which the tree does not have"
                                       f"{did_you_mean(fname, frames)}")
    joints = list(model.names)[1:]
    for name in side.actuated:
        if not model.existJointName(name):
            raise ClosureFileError(f"closure file {source}: actuated joint '{name}' is not a "
                                   f"joint of the tree{did_you_mean(name, joints)}")
    if side.end_effector is not None and not model.existFrame(side.end_effector):
        raise ClosureFileError(f"closure file {source}: end_effector '{side.end_effector}' is "
                               f"not a frame of the tree{did_you_mean(side.end_effector, frames)}")


# -- Extended URDF ---------------------------------------------------------------------------------
def _yaml_list(data: dict, key: str, source: Path, required: bool = True) -> list:
    if key not in data:
        if required:
            raise ClosureFileError(f"closure file {source}: key '{key}' is missing (an Extended "
                                   "URDF YAML needs closed_loop, type and name_mot)")
        return []
    val = data[key]
    if not isinstance(val, list):
        raise ClosureFileError(f"closure file {source}: '{key}' must be a list, got {val!r}")
    return val


def _load_extended_yaml(model: pin.Model, path: Path) -> tuple[pin.Model, SideFile]:
    import yaml  # PyYAML: the format's own parser; safe_load builds plain data only

    text = _read_text(path, "closure file")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise ClosureFileError(f"closure file {path}{where}: not valid YAML ({problem})") from None
    if not isinstance(data, dict):
        raise ClosureFileError(f"closure file {path}: must be a mapping with closed_loop, type "
                               f"and name_mot, got {type(data).__name__}")
    known = ("closed_loop", "type", "name_mot", "joint_name", "joint_type", "end_effector")
    for key in data:
        if key not in known:
            raise ClosureFileError(f"closure file {path}: unknown key {key!r}"
                                   f"{did_you_mean(key, known)}; known: {list(known)}")
    loops = _yaml_list(data, "closed_loop", path)
    types = _yaml_list(data, "type", path)
    motors = _yaml_list(data, "name_mot", path)
    if len(types) != len(loops):
        raise ClosureFileError(f"closure file {path}: 'type' has {len(types)} entries for "
                               f"{len(loops)} loops in 'closed_loop'")
    closures = []
    for k, (pair, kind) in enumerate(zip(loops, types, strict=True)):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(f, str) for f in pair)):
            raise ClosureFileError(f"closure file {path}: closed_loop[{k}] must be a pair of frame "
                                   f"names, got {pair!r}")
        if not isinstance(kind, str) or kind.lower() not in _EXT_TYPES:
            raise ClosureFileError(f"closure file {path}: type[{k}] = {kind!r}; allowed: "
                                   "'3d' or '6d'")
        if pair[0] == pair[1]:
            raise ClosureFileError(f"closure file {path}: closed_loop[{k}] closes frame "
                                   f"'{pair[0]}' on itself")
        closures.append(ClosureSpec(f"loop{k}_{pair[0]}_{pair[1]}", pair[0], pair[1],
                                    _EXT_TYPES[kind.lower()]))
    if not closures:
        raise ClosureFileError(f"closure file {path}: 'closed_loop' is empty: a closed-loop robot "
                               "needs a loop")
    if not motors or not all(isinstance(m, str) for m in motors):
        raise ClosureFileError(f"closure file {path}: 'name_mot' must be a non-empty list of joint "
                               f"names, got {motors!r}")
    dup = sorted({m for m in motors if motors.count(m) > 1})
    if dup:
        raise ClosureFileError(f"closure file {path}: actuated joints {dup} are listed twice")
    names = _yaml_list(data, "joint_name", path, required=False)
    kinds = _yaml_list(data, "joint_type", path, required=False)
    if len(names) != len(kinds):
        raise ClosureFileError(f"closure file {path}: 'joint_name' has {len(names)} entries and "
                               f"'joint_type' {len(kinds)}")
    if names:
        model = _substitute_joints(model, dict(zip(names, kinds, strict=True)), path)
    ee = data.get("end_effector")
    if ee is not None and not isinstance(ee, str):
        raise ClosureFileError(f"closure file {path}: 'end_effector' must be a frame name, got "
                               f"{ee!r}")
    return model, SideFile(tuple(closures), tuple(motors), ee, None)


def _substitute_joints(model: pin.Model, subs: dict, path: Path) -> pin.Model:
    """The tree with the joints ``subs`` names replaced, as Gepetto's loader does:
    ``SPHERICAL`` (a ball joint at the joint's placement), ``UJOINT_AB`` (a universal joint, a
    revolute about A then one about B, named ``<joint>_A`` and ``<joint>_B``), ``FIXED`` (the
    joint locked at 0 and removed)."""
    joints = list(model.names)[1:]
    for name, kind in subs.items():
        if not isinstance(name, str) or name not in joints:
            raise ClosureFileError(f"closure file {path}: joint_name {name!r} is not a joint of "
                                   f"the tree{did_you_mean(name, joints)}")
        if kind not in ("SPHERICAL", "FIXED") and not (isinstance(kind, str)
                                                       and _UJOINT.fullmatch(kind)):
            raise ClosureFileError(f"closure file {path}: joint_type {kind!r} of '{name}'; "
                                   "allowed: 'SPHERICAL', 'FIXED', 'UJOINT_XY' (any two of X, Y, "
                                   "Z)")
    axes = {"X": pin.JointModelRX, "Y": pin.JointModelRY, "Z": pin.JointModelRZ}
    new = pin.Model()
    new.name = model.name
    last = {}  # old joint id -> new joint id carrying its body
    fixed = []
    for jid in range(1, model.njoints):
        name = model.names[jid]
        parent = last[model.parents[jid]] if model.parents[jid] else 0
        place = model.jointPlacements[jid]
        kind = subs.get(name)
        if kind == "SPHERICAL":
            new_id = new.addJoint(parent, pin.JointModelSpherical(), place, name)
        elif kind is not None and kind.startswith("UJOINT"):
            a, b = _UJOINT.fullmatch(kind).groups()
            mid = new.addJoint(parent, axes[a](), place, f"{name}_{a}")
            new.addJointFrame(mid)
            new_id = new.addJoint(mid, axes[b](), pin.SE3.Identity(), f"{name}_{b}")
        else:
            new_id = new.addJoint(parent, model.joints[jid], place, name)
            if kind == "FIXED":
                fixed.append(new_id)
        new.appendBodyToJoint(new_id, model.inertias[jid], pin.SE3.Identity())
        last[jid] = new_id
    for f in list(model.frames)[1:]:
        parent = last.get(f.parentJoint, 0) if f.parentJoint else 0
        if new.existFrame(f.name):
            continue
        new.addFrame(pin.Frame(f.name, parent, f.placement, f.type), False)
    if fixed:
        new = pin.buildReducedModel(new, fixed, pin.neutral(new))
    return new


# -- MJCF --------------------------------------------------------------------------------------
def _load_mjcf(path: Path) -> ClosedLoopFiles:
    text = _read_text(path, "MJCF")
    try:
        root = ElementTree.fromstring(text)
    except ElementTree.ParseError as exc:
        line, col = exc.position
        raise RobotFileError(f"MJCF {path}:{line}:{col + 1}: not well-formed XML") from None
    if root.find(".//include") is not None:
        raise RobotFileError(f"MJCF {path}: <include> is refused (a robot file may not read other "
                             "files)")
    motors = []
    for act in root.iter():
        if act.tag in ("motor", "general", "position", "velocity") and "joint" in act.attrib:
            motors.append(act.attrib["joint"])
    if not motors:
        raise ClosureFileError(f"MJCF {path}: no <actuator> names a joint: the actuated joints "
                               "are those of <actuator><motor joint=...>")
    # Pinocchio's parser reads the file by name; hand it a copy with the geometry stripped so
    # that no mesh or texture path of the file is ever opened.
    for parent in root.iter():
        for child in list(parent):
            if child.tag in ("asset", "geom", "site", "camera", "light", "compiler"):
                if child.tag == "geom" and "mass" in child.attrib:
                    continue
                if child.tag == "compiler":
                    for key in ("meshdir", "texturedir", "assetdir"):
                        child.attrib.pop(key, None)
                    continue
                parent.remove(child)
    # Pinocchio 4.1's MJCF parser reads only the first body under <worldbody> and silently
    # drops its siblings (seen on a 5-bar's two arms): the bodies go under one fixed, massless
    # body, which changes no dynamics.
    world = root.find("worldbody")
    bodies = [] if world is None else [b for b in world if b.tag == "body"]
    if len(bodies) > 1:
        wrapper = ElementTree.SubElement(world, "body", {"name": "pkm_pin_world"})
        for b in bodies:
            world.remove(b)
            wrapper.append(b)
    with tempfile.TemporaryDirectory(prefix="pkm_pin-mjcf-") as tmp:
        clean = Path(tmp) / "robot.xml"
        clean.write_text(ElementTree.tostring(root, encoding="unicode"), encoding="utf-8")
        try:
            # The legacy variant gives RigidConstraintModels (CONTACT_3D for <connect>,
            # CONTACT_6D for <weld>); the other drops welds in Pinocchio 4.1.
            model, cms = pin.buildModelAndLegacyConstraintsFromMJCF(str(clean))[:2]
        except (RuntimeError, ValueError, TypeError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise RobotFileError(f"MJCF {path}: Pinocchio's parser refuses it ({first})") from None
    closures = []
    for k, cm in enumerate(cms):
        kind = "6d" if cm.type == pin.ContactType.CONTACT_6D else "point"
        names = []
        for side, (jid, place) in enumerate(((cm.joint1_id, cm.joint1_placement),
                                             (cm.joint2_id, cm.joint2_placement))):
            fname = f"mjcf_loop{k}_{'AB'[side]}"
            model.addFrame(pin.Frame(fname, jid, place, pin.FrameType.OP_FRAME), False)
            names.append(fname)
        closures.append(ClosureSpec(getattr(cm, "name", "") or f"mjcf_loop{k}", *names, kind))
    if not closures:
        raise ClosureFileError(f"MJCF {path}: no <equality><connect> or <weld>: a closed-loop "
                               "robot needs a loop")
    side = SideFile(tuple(closures), tuple(motors), None, None)
    _check_names(model, side, str(path))
    return ClosedLoopFiles(model, side, "mjcf", (str(path),))


def tree_summary(model: pin.Model) -> dict:
    """Joint count, nq, nv and total mass of a tree, for reports."""
    return {"joints": model.njoints - 1, "nq": model.nq, "nv": model.nv,
            "mass_kg": float(sum(i.mass for i in model.inertias)),
            "neutral_finite": bool(np.all(np.isfinite(pin.neutral(model))))}
