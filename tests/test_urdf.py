"""Closure side files and the naming contract: errors name the file, the frame or joint, and the
nearest names the model has. (Every robot's files are tested in tests/test_robots.py.)"""

from __future__ import annotations

import pinocchio as pin
import pytest

from pkm_pin.description.params import load_params
from pkm_pin.description.resources import robot_file
from pkm_pin.description.sidefile import read_side_file
from pkm_pin.description.urdfgen import generate_urdf
from pkm_pin.dynamics.mechanism import Mechanism
from pkm_pin.exceptions import ClosureFileError, RobotFileError
from pkm_pin.models.tree import build_tree


def test_closure_file_with_unknown_frame_names_frame_and_file(tmp_path):
    text = robot_file("delta", "closures").read_text().replace('"plate_att0_0"', '"plate_attX"')
    bad = tmp_path / "bad.closures.toml"
    bad.write_text(text)
    side = read_side_file(bad)
    model = pin.buildModelFromUrdf(str(robot_file("delta", "urdf")))
    with pytest.raises(ClosureFileError,
                       match=r"bad\.closures\.toml.*'plate_attX'.*did you mean 'plate_att\d_\d'"):
        Mechanism(model, side.closures, side.actuated, source=str(bad))


def test_closure_file_bad_type_and_actuation(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text('actuated = ["leg0_motor"]\n[[closure]]\nname="a"\ntype="weld"\n'
                   'frame1="x"\nframe2="y"\n')
    with pytest.raises(ClosureFileError, match=r"c\.toml.*'weld'.*allowed"):
        read_side_file(bad)
    bad.write_text('actuated = 3\n[[closure]]\nname="a"\ntype="point"\nframe1="x"\nframe2="y"\n')
    with pytest.raises(ClosureFileError, match=r"c\.toml.*actuated"):
        read_side_file(bad)


def test_urdf_without_a_contract_name_says_which_and_the_nearest(tmp_path):
    """A hand-written URDF that renames a joint of the naming contract is refused with the
    missing name and the nearest one it has."""
    p = load_params(robot_file("delta", "toml"))
    bad = tmp_path / "renamed.urdf"
    bad.write_text(generate_urdf(p).replace('"leg1_motor"', '"leg1_mot"'))
    with pytest.raises(RobotFileError, match=r"renamed\.urdf.*'leg1_motor'.*did you mean "
                       r".*'leg1_mot'"):
        build_tree(p, bad)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(RobotFileError, match=r"broken\.urdf.*cannot be built"):
        build_tree(p, broken)


def test_joint_name_patterns_match_the_names_the_generator_writes():
    """The replay finds motor and hinge joints by naming's patterns: they must match
    motor_joint/flex_joint for any leg and segment, and not the segments' links."""
    import re

    from pkm_pin.description import naming as nm

    for leg in (0, 3, 11):
        assert re.fullmatch(nm.MOTOR_JOINT_PATTERN, nm.motor_joint(leg))
        for k in (1, 9, 64):
            assert re.fullmatch(nm.FLEX_JOINT_PATTERN, nm.flex_joint(leg, k))
            assert not re.fullmatch(nm.FLEX_JOINT_PATTERN, nm.arm_segment(leg, k))
        assert not re.fullmatch(nm.MOTOR_JOINT_PATTERN, nm.arm_link(leg))
