"""meshcat replay of recorded runs, exported as one self-contained offline HTML file.

Never imported by the numerical core. The scene is built with meshcat's own objects and
commands (geometry, materials, ``meshcat.animation.Animation``) but recorded in-process instead
of being sent to a meshcat server: meshcat 0.3.2's server binds its web port on every network
interface, and an offline export needs no server at all. The recorder keeps the scene tree the
way the server does and writes the same standalone page the server's ``static_html()`` would:
meshcat's viewer (three.js inlined) and every command as an inline ``data:`` URI. No socket is
opened and no process started (``tests/test_viz.py`` checks both).

Object ids: meshcat 0.3.2 gives every geometry, material and object ``str(uuid.uuid1())``
(MAC address and clock; libuuid asks the uuidd daemon over a Unix socket). While a scene is
built, :func:`_deterministic_uuids` replaces the ``uuid`` module meshcat.geometry sees by one
whose ``uuid1()`` returns ``uuid5(REPLAY_NAMESPACE, "<scene>/<counter>")``: the same run gives the
same page, byte for byte, and nothing about the machine or the time is written in it.

Every string of a run that reaches the page or the URDF is validated or escaped: the robot and
controller names and ``robot_params.name`` must match :data:`~pkm_pin.sim.runs.NAME_PATTERN`
(checked when the run is loaded and again here), the title is ``html.escape``'d, commands are
base64 ``data:`` URIs.
"""

from __future__ import annotations

import base64
import contextlib
import html
import importlib.resources
import math
import re
import sys
import threading
import types
import uuid
from collections.abc import Iterator
from dataclasses import fields
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..description import naming
from ..description.params import ArmCompliance, RobotParams
from ..description.urdfgen import generate_urdf
from ..exceptions import PkmError, RunFileError
from ..io import atomic_write_text
from ..sim.runs import NAME_PATTERN, Run, is_name, is_real, short_repr

#: Display rate of the exported animation [frames/s]: runs are decimated to it.
DISPLAY_FPS = 30
#: Sampling of the drawn paths [s].
PATH_STEP = 0.005
#: The view of a run that records none: the scene as it is, the camera 1 m out.
DEFAULT_VIEW = {"scene_offset_m": [0.0, 0.0, 0.0], "camera_position_m": [0.6, 0.6, 0.6]}
#: Namespace of the replay's object ids (uuid5 of "<scene>/<counter>").
REPLAY_NAMESPACE = uuid.UUID("6f1d7c0e-3b1a-5c52-9d0e-2f6b1c7a9e41")
#: Most legs a replayed run may have (the URDF and the scene grow with them).
MAX_LEGS = 16
#: Most animation frames of a replay (a 10 min run at DISPLAY_FPS).
MAX_FRAMES = 18_000
_ARRAY_PARAMS = {"leg_azimuths": None, "gravity": 3, "plate_inertia": 3}
_UUID_LOCK = threading.Lock()


def _uuid1_stand_in(scene: str):
    """A ``uuid.uuid1`` of the same signature returning ``uuid5(REPLAY_NAMESPACE,
    f"{scene}/{k}")``, k = 0, 1, ...: no clock, no MAC address, no uuidd socket."""
    counter = iter(range(1 << 62))

    def uuid1(node=None, clock_seq=None):
        return uuid.uuid5(REPLAY_NAMESPACE, f"{scene}/{next(counter)}")

    return uuid1


def _import_meshcat():
    """meshcat, meshcat.geometry and meshcat's Animation. The first import runs with
    ``uuid.uuid1`` replaced (then restored): meshcat.geometry builds a default material when it
    is imported (``Object.__init__``'s default argument), which would call libuuid."""
    with _UUID_LOCK:
        if "meshcat.geometry" not in sys.modules:
            saved = uuid.uuid1
            uuid.uuid1 = _uuid1_stand_in("import")
            try:
                import meshcat.geometry
            finally:
                uuid.uuid1 = saved
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    return meshcat, mg, Animation


@contextlib.contextmanager
def _deterministic_uuids(scene: str) -> Iterator[None]:
    """meshcat.geometry's ``uuid.uuid1()`` returns ``uuid5(REPLAY_NAMESPACE, f"{scene}/{k}")``
    for k = 0, 1, ... while inside; meshcat's module is restored on exit. Only meshcat.geometry
    (the one meshcat module that makes uuids) sees the stand-in, not the process's ``uuid``;
    a lock keeps two scenes built in two threads from sharing a counter."""
    _, mg, _ = _import_meshcat()
    stand_in = types.SimpleNamespace(uuid1=_uuid1_stand_in(scene))
    with _UUID_LOCK:
        saved = mg.uuid
        mg.uuid = stand_in
        try:
            yield
        finally:
            mg.uuid = saved


class _Node(dict):
    def __init__(self):
        super().__init__()
        self.object = None
        self.properties = []
        self.transform = None
        self.animation = None


class SceneRecorder:
    """A meshcat ``ViewerWindow`` stand-in: records commands in a scene tree (like the server)."""

    def __init__(self):
        self.tree = _Node()
        self.order: list[tuple[str, ...]] = []

    def _node(self, path: tuple[str, ...]) -> _Node:
        node = self.tree
        for p in path:
            node = node.setdefault(p, _Node())
        if path not in self.order:
            self.order.append(path)
        return node

    def send(self, command) -> None:
        import umsgpack

        data = command.lower()
        path = tuple(p for p in data["path"].split("/") if p)
        packed = umsgpack.packb(data)
        kind = data["type"]
        node = self._node(path)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:  # pragma: no cover - we only issue the four above
            raise PkmError(f"unsupported meshcat command {kind!r}")

    def commands(self) -> list[bytes]:
        out = []
        for path in self.order:
            node = self._node(path)
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out

    def static_html(self, title: str = "pkm_pin replay") -> str:
        """The standalone page: meshcat's viewer script inlined and the recorded commands."""
        js = importlib.resources.files("meshcat").joinpath("viewer/dist/main.min.js").read_text(
            encoding="utf-8")
        cmds = "\n".join(
            'fetch("data:application/octet-binary;base64,{}")\n'
            "    .then(res => res.arrayBuffer())\n"
            "    .then(buffer => viewer.handle_command_bytearray(new Uint8Array(buffer)));"
            .format(base64.b64encode(c).decode("ascii")) for c in self.commands())
        return (f"<!DOCTYPE html>\n<html>\n<head><meta charset=utf-8><title>{html.escape(title)}"
                "</title>"
                "</head>\n<body>\n<div id=\"meshcat-pane\"></div>\n<script>\n" + js
                + "\n</script>\n<script>\nvar viewer = new MeshCat.Viewer("
                "document.getElementById(\"meshcat-pane\"));\n" + cmds
                + "\n</script>\n<style>body {margin: 0;} #meshcat-pane {width: 100vw; "
                "height: 100vh; overflow: hidden;}</style>\n</body>\n</html>\n")


def _params_from_run(run: Run) -> RobotParams:
    """The robot's parameters recorded in the run, every key checked before the URDF is made.

    Raises:
        RunFileError: names the run file, the key, its value and what is allowed.
    """
    where = run.where
    raw = run.meta.robot_params

    def bad(key: str, allowed: str) -> RunFileError:
        return RunFileError(f"{where}: meta 'robot_params.{key}' = {short_repr(raw[key])}: "
                            f"{allowed}")

    if not isinstance(raw, dict):
        raise RunFileError(f"{where}: meta 'robot_params' is {type(raw).__name__}: must be a "
                           "JSON object")
    names = [f.name for f in fields(RobotParams)
             if f.name not in ("sources", "file", "compliance")]
    missing = [k for k in names if k not in raw]
    if missing:
        raise RunFileError(f"{where}: meta 'robot_params' lacks {missing}: the replay rebuilds "
                           "the robot from them")
    unknown = sorted(str(k) for k in raw if k not in names and k != "compliance")
    if unknown:
        raise RunFileError(f"{where}: meta 'robot_params' has unknown keys {unknown[:5]}; "
                           f"allowed: {names}")
    if not is_name(raw["name"]):
        raise bad("name", f"must be a string matching {NAME_PATTERN}")
    n_legs = raw["n_legs"]
    if isinstance(n_legs, bool) or not isinstance(n_legs, int) or not 3 <= n_legs <= MAX_LEGS:
        raise bad("n_legs", f"must be an integer in [3, {MAX_LEGS}]")
    kw = {}
    for key in names:
        value = raw[key]
        if key in ("name", "n_legs"):
            kw[key] = value
        elif key in _ARRAY_PARAMS:
            length = _ARRAY_PARAMS[key] or n_legs
            if not (isinstance(value, list) and len(value) == length
                    and all(is_real(x) and math.isfinite(float(x)) for x in value)):
                raise bad(key, f"must be a list of {length} finite numbers")
            kw[key] = np.asarray(value, dtype=float)
        else:
            if not (is_real(value) and math.isfinite(float(value))):
                raise bad(key, "must be a finite number (SI)")
            kw[key] = float(value)
    comp = raw.get("compliance")
    if comp is not None:
        keys = [f.name for f in fields(ArmCompliance)]
        if not (isinstance(comp, dict) and sorted(comp) == sorted(keys)):
            raise bad("compliance", f"must be an object with exactly {keys}")
        if not isinstance(comp["welded"], bool):
            raise bad("compliance", "welded must be true or false")
        seg = comp["segments"]
        if isinstance(seg, bool) or not isinstance(seg, int) or not 1 <= seg <= 64:
            raise bad("compliance", "segments must be an integer in [1, 64]")
        for k in keys:
            if k not in ("welded", "segments") and not (
                    is_real(comp[k]) and math.isfinite(float(comp[k])) and float(comp[k]) >= 0):
                raise bad("compliance", f"{k} must be a finite number >= 0 (SI)")
        kw["compliance"] = ArmCompliance(**{k: (comp[k] if k in ("welded", "segments")
                                                else float(comp[k])) for k in keys})
    params = RobotParams(**kw)
    try:
        params.validate()
    except PkmError as exc:
        raise RunFileError(f"{where}: robot_params cannot rebuild the robot ({exc})") from None
    return params


def _robot_model(run: Run, params: RobotParams):
    """The URDF of the recorded parameters, its pinocchio model and visual geometry."""
    try:
        urdf = generate_urdf(params)
        model = pin.buildModelFromXML(urdf)
        gmodel = pin.GeometryModel()
        # buildGeomFromUrdfString exists in pin >= 3; the geometry primitives need no mesh files.
        pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL, gmodel)
    except (ValueError, RuntimeError, ArithmeticError) as exc:
        raise RunFileError(f"{run.where}: robot_params cannot rebuild the robot "
                           f"({' '.join(str(exc).split())[:200]})") from None
    return model, gmodel


def _check_replayable(run: Run, nq: int) -> float:
    """The sample period the replay uses; the series it draws checked against the model.

    Raises:
        RunFileError: names the run file and the array (q_tree's width against the model's nq,
            non-finite values, fewer than 2 samples).
    """
    where = run.where
    if len(run.t) < 2:
        raise RunFileError(f"{where}: the run has {len(run.t)} sample(s): the replay needs "
                           "at least 2")
    if run.q_tree.shape[1] != nq:
        raise RunFileError(f"{where}: array 'q_tree' has shape {run.q_tree.shape}: must be "
                           f"(N, {nq}), the tree configuration of the robot of robot_params")
    for name in ("q_tree", "X", "X_d"):
        if not np.all(np.isfinite(getattr(run, name))):
            raise RunFileError(f"{where}: array '{name}' has non-finite values: the replay "
                               "draws it, every value must be finite")
    # The paths are drawn in float32 (three.js): beyond its range they would become inf.
    big = float(np.finfo(np.float32).max)
    for name in ("X", "X_d"):
        if np.max(np.abs(getattr(run, name))) > big:
            raise RunFileError(f"{where}: array '{name}' has values beyond {big:.3g} m: the "
                               "replay draws it in float32")
    dt = float(run.t[1] - run.t[0])
    if not (math.isfinite(dt) and dt > 1e-300):
        raise RunFileError(f"{where}: array 't' starts with a period {dt!r} s: the replay "
                           "needs a finite period > 0")
    return dt


def _geometry(obj):
    import meshcat.geometry as mg

    g = obj.geometry
    name = type(g).__name__
    if name == "Cylinder":
        return mg.Cylinder(2.0 * g.halfLength, g.radius), \
            pin.SE3(pin.utils.rotate("x", np.pi / 2), np.zeros(3))
    if name == "Box":
        return mg.Box(2.0 * np.asarray(g.halfSide)), pin.SE3.Identity()
    if name == "Sphere":
        return mg.Sphere(g.radius), pin.SE3.Identity()
    raise PkmError(f"geometry '{obj.name}': type {name} is not drawn by the replay")


def _check_magnify(magnify) -> float:
    if isinstance(magnify, bool) or not isinstance(magnify, int | float) or \
            not (np.isfinite(magnify) and 1 <= magnify <= 1e4):
        raise PkmError(f"magnify = {magnify!r}: must be a number in [1, 10000] (the factor on "
                       "the arms' deflection)")
    return float(magnify)


def _flex_idx_q(model) -> np.ndarray:
    """q indices of the compliant arms' hinges (joints ``leg*_flex*``)."""
    return np.array([model.joints[j].idx_q for j in range(1, model.njoints)
                     if re.fullmatch(naming.FLEX_JOINT_PATTERN, model.names[j])], dtype=int)


def flex_configuration(model, q: np.ndarray, magnify: float,
                       idx_q: np.ndarray | None = None) -> np.ndarray:
    """The tree configuration with the compliant arms' hinge angles multiplied by ``magnify``:
    what the replay draws the arm segments with (``idx_q``: the hinges, if already known)."""
    q = np.array(q, dtype=float)
    idx = _flex_idx_q(model) if idx_q is None else idx_q
    q[idx] *= magnify
    return q


def build_scene(run: Run, fps: float = DISPLAY_FPS, magnify: float = 1.0) -> SceneRecorder:
    """Record the animated scene of a run: every body, the desired and the actual plate path.

    Args:
        magnify: factor on the deflection of compliant arms (their hinge angles) in the drawing
            of the arm segments; the rods, the plate and the paths stay at true scale (so the
            rods meet the true, not the magnified, elbows). 1: true scale.

    Raises:
        RunFileError: the run (its robot_params, q_tree, t, X, X_d) cannot be replayed.
    """
    magnify = _check_magnify(magnify)
    meshcat, mg, Animation = _import_meshcat()
    run.validate()
    params = _params_from_run(run)
    model, gmodel = _robot_model(run, params)
    dt = _check_replayable(run, model.nq)
    with _deterministic_uuids("pkm"):
        return _record(run, fps, dt, model, gmodel, meshcat, mg, Animation, magnify)


def _rotation_to_z(u: np.ndarray) -> np.ndarray:
    """The smallest rotation taking the direction u onto +z (identity if u is zero or +z)."""
    n = np.linalg.norm(u)
    if not n > 0:
        return np.eye(3)
    u = u / n
    ez = np.array([0.0, 0.0, 1.0])
    axis = np.cross(u, ez)
    s, c = np.linalg.norm(axis), float(u @ ez)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return pin.AngleAxis(float(np.arctan2(s, c)), axis / s).toRotationMatrix()


#: Rod colours of the prestress: from the rods' orange (none) to red (the largest RMS).
_ROD_RGB, _HOT_RGB = np.array([0.95, 0.55, 0.10]), np.array([0.85, 0.05, 0.05])


def _rod_prestress_colours(run: Run) -> dict[str, np.ndarray]:
    """Geometry name -> colour of each rod, by the RMS of the rod force the internal torque
    caused (``rod_force_internal``): the prestress of a redundantly actuated robot. Empty when
    there is none (a Delta, or eq. 52 applied)."""
    f = np.asarray(run.rod_force_internal, dtype=float)
    rms = np.sqrt(np.nanmean(f**2, axis=0)) if f.size else np.zeros(0)
    if not rms.size or not np.nanmax(rms) > 1e-6:
        return {}
    n_legs = int(run.meta.robot_params["n_legs"])
    names = [naming.rod_name(i, j) for i in range(n_legs) for j in range(len(naming.ROD_SIGNS))]
    w = np.nan_to_num(rms / np.nanmax(rms))
    return {f"{name}_0": np.append((1 - wk) * _ROD_RGB + wk * _HOT_RGB, 1.0)
            for name, wk in zip(names, w, strict=False)}


def _every(samples_per_item: float, n: int) -> int:
    """Decimation step: ``samples_per_item`` rounded, within [1, n] (inf and nan give n, 1)."""
    if not samples_per_item >= 1.0:
        return 1
    return int(round(min(samples_per_item, float(n))))


def _record(run: Run, fps: float, dt: float, model, gmodel, meshcat, mg, animation_cls,
            magnify: float = 1.0) -> SceneRecorder:
    gdata = gmodel.createData()
    data = model.createData()
    # The arm segments (geometry on a motor or hinge joint) drawn with magnified hinges.
    arm_geoms = [gi for gi, obj in enumerate(gmodel.geometryObjects)
                 if re.fullmatch(f"{naming.MOTOR_JOINT_PATTERN}|{naming.FLEX_JOINT_PATTERN}",
                                 model.names[obj.parentJoint])]
    if magnify != 1.0:
        mdata, mgdata = model.createData(), gmodel.createData()
        flex_q = _flex_idx_q(model)
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    root = vis["pkm"]
    # The robot's replay camera (its setup file's [replay], recorded in the run); the scene is
    # turned so that gravity points down the viewer's z (a horizontal machine lies as it stands).
    view = run.meta.replay or DEFAULT_VIEW
    up = _rotation_to_z(-np.asarray(run.meta.robot_params["gravity"], dtype=float))
    root.set_transform(pin.SE3(up, np.asarray(view["scene_offset_m"], dtype=float)).homogeneous)
    vis["/Background"].set_property("top_color", [0.97, 0.97, 0.97])
    vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.85])
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(x) for x in view["camera_position_m"]])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    offsets = {}
    prestress = _rod_prestress_colours(run)
    for obj in gmodel.geometryObjects:
        geom, offset = _geometry(obj)
        colour = prestress.get(obj.name, obj.meshColor)
        rgb = int(colour[0] * 255) << 16 | int(colour[1] * 255) << 8 | int(colour[2] * 255)
        root["bodies"][obj.name].set_object(geom, mg.MeshLambertMaterial(color=rgb))
        offsets[obj.name] = offset
    t = np.asarray(run.t)
    # Decimate to the display rate, and to MAX_FRAMES frames at most (min() keeps inf out).
    with np.errstate(over="ignore", divide="ignore"):
        step = _every(float(np.float64(1.0) / (np.float64(fps) * dt)), len(t))
        pstep = _every(float(np.float64(PATH_STEP) / dt), len(t))
    step = max(step, -(-len(t) // MAX_FRAMES))
    idx = np.arange(0, len(t), step)
    frame_rate = 1.0 / (dt * step)  # true time scale
    anim = animation_cls(default_framerate=frame_rate)
    for k_frame, k in enumerate(idx):
        pin.forwardKinematics(model, data, np.asarray(run.q_tree[k]))
        pin.updateGeometryPlacements(model, data, gmodel, gdata)
        placements = gdata.oMg
        if magnify != 1.0:
            pin.forwardKinematics(model, mdata,
                                  flex_configuration(model, run.q_tree[k], magnify, flex_q))
            pin.updateGeometryPlacements(model, mdata, gmodel, mgdata)
        with anim.at_frame(vis, k_frame) as frame:
            for gi, obj in enumerate(gmodel.geometryObjects):
                oMg = mgdata.oMg[gi] if magnify != 1.0 and gi in arm_geoms else placements[gi]
                M = oMg * offsets[obj.name]
                frame["pkm"]["bodies"][obj.name].set_transform(M.homogeneous)
    for name, pts, colour in (("desired", run.X_d, 0x202020), ("actual", run.X, 0xD62728)):
        P = np.asarray(pts)[::pstep].T.astype(np.float32)
        root["paths"][name].set_object(mg.Line(mg.PointsGeometry(P),
                                               mg.LineBasicMaterial(color=colour, linewidth=2)))
    vis.set_animation(anim, play=True, repetitions=1)
    return rec


def export_html(run: Run | str | Path, path: str | Path, fps: float = DISPLAY_FPS,
                magnify: float = 1.0) -> Path:
    """Write the replay of a run (object or run file) as one offline HTML file, atomically
    (``magnify``: see :func:`build_scene`; the page's title says the factor)."""
    if not (isinstance(fps, int | float) and np.isfinite(fps) and fps > 0):
        raise PkmError(f"fps = {fps!r}: must be a finite number > 0 [frames/s]")
    if isinstance(run, Run):
        run.validate()  # a run made in memory (Run.load validates what it reads)
    else:
        run = Run.load(run)
    if len(run.t) < 2:
        raise RunFileError(f"{run.where}: fewer than 2 samples: nothing to replay")
    rec = build_scene(run, fps, magnify)
    title = f"pkm_pin: {run.meta.robot} {run.meta.controller}"
    if magnify != 1.0:
        title += f" (arm deflection magnified x{magnify:g})"
    return atomic_write_text(path, rec.static_html(title))


def jupyter_replay(run: Run | str | Path, height: int = 480, fps: float = DISPLAY_FPS):
    """The replay inline in Jupyter (an iframe holding the same standalone page)."""
    from IPython.display import HTML

    if isinstance(height, bool) or not isinstance(height, int) or height <= 0:
        raise PkmError(f"height = {height!r}: must be an integer > 0 [px]")
    if not isinstance(run, Run):
        run = Run.load(run)
    page = build_scene(run, fps).static_html()
    return HTML(f'<iframe srcdoc="{html.escape(page)}" style="width:100%;height:{height}px;'
                'border:none"></iframe>')
