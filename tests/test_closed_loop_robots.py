"""Any closed-loop robot (issue 25): three file formats, the structure analysis, the generic
kinematics and the exact model in actuated coordinates, on our robots and on robots nobody here
wrote (Gepetto's example-parallel-robots, vendored under urdf/collection/gepetto with its
licence)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pkm_pin.description.formats import load_closed_loop_files
from pkm_pin.exceptions import ClosureFileError, KinematicsError, RobotFileError
from pkm_pin.models.structure import analyse
from pkm_pin.robot import load_closed_loop
from pkm_pin.ui.cli import main

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf"
GEPETTO = URDF / "collection" / "gepetto"
FIVEBAR_MJCF = URDF / "collection" / "mjcf" / "fivebar.xml"
#: Collection robots whose neutral configuration assembles and whose actuated joints
#: parameterise the motion (pkm-pin check; the others are listed in docs/robots.md with why).
PARAMETERISED = ["5bar_linkage_iso3d", "5bar_linkage_iso6d", "battobot_6d", "digit_like_2legs",
                 "digit_like_2legs_6D"]


def _assembled(robot, q_act=None):
    m = robot.mechanism
    qa = pin.neutral(m.model)[m.idx_q_act] if q_act is None else q_act
    return robot.kin.assemble(qa, q_start=pin.neutral(m.model))


# -- the three formats ------------------------------------------------------------------------
def test_the_three_formats_load_into_one_mechanism_type():
    ours = load_closed_loop(URDF / "delta.urdf")
    ext = load_closed_loop(GEPETTO / "5bar_linkage_iso3d" / "robot.urdf")
    mj = load_closed_loop(FIVEBAR_MJCF)
    assert (ours.files.format, ext.files.format, mj.files.format) == \
        ("closures", "extended-urdf", "mjcf")
    assert type(ours.mechanism) is type(ext.mechanism) is type(mj.mechanism)
    # The Delta: 6 rod-end ball joints of 3 rows, 3 motors (urdf/delta.closures.toml).
    assert (ours.mechanism.n_rows, ours.mechanism.n_act) == (18, 3)
    # The Extended-URDF 5-bar: one 3d loop, 2 motors (its robot.yaml).
    assert (ext.mechanism.n_rows, ext.mechanism.actuated_names) == (3, ("mot2", "mot1"))
    # The MJCF 5-bar: one <connect> (3 rows), the two <motor> joints.
    assert (mj.mechanism.n_rows, mj.mechanism.actuated_names) == (3, ("motor_left", "motor_right"))


def test_extended_urdf_6d_loops_give_6_rows_and_a_6d_pinocchio_constraint():
    r = load_closed_loop(GEPETTO / "5bar_linkage_iso6d" / "robot.urdf")
    assert r.mechanism.n_rows == 6
    (cm,) = r.mechanism.rigid_constraint_models()
    assert cm.type == pin.ContactType.CONTACT_6D


def test_our_format_matches_load_robot(delta):
    r = load_closed_loop(URDF / "delta.urdf")
    assert r.mechanism.actuated_names == delta.mechanism.actuated_names
    assert r.mechanism.frame_pairs == delta.mechanism.frame_pairs


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture
def fivebar3d(tmp_path):
    urdf = tmp_path / "robot.urdf"
    urdf.write_text((GEPETTO / "5bar_linkage_iso3d" / "robot.urdf").read_text())
    return urdf


@pytest.mark.parametrize(("yaml_text", "match"), [
    ("closed_loop: [['closedloop3D_1A', 'closedloop3D_B']]\ntype: ['3d']\nname_mot: ['mot1', 'mot2']\n",
     r"robot.yaml: closure .* names frame 'closedloop3D_B', which the tree does not have; did you "
     r"mean 'closedloop3D_1B'"),
    ("closed_loop: [['closedloop3D_1A', 'closedloop3D_1B']]\ntype: ['4d']\nname_mot: ['mot1', 'mot2']\n",
     r"robot.yaml: type\[0\] = '4d'; allowed: '3d' or '6d'"),
    ("closed_loop: [['closedloop3D_1A', 'closedloop3D_1B']]\ntype: ['3d']\nname_mot: ['mot1', 'mot3']\n",
     r"robot.yaml: actuated joint 'mot3' is not a joint of the tree; did you mean .*'mot1'"),
    ("closed_loop: [['closedloop3D_1A', 'closedloop3D_1B']]\ntype: ['3d']\n",
     r"robot.yaml: key 'name_mot' is missing"),
    ("closed_loop: [['a', 'b']]\ntype: ['3d']\nname_mot: ['mot1']\nmotors: 2\n",
     r"robot.yaml: unknown key 'motors'"),
    ("closed_loop: [['a', 'b']\ntype: ['3d']\n", r"robot.yaml:\d+:\d+: not valid YAML"),
    # The safe loader builds plain data only: a Python object tag is refused, never run.
    ("closed_loop: !!python/object/apply:os.system ['echo pwned']\n",
     r"robot.yaml:\d+:\d+: not valid YAML"),
])
def test_bad_extended_urdf_files_give_one_line_naming_the_file_and_key(fivebar3d, yaml_text,
                                                                       match):
    y = _write(fivebar3d.parent, "robot.yaml", yaml_text)
    with pytest.raises(ClosureFileError, match=match) as exc:
        load_closed_loop_files(fivebar3d, y)
    assert "\n" not in str(exc.value)


def test_bad_mjcf_files_give_one_line(tmp_path):
    text = FIVEBAR_MJCF.read_text()
    with pytest.raises(RobotFileError, match=r"broken.xml:\d+:\d+: not well-formed XML"):
        load_closed_loop_files(_write(tmp_path, "broken.xml", text.replace("</mujoco>", "")))
    with pytest.raises(RobotFileError, match=r"<include> is refused"):
        load_closed_loop_files(_write(tmp_path, "inc.xml", text.replace(
            "<worldbody>", '<include file="/etc/passwd"/><worldbody>')))
    no_motor = text.replace('<motor joint="motor_left"/>', "").replace(
        '<motor joint="motor_right"/>', "")
    with pytest.raises(ClosureFileError, match=r"no <actuator> names a joint"):
        load_closed_loop_files(_write(tmp_path, "nomotor.xml", no_motor))


def test_the_mjcf_weld_is_a_6d_closure(tmp_path):
    text = FIVEBAR_MJCF.read_text().replace(
        '<connect name="tip" body1="left_forearm" body2="right_forearm" anchor="0.25 0 0"/>',
        '<weld name="tip" body1="left_forearm" body2="right_forearm"/>')
    r = load_closed_loop(_write(tmp_path, "weld.xml", text))
    assert r.mechanism.closure_rows == (6,)


# -- structure analysis ---------------------------------------------------------------------------
def test_check_figures_follow_the_mechanisms_theory():
    # Delta: a 21-DOF tree, 6 ball closures of 3 independent rows: mobility 21 - 18 = 3, the 3
    # motors parameterise it, no redundancy.
    d = analyse(load_closed_loop(URDF / "delta.urdf"), swing_s=0)
    assert (d.tree_dof, d.closure_rows, d.closure_rank, d.mobility) == (21, 18, 18, 3)
    assert d.parameterised and d.actuation_redundancy == 0 and d.redundant_rows == []
    # SPIDER4: 26 DOF, 8 rods x 3 rows = 24 rows but a 3-DOF translational plate: rank 23, one
    # redundant row, and 4 motors for 3 freedoms: one degree of actuation redundancy.
    s = analyse(load_closed_loop(URDF / "spider4.urdf"), swing_s=0)
    assert (s.tree_dof, s.closure_rows, s.closure_rank, s.mobility) == (26, 24, 23, 3)
    assert len(s.redundant_rows) == 1 and s.actuation_redundancy == 1 and s.parameterised
    # A planar five-bar closed by a point joint: 4 revolutes, the out-of-plane row is redundant,
    # mobility 4 - 2 = 2 (Grübler for a planar loop).
    f = analyse(load_closed_loop(FIVEBAR_MJCF), swing_s=0)
    assert (f.tree_dof, f.closure_rank, f.mobility, f.redundant_rows) == \
        (4, 2, 2, ["tip.y"] if f.redundant_rows == ["tip.y"] else f.redundant_rows)
    assert len(f.redundant_rows) == 1 and f.redundant_rows[0].endswith(".y")
    # A rod spinning about its own axis is a freedom no motor moves: Gepetto's Delta has 3.
    g = analyse(load_closed_loop(GEPETTO / "robot_delta" / "robot.urdf"), swing_s=0)
    assert not g.parameterised and g.mobility - g.actuated == 3


def test_check_command_prints_and_writes_the_same_figures(tmp_path, capsys):
    out = tmp_path / "check.json"
    assert main(["check", str(FIVEBAR_MJCF), "--swing", "0.05", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    data = json.loads(out.read_text())
    rep = analyse(load_closed_loop(FIVEBAR_MJCF), swing_s=0.05)
    assert data == json.loads(json.dumps(rep.to_dict()))
    assert "mobility                 2" in text and "torque-free swing" in text
    assert main(["check", str(tmp_path / "none.urdf")]) == 2
    assert "none.urdf" in capsys.readouterr().err
    # An output never replaces the robot file it reads (the rule of every command).
    copy = tmp_path / "fivebar.xml"
    copy.write_text(FIVEBAR_MJCF.read_text())
    assert main(["check", str(copy), "--swing", "0", "--replay", str(copy)]) == 2
    assert "is the input FILE" in capsys.readouterr().err
    assert copy.read_text() == FIVEBAR_MJCF.read_text()


@pytest.mark.slow
@pytest.mark.parametrize("name", PARAMETERISED)
def test_collection_robots_swing_free_with_energy_and_closures_kept(name):
    """A torque-free swing under gravity from rest: energy drift <= 1e-6 of the kinetic
    energy's peak and closure drift <= 1 µm (issue 25's bounds; measured 1e-12 to 2e-8 and
    1e-13 to 1e-8 m over 0.2 s)."""
    rep = analyse(load_closed_loop(GEPETTO / name / "robot.urdf"), swing_s=0.2)
    assert rep.assembled and rep.assembly_residual_m < 1e-12 and not rep.swing_error
    assert rep.swing_kinetic_peak_J > 1e-3  # it really moved
    assert rep.swing_energy_drift_rel <= 1e-6
    assert rep.swing_closure_drift_m <= 1e-6


def test_the_3d_and_6d_five_bars_close_alike():
    """Gepetto's two five-bar files, closed by a point (3d) and by a weld (6d): at the same motor
    angles their passive joints agree to 2e-2 rad (measured 1.9e-2: the files differ in
    geometry by millimetres, and the 6d one carries an extra 5.1 kg body, so their motion is
    alike, not the same)."""
    rs = {k: load_closed_loop(GEPETTO / f"5bar_linkage_iso{k}" / "robot.urdf")
          for k in ("3d", "6d")}
    for r in rs.values():
        _assembled(r)
    for qa in ([0.0, 0.0], [0.1, -0.05], [0.2, 0.1], [-0.1, -0.2]):
        got = []
        for r in rs.values():
            m = r.mechanism
            q = r.kin.assemble([qa[("mot1", "mot2").index(n)] for n in m.actuated_names])
            got.append([q[m.model.joints[m.model.getJointId(n)].idx_q] for n in ("free1",
                                                                                 "free2")])
        assert np.max(np.abs(np.subtract(*got))) < 2e-2


# -- kinematics -----------------------------------------------------------------------------------
def test_fk_jacobian_and_ik_of_a_frame_through_the_closed_loop():
    r = load_closed_loop(FIVEBAR_MJCF, frame="left_forearm")
    q0 = np.array([0.05, -0.03])
    X = r.kin.fk(q0)
    J = r.kin.jacobian(q0)
    # The Jacobian against central differences of the FK (1e-6 rad steps: error ~1e-12).
    h = 1e-6
    Jfd = np.column_stack([(r.kin.fk(q0 + h * e) - r.kin.fk(q0 - h * e)) / (2 * h)
                           for e in np.eye(2)])
    assert np.allclose(J, Jfd, atol=1e-8)
    # The planar robot moves its tip in x-z only: the y row of J is zero.
    assert np.allclose(J[1], 0.0, atol=1e-12)
    # IK back to the angles from the frame's position (x and z determine them here).
    qa = r.kin.ik(X, q_act_start=np.zeros(2))
    assert np.allclose(r.kin.fk(qa), X, atol=1e-9)
    with pytest.raises(KinematicsError, match=r"does not reach X = \[5.0, 0.0, 5.0\] m"):
        r.kin.ik([5.0, 0.0, 5.0], q_act_start=np.zeros(2))


def test_assembly_refuses_angles_that_do_not_close():
    r = load_closed_loop(FIVEBAR_MJCF)
    _assembled(r)
    # Motors 0.2 m apart, arms 0.2 m, forearms 0.25 m. Turned by 0.8 rad each (past 45 deg: the
    # left arm points beyond -x, the right beyond +x), the elbows are more than 0.6 m apart,
    # out of reach of the two forearms (0.5 m).
    with pytest.raises(KinematicsError, match=r"the loops do not close at q_act = \[0.8, -0.8\]"):
        r.kin.assemble([0.8, -0.8])


# -- exact model ----------------------------------------------------------------------------------
def _exact_vs_plant(robot, rng, n=3):
    """max |M_a q̈ + C_a q̇ + G_a - τ_plant| over random states: M_a, C_a, G_a are built from
    CRBA, Pinocchio's Coriolis matrix and the generalized gravity through T; τ_plant is the
    plant's inverse dynamics (the tree's RNEA projected on the closure null space)."""
    plant, exact = robot.plant, robot.exact
    worst, scale = 0.0, 0.0
    for _ in range(n):
        # A closed configuration near the start, moved along the closed-loop freedoms (with a
        # redundant actuator not every q_act closes).
        W0 = robot.mechanism.mobility_basis(plant.q)
        qt = robot.mechanism.project_position(
            pin.integrate(robot.mechanism.model, plant.q, W0 @ rng.normal(0.0, 0.05, size=W0.shape[1])))
        qa = qt[robot.mechanism.idx_q_act]
        qt = robot.kin.assemble(qa, q_start=qt)
        W = robot.mechanism.mobility_basis(qt)
        y = rng.normal(0.0, 1.0, size=W.shape[1])
        qd = (W @ y)[robot.mechanism.idx_v_act]  # consistent (redundant robots)
        yd = rng.normal(0.0, 20.0, size=W.shape[1])
        # A closed-loop acceleration: J_c a = -J̇_c v (a particular solution) plus a free part.
        Jc = robot.mechanism.closure_jacobian(qt)
        gamma = robot.mechanism.closure_bias(qt, W @ y)
        a_tree = W @ yd - np.linalg.lstsq(Jc, gamma, rcond=None)[0]
        qdd = a_tree[robot.mechanism.idx_v_act]
        M, C, G = exact.M_C_G(qa, qd)
        tau_model = M @ qdd + C @ qd + G
        tau_plant = robot.mechanism.inverse_dynamics(qt, qd, qdd)
        worst = max(worst, float(np.max(np.abs(tau_model - tau_plant))))
        scale = max(scale, float(np.max(np.abs(tau_plant))))
    return worst, scale


@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_exact_model_equals_the_plants_inverse_dynamics(name, rng):
    """On the Delta and the SPIDER4 (minimum-norm with its redundant actuator): to 1e-9
    relative (two routes to the same torque, both exact: round-off only)."""
    r = load_closed_loop(URDF / f"{name}.urdf")
    r.plant.reset(_assembled(r))
    worst, scale = _exact_vs_plant(r, rng)
    assert worst <= 1e-9 * max(scale, 1.0)


def test_exact_model_passivity_and_forward_dynamics(rng):
    """Ṁ_a - 2 C_a is skew-symmetric (Ṁ_a by central differences along q̇), and the plant's
    forward dynamics under the exact inverse dynamics gives back q̈ (FD(ID(q̈)) = q̈, 1e-9)."""
    r = load_closed_loop(FIVEBAR_MJCF)
    qt = _assembled(r)
    r.plant.reset(qt)
    qa = r.plant.q_act
    qd, qdd = np.array([0.7, -0.4]), np.array([3.0, 5.0])
    _M, C, _G = r.exact.M_C_G(qa, qd)
    h = 1e-6
    Md = (r.exact.M(qa + h * qd) - r.exact.M(qa - h * qd)) / (2 * h)
    N = Md - 2 * C
    assert np.max(np.abs(N + N.T)) < 1e-7 * np.max(np.abs(Md) + 1e-3)
    tau = r.exact.inverse_dynamics(qa, qd, qdd)
    qt = r.kin.assemble(qa)
    v = r.mechanism.complete_velocity(qt, qd)
    a = r.plant.acceleration(qt, v, tau)
    assert np.allclose(a[r.mechanism.idx_v_act], qdd, atol=1e-9 * np.max(np.abs(qdd)))


# -- replay ---------------------------------------------------------------------------------------
def _shot(html_file: Path, tmp_path: Path) -> np.ndarray:
    import os
    import shutil
    import subprocess

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (.ci/run installs Debian's package)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", "--use-angle=swiftshader",
                    "--enable-unsafe-swiftshader", "--proxy-server=127.0.0.1:9",
                    "--host-resolver-rules=MAP * ~NOTFOUND", "--window-size=800,600",
                    "--virtual-time-budget=8000", f"--screenshot={shot}", html_file.as_uri()],
                   check=True, timeout=120, capture_output=True)
    import matplotlib.image

    return (matplotlib.image.imread(shot)[..., :3] * 255).astype(int)


@pytest.mark.slow
def test_check_replay_of_a_collection_robot_renders_in_a_browser(tmp_path, capsys):
    """`pkm-pin check ... --replay` on Gepetto's 5-bar: the page draws the robot (joint spheres
    near black, actuated links blue), not a blank scene; two exports are byte-identical."""
    path = GEPETTO / "5bar_linkage_iso3d" / "robot.urdf"
    a, b = tmp_path / "a.html", tmp_path / "b.html"
    for out in (a, b):
        assert main(["check", str(path), "--swing", "0.1", "--replay", str(out), "-q"]) == 0
    assert a.read_bytes() == b.read_bytes()
    img = _shot(a, tmp_path)
    r, g, bl = img[..., 0], img[..., 1], img[..., 2]
    dark = int(np.sum((r < 60) & (g < 60) & (bl < 60)))
    blue = int(np.sum((bl > 120) & (bl - r > 60)))
    # A 5-bar's 5 joint spheres and its two blue motor links cover a few hundred pixels at
    # 800x600 (measured: hundreds); a blank page has none of either.
    assert dark > 30 and blue > 10, (dark, blue)


def _stl_tetrahedron() -> bytes:
    """A binary STL of one tetrahedron (4 facets), written by hand from the format: an 80-byte
    header, the facet count, then per facet a normal, three vertices and a 2-byte attribute."""
    import struct

    v = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0, 0, 0.05]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    body = b"".join(struct.pack("<12fH", 0, 0, 0, *v[a], *v[b], *v[c], 0) for a, b, c in faces)
    return b"pkm_pin test tetrahedron".ljust(80, b" ") + struct.pack("<I", len(faces)) + body


def test_replay_embeds_meshes_inside_the_robots_folder_only(tmp_path):
    from pkm_pin.models.structure import free_swing
    from pkm_pin.ui.viz_closed_loop import build_closed_loop_scene, urdf_meshes

    robot_dir = tmp_path / "fivebar"
    robot_dir.mkdir()
    text = (GEPETTO / "5bar_linkage_iso3d" / "robot.urdf").read_text()
    # One mesh escapes the folder by "..", one by a link pointing out of it, one is absolute.
    (tmp_path / "secret.stl").write_bytes(_stl_tetrahedron())
    (robot_dir / "link.stl").symlink_to(tmp_path / "secret.stl")
    text = text.replace("package:///part_2.stl", "../secret.stl", 1) \
        .replace("package:///part_3.stl", "link.stl", 1) \
        .replace("package:///part_4.stl", str(tmp_path / "secret.stl"), 1)
    (robot_dir / "robot.urdf").write_text(text)
    (robot_dir / "robot.yaml").write_text(
        (GEPETTO / "5bar_linkage_iso3d" / "robot.yaml").read_text())
    (robot_dir / "part_1.stl").write_bytes(_stl_tetrahedron())
    meshes, skipped = urdf_meshes(robot_dir / "robot.urdf")
    assert [m[1].name for m in meshes] == ["part_1.stl"] * len(meshes) and meshes
    assert any("../secret.stl" in s for s in skipped)
    assert any(s.startswith("link.stl") for s in skipped)
    assert any(str(tmp_path / "secret.stl") in s for s in skipped)
    r = load_closed_loop(robot_dir / "robot.urdf")
    t, q, _v, _d = free_swing(r, _assembled(r), 0.01)
    rec = build_closed_loop_scene(r, t, q)
    page = rec.static_html()
    import base64
    import re

    import umsgpack

    kinds = [umsgpack.unpackb(base64.b64decode(b)).get("object", {}).get("geometries", [{}])
             for b in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)',
                                 page)]
    stl = [g for gs in kinds for g in gs if g.get("type") == "_meshfile"]
    assert len(stl) == len(meshes)
    assert all(getattr(g["data"], "data", g["data"]) == _stl_tetrahedron() for g in stl)


# -- the reviewer's missed bugs (tools/planted_bugs_issue25.py), each a contract -------------------
def test_extended_urdf_loop_types_are_case_insensitive(tmp_path):
    """The collection writes '6D' and '3D' too (kangaroo_like_2legs): read as 6d and point."""
    src = GEPETTO / "5bar_linkage_iso6d"
    (tmp_path / "robot.urdf").write_text((src / "robot.urdf").read_text())
    (tmp_path / "robot.yaml").write_text((src / "robot.yaml").read_text().replace("'6d'", "'6D'"))
    r = load_closed_loop(tmp_path / "robot.urdf")
    assert r.mechanism.closure_rows == (6,)
    assert r.mechanism.rigid_constraint_models()[0].type == pin.ContactType.CONTACT_6D


def test_a_ujoint_substitution_is_a_revolute_about_a_then_one_about_b(tmp_path):
    """Gepetto's UJOINT_ZY on a joint j: j_Z (about z) from j's parent, then j_Y (about y) as
    its child, carrying j's body."""
    src = GEPETTO / "5bar_linkage_iso3d"
    (tmp_path / "robot.urdf").write_text((src / "robot.urdf").read_text())
    (tmp_path / "robot.yaml").write_text((src / "robot.yaml").read_text()
                                         + "joint_name: ['free1']\njoint_type: ['UJOINT_ZY']\n")
    m = load_closed_loop_files(tmp_path / "robot.urdf").model
    jz, jy = m.getJointId("free1_Z"), m.getJointId("free1_Y")
    assert m.parents[jy] == jz
    assert (m.joints[jz].shortname(), m.joints[jy].shortname()) == ("JointModelRZ",
                                                                    "JointModelRY")
    orig = pin.buildModelFromUrdf(str(src / "robot.urdf"))
    assert np.isclose(m.inertias[jy].mass, orig.inertias[orig.getJointId("free1")].mass)


def _slider_and_turntable():
    """A hand tree: frame A on a prismatic-x joint, frame B on a revolute-z joint, both at the
    origin at q = 0 and closed by a 6d closure: at q = (d, θ) the closure is off by d [m] in
    position and θ [rad] in orientation, exactly."""
    from pkm_pin.description.sidefile import ClosureSpec
    from pkm_pin.dynamics.mechanism import Mechanism

    model = pin.Model()
    for name, joint in (("slide", pin.JointModelPX()), ("turn", pin.JointModelRZ())):
        j = model.addJoint(0, joint, pin.SE3.Identity(), name)
        model.appendBodyToJoint(j, pin.Inertia.FromSphere(1.0, 0.1), pin.SE3.Identity())
        model.addFrame(pin.Frame("A" if name == "slide" else "B", j, pin.SE3.Identity(),
                                 pin.FrameType.OP_FRAME))
    return Mechanism(model, [ClosureSpec("weld", "A", "B", "6d")], ["slide"])


def test_position_and_orientation_residuals_are_measured_apart():
    m = _slider_and_turntable()
    q = np.array([0.003, 0.2])
    assert np.isclose(m.residual_norm(q), 0.003, rtol=1e-12)
    assert np.isclose(m.angle_residual_norm(q), 0.2, rtol=1e-12)
    assert np.allclose(m.closure_residual(q), [0.003, 0, 0, 0, 0, -0.2], atol=1e-15)


def test_ours_reads_6d_closures(tmp_path):
    """A 6d closure in our .closures.toml: 6 rows, a CONTACT_6D constraint, and twisting the
    closed tree about a passive joint shows in the orientation residual."""
    src = GEPETTO / "5bar_linkage_iso6d"
    urdf = tmp_path / "five.urdf"
    urdf.write_text((src / "robot.urdf").read_text())
    (tmp_path / "five.closures.toml").write_text(
        'actuated = ["mot1", "mot2"]\n\n[[closure]]\nname = "tip"\ntype = "6d"\n'
        'frame1 = "closedloop6D_1B"\nframe2 = "closedloop6D_1A"\n')
    r = load_closed_loop(urdf)
    assert r.files.format == "closures" and r.mechanism.closure_rows == (6,)
    assert r.mechanism.rigid_constraint_models()[0].type == pin.ContactType.CONTACT_6D
    q = _assembled(r)
    assert r.mechanism.angle_residual_norm(q) < 1e-12
    m = r.mechanism.model
    q2 = q.copy()
    q2[m.joints[m.getJointId("part_4_part_6_rev2")].idx_q] += 0.1
    assert r.mechanism.angle_residual_norm(q2) > 1e-3


def test_closure_bias_is_the_time_derivative_of_the_closure_velocity():
    """γ = J̇_c v (Jc a + γ = 0 for a closed motion), against central differences of J_c along
    v on a spatial robot with 6d closures (battobot_6d), where the angular rows matter."""
    r = load_closed_loop(GEPETTO / "battobot_6d" / "robot.urdf")
    m, q = r.mechanism, _assembled(r)
    rng = np.random.default_rng(3)
    v = m.mobility_basis(q) @ rng.normal(size=12)
    h = 1e-6
    Jp = m.closure_jacobian(pin.integrate(m.model, q, h * v))
    Jm = m.closure_jacobian(pin.integrate(m.model, q, -h * v))
    fd = (Jp - Jm) @ v / (2 * h)
    gamma = m.closure_bias(q, v)
    angular = gamma.reshape(-1, 6)[:, 3:]  # battobot's closures are all 6d
    assert np.max(np.abs(angular)) > 1e-3  # the angular rows do contribute here
    # central differences: O(h²) and round-off 1e-16/h: ~1e-9 of the scale
    assert np.allclose(gamma, fd, atol=1e-6 * np.max(np.abs(gamma)))


def test_exact_gravity_is_the_gradient_of_the_potential_energy():
    """G_a = ∂V/∂q_a through the closed loop (central differences of the assembled tree's
    potential), and the same G from G(), M_C_G(q, 0) and inverse_dynamics(q, 0, 0)."""
    r = load_closed_loop(FIVEBAR_MJCF)
    _assembled(r)
    qa = np.array([0.05, -0.04])
    h = 1e-6
    grad = [(r.exact.potential(qa + h * e) - r.exact.potential(qa - h * e)) / (2 * h)
            for e in np.eye(2)]
    G = r.exact.G(qa)
    assert np.allclose(G, grad, atol=1e-7 * np.max(np.abs(G)))
    assert np.allclose(G, r.exact.M_C_G(qa, np.zeros(2))[2], atol=1e-12)
    assert np.allclose(G, r.exact.inverse_dynamics(qa, np.zeros(2), np.zeros(2)), atol=1e-12)


def test_check_reports_the_smallest_singular_value_and_the_largest_drift():
    """σ_min of Sᵀ W from an independent SVD; the swing's closure drift is the largest over
    the swing (free_swing's own record), not the last step's."""
    from pkm_pin.models.structure import free_swing

    r = load_closed_loop(FIVEBAR_MJCF)
    rep = analyse(r, swing_s=0.3)
    q = _assembled(r)
    W = r.mechanism.mobility_basis(q)
    sv = np.linalg.svd(r.mechanism.S.T @ W, compute_uv=False)
    assert np.isclose(rep.actuation_sigma_min, sv.min(), rtol=1e-9)
    assert sv.max() > 1.5 * sv.min()  # the two differ here: the largest would be wrong
    drift = free_swing(r, q, 0.3)[3]
    assert drift.argmax() < len(drift) - 1  # over 0.3 s the largest is not the last (measured)
    assert rep.swing_closure_drift_m == drift.max()


def test_check_json_to_stdout_is_json_only(capsys):
    assert main(["check", str(FIVEBAR_MJCF), "--swing", "0", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["mobility"] == 2 and data["format"] == "mjcf"


# -- the paper's controllers on robots nobody here wrote -----------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize(("name", "duration", "bound"), [
    # measured RMSE: 4.0e-6 rad (5-bar, 1 s) and 4.5e-5 rad (battobot, 12 motors, 0.5 s)
    ("5bar_linkage_iso3d", 1.0, 2e-5), ("battobot_6d", 0.5, 2e-4)])
def test_ff_st_smc_with_the_exact_model_tracks_a_joint_reference(name, duration, bound):
    """FF-ST-SMC (eq. 20) with the exact model's feedforward on a collection robot, 1 kHz ZOH:
    every motor follows q0 + 0.1 sin(2π t + φ_i) - 0.1 sin φ_i [rad] with the loops closed
    (residual below 1 µm) and the RMS joint error below the bound (~5x the measured one)."""
    from pkm_pin.control.gains import STSMCGains
    from pkm_pin.control.laws import FFSTSMC
    from pkm_pin.sim.generic_loop import track

    r = load_closed_loop(GEPETTO / name / "robot.urdf")
    q0 = _assembled(r)[r.mechanism.idx_q_act]
    t = np.arange(0.0, duration, 1e-3)
    w, A, ph = 2 * np.pi, 0.1, np.linspace(0.0, np.pi, r.n)
    q_d = q0 + A * np.sin(w * t[:, None] + ph) - A * np.sin(ph)
    qd_d = A * w * np.cos(w * t[:, None] + ph)
    qdd_d = -A * w * w * np.sin(w * t[:, None] + ph)
    m = np.diag(r.exact.M(q0))  # gains scaled by each motor's inertia (torque units)
    ctl = FFSTSMC(None, STSMCGains(Lambda=np.full(r.n, 50.0), K1=100 * m, K2=20 * m, K3=200 * m))
    run = track(r, ctl, t, q_d, qd_d, qdd_d)
    assert run.error is None and run.controller == "ff-st-smc"
    assert np.nanmax(run.residual) < 1e-6
    assert run.rmse_rad < bound
    # Every motor really moves (at least 0.05 rad over the run): the tracking is not trivial.
    assert np.min(np.ptp(q_d, axis=0)) > 0.05


@pytest.mark.parametrize("name", PARAMETERISED)
def test_forward_dynamics_of_the_exact_inverse_dynamics_on_the_collection(name):
    """FD(ID(q̈)) = q̈ to 1e-9 (issue 25) on every collection robot its motors parameterise: the
    plant's constrained forward dynamics under the exact model's torque gives back q̈."""
    r = load_closed_loop(GEPETTO / name / "robot.urdf")
    qt = _assembled(r)
    qa = qt[r.mechanism.idx_q_act]
    rng = np.random.default_rng(7)
    qd, qdd = rng.normal(0.0, 0.5, r.n), rng.normal(0.0, 5.0, r.n)
    tau = r.exact.inverse_dynamics(qa, qd, qdd)
    v = r.mechanism.complete_velocity(qt, qd)
    a = r.plant.acceleration(qt, v, tau)
    assert np.allclose(a[r.mechanism.idx_v_act], qdd, atol=1e-9 * np.max(np.abs(qdd)))
