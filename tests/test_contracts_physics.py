"""Contracts of the plant's physics that the newer features rely on, each against hand statics or
a documented formula (issue 26): the rod forces' sign convention, the SPIDER4's internal forces
and eq. 52, the compliant arm as ``load_robot`` wires it, the workspace analysis's grid.

Expected values are computed here from the robot files and free-body diagrams, not read back
from the code under test."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

import pkm_pin
from pkm_pin.control.redundancy import redundancy_projection
from pkm_pin.description import naming as nm
from pkm_pin.studies.workspace import analyse_workspace

REPO = Path(__file__).resolve().parent.parent
TOOL_ROBOTS = REPO / "tools" / "robots"


def _toml(path: Path) -> dict:
    with open(path, "rb") as f:
        return tomllib.load(f)


def _value(table: dict, unit: str) -> float:
    """A robot file's { value, unit } converted here from the few units these tests read."""
    scale = {"m": 1.0, "mm": 1e-3, "kg": 1.0, "g": 1e-3, "GPa": 1e9, "Pa": 1.0, "kg/m^3": 1.0,
             "1": 1.0}[table["unit"]]
    assert table["unit"] == unit, (table, unit)
    return table["value"] * scale


def _rod_geometry(robot, q_tree):
    """Per rod (closure order: leg-major, rod 0 then 1): the unit vector from its plate end to
    its elbow, the plate end and the elbow [m], from the tree's frames."""
    m, d = robot.mechanism.model, robot.mechanism.data
    pin.framesForwardKinematics(m, d, q_tree)
    u, ends, elbows = [], [], []
    for i in range(robot.n):
        for j in range(2):
            end = d.oMf[m.getFrameId(nm.rod_end(i, j))].translation.copy()
            elbow = d.oMi[m.getJointId(nm.rod_joint(i, j, 1))].translation.copy()
            u.append((elbow - end) / np.linalg.norm(elbow - end))
            ends.append(end)
            elbows.append(elbow)
    return np.array(u), np.array(ends), np.array(elbows)


def _static(robot, X):
    """The tree at rest with the plate at X [m] and the torque that holds it (minimum norm)."""
    q = robot.ik(X)
    tau = robot.plant.inverse_dynamics(q, np.zeros(robot.n), np.zeros(robot.n))
    return robot.assemble(X), np.zeros(robot.plant.model.nv), tau


def _expected_rod_pull(robot, u, payload):
    """Hand statics of a plate hung on uniform rods with ball ends (mass m each, at rest).

    Rod i, ends A (elbow) and B (plate): moments about A give F_B + m g/2 parallel to the rod,
    so the plate receives f_i u_i + (m/2)(g - (g.u_i) u_i) from it, f_i its axial force
    (tension > 0, u_i towards the elbow). The plate's balance, M g + sum of those = 0, gives

        sum_i f_i u_i = -M g - (m/2) sum_i (g - (g.u_i) u_i),   M = plate + payload.
    """
    g = np.asarray(robot.params.gravity, dtype=float)
    M = robot.params.plate_mass + payload
    m = robot.params.rod_mass
    transverse = sum(g - (g @ ui) * ui for ui in u)
    return -M * g - 0.5 * m * transverse


# -- 1. the rod forces' sign convention ----------------------------------------------------------

def test_delta_rods_at_rest_carry_the_plate_and_payload_in_tension():
    """At rest under gravity, the rods' axial forces along their axes add up to the plate's and
    payload's weight plus the rods' own transverse share (hand statics above), and every rod of
    the hanging Delta pulls (tension > 0, as documented). A flipped sign gives -4.5 N for +4.5 N.
    Tolerance 1e-9 N: the constrained solve's proximal regularisation (mu = 1e-8) on ~1 N."""
    payload = 0.21
    robot = pkm_pin.load_robot("delta", payload=payload)
    # Check the rod mass the hand statics use: the file's forearm mass is both rods'.
    forearm = _toml(REPO / "urdf" / "delta.toml")["forearm"]["mass"]
    assert robot.params.rod_mass == pytest.approx(_value(forearm, "kg") / 2, rel=1e-12)
    for X in ([0.0, 0.0, -0.45], [0.06, -0.04, -0.42]):
        qt, vt, tau = _static(robot, np.array(X))
        f = robot.rod_forces(qt, vt, tau)
        u, _, _ = _rod_geometry(robot, qt)
        np.testing.assert_allclose(f @ u, _expected_rod_pull(robot, u, payload), atol=1e-9)
        assert np.all(f > 0), f
        # The vertical part alone, as the issue states it: at least the plate's weight.
        assert f @ u[:, 2] > (robot.params.plate_mass + payload) * 9.81


def test_spider4_rods_at_rest_carry_the_nacelle_upper_legs_pull_lower_legs_push():
    """The horizontal SPIDER4 (gravity along -y, rods along ~z): the same plate balance holds in
    all three axes. Its rods are not all in tension (the brief's "each in tension" is the
    Delta's; here gravity is across the rods): by the balance along z (no gravity there, every
    u_z > 0) the legs' axial forces cannot all have one sign, and by the x-mirror symmetry of
    the legs and of the minimum-norm torque the two upper legs (elbows above the plate) pull and
    the two lower ones push. 1e-9 relative: the proximal regularisation on ~300 N."""
    robot = pkm_pin.load_robot("spider4")
    X = 0.5 * (robot.setup.workspace_low + robot.setup.workspace_high)
    qt, vt, tau = _static(robot, X)
    f = robot.rod_forces(qt, vt, tau)
    u, _, elbows = _rod_geometry(robot, qt)
    expect = _expected_rod_pull(robot, u, 0.0)
    np.testing.assert_allclose(f @ u, expect, atol=1e-9 * np.abs(f).max())
    assert f @ u[:, 1] > robot.params.plate_mass * 9.81  # holds the nacelle up, not down
    legs = f.reshape(robot.n, 2).sum(axis=1)
    upper = elbows.reshape(robot.n, 2, 3)[:, 0, 1] > X[1]
    assert upper.sum() == 2
    assert np.all(legs[upper] > 0) and np.all(legs[~upper] < 0), legs


# -- 2. SPIDER4 internal forces and eq. 52 --------------------------------------------------------

def test_spider4_prestress_rod_forces_are_self_equilibrated_and_balance_the_motors():
    """An internal torque c N (N: the null space of Aᵀ) moves nothing: the rod forces it adds
    put no net force on the plate (sum Δf_i u_i = 0), no net moment about its centre, and on
    each arm at rest they balance the motor's share: Δτ_i = sum over its rods of
    ((elbow - motor axis point) x Δf u)·axis (the rod pulls its elbow towards the plate with
    -Δf u; the U-joint's first axis is the motor's, so it carries no moment about it).
    1e-6 relative to the prestress rods' ~300 N: the proximal regularisation."""
    robot = pkm_pin.load_robot("spider4")
    X = 0.5 * (robot.setup.workspace_low + robot.setup.workspace_high) + [0.03, -0.02, 0.01]
    qt, vt, tau = _static(robot, X)
    N = robot.plant.internal_force_basis(robot.ik(X))
    c = 500.0
    df = robot.rod_forces(qt, vt, tau + c * N[:, 0]) - robot.rod_forces(qt, vt, tau)
    u, ends, elbows = _rod_geometry(robot, qt)
    scale = np.abs(df).max()
    assert scale > 50.0  # 500 N m of prestress loads the rods
    np.testing.assert_allclose(df @ u, 0.0, atol=1e-6 * scale)
    moment = sum(np.cross(e - X, dfi * ui) for e, dfi, ui in zip(ends, df, u, strict=True))
    np.testing.assert_allclose(moment, 0.0, atol=1e-6 * scale)
    m, d = robot.mechanism.model, robot.mechanism.data
    for i in range(robot.n):
        o = d.oMi[m.getJointId(nm.motor_joint(i))]
        axis = o.rotation[:, 1]  # the motor joints are revolutes about their local y
        assert m.joints[m.getJointId(nm.motor_joint(i))].shortname() == "JointModelRY"
        share = sum(np.cross(elbows[2 * i + j] - o.translation, df[2 * i + j] * u[2 * i + j])
                    @ axis for j in range(2))
        assert share == pytest.approx(c * N[i, 0], abs=1e-6 * scale)


def test_eq52_projection_of_a_hand_built_redundant_jacobian():
    """Eq. 52 on J_m = [e_x; e_y; e_z; (1, 1, 1)] (4 actuators, 3 DOF): Aᵀ x = 0 means
    x0 = x1 = x2 = -x3, so the internal direction is n = (1, 1, 1, -1)/2 and R = I - n nᵀ. For
    Γ = (1, 2, 3, 4): n·Γ = 1, R Γ = (0.5, 1.5, 2.5, 4.5). Round-off only (1e-12)."""
    Jm = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [1.0, 1.0, 1.0]])
    R = redundancy_projection(Jm)
    n = np.array([1.0, 1.0, 1.0, -1.0]) / 2.0
    np.testing.assert_allclose(R, np.eye(4) - np.outer(n, n), atol=1e-12)
    np.testing.assert_allclose(R @ [1.0, 2.0, 3.0, 4.0], [0.5, 1.5, 2.5, 4.5], atol=1e-12)
    # The projected torque does the same virtual work on every platform velocity: Jmᵀ R = Jmᵀ.
    np.testing.assert_allclose(Jm.T @ R, Jm.T, atol=1e-12)


# -- 3. the compliant arm as load_robot wires it ------------------------------------------------

def _beam_beta(r: float) -> float:
    """First root of the clamped beam with a tip mass ratio r = M/(mu L) (Blevins, table 8-2,
    case 'clamped-free with tip mass'): 1 + cos b cosh b + r b (cos b sinh b - sin b cosh b)."""
    def f(b):
        return (1 + math.cos(b) * math.cosh(b)
                + r * b * (math.cos(b) * math.sinh(b) - math.sin(b) * math.cosh(b)))
    return scipy.optimize.brentq(f, 0.1, 1.8752, xtol=1e-15)


def test_loaded_compliant_arm_carries_the_documented_stiffness_damping_and_tip_mass(monkeypatch):
    """`load_robot("delta_flex")` (tools/robots): every hinge carries k_N = (EI/h)(4N²-1)/(4N²)
    and c = η k_N / ω₁ (models/beam.py's docstring), ω₁ the clamped beam's first frequency with
    the tip mass M = m_forearm/2 + m_plate/n_legs (robot.arm_tip_mass's docstring), all
    computed here from the robot file's numbers. A damping computed without the tip mass is
    3.2x smaller (ω₁ 3.2x higher bare); with the whole forearm on the tip, 12 % larger.
    1e-9 relative: the root finders'."""
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(TOOL_ROBOTS))
    data = _toml(TOOL_ROBOTS / "delta_flex.toml")
    c = data["arm_compliance"]
    n_seg = c["segments"]["value"]
    D, t = _value(c["outer_diameter"], "mm"), _value(c["wall"], "mm")
    E, eta = _value(c["youngs_modulus"], "GPa"), _value(c["loss_factor"], "1")
    L, m_arm = _value(data["rear_arm"]["length"], "m"), _value(data["rear_arm"]["mass"], "kg")
    tip = _value(data["forearm"]["mass"], "kg") / 2 + \
        _value(data["plate"]["mass"], "kg") / data["base"]["n_legs"]["value"]
    EI = E * math.pi * (D**4 - (D - 2 * t) ** 4) / 64.0
    k = EI / (L / n_seg) * (4 * n_seg**2 - 1) / (4 * n_seg**2)
    mu = m_arm / L
    omega = _beam_beta(tip / (mu * L)) ** 2 * math.sqrt(EI / (mu * L**4))
    robot = pkm_pin.load_robot("delta_flex", payload=0.21)  # the payload is not the arm's
    sp = robot.plant.springs
    assert len(sp.idx_v) == 3 * n_seg
    np.testing.assert_allclose(sp.stiffness, k, rtol=1e-12)
    np.testing.assert_allclose(sp.damping, eta * k / omega, rtol=1e-9)
    # The joints are the hinges of the naming contract, leg by leg from the motor out.
    m = robot.mechanism.model
    assert [m.names[j] for j in range(1, m.njoints) if m.joints[j].idx_v in set(sp.idx_v)] == \
        [nm.flex_joint(i, s) for i in range(3) for s in range(1, n_seg + 1)]


# -- 4. the workspace analysis's grid -------------------------------------------------------------

def test_workspace_default_grid_is_twice_the_setup_box_about_its_centre(delta):
    """Documented: the default grid spans the setup's workspace box doubled about its centre,
    c ± (high - low), from the setup file's numbers: x, y in [-0.2, 0.2] m, z in [-0.55, -0.35]
    m for the Delta's [-0.1, 0.1]² x [-0.5, -0.4]. counts are points per axis (linspace)."""
    ws = _toml(REPO / "urdf" / "delta.setup.toml")["workspace"]
    lo = np.array([ws[a]["value"][0] for a in "xyz"])
    hi = np.array([ws[a]["value"][1] for a in "xyz"])
    centre, size = (lo + hi) / 2, hi - lo
    rep = analyse_workspace(delta, counts=(3, 4, 2))
    for a in range(3):
        assert len(rep.axes[a]) == (3, 4, 2)[a]
        np.testing.assert_allclose([rep.axes[a][0], rep.axes[a][-1]],
                                   [centre[a] - size[a], centre[a] + size[a]], atol=1e-15)
    np.testing.assert_allclose(rep.axes[2], [-0.55, -0.35], atol=1e-15)
    np.testing.assert_allclose(rep.axes[0], [-0.2, 0.0, 0.2], atol=1e-15)


def test_workspace_box_and_path_offsets_on_a_hand_case(delta):
    """A 3 x 3 x 2 grid of the setup box itself (all reachable, cond(A) <= 2.5 measured): the
    box is the whole grid; a path from (-0.05, 0, -0.45) to (0.02, 0.03, -0.45) fits, and the
    shifts that keep it in are box_low - path_low .. box_high - path_high, worked out here:
    x in [-0.05, 0.08], y in [-0.1, 0.07], z in [-0.05, 0.05]. An unreachable point (5 m down)
    makes its grid point unreachable with cond = inf."""
    s = delta.setup
    path = np.array([[-0.05, 0.0, -0.45], [0.02, 0.03, -0.45]])
    rep = analyse_workspace(delta, s.workspace_low, s.workspace_high, counts=(3, 3, 2),
                            path_points=path)
    assert rep.reachable.all() and np.all(rep.cond <= 2.5)
    np.testing.assert_allclose(rep.box_low, [-0.1, -0.1, -0.5], atol=1e-15)
    np.testing.assert_allclose(rep.box_high, [0.1, 0.1, -0.4], atol=1e-15)
    assert rep.path_fits
    np.testing.assert_allclose(rep.offsets["shift_low_m"], [-0.05, -0.1, -0.05], atol=1e-15)
    np.testing.assert_allclose(rep.offsets["shift_high_m"], [0.08, 0.07, 0.05], atol=1e-15)
    far = analyse_workspace(delta, [-0.1, -0.1, -5.0], [0.1, 0.1, -0.45], counts=(2, 2, 2))
    assert not far.reachable[:, :, 0].any() and np.all(np.isinf(far.cond[:, :, 0]))
    assert far.reachable[:, :, 1].all()
