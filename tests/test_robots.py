"""Every robot's files load, validate and simulate (menagerie-style), and a robot is data: a copy
of the Delta's files under another name passes the same tests through load_robot, with no code
change."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy
from helpers import copy_robot

import pkm_pin
from pkm_pin.control import CONTROLLERS, SensorModel, controller_for
from pkm_pin.description.params import load_params
from pkm_pin.description.resources import ROBOT_PATH_ENV, available_robots, robot_file
from pkm_pin.description.urdfgen import generate_closures, generate_urdf
from pkm_pin.exceptions import ParameterError, UnknownNameError
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan

REPO_URDF = Path(__file__).resolve().parent.parent / "urdf"
COPY = "delta_copy"
ROBOTS = [*available_robots(), COPY]


@pytest.fixture(scope="session")
def copies(tmp_path_factory):
    d = tmp_path_factory.mktemp("robots")
    copy_robot("delta", COPY, d)
    return d


@pytest.fixture
def name(request, copies, monkeypatch):
    """A robot name; the copy is found through the robot search path."""
    monkeypatch.setenv(ROBOT_PATH_ENV, str(copies))
    return request.param


def _robot_tests(fn):
    return pytest.mark.parametrize("name", ROBOTS, indirect=True)(fn)


@_robot_tests
def test_files_match_the_generator(name):
    """The URDF and closures are generated from the parameter file: regeneration reproduces
    them byte for byte (the checkout's, the installed copies, the user's copy)."""
    dirs = {robot_file(name, "toml").parent}
    if (REPO_URDF / f"{name}.toml").exists():
        dirs.add(REPO_URDF)
    for where in dirs:
        p = load_params(where / f"{name}.toml")
        assert (where / f"{name}.urdf").read_text() == generate_urdf(p), where
        assert (where / f"{name}.closures.toml").read_text() == generate_closures(p), where


@_robot_tests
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


@_robot_tests
def test_loads_closes_and_simulates(name):
    rob = pkm_pin.load_robot(name)
    assert rob.name == name and rob.setup.name == name
    rob.plant.reset_actuated(np.full(rob.n, 0.5))  # symmetric pose, arms 29 deg down
    for _ in range(20):
        rep = rob.plant.step(np.zeros(rob.n), 1e-3)
        assert rep.drift <= 1e-6
    assert np.all(np.isfinite(rob.plant.q))


@_robot_tests
def test_workspace_is_served_by_the_kinematics(name):
    """Every point of the setup's workspace grid: IK then FK returns it (1e-12 m, round-off of
    the closed forms) and the tree assembled there closes its loops (1e-12 m)."""
    rob = pkm_pin.load_robot(name)
    for X in rob.setup.workspace_grid():
        q = rob.ik(X)
        np.testing.assert_allclose(rob.fk(q), X, atol=1e-12)
        assert rob.mechanism.residual_norm(rob.assemble(X)) <= 1e-12


@_robot_tests
def test_setup_feeds_every_controller_and_the_closed_loop(name):
    """Each controller of the setup builds from its gain table; each scenario controller tracks
    the first 0.3 s of the robot's first scenario with the setup's friction and sensors."""
    base = pkm_pin.load_robot(name)
    setup = base.setup
    assert set(setup.gains) <= set(CONTROLLERS)
    assert set(setup.scenario_controllers) <= set(setup.gains)
    for ctl in setup.gains:
        assert controller_for(base, ctl).gains.for_joints(base.n)
    assert setup_friction(setup).viscous.shape == (base.n,)
    sc = setup.scenarios[min(setup.scenarios)]
    robot = pkm_pin.load_robot(name, payload=sc.payload, friction=setup_friction(setup))
    k = int(round(0.3 / setup.control_period))
    tr = scenario_plan(robot, setup, sc).discretize(setup.control_period).head(k)
    tr.to_joint_space(robot)
    for ctl in setup.scenario_controllers:
        run = pkm_pin.simulate(robot, controller_for(robot, ctl), tr,
                               sensors=SensorModel.from_setup(setup))
        assert run.complete and run.meta.robot == name
        # A working loop tracks within 5x the paper's worst RMSE_T of the scenario (Delta 0.14,
        # SPIDER4 1.99 mm; measured 0.002-1.7 mm over these 0.3 s): a broken loop (a sign, a
        # missing feedforward) is off by orders of magnitude.
        worst = max(p[0] for p in sc.paper.values())
        assert run.metrics().rmse_T_mm < 5 * worst
        assert run.meta.control_period_s == pytest.approx(setup.control_period, rel=1e-12)


def test_copy_is_refused_when_its_name_disagrees(copies, tmp_path, monkeypatch):
    """A copied parameter file that keeps the old robot.name is refused, naming file and key."""
    copy_robot("delta", "other", tmp_path)
    toml = tmp_path / "other.toml"
    toml.write_text(toml.read_text().replace('name = "other"', 'name = "delta"'))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    with pytest.raises(ParameterError, match=r"robot\.name.*other\.toml.*'delta'.*stem 'other'"):
        pkm_pin.load_robot("other")


def test_unknown_robot_lists_the_nearest(monkeypatch):
    with pytest.raises(UnknownNameError, match=r"unknown robot 'detla'.*did you mean 'delta'"):
        pkm_pin.load_robot("detla")


@pytest.mark.parametrize(
    ("section", "old", "new", "message"),
    [
        ("friction", "value = [0.01, 0.01, 0.01]", "value = [0.01, 0.01]",
         r"friction\.viscous.*list of 3 numbers"),
        ("gains", "Kp = 720.0", "Kp = [720.0, 720.0]", r"gains\.pidff\.Kp.*one per actuated"),
        ("control", 'period = { value = 1.0, unit = "ms"', 'period = { value = -1.0, unit = "ms"',
         r"control\.period.*must be > 0"),
        ("sensors", 'velocity_estimator = "lowpass-difference"', 'velocity_estimator = 3',
         r"sensors\.velocity_estimator.*estimator name"),
        ("workspace", 'x = { value = [-0.10, 0.10]', 'x = { value = [0.10, -0.10]',
         r"workspace\.x.*increasing"),
        ("extra", "[replay]", "[replays]\n[replay]", r"'replays'.*unknown section"),
    ],
)
def test_bad_setup_values_name_file_key_and_range(tmp_path, monkeypatch, section, old, new,
                                                  message):
    copy_robot("delta", "bad", tmp_path)
    setup = tmp_path / "bad.setup.toml"
    text = setup.read_text()
    assert old in text
    setup.write_text(text.replace(old, new, 1))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    with pytest.raises(ParameterError, match=message) as err:
        pkm_pin.load_robot("bad")
    assert "bad.setup.toml" in str(err.value)


def test_gains_of_the_wrong_law_are_refused(tmp_path, monkeypatch):
    copy_robot("delta", "badgains", tmp_path)
    setup = tmp_path / "badgains.setup.toml"
    setup.write_text(setup.read_text().replace("Ki = 3600.0", "Lambda = 3600.0"))
    monkeypatch.setenv(ROBOT_PATH_ENV, str(tmp_path))
    rob = pkm_pin.load_robot("badgains")
    with pytest.raises(ParameterError, match=r"gains\.pidff.*badgains\.setup\.toml.*exactly "
                       r"\['Kp', 'Kd', 'Ki'\]"):
        controller_for(rob, "pidff")
