"""The compliant rear arm: its beam model, its segmented tree and its springs in the plant."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from helpers import al_arm, compliant_robot

from pkm_pin.description.params import ArmCompliance, parse_params
from pkm_pin.description.quantities import read_toml
from pkm_pin.description.urdfgen import generate_urdf
from pkm_pin.exceptions import ParameterError
from pkm_pin.models.beam import (
    beam_frequency,
    beam_tip_deflection,
    chain_frequency,
    chain_tip_deflection,
    hinge_positions,
    hinge_stiffness,
    segments_for,
)
from pkm_pin.robot import arm_springs, load_robot, robot_setup

AL = al_arm()
TABLE = {"segments": {"value": 3, "unit": "1", "source": "t"},
         "outer_diameter": {"value": 20.0, "unit": "mm", "source": "t"},
         "wall": {"value": 1.5, "unit": "mm", "source": "t"},
         "youngs_modulus": {"value": 69.0, "unit": "GPa", "source": "t"},
         "density": {"value": 2700.0, "unit": "kg/m^3", "source": "t"},
         "loss_factor": {"value": 0.002, "unit": "1", "source": "t"}}


def _params(**changes):
    data = read_toml(load_robot("delta").params.file)
    tab = {k: dict(v) for k, v in TABLE.items()}
    for k, v in changes.items():
        tab[k]["value"] = v
    data["arm_compliance"] = tab
    return parse_params(data, "arm.toml")


@pytest.mark.parametrize("key, value, allowed", [
    ("youngs_modulus", 0.0, "> 0"), ("youngs_modulus", -69.0, "> 0"),
    ("wall", 10.5, "half the outer diameter"), ("segments", 0, "integer >= 1"),
    ("segments", 2.5, "integer >= 1"), ("loss_factor", 1.5, "[0, 1)")])
def test_bad_compliance_names_key_value_and_what_is_allowed(key, value, allowed):
    with pytest.raises(ParameterError) as exc:
        _params(**{key: value})
    msg = str(exc.value)
    assert f"arm_compliance.{key}" in msg and "arm.toml" in msg and allowed in msg, msg


def test_tube_arm_refuses_a_wall_thicker_than_the_radius():
    with pytest.raises(ParameterError, match=r"arm_compliance\.wall.*half the outer diameter"):
        replace(AL, wall=0.011)
    with pytest.raises(ParameterError, match=r"segments.*integer >= 1"):
        hinge_stiffness(AL, 0)


def test_parsed_compliance_is_si():
    c = _params().compliance
    assert c == ArmCompliance(3, 0.02, 0.0015, 69e9, 2700.0, 0.002)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_chain_tip_deflection_is_the_beams(n):
    """Each hinge at a segment's middle with k = (EI/h)(4N² − 1)/(4N²): the chain's tip
    deflection under a tip load is P L³/(3 EI) exactly (round-off: 1e-12 relative)."""
    P = 3.7
    assert chain_tip_deflection(AL, n, P) == pytest.approx(P * AL.length**3 / (3 * AL.EI),
                                                           rel=1e-12)
    assert beam_tip_deflection(AL, P) == pytest.approx(P * 0.24**3 / (3 * 69e9 * AL.second_moment))
    np.testing.assert_allclose(np.diff(hinge_positions(AL, n)), 0.24 / n)


def test_beam_frequency_without_tip_mass_is_the_cantilevers():
    """f1 = 1.87510² / (2π) √(EI/(μ L⁴)), the clamped-free beam's first root."""
    mu = AL.mass / AL.length
    f = 1.8751041**2 / (2 * math.pi) * math.sqrt(AL.EI / (mu * AL.length**4))
    assert beam_frequency(AL, 0.0) == pytest.approx(f, rel=1e-6)
    # With a tip mass M ≫ μL, the massless-beam spring-mass limit √(3EI/L³ / (M + 0.2357 μL)).
    M = 50 * AL.mass
    f_lim = math.sqrt(3 * AL.EI / AL.length**3 / (M + 0.2357 * AL.mass)) / (2 * math.pi)
    assert beam_frequency(AL, M) == pytest.approx(f_lim, rel=1e-3)


def test_chain_frequency_converges_to_the_beam_and_the_count_is_chosen_by_it():
    fb = beam_frequency(AL, 0.0)
    errs = [abs(chain_frequency(AL, n, 0.0) - fb) / fb for n in range(1, 9)]
    assert all(a > b for a, b in itertools.pairwise(errs))  # monotone convergence
    assert errs[2] < 0.02 < errs[1]  # N = 3 is the first within 2 % (bare arm)
    assert segments_for(AL, 0.0) == 3 and segments_for(AL, 0.144) == 1


def _tree(params):
    model = pin.buildModelFromXML(generate_urdf(params))
    return model, model.createData()


def test_segmented_arm_has_the_rigid_arms_inertia():
    """Welded (fixed hinges), the segmented tree is the rigid tree: the same mass matrix and
    gravity torques at random configurations (1e-12: round-off of the sums over pieces)."""
    p = load_robot("delta").params
    rigid, rd = _tree(p)
    welded, wd = _tree(p.with_(compliance=ArmCompliance(3, 0.02, 0.0015, 69e9, 2700, 0.0,
                                                        welded=True)))
    assert rigid.nv == welded.nv
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(-1, 1, rigid.nq)
        np.testing.assert_allclose(pin.crba(welded, wd, q), pin.crba(rigid, rd, q), atol=1e-12)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(welded, wd, q),
                                   pin.computeGeneralizedGravity(rigid, rd, q), atol=1e-12)


def test_springs_are_the_beams_hinges_on_every_leg():
    robot = compliant_robot()
    sp = robot.plant.springs
    assert len(sp.idx_v) == 9  # 3 legs x 3 hinges
    np.testing.assert_allclose(sp.stiffness, hinge_stiffness(AL, 3))
    assert arm_springs(load_robot("delta").params, load_robot("delta").mechanism.model) is None


def test_static_equilibrium_balances_springs_and_gravity():
    robot = compliant_robot()
    qa = robot.ik([0.0, 0.0, -0.45])
    q = robot.plant.static_equilibrium(qa)
    W = robot.plant.flex_basis(q)
    # Newton's residual is the projected static force; 1e-9 N m is far below the 1e-2 N m that
    # a hinge of 4.2e3 N m/rad carries at its 1e-4 rad sag.
    assert np.max(np.abs(W.T @ robot.plant._static_force(q))) < 1e-9
    assert robot.mechanism.residual_norm(q) < 1e-12
    np.testing.assert_array_equal(q[robot.mechanism.idx_q_act], qa)
    theta = q[robot.plant.springs.idx_q]
    # The arms sag downward (q > 0 rotates an arm down), by ~1e-4 rad at the root hinge.
    assert np.all(theta > 0) and 5e-5 < np.max(theta) < 5e-4


def test_natural_frequencies_scale_with_the_square_root_of_the_stiffness():
    """The springs dominate gravity: E x 4 doubles every frequency (measured 2.000 to 1e-4)."""
    soft, stiff = compliant_robot(), compliant_robot(E=4 * 69e9)
    qa = soft.ik([0.0, 0.0, -0.45])
    f1, _ = soft.plant.stiffness_modes(soft.plant.static_equilibrium(qa))
    f4, _ = stiff.plant.stiffness_modes(stiff.plant.static_equilibrium(qa))
    np.testing.assert_allclose(f4 / f1, 2.0, rtol=1e-3)
    # Motors locked: two horizontal plate modes (equal by symmetry), then the vertical one.
    assert f1[0] == pytest.approx(f1[1], rel=1e-6) and f1[2] > f1[1]


def test_natural_frequencies_are_those_of_the_free_vibration_in_time():
    """stiffness_modes (a linearised eigenproblem) against the nonlinear constrained plant in
    time: undamped arms (loss factor 0), motors locked by a 1e6 kg m² rotor inertia, started at
    the static equilibrium with a 1e-4 velocity along one mode; the modal velocity φᵀMv
    oscillates at that mode's frequency. Measured from 12 periods' zero crossings: 70.6326 Hz
    (vertical) and 49.7338 Hz (horizontal) agree to 3.2e-5 and 7.8e-5; asserted to 1.2e-4 (1.5x the
    larger). Not the
    integrator's phase (the same at a 0.05 ms step), little of it the finite rotor inertia
    (2.9e-5 and 7.8e-5 at 1e8 kg m²); the rest is not attributed (measured in session 4)."""
    robot = compliant_robot(loss_factor=0.0, params={"actuator_inertia": 1e6})
    plant = robot.plant
    q0 = plant.static_equilibrium(robot.ik([0.0, 0.0, -0.45]))
    f, modes = plant.stiffness_modes(q0)
    M = plant.mech.mass_matrix(q0)
    dt = 1e-4
    for m in (2, 0):  # the vertical mode, then one of the two equal horizontal ones
        phi = modes[:, m] / np.sqrt(modes[:, m] @ M @ modes[:, m])
        plant.reset(q0, 1e-4 * phi)
        n = int(12 / f[m] / dt)
        c_ = np.empty(n)
        for k in range(n):
            plant.step(np.zeros(3), dt)
            c_[k] = phi @ M @ plant.v
        t = dt * np.arange(1, n + 1)
        s = np.flatnonzero(np.sign(c_[:-1]) != np.sign(c_[1:]))
        tz = t[s] - c_[s] * dt / (c_[s + 1] - c_[s])  # linear interpolation of each crossing
        assert len(tz) == 24  # 12 periods (the record ends at 11.75 periods past the last)
        f_time = (len(tz) - 1) / (2.0 * (tz[-1] - tz[0]))
        assert f_time == pytest.approx(f[m], rel=1.2e-4)


def test_compliant_plant_has_no_inverse_dynamics():
    robot = compliant_robot()
    with pytest.raises(ParameterError, match="compliant plant has no inverse dynamics"):
        robot.plant.inverse_dynamics(np.full(3, 0.5), np.zeros(3), np.zeros(3))


@pytest.mark.slow
def test_welded_and_very_stiff_arms_reproduce_the_rigid_plant():
    """The cross-check: the 2.5 G cycle's first 0.1 s with PIDFF on the rigid plant; its
    torques, replayed open loop, drive the welded segmented plant (to 1e-9 m: the same tree) and
    ever stiffer springs: the plate's deviation falls as 1/E (E x 100 -> x 400: 4x smaller,
    within 5 %: the hinges deflect quasi-statically, ∝ load/k) and is <= 1 um at E x 400
    (measured 0.17 um). Steps shrink as 1/√E with the hinges' highest mode (5 us, 2.5 us).
    Open loop, because closed loop the E x 100 run parts from the rigid one (measured: 58 um
    after 60 ms with ideal sensors); that its modes near the 1 kHz controller's 500 Hz Nyquist
    frequency cause it is a hypothesis."""
    from pkm_pin.control.registry import controller_for
    from pkm_pin.sim.closed_loop import simulate
    from pkm_pin.studies.scenarios import get_scenario, scenario_reference

    setup = robot_setup("delta")
    rigid = load_robot("delta")
    traj = scenario_reference(rigid, setup, get_scenario(setup, 1), cycles=1)
    n = 100
    traj = traj.head(n)
    ref = simulate(rigid, controller_for(rigid, "pidff"), traj)

    def replay(robot):
        plant = robot.plant
        plant.reset_actuated(traj.q[0], traj.qd[0])
        X = []
        for k in range(n):
            X.append(robot.plate_pose(plant.q).translation)
            if k < n - 1:
                plant.step(ref.tau[k], 1e-3)
        return np.max(np.linalg.norm(np.array(X) - ref.X, axis=1))

    p = rigid.params
    welded = load_robot(params=p.with_(compliance=ArmCompliance(3, 0.02, 0.0015, 69e9, 2700,
                                                                0.002, welded=True)),
                        setup=setup)
    assert replay(welded) < 1e-9
    dev = {f: replay(compliant_robot(E=f * 69e9, max_step=h)) for f, h in ((100, 5e-6),
                                                                            (400, 2.5e-6))}
    assert dev[100] / dev[400] == pytest.approx(4.0, rel=0.05)
    assert dev[400] <= 1e-6


TOOL_ROBOTS = __import__("pathlib").Path(__file__).resolve().parent.parent / "tools" / "robots"


@pytest.mark.parametrize("name", ["delta_flex", "delta_carbon_flex"])
def test_compliant_robot_files_match_their_generator_and_set_the_step(name, monkeypatch):
    """The Table X compliant variants (tools/robots, not shipped): URDF and closures are the
    generator's; the setup's [plant] max_step reaches the plant."""
    from pkm_pin.description.params import load_params
    from pkm_pin.description.urdfgen import generate_closures

    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(TOOL_ROBOTS))
    p = load_params(TOOL_ROBOTS / f"{name}.toml")
    assert (TOOL_ROBOTS / f"{name}.urdf").read_text() == generate_urdf(p)
    assert (TOOL_ROBOTS / f"{name}.closures.toml").read_text() == generate_closures(p) + "\n" \
        or (TOOL_ROBOTS / f"{name}.closures.toml").read_text() == generate_closures(p)
    assert robot_setup(name).plant_max_step == pytest.approx(5e-5)
    assert robot_setup("delta").plant_max_step is None
    assert p.compliance.segments == 3 and p.compliance.welded is False


def test_replay_magnifies_only_the_compliant_arms(tmp_path):
    """`pkm-pin replay --magnify N`: the hinge angles are scaled in the drawing of the arm
    segments only; a rigid run has no hinge, so its scene is the same at any factor; the page's
    title says the factor."""
    pytest.importorskip("meshcat")
    from pkm_pin.control.registry import controller_for
    from pkm_pin.sim.closed_loop import simulate
    from pkm_pin.studies.scenarios import get_scenario, scenario_reference
    from pkm_pin.ui.viz import build_scene, export_html, flex_configuration

    robot = compliant_robot(max_step=5e-5)
    q = robot.plant.static_equilibrium(robot.ik([0.0, 0.0, -0.45]))
    qm = flex_configuration(robot.mechanism.model, q, 10.0)
    sp = robot.plant.springs
    np.testing.assert_allclose(qm[sp.idx_q], 10.0 * q[sp.idx_q])
    others = np.setdiff1d(np.arange(len(q)), sp.idx_q)
    np.testing.assert_array_equal(qm[others], q[others])

    setup = robot_setup("delta")
    traj = scenario_reference(robot, setup, get_scenario(setup, 3), cycles=1)
    n = 20
    traj = traj.head(n)
    flex = simulate(robot, controller_for(robot, "pidff"), traj)
    rigid = simulate(load_robot("delta"), controller_for(load_robot("delta"), "pidff"), traj)
    assert build_scene(rigid, magnify=50).commands() == build_scene(rigid).commands()
    assert build_scene(flex, magnify=50).commands() != build_scene(flex).commands()
    page = export_html(flex, tmp_path / "f.html", magnify=50).read_text()
    assert "arm deflection magnified x50" in page
