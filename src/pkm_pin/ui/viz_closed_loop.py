"""Replay of any closed-loop robot's motion as one offline HTML file (meshcat, recorded in-process).

A body is drawn as the segments, fixed in the body, from its joint's origin to the origins of its
child joints and to its closure frames (so that every loop is seen closing), with a small sphere
at each joint. Where the URDF gives a link visual mesh (STL, OBJ or DAE) that lies inside the
robot's own folder, the mesh is drawn too, embedded in the page: a mesh path that leaves the
folder (``..``, an absolute path, a link out of it), a ``package://`` URI or a file over
:data:`MAX_MESH_BYTES` is not opened, and the page says which were left out. The bodies'
placements are animated. The same motion gives the same page, byte for byte (object ids from
:func:`~pkm_pin.ui.viz._deterministic_uuids`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..exceptions import ParameterError
from ..io import atomic_write_text
from .viz import DISPLAY_FPS, MAX_FRAMES, SceneRecorder, _deterministic_uuids, _import_meshcat

#: Colours of the drawing: actuated bodies, passive bodies, joints, closure points.
COLOURS = {"actuated": 0x1F77B4, "passive": 0x7F7F7F, "joint": 0x202020, "closure": 0xD62728}
#: Radius of the joint spheres [m], as a fraction of the robot's size.
JOINT_SIZE = 0.012
#: Largest mesh file embedded [bytes], and all meshes of a page together.
MAX_MESH_BYTES = 8 * 1024 * 1024
MAX_MESHES_BYTES = 64 * 1024 * 1024
_MESH_KINDS = {".stl": "stl", ".obj": "obj", ".dae": "dae"}


def urdf_meshes(urdf: Path) -> tuple[list[tuple[str, Path, pin.SE3, np.ndarray]], list[str]]:
    """The link visual meshes of a URDF that may be drawn: (link, file, origin in the link,
    scale), and the mesh names left out with why. Only files inside the URDF's folder."""
    from xml.etree import ElementTree

    folder = urdf.resolve().parent
    root = ElementTree.fromstring(urdf.read_text(encoding="utf-8"))
    out, skipped, total = [], [], 0
    for link in root.iter("link"):
        for vis in link.iter("visual"):
            mesh = vis.find("geometry/mesh")
            if mesh is None:
                continue
            name = mesh.attrib.get("filename", "")
            rel = name
            # package:///x and package://<the folder's name>/x are the robot's folder, as
            # Gepetto's loader reads them (its package_dirs is the robot's folder).
            for prefix in ("package:///", f"package://{folder.name}/"):
                if name.startswith(prefix):
                    rel = name[len(prefix):]
            path = Path(rel)
            if "://" in rel or path.is_absolute():
                skipped.append(f"{name} (not a path inside the robot's folder)")
                continue
            full = (folder / path).resolve()
            if not full.is_relative_to(folder) or full.suffix.lower() not in _MESH_KINDS:
                skipped.append(f"{name} (outside the robot's folder or not STL/OBJ/DAE)")
                continue
            if not full.is_file():
                skipped.append(f"{name} (missing)")
                continue
            size = full.stat().st_size
            if size > MAX_MESH_BYTES or total + size > MAX_MESHES_BYTES:
                skipped.append(f"{name} (over the {MAX_MESH_BYTES} / {MAX_MESHES_BYTES} byte "
                               "budget)")
                continue
            total += size
            origin = vis.find("origin")
            xyz = [float(v) for v in (origin.attrib.get("xyz", "0 0 0").split()
                                      if origin is not None else [0, 0, 0])]
            rpy = [float(v) for v in (origin.attrib.get("rpy", "0 0 0").split()
                                      if origin is not None else [0, 0, 0])]
            scale = np.array([float(v) for v in mesh.attrib.get("scale", "1 1 1").split()])
            out.append((link.attrib.get("name", ""), full,
                        pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)), scale))
    return out, skipped


def _local_segments(model: pin.Model, closure_frames: set[int]) -> dict[int, np.ndarray]:
    """Per joint: the points (k, 3) [m] in its frame that the drawing joins to its origin."""
    pts: dict[int, list] = {j: [] for j in range(1, model.njoints)}
    for j in range(1, model.njoints):
        parent = model.parents[j]
        if parent > 0:
            pts[parent].append(model.jointPlacements[j].translation)
    for fid in closure_frames:
        f = model.frames[fid]
        if f.parentJoint > 0:
            pts[f.parentJoint].append(f.placement.translation)
    return {j: np.array(p) for j, p in pts.items() if p}


def build_closed_loop_scene(robot, t: np.ndarray, q: np.ndarray, fps: float = DISPLAY_FPS
                            ) -> SceneRecorder:
    """Record the animated scene of a motion (t [s], tree configurations q (N, nq))."""
    meshcat, mg, Animation = _import_meshcat()
    model = robot.mechanism.model
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1 or len(t) < 2 or q.shape != (len(t), model.nq):
        raise ParameterError("motion", (t.shape, q.shape),
                             f"needs t (N >= 2) and q (N, {model.nq})")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.diff(t) > 0)):
        raise ParameterError("motion", "t, q", "must be finite with t increasing")
    closure_frames = {f for pair in robot.mechanism.frame_pairs for f in pair}
    segs = _local_segments(model, closure_frames)
    data = model.createData()
    # The robot's size from the assembled first configuration: spheres scale with it.
    pin.forwardKinematics(model, data, q[0])
    origins = np.array([data.oMi[j].translation for j in range(1, model.njoints)])
    size = max(float(np.ptp(origins, axis=0).max()), 1e-3)
    actuated = {model.joints[model.getJointId(n)].id for n in robot.mechanism.actuated_names}
    with _deterministic_uuids("closed-loop"):
        rec = SceneRecorder()
        vis = meshcat.Visualizer(window=rec)
        root = vis["robot"]
        vis["/Background"].set_property("top_color", [0.97, 0.97, 0.97])
        vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.85])
        centre = origins.mean(axis=0)
        vis["/Cameras/default/rotated/<object>"].set_property(
            "position", [float(1.6 * size), float(1.6 * size), float(1.2 * size)])
        root.set_transform(pin.SE3(np.eye(3), -centre).homogeneous)
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        names = {}
        for j in range(1, model.njoints):
            name = f"j{j:03d}"
            names[j] = name
            body = root["bodies"][name]
            body["joint"].set_object(mg.Sphere(JOINT_SIZE * size),
                                     mg.MeshLambertMaterial(color=COLOURS["joint"]))
            if j in segs:
                P = np.repeat(segs[j], 2, axis=0)
                P[0::2] = 0.0  # each segment from the joint's origin
                colour = COLOURS["actuated"] if j in actuated else COLOURS["passive"]
                body["links"].set_object(mg.LineSegments(
                    mg.PointsGeometry(P.T.astype(np.float32)),
                    mg.LineBasicMaterial(color=colour, linewidth=3)))
        src = Path(robot.files.sources[0])
        meshes, skipped = urdf_meshes(src) if src.suffix.lower() == ".urdf" else ([], [])
        for k, (link, path, origin, scale) in enumerate(meshes):
            if not model.existFrame(link):
                skipped.append(f"{path.name} (link '{link}' is not a frame of the tree)")
                continue
            f = model.frames[model.getFrameId(link)]
            fmt = _MESH_KINDS[path.suffix.lower()]
            if fmt == "stl":  # as meshcat's StlMeshGeometry.from_file packs it (its __init__
                # is broken in meshcat 0.3.2)
                import umsgpack

                contents = umsgpack.Ext(mg.threejs_type(np.uint8)[1], path.read_bytes())
            else:
                contents = path.read_text(encoding="utf-8")
            geom = mg.MeshGeometry(contents, fmt)
            node = root["bodies"][names.get(f.parentJoint, "world")][f"mesh{k}"]
            node.set_object(geom, mg.MeshLambertMaterial(color=0xB0B0B0, opacity=0.6,
                                                         transparent=True))
            M = (f.placement * origin).homogeneous
            M[:3, :3] = M[:3, :3] @ np.diag(scale)
            node.set_transform(M)
        rec.skipped_meshes = skipped
        for k, fid in enumerate(sorted(closure_frames)):
            f = model.frames[fid]
            ball = root["bodies"][names.get(f.parentJoint, "world")][f"closure{k}"]
            ball.set_object(mg.Sphere(0.6 * JOINT_SIZE * size),
                            mg.MeshLambertMaterial(color=COLOURS["closure"]))
            ball.set_transform(f.placement.homogeneous)
        dt = float(np.median(np.diff(t)))
        step = max(1, int(round(1.0 / (fps * dt))), -(-len(t) // MAX_FRAMES))
        anim = Animation(default_framerate=1.0 / (dt * step))
        for k_frame, k in enumerate(range(0, len(t), step)):
            pin.forwardKinematics(model, data, q[k])
            with anim.at_frame(vis, k_frame) as frame:
                for j, name in names.items():
                    frame["robot"]["bodies"][name].set_transform(data.oMi[j].homogeneous)
        vis.set_animation(anim, play=True, repetitions=1)
    return rec


def export_closed_loop_html(robot, t: np.ndarray, q: np.ndarray, path: str | Path,
                            fps: float = DISPLAY_FPS) -> Path:
    """Write the replay of a motion of any closed-loop robot as one offline HTML file,
    atomically."""
    rec = build_closed_loop_scene(robot, t, q, fps)
    title = f"pkm_pin: {robot.name}"
    if rec.skipped_meshes:
        title += f" ({len(rec.skipped_meshes)} meshes not drawn)"
    return atomic_write_text(path, rec.static_html(title))
