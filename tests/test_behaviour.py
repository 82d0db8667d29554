"""Behaviour tests: each one pins a property of the core against physics or an equation written
out here, independently of the code under test, so that a realistic one-line bug in the core fails
a test with a name that says what broke (see docs/mutation.md for the audit behind them)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import CTSTSMC, FFSTSMC, PIDFF, JointReference, controller_for
from pkm_pin.description import naming as nm
from pkm_pin.exceptions import ParameterError
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_program
from pkm_pin.reference.motion import G0
from pkm_pin.reference.trajectory import pick_and_place
from pkm_pin.robot import setup_friction
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.sim.runs import ARRAYS
from pkm_pin.studies.scenarios import run_case

#: The paper's Table VI gains of the Delta (its setup file must carry them unchanged).
PIDFF_TABLE_VI = {"Kp": 720.0, "Kd": 2.0, "Ki": 3600.0}
FFSTSMC_TABLE_VI = {"Lambda": 360.0, "K1": 0.25, "K2": 1.5, "K3": 2.0}
#: CT-ST-SMC's (assumed) gains in acceleration units, from the Delta's setup file.
CTSTSMC_SETUP = {"Lambda": 360.0, "K1": 41.666666666666664, "K2": 250.0, "K3": 333.3333333333333}


# -- the plant against hand-worked physics -------------------------------------------------------

def _free_swing_drift(**plant_options):
    """Largest closure drift [m] of a 0.5 s free swing with the projection switched off
    (threshold 1 m: never reached), so that only the Baumgarte terms hold the loops."""
    robot = pkm_pin.load_robot("delta", projection_threshold=1.0, residual_bound=1e-2,
                               max_step=0.5e-3, **plant_options)
    plant = robot.plant
    plant.reset_actuated(robot.ik(np.array([0.05, 0.02, -0.42])), np.array([2.0, -1.0, 0.5]))
    drift = []
    for _ in range(500):
        rep = plant.step(np.zeros(3), 1e-3)
        assert not rep.projected
        drift.append(rep.drift)
    assert np.ptp(plant.q_act) > 0.1  # the arms really swung
    return max(drift)


def test_baumgarte_alone_holds_the_loops_closed_without_projection():
    """The plant's default Baumgarte gains keep a free swing on the constraint manifold; without
    them the drift grows, with their sign flipped it diverges."""
    # Measured 5.3e-8 m at h = 0.5 ms with the default (400, 40) gains. Regression bound 1.5x
    # the measured value: 8e-8 m, inside the project's 1e-6 m requirement.
    default = _free_swing_drift()
    assert default < 8e-8
    # Zero gains: 7.6e-7 m measured (14x); the sign flipped diverges (> 1e-2 m at 0.47 s). The
    # contrast (> 5x) shows the default gains are what holds the loops.
    assert _free_swing_drift(baumgarte=(0.0, 0.0)) > 5 * default


def test_rod_kinetic_energy_is_that_of_a_uniform_thin_rod(delta_params):
    """One rod swinging about its elbow (every other joint at rest), on the tree generated from
    the parameters: T = 1/2 m |v_c|^2 + 1/2 (m l^2 / 12) |w_perp|^2, written out by hand."""
    robot = pkm_pin.load_robot(params=delta_params)  # URDF generated in memory from the params
    model = robot.mechanism.model
    q = robot.assemble(np.array([0.02, -0.03, -0.45]))
    m, l_rod = delta_params.forearm_mass / 2, delta_params.forearm_length
    j1, j2 = (model.joints[model.getJointId(nm.rod_joint(1, 0, k))] for k in (1, 2))
    w1, w2 = 1.7, -2.3  # [rad/s] about the cross axis (y) and the rod's own x axis
    v = np.zeros(model.nv)
    v[j1.idx_v], v[j2.idx_v] = w1, w2
    th2 = q[j2.idx_q]
    w = np.array([w2, w1 * np.cos(th2), -w1 * np.sin(th2)])  # rod frame: R_x(th2)^T (w1 e_y) + w2 e_x
    c = np.array([0.0, 0.0, -l_rod / 2])  # COM below the elbow (rod along -z of its frame)
    T_hand = 0.5 * m * np.sum(np.cross(w, c) ** 2) + 0.5 * (m * l_rod**2 / 12) * (w[0]**2 + w[1]**2)
    T_model = robot.mechanism.energy(q, v)[0]
    assert T_model == pytest.approx(T_hand, rel=1e-12)  # identity: round-off only
    # And the rod's inertia about its COM, read back from the model: diag(m l^2/12, m l^2/12, 0).
    inertia = model.inertias[model.getJointId(nm.rod_joint(1, 0, 2))]
    assert inertia.mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(inertia.lever, c, atol=1e-15)
    np.testing.assert_allclose(inertia.inertia, np.diag([m * l_rod**2 / 12] * 2 + [0.0]),
                               atol=1e-15)


def test_inverse_dynamics_friction_is_viscous_plus_smoothed_coulomb(delta):
    """ID with the setup's friction minus ID without it is exactly what the actuators must add:
    viscous q̇ + coulomb tanh(q̇ / 0.05 rad/s) (the setup file's values)."""
    fr = setup_friction(delta.setup)
    assert fr.smoothing == 0.05  # delta.setup.toml [friction] smoothing
    rough = pkm_pin.load_robot("delta", friction=fr)
    q = delta.ik(np.array([0.02, -0.01, -0.46]))
    qd = np.array([0.03, -0.02, 0.08])  # [rad/s] ~ the smoothing scale: tanh is not saturated
    qdd = np.array([5.0, -3.0, 1.0])
    diff = rough.plant.inverse_dynamics(q, qd, qdd) - delta.plant.inverse_dynamics(q, qd, qdd)
    hand = np.array([0.01, 0.01, 0.01]) * qd + np.array([0.05, 0.05, 0.05]) * np.tanh(qd / 0.05)
    np.testing.assert_allclose(diff, hand, atol=1e-12)  # identity: RNEA round-off only


# -- units and metrics ----------------------------------------------------------------------------

def test_g20_feed_is_inches_per_minute():
    blocks = parse_program("G20 G90 G0 X0 Y0 Z0\nG1 X1 F10\n", "inch.ngc")
    feed = 10 * 25.4e-3 / 60  # 10 in/min = 4.2333 mm/s
    assert blocks[-1].feed == pytest.approx(feed, rel=1e-12)
    assert blocks[-1].segment.length == pytest.approx(25.4e-3, rel=1e-12)
    # The planner cruises at that feed (limits far above it): peak speed = feed (sampling: 1e-3).
    plan = plan_program(blocks[-1:], MachineLimits(speed=1.0, accel=2 * G0, jerk=2000.0))
    tr = plan.discretize(1e-4)
    assert tr.peak_speed == pytest.approx(feed, rel=1e-3)


@pytest.fixture(scope="module")
def base_run():
    return run_case("delta", "pidff", 2.5, 1.5, 0.0, 1)


def test_metrics_on_a_hand_built_run(base_run):
    """RMSE is over N samples (not N - 1), E_Γ is Σ|Γ| over samples and joints."""
    n = 4
    run = dataclasses.replace(base_run, **{a: np.array(getattr(base_run, a)[:n]) for a in ARRAYS})
    X_meas = np.zeros((n, 3))
    ex = np.array([[3e-3, 0, 0], [0, 4e-3, 0], [0, 0, 0], [0, 0, 0]])  # |e| = 3, 4, 0, 0 mm
    q_meas = np.zeros((n, 3))
    ej = np.deg2rad([[1.0, 0, 0], [0, 0, 1.0], [0, 0, 0], [0, 0, 0]])
    tau = np.array([[1.0, -2.0, 0.5], [0.0, 0.0, 0.0], [-3.0, 0.0, 0.0], [0.0, 0.25, 0.0]])
    run = dataclasses.replace(run, X_meas=X_meas, X_d=X_meas + ex, q_meas=q_meas,
                              q_d=q_meas + ej, tau=tau)
    m = run.metrics()
    assert m.rmse_T_mm == pytest.approx(np.sqrt((9 + 16) / 4), rel=1e-12)  # 2.5 mm, not 2.89
    assert m.max_T_mm == pytest.approx(4.0, rel=1e-12)
    assert m.rmse_J_deg == pytest.approx(np.sqrt(2 / 4), rel=1e-12)
    assert m.E_tau == pytest.approx(1 + 2 + 0.5 + 3 + 0.25, rel=1e-12)
    assert m.tau_max == 3.0


# -- the simplified model ------------------------------------------------------------------------

def test_simplified_model_default_split_is_half(delta_params, delta):
    """Assumption 2 of the paper: half of each forearm at the elbow, half on the plate."""
    sm = SimplifiedModel(delta_params, delta.kin)
    assert sm.split == 0.5
    p = delta_params
    assert sm.m_tp == pytest.approx(p.plate_mass + 3 * 0.5 * p.forearm_mass, rel=1e-15)
    assert sm.I_arm == pytest.approx(p.actuator_inertia + p.arm_inertia_axis
                                     + 0.5 * p.forearm_mass * p.arm_length**2, rel=1e-15)


# -- the control laws against their equations ----------------------------------------------------

@pytest.fixture(scope="module")
def law_setup():
    robot = pkm_pin.load_robot("delta")
    tr = pick_and_place(5.0, 1.5, robot.setup).discretize(1e-3, robot)
    ks = slice(100, 110)  # mid-move: q̇_d != 0 so that the Coriolis terms matter
    ref = JointReference(tr.q[ks], tr.qd[ks], tr.qdd[ks])
    rng = np.random.default_rng(20261213)
    # Non-zero errors: e ~ 0.3 mrad, ė ~ 0.03 rad/s, so |s| = |ė + Λe| ~ 0.1, far from 1 (at
    # |s| = 1, |s| and |s|^½ coincide).
    e = rng.normal(scale=3e-4, size=(10, 3))
    ed = rng.normal(scale=0.03, size=(10, 3))
    return robot, ref, e, ed


def _run_law(ctl, ref, e, ed):
    ctl.reset(ref, 1e-3)
    return np.array([ctl.torque(k, ref.q[k] - e[k], ref.qd[k] - ed[k]) for k in range(len(e))])


def test_pidff_law_at_nonzero_error(law_setup):
    robot, ref, e, ed = law_setup
    ctl = controller_for(robot, "pidff")
    assert isinstance(ctl, PIDFF)
    tau = _run_law(ctl, ref, e, ed)
    sm, g, dt = robot.simplified, PIDFF_TABLE_VI, 1e-3
    integral = np.zeros(3)
    for k in range(len(e)):
        qd_, vd, ad = ref.q[k], ref.qd[k], ref.qdd[k]
        integral = integral + e[k] * dt  # forward Euler, updated before use
        hand = (sm.M(qd_) @ ad + sm.C(qd_, vd) @ vd + sm.G(qd_)
                + g["Kp"] * e[k] + g["Kd"] * ed[k] + g["Ki"] * integral)
        np.testing.assert_allclose(tau[k], hand, atol=1e-10)  # same equation: round-off only
    # The test is sensitive: the integral term is not negligible at the last sample.
    assert np.abs(g["Ki"] * integral).max() > 1e-3


def test_pid_without_feedforward_is_the_feedback_alone(law_setup):
    robot, ref, e, ed = law_setup
    ctl = PIDFF(robot.simplified, controller_for(robot, "pidff").gains, feedforward=False)
    assert ctl.name == "pid"
    tau = _run_law(ctl, ref, e, ed)
    np.testing.assert_array_equal(ctl.ff, np.zeros_like(ref.q))
    g = PIDFF_TABLE_VI
    integral = np.cumsum(e, axis=0) * 1e-3
    np.testing.assert_allclose(tau, g["Kp"] * e + g["Kd"] * ed + g["Ki"] * integral, atol=1e-12)


def test_ff_st_smc_law_eq20_at_nonzero_error(law_setup):
    robot, ref, e, ed = law_setup
    ctl = controller_for(robot, "ff-st-smc")
    assert isinstance(ctl, FFSTSMC)
    tau = _run_law(ctl, ref, e, ed)
    sm, g, dt = robot.simplified, FFSTSMC_TABLE_VI, 1e-3
    w = np.zeros(3)
    for k in range(len(e)):
        qd_, vd, ad = ref.q[k], ref.qd[k], ref.qdd[k]
        s = ed[k] + g["Lambda"] * e[k]
        hand = (sm.M(qd_) @ ad + sm.C(qd_, vd) @ vd + sm.G(qd_)
                + g["K1"] * s + g["K2"] * np.abs(s) ** 0.5 * np.sign(s) + w)
        w = w + dt * g["K3"] * np.sign(s)
        np.testing.assert_allclose(tau[k], hand, atol=1e-10)
        assert np.all(np.abs(s) < 0.8)  # |s|^½ and |s| really differ here


def test_ct_st_smc_law_eq19_at_nonzero_error(law_setup):
    robot, ref, e, ed = law_setup
    ctl = controller_for(robot, "ct-st-smc")
    assert isinstance(ctl, CTSTSMC)
    tau = _run_law(ctl, ref, e, ed)
    sm, g, dt = robot.simplified, CTSTSMC_SETUP, 1e-3
    w = np.zeros(3)
    for k in range(len(e)):
        q, qd = ref.q[k] - e[k], ref.qd[k] - ed[k]  # the measured state
        s = ed[k] + g["Lambda"] * e[k]
        u = g["K1"] * s + g["K2"] * np.abs(s) ** 0.5 * np.sign(s) + w
        w = w + dt * g["K3"] * np.sign(s)
        rdd = ref.qdd[k] + g["Lambda"] * ed[k]
        Cqd = sm.C(q, qd) @ qd
        hand = sm.M(q) @ (rdd + u) + Cqd + sm.G(q)
        # FK of the measured angles to MEASURED_FK_TOL inside the law: 1e-9 N m is round-off.
        np.testing.assert_allclose(tau[k], hand, atol=1e-9)
        assert np.abs(Cqd).max() > 1e-3  # the Coriolis term is far above the tolerance


# -- the closed loop ------------------------------------------------------------------------------

def test_saturation_clips_the_controller_output():
    """Every applied torque is the controller's output clipped at the limit, and never above."""
    robot = pkm_pin.load_robot("delta")
    tr = pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot)
    tr.t, tr.X, tr.q, tr.qd, tr.qdd = (a[:300] for a in (tr.t, tr.X, tr.q, tr.qd, tr.qdd))
    ctl = controller_for(robot, "pidff")
    raw = []
    law = ctl.torque
    ctl.torque = lambda k, q, qd: raw.append(law(k, q, qd)) or raw[-1]
    limit = 2.0  # [N m] below the ~3.2 N m peak this reference asks: saturation is active
    run = simulate(robot, ctl, tr, torque_limit=limit)
    raw = np.array(raw)
    assert run.complete and np.abs(raw).max() > limit
    np.testing.assert_array_equal(run.tau, np.clip(raw, -limit, limit))
    assert np.abs(run.tau).max() <= limit


def test_ff_st_smc_beats_pidff_at_2_5g():
    """The paper's qualitative claim at 2.5 G (its Table IV regime): FF-ST-SMC tracks better."""
    rmse = {c: run_case("delta", c, 2.5, 1.5, 0.0, 1).metrics().rmse_T_mm
            for c in ("pidff", "ff-st-smc")}
    # Measured per cycle: PIDFF 0.1318 mm, FF-ST-SMC 0.0687 mm (ratio 1.92). Regression bounds
    # 1.5x; the claim with the measured margin: at least 1.5x better (1.92 / 1.28).
    assert rmse["pidff"] < 1.5 * 0.1318 and rmse["ff-st-smc"] < 1.5 * 0.0687
    assert rmse["ff-st-smc"] < rmse["pidff"] / 1.5


def test_urdf_rod_inertias_match_generated(delta, delta_params):
    """The committed URDF and the one generated from the parameters agree on every rod body."""
    gen = pkm_pin.load_robot(params=delta_params).mechanism.model
    com = delta.mechanism.model
    for leg in range(3):
        for r in range(2):
            a = com.inertias[com.getJointId(nm.rod_joint(leg, r, 2))]
            b = gen.inertias[gen.getJointId(nm.rod_joint(leg, r, 2))]
            assert a.mass == b.mass
            np.testing.assert_array_equal(a.lever, b.lever)
            np.testing.assert_allclose(a.inertia, b.inertia, rtol=1e-12)  # URDF text: 12 digits


# -- eq. 11 and det Q~ (the super-twisting conditions), against the matrices written out ------

@pytest.mark.parametrize("k1, k2, eps", [(1.5, 2.0, 0.1), (0.1, 2.0, 0.1), (1.5, 0.01, 0.5),
                                         (3.0, 50.0, 0.2), (0.4, 0.3, 0.2), (2.0, 1.0, 0.0)])
def test_super_twisting_conditions_against_eq11_and_the_matrix(k1, k2, eps):
    from pkm_pin.control import check_super_twisting

    c = check_super_twisting(k1, k2, eps)
    # eq. 11 written out; k2's bound is infinite when k1 <= 2 eps (no k2 can do).
    k2_bound = np.inf if k1 <= 2 * eps else k1 * (5 * eps * k1 + 4 * eps**2) / (2 * (k1 - 2 * eps))
    Q = k1 / 2 * np.array([[2 * k2 + k1**2 - (4 * k2 / k1 + k1) * eps, -k1 + 2 * eps],
                           [-k1 + 2 * eps, 1.0]])
    assert (c.k1, c.k2, c.eps, c.k1_bound) == (k1, k2, eps, 2 * eps)
    assert c.k2_bound == pytest.approx(k2_bound, rel=1e-12)
    assert c.det_Q == pytest.approx(np.linalg.det(Q), rel=1e-9, abs=1e-12)  # LU round-off
    ok = k1 > 2 * eps and k2 > k2_bound and np.linalg.det(Q) > 0
    assert c.ok is bool(ok)
    fails = c.failures()
    assert (len(fails) == 0) == ok
    assert any(f.startswith("k1 =") for f in fails) == (not k1 > 2 * eps)
    assert any(f.startswith("k2 =") for f in fails) == (not k2 > k2_bound)
    assert any("det Q~" in f for f in fails) == (not np.linalg.det(Q) > 0)


@pytest.mark.parametrize("k1, k2, eps", [(0.0, 1.0, 0.1), (1.0, 0.0, 0.1), (1.0, 1.0, -0.1),
                                         (-1.0, 1.0, 0.0), (float("nan"), 1.0, 0.1)])
def test_super_twisting_conditions_refuse_bad_gains(k1, k2, eps):
    from pkm_pin.control import check_super_twisting

    with pytest.raises(ParameterError, match=r"super-twisting gains.*k1 > 0, k2 > 0, eps >= 0"):
        check_super_twisting(k1, k2, eps)


# -- the sensor model's and the gains' input checks ---------------------------------------------

@pytest.mark.parametrize(
    ("kwargs", "key"),
    [({"counts_per_rev": 0}, "counts_per_rev"), ({"counts_per_rev": 2.5}, "counts_per_rev"),
     ({"counts_per_rev": True}, "counts_per_rev"), ({"noise_std": -1e-3}, "noise_std"),
     ({"noise_std": float("nan")}, "noise_std"), ({"noise_std": "x"}, "noise_std"),
     ({"velocity_cutoff_hz": 0.0}, "velocity_cutoff_hz"),
     ({"velocity_cutoff_hz": float("inf")}, "velocity_cutoff_hz"),
     ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"seed": True}, "seed")],
)
def test_sensor_model_refuses_each_bad_setting(kwargs, key):
    from pkm_pin.control import SensorModel

    base = {"counts_per_rev": 1000, "velocity_cutoff_hz": 50.0}
    with pytest.raises(ParameterError, match=rf"parameter '{key}'"):
        SensorModel(**{**base, **kwargs})
    SensorModel(**base)  # the base is valid: the error is the setting's
    SensorModel(counts_per_rev=None, velocity_cutoff_hz=None)  # ideal encoder, no filter


def test_ideal_sensors_return_the_true_angle_and_the_raw_difference():
    from pkm_pin.control import SensorModel, Sensors

    s = Sensors(SensorModel(counts_per_rev=None, velocity_cutoff_hz=None), 1e-3)
    s.reset(np.zeros(3))
    q, qd = s.measure(np.array([1e-3, -2e-3, 0.5e-3]))
    np.testing.assert_array_equal(q, [1e-3, -2e-3, 0.5e-3])  # no quantisation, no noise
    np.testing.assert_allclose(qd, [1.0, -2.0, 0.5], rtol=1e-12)  # (q - q0) / dt, unfiltered
    # A 1000-count encoder rounds to 2 pi / 1000 steps; the filter's first step is alpha.
    f = Sensors(SensorModel(counts_per_rev=1000, velocity_cutoff_hz=50.0), 1e-3)
    f.reset(np.zeros(1))
    step = 2 * np.pi / 1000
    q, qd = f.measure(np.array([1.4 * step]))
    alpha = 1.0 - np.exp(-2.0 * np.pi * 50.0 * 1e-3)
    np.testing.assert_allclose(q, [step], rtol=1e-12)
    np.testing.assert_allclose(qd, [alpha * step / 1e-3], rtol=1e-12)


@pytest.mark.parametrize(
    ("value", "message"),
    [(-1.0, "finite and > 0"), (0.0, "finite and > 0"), (float("inf"), "finite and > 0"),
     ("abc", "a number or a list"), ([[1.0]], "scalar or a vector")],
)
def test_gains_refuse_bad_values_and_name_the_gain(value, message):
    from pkm_pin.control import PIDGains

    with pytest.raises(ParameterError, match=rf"PIDGains\.Kp.*{message}"):
        PIDGains(Kp=value, Kd=1.0, Ki=0.0)
    g = PIDGains(Kp=[1.0, 2.0, 3.0], Kd=0.0, Ki=0.0)  # zero allowed for Kd, Ki
    np.testing.assert_array_equal(g.for_joints(3)["Kp"], [1.0, 2.0, 3.0])
    np.testing.assert_array_equal(g.for_joints(3)["Kd"], [0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match=r"PIDGains\.Kd.*finite and >= 0"):
        PIDGains(Kp=1.0, Kd=-1.0, Ki=0.0)
