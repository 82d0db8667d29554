"""Robot files: generated URDF does not drift, loads in yourdfpy and Pinocchio alike, closures
name real frames. Every robot file under urdf/ loads and simulates (menagerie-style)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from pkm_pin import load_robot
from pkm_pin.exceptions import ClosureFileError
from pkm_pin.mechanism import Mechanism, read_side_file
from pkm_pin.params import load_params
from pkm_pin.resources import available_robots, robot_file
from pkm_pin.urdfgen import generate_closures, generate_urdf

ROBOTS = available_robots()
REPO_URDF = Path(__file__).resolve().parent.parent / "urdf"


@pytest.mark.parametrize("name", ROBOTS)
def test_committed_files_match_generator(name):
    """tools/generate_urdf.py output is committed: regeneration must reproduce it byte for byte
    (the checkout's files and the installed copies alike)."""
    for where in {REPO_URDF, robot_file(name, "toml").parent}:
        p = load_params(where / f"{name}.toml")
        assert (where / f"{name}.urdf").read_text() == generate_urdf(p), where
        assert (where / f"{name}.closures.toml").read_text() == generate_closures(p), where


@pytest.mark.parametrize("name", ROBOTS)
def test_yourdfpy_validates_and_fk_agrees_with_pinocchio(name, rng):
    path = robot_file(name, "urdf")
    u = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    assert u.validate()
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    frames = [f.name for f in model.frames if f.type == pin.FrameType.BODY and f.name != "base"]
    assert len(frames) == len(u.link_map) - 1  # every link except the root is a body frame
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, model.nq)
        cfg = {model.names[j]: q[model.joints[j].idx_q] for j in range(1, model.njoints)}
        u.update_cfg(cfg)
        pin.framesForwardKinematics(model, data, q)
        for fname in frames:
            T_y = u.get_transform(fname, "base")
            T_p = data.oMf[model.getFrameId(fname)].homogeneous
            # Same kinematics, two implementations: agreement to round-off (1e-12).
            np.testing.assert_allclose(T_p, T_y, atol=1e-12, err_msg=fname)


def test_closure_file_with_unknown_frame_names_frame_and_file(tmp_path):
    text = robot_file("delta", "closures").read_text().replace('"plate_att0_0"', '"plate_attX"')
    bad = tmp_path / "bad.closures.toml"
    bad.write_text(text)
    side = read_side_file(bad)
    model = pin.buildModelFromUrdf(str(robot_file("delta", "urdf")))
    with pytest.raises(ClosureFileError, match=r"bad\.closures\.toml.*'plate_attX'"):
        Mechanism(model, side.closures, side.actuated, source=str(bad))


def test_closure_file_bad_type_and_actuation(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text('actuated = ["leg0_motor"]\n[[closure]]\nname="a"\ntype="weld"\n'
                   'frame1="x"\nframe2="y"\n')
    with pytest.raises(ClosureFileError, match=r"c\.toml.*'weld'.*allowed"):
        read_side_file(bad)
    bad.write_text("actuated = 3\n")
    with pytest.raises(ClosureFileError, match=r"c\.toml.*actuated"):
        read_side_file(bad)


@pytest.mark.parametrize("name", ROBOTS)
def test_every_robot_loads_closes_and_simulates(name):
    rob = load_robot(name)
    rob.plant.reset_actuated(np.full(rob.n, 0.5))  # symmetric pose, arms 29 deg down
    for _ in range(20):
        rep = rob.plant.step(np.zeros(rob.n), 1e-3)
        assert rep.drift <= 1e-6
    assert np.all(np.isfinite(rob.plant.q))
