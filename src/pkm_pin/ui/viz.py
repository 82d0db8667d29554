"""meshcat replay of recorded runs, exported as one self-contained offline HTML file.

Never imported by the numerical core. The scene is built with meshcat's own objects and
commands (geometry, materials, ``meshcat.animation.Animation``) but recorded in-process instead
of being sent to a meshcat server: meshcat 0.3.2's server binds its web port on every network
interface, and an offline export needs no server at all. The recorder keeps the scene tree the
way the server does and writes the same standalone page the server's ``static_html()`` would:
meshcat's viewer (three.js inlined) and every command as an inline ``data:`` URI. No socket is
opened and no process started (``tests/test_viz.py`` checks both).
"""

from __future__ import annotations

import base64
import html
import importlib.resources
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..description.params import RobotParams
from ..description.urdfgen import generate_urdf
from ..exceptions import PkmError, RunFileError
from ..io import atomic_write_text
from ..sim.runs import Run

#: Display rate of the exported animation [frames/s]: runs are decimated to it.
DISPLAY_FPS = 30
#: Sampling of the drawn paths [s].
PATH_STEP = 0.005
#: The view of a run that records none: the scene as it is, the camera 1 m out.
DEFAULT_VIEW = {"scene_offset_m": [0.0, 0.0, 0.0], "camera_position_m": [0.6, 0.6, 0.6]}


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
    raw = dict(run.meta.robot_params)
    try:
        for k in ("leg_azimuths", "gravity", "plate_inertia"):
            raw[k] = np.asarray(raw[k], dtype=float)
        params = RobotParams(**raw)
        params.validate()
    except (KeyError, TypeError, ValueError) as exc:
        raise RunFileError(f"run of {run.meta.robot!r}: robot_params cannot rebuild the robot "
                           f"({exc})") from None
    return params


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


def build_scene(run: Run, fps: float = DISPLAY_FPS) -> SceneRecorder:
    """Record the animated scene of a run: every body, the desired and the actual plate path."""
    import meshcat
    import meshcat.geometry as mg
    from meshcat.animation import Animation

    params = _params_from_run(run)
    urdf = generate_urdf(params)
    model = pin.buildModelFromXML(urdf)
    gmodel = pin.GeometryModel()
    # buildGeomFromUrdfString exists in pin >= 3; the geometry primitives need no mesh files.
    pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL, gmodel)
    gdata = gmodel.createData()
    data = model.createData()
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    root = vis["pkm"]
    # The robot's replay camera (its setup file's [replay], recorded in the run).
    view = run.meta.replay or DEFAULT_VIEW
    root.set_transform(pin.SE3(np.eye(3), np.asarray(view["scene_offset_m"], dtype=float)
                               ).homogeneous)
    vis["/Background"].set_property("top_color", [0.97, 0.97, 0.97])
    vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.85])
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(x) for x in view["camera_position_m"]])
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    offsets = {}
    for obj in gmodel.geometryObjects:
        geom, offset = _geometry(obj)
        colour = obj.meshColor
        rgb = int(colour[0] * 255) << 16 | int(colour[1] * 255) << 8 | int(colour[2] * 255)
        root["bodies"][obj.name].set_object(geom, mg.MeshLambertMaterial(color=rgb))
        offsets[obj.name] = offset
    t = np.asarray(run.t)
    step = max(1, int(round(1.0 / (fps * (t[1] - t[0])))))
    idx = np.arange(0, len(t), step)
    frame_rate = 1.0 / ((t[1] - t[0]) * step)  # true time scale
    anim = Animation(default_framerate=frame_rate)
    for k_frame, k in enumerate(idx):
        pin.forwardKinematics(model, data, np.asarray(run.q_tree[k]))
        pin.updateGeometryPlacements(model, data, gmodel, gdata)
        with anim.at_frame(vis, k_frame) as frame:
            for gi, obj in enumerate(gmodel.geometryObjects):
                M = gdata.oMg[gi] * offsets[obj.name]
                frame["pkm"]["bodies"][obj.name].set_transform(M.homogeneous)
    pstep = max(1, int(round(PATH_STEP / (t[1] - t[0]))))
    for name, pts, colour in (("desired", run.X_d, 0x202020), ("actual", run.X, 0xD62728)):
        P = np.asarray(pts)[::pstep].T.astype(np.float32)
        root["paths"][name].set_object(mg.Line(mg.PointsGeometry(P),
                                               mg.LineBasicMaterial(color=colour, linewidth=2)))
    vis.set_animation(anim, play=True, repetitions=1)
    return rec


def export_html(run: Run | str | Path, path: str | Path, fps: float = DISPLAY_FPS) -> Path:
    """Write the replay of a run (object or run file) as one offline HTML file, atomically."""
    if not (isinstance(fps, int | float) and np.isfinite(fps) and fps > 0):
        raise PkmError(f"fps = {fps!r}: must be a finite number > 0 [frames/s]")
    if not isinstance(run, Run):
        run = Run.load(run)
    if len(run.t) < 2:
        raise PkmError("run has fewer than 2 samples: nothing to replay")
    rec = build_scene(run, fps)
    title = f"pkm_pin: {run.meta.robot} {run.meta.controller}"
    return atomic_write_text(path, rec.static_html(title))


def jupyter_replay(run: Run | str | Path, height: int = 480, fps: float = DISPLAY_FPS):
    """The replay inline in Jupyter (an iframe holding the same standalone page)."""
    from IPython.display import HTML

    if not isinstance(run, Run):
        run = Run.load(run)
    page = build_scene(run, fps).static_html()
    return HTML(f'<iframe srcdoc="{html.escape(page)}" style="width:100%;height:{height}px;'
                'border:none"></iframe>')
