"""Controllers, sensors, the closed loop, run files and the scenarios (short runs)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import (
    CONTROLLERS,
    FFSTSMC,
    PIDFF,
    JointReference,
    PIDGains,
    STSMCGains,
    check_super_twisting,
    controller_for,
    make_controller,
    setup_gains,
)
from pkm_pin.control.sensors import SensorModel, Sensors
from pkm_pin.exceptions import ParameterError, UnknownNameError
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.trajectory import pick_and_place
from pkm_pin.robot import setup_friction
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.sim.runs import FORMAT_VERSION, Run, RunFileError
from pkm_pin.studies.reproduce import reproduce
from pkm_pin.studies.scenarios import results_table, run_case
from pkm_pin.ui.cli import main


@pytest.fixture(scope="module")
def short_run():
    """FF-ST-SMC, one 20 G cycle with the unknown 210 g payload: a realistic short run."""
    return run_case("delta", "ff-st-smc", 10.0, 1.9, 0.21, 1)


def test_gains_are_validated():
    with pytest.raises(ParameterError, match=r"PIDGains\.Kp.*> 0"):
        PIDGains(Kp=-1.0, Kd=1.0, Ki=0.0)
    with pytest.raises(ParameterError, match=r"STSMCGains\.K2.*finite"):
        STSMCGains(Lambda=1.0, K1=0.0, K2=np.nan, K3=1.0)
    with pytest.raises(ParameterError, match=r"needs 1 or 3 values"):
        PIDGains(Kp=[1.0, 2.0], Kd=1.0, Ki=0.0).for_joints(3)
    with pytest.raises(UnknownNameError, match=r"unknown controller 'lqr'; known: .*'pidff'"):
        make_controller("lqr", None, PIDGains(Kp=1.0, Kd=1.0, Ki=0.0))
    # A near miss is named: the nearest registered controller.
    with pytest.raises(UnknownNameError, match=r"did you mean 'ff-st-smc'"):
        CONTROLLERS.get("ff_st_smc")
    with pytest.raises(ParameterError, match=r"pidff gains.*STSMCGains.*needs a PIDGains"):
        make_controller("pidff", None, STSMCGains(Lambda=1.0, K1=0.0, K2=1.0, K3=1.0))
    g = PIDGains(Kp=720.0, Kd=2.0, Ki=3600.0)
    with pytest.raises(AttributeError):
        g.Kp = 1.0  # immutable


def test_super_twisting_conditions():
    ok = check_super_twisting(1.5, 2.0, eps=0.1)
    assert ok.ok and not ok.failures()
    bad = check_super_twisting(0.1, 2.0, eps=0.1)
    assert not bad.ok and any("2 eps" in f for f in bad.failures())
    bad2 = check_super_twisting(1.5, 0.01, eps=0.5)
    assert any("k2 =" in f for f in bad2.failures())


def test_feedforward_is_precomputed_from_the_reference(delta):
    """The feedforward depends only on the reference: precomputed at reset, it equals eq. 51
    written out, M(q_d)q̈_d + C(q_d, q̇_d)q̇_d + G(q_d), at every sample; and at a non-zero
    error the PIDFF and FF-ST-SMC torques are that feedforward plus their feedback terms."""
    model = SimplifiedModel(delta.params, delta.kin)
    tr = pick_and_place(5.0, 1.5, delta.setup).discretize(1e-3, delta)
    ref = JointReference(tr.q[:50], tr.qd[:50], tr.qdd[:50])
    ctl = PIDFF(model, PIDGains(Kp=720.0, Kd=2.0, Ki=3600.0))
    ctl.reset(ref, 1e-3)
    hand = np.array([model.M(q) @ a + model.C(q, v) @ v + model.G(q)
                     for q, v, a in zip(ref.q, ref.qd, ref.qdd, strict=True)])
    np.testing.assert_allclose(ctl.ff, hand, atol=1e-10)  # same equation: round-off only
    k, e, ed = 30, np.array([2e-4, -1e-4, 3e-4]), np.array([0.02, 0.01, -0.03])
    tau = ctl.torque(k, tr.q[k] - e, tr.qd[k] - ed)  # first call: ∫e = e dt
    np.testing.assert_allclose(tau, hand[k] + 720.0 * e + 2.0 * ed + 3600.0 * e * 1e-3,
                               atol=1e-10)
    st = FFSTSMC(model, setup_gains(delta, "ff-st-smc"))
    st.reset(ref, 1e-3)
    s = ed + 360.0 * e  # Table VI: Lambda = 360 1/s, K1 = 0.25, K2 = 1.5 (w = 0 at the start)
    np.testing.assert_allclose(st.torque(k, tr.q[k] - e, tr.qd[k] - ed),
                               hand[k] + 0.25 * s + 1.5 * np.sqrt(np.abs(s)) * np.sign(s),
                               atol=1e-10)


def test_sensors_quantise_and_filter():
    sm = SensorModel(counts_per_rev=1000, velocity_cutoff_hz=50.0)
    s = Sensors(sm, 1e-3)
    s.reset(np.zeros(3))
    qds = []
    for k in range(1, 400):
        q, qd = s.measure(np.full(3, 2.0 * k * 1e-3))  # constant 2 rad/s
        qds.append(qd)
    assert np.all(np.abs(q / sm.resolution - np.round(q / sm.resolution)) < 1e-9)
    # The last 200 filtered velocities: one count (6.3 mrad) every ~3.1 samples makes the
    # backward difference a pulse train; the 50 Hz filter leaves a ripple around the true 2 rad/s.
    tail = np.array(qds[-200:])
    # Mean: the quantised position's end-to-end slope, within one count over the 0.2 s window
    # (6.3e-3 / 0.2 = 0.031 rad/s); measured 2.0033.
    assert np.abs(tail.mean(axis=0) - 2.0).max() <= sm.resolution / 0.2
    # Ripple amplitude (half peak-to-peak): measured 0.847 rad/s; two-sided 1.5x regression
    # bounds (unfiltered it would be pi rad/s, a filter 10x slower ~0.1).
    ripple = np.ptp(tail, axis=0) / 2
    assert np.all((0.847 / 1.5 < ripple) & (ripple < 0.847 * 1.5))
    noisy = SensorModel(counts_per_rev=2**17, velocity_cutoff_hz=200.0, noise_std=1e-4, seed=3)
    a = Sensors(noisy, 1e-3)
    b = Sensors(noisy, 1e-3)
    a.reset(np.zeros(3))
    b.reset(np.zeros(3))
    np.testing.assert_array_equal(a.measure(np.ones(3))[0], b.measure(np.ones(3))[0])
    with pytest.raises(ParameterError, match="counts_per_rev"):
        SensorModel(counts_per_rev=0, velocity_cutoff_hz=None)
    with pytest.raises(UnknownNameError, match=r"velocity estimator 'kalman'.*'difference'"):
        SensorModel(counts_per_rev=None, velocity_cutoff_hz=None, velocity_estimator="kalman")


#: RMSE_T and max_T [mm] measured on the first 0.4 s of the 2.5 G cycle with friction.
TRACKING_2_5G = {"pidff": (0.1321, 0.2817), "ct-st-smc": (0.0930, 0.1897),
                 "ff-st-smc": (0.0687, 0.1261)}


@pytest.mark.parametrize("name", ["pidff", "ct-st-smc", "ff-st-smc"])
def test_closed_loop_tracks_with_bounded_error(name):
    robot = pkm_pin.load_robot("delta")
    robot = pkm_pin.load_robot("delta", friction=setup_friction(robot.setup))
    model = SimplifiedModel(robot.params, robot.kin)
    tr = pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot)
    tr.t, tr.X, tr.q, tr.qd, tr.qdd = tr.t[:400], tr.X[:400], tr.q[:400], tr.qd[:400], \
        tr.qdd[:400]
    run = simulate(robot, controller_for(robot, name, model), tr)
    m = run.metrics()
    assert run.complete and np.all(np.isfinite(run.tau))
    assert np.abs(run.tau).max() <= robot.params.torque_limit
    # 2.5 G (the paper measures 0.10-0.14 mm): regression bounds 1.5x the measured values.
    rmse, peak = TRACKING_2_5G[name]
    assert m.rmse_T_mm < 1.5 * rmse and m.max_T_mm < 1.5 * peak
    assert np.max(run.residual) <= 1e-6


def test_run_file_round_trip_and_determinism(short_run, tmp_path):
    p1 = short_run.save(tmp_path / "a.npz")
    loaded = Run.load(p1)
    assert loaded.metrics() == short_run.metrics()  # identical figures, exactly
    assert loaded.meta == short_run.meta and loaded.complete
    assert loaded.meta.gains["Lambda"] == [360.0]  # Table VI's Lambda [1/s] for FF-ST-SMC
    with np.load(p1) as data:
        assert json.loads(str(data["meta"]))["format_version"] == FORMAT_VERSION
    assert not list(tmp_path.glob(".*tmp"))  # the temporary file was renamed away
    again = run_case("delta", "ff-st-smc", 10.0, 1.9, 0.21, 1)
    assert again.to_bytes() == short_run.to_bytes()  # same inputs and seed, same bytes
    with np.load(p1) as data:  # numpy alone reads it
        assert data["q"].shape == (len(data["t"]), 3)


def test_run_file_errors(short_run, tmp_path, monkeypatch):
    with pytest.raises(RunFileError, match="no such file"):
        Run.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(RunFileError, match="corrupt"):
        Run.load(bad)
    import pkm_pin.sim.runs as runs_mod

    with monkeypatch.context() as mp:  # a file from a future pkm_pin
        mp.setattr(runs_mod, "FORMAT_VERSION", FORMAT_VERSION + 1)
        short_run.save(tmp_path / "newer.npz")
    with pytest.raises(RunFileError, match="newer"):
        Run.load(tmp_path / "newer.npz")
    with monkeypatch.context() as mp:  # a file of pkm_pin 0.1 (format 1, untyped meta)
        mp.setattr(runs_mod, "FORMAT_VERSION", 1)
        short_run.save(tmp_path / "older.npz")
    with pytest.raises(RunFileError, match=r"older.*regenerate it: pkm-pin simulate delta "
                       r"--controller ff-st-smc --out"):
        Run.load(tmp_path / "older.npz")


def test_diverging_run_is_returned_incomplete(tmp_path):
    robot = pkm_pin.load_robot("delta", residual_bound=1e-12)
    model = SimplifiedModel(robot.params, robot.kin)
    tr = pick_and_place(10.0, 1.9, robot.setup).discretize(1e-3, robot)
    run = simulate(robot, controller_for(robot, "pidff", model), tr)
    assert not run.complete and "diverged" in run.meta.error
    assert 0 < len(run.t) < len(tr.t)
    Run.load(run.save(tmp_path / "div.npz"))  # what it has is written, and readable


def test_reproduce_prints_paper_beside_simulation(capsys):
    res = reproduce("delta", scenarios=(3,), cycles_override=1)
    assert {r.controller for r in res} == {"pidff", "ff-st-smc"}
    assert all(r.paper is not None for r in res)
    text = results_table(res)
    assert "1.0732" in text and "improvement" in text


def test_cli_simulate_writes_a_run(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main(["-q", "simulate", "delta", "--controller", "pidff", "--scenario", "3",
                 "--cycles", "1", "--out", str(out)]) == 0
    run = Run.load(out)
    assert run.meta.scenario["id"] == 3 and run.meta.controller == "pidff"
    assert main(["simulate", "delta", "--scenario", "7", "--out", str(out)]) == 2
    assert "allowed" in capsys.readouterr().err


def test_redundancy_projection_removes_only_internal_torque(delta4_params, rng):
    """Eq. 52 on a 4-leg robot: the projected torque moves the plant exactly as the raw one
    (internal torques only prestress a rigid redundant PKM), and has no internal component."""
    from pkm_pin.control import redundancy_projection

    robot = pkm_pin.load_robot(params=delta4_params)
    X = np.array([0.02, -0.01, -0.45])
    q = robot.ik(X)
    Jinv = robot.kin.inverse_jacobian(q)
    R = redundancy_projection(Jinv)
    np.testing.assert_allclose(R @ R, R, atol=1e-12)  # a projector (identity up to round-off)
    internal = np.linalg.svd(Jinv.T)[2][-1]
    np.testing.assert_allclose(R @ internal, 0.0, atol=1e-12)
    tau = rng.normal(size=4)
    qt = robot.assemble(X)
    vt = robot.mechanism.complete_velocity(qt, Jinv @ np.array([0.3, -0.2, 0.1]))
    a_raw = robot.plant.acceleration(qt, vt, tau)
    a_proj = robot.plant.acceleration(qt, vt, R @ tau)
    # Same motion; the KKT solve's regularisation (mu = 1e-8) bounds the difference.
    np.testing.assert_allclose(a_proj, a_raw, atol=1e-6 * np.abs(a_raw).max())
    # Non-redundant Delta: R is the identity.
    d = pkm_pin.load_robot("delta")
    np.testing.assert_allclose(redundancy_projection(d.kin.inverse_jacobian(d.ik(X))),
                               np.eye(3), atol=1e-12)


def test_four_leg_closed_loop_with_projection(delta4_params):
    delta = pkm_pin.load_robot("delta")
    robot = pkm_pin.load_robot(params=delta4_params)
    model = SimplifiedModel(robot.params, robot.kin)
    tr = pick_and_place(2.5, 1.5, delta.setup).discretize(1e-3, robot)
    tr.t, tr.X, tr.q, tr.qd, tr.qdd = (a[:300] for a in (tr.t, tr.X, tr.q, tr.qd, tr.qdd))
    run = simulate(robot, make_controller("ff-st-smc", model, setup_gains(delta, "ff-st-smc")),
                   tr, sensors=SensorModel.from_setup(delta.setup))
    assert run.meta.redundancy_projection and run.complete
    assert run.metrics().rmse_T_mm < 0.5 and np.max(run.residual) <= 1e-6
    # Every applied torque is free of the internal (antagonistic) direction, up to saturation.
    from pkm_pin.control import redundancy_projection

    for k in range(0, 300, 50):
        R = redundancy_projection(robot.kin.inverse_jacobian(run.q_meas[k], run.X_meas[k]))
        np.testing.assert_allclose(R @ run.tau[k], run.tau[k], atol=1e-9)


def test_closure_residual_below_1um_on_the_paper_30g_cycle(monkeypatch):
    """Scenario 3's reference (the Fig. 8 cycle at 30 G, 2.65 m/s) in closed loop: the plant's
    loop-closure residual stays below 1 µm at every 1 ms step, saturation included; every
    applied torque is the controller's output clipped at the 23 N m limit."""
    import pkm_pin.studies.scenarios as scenarios

    raw = []

    def recording(robot, name, model=None, anti_windup="off", **kwargs):
        ctl = controller_for(robot, name, model, anti_windup, **kwargs)
        law = ctl.torque
        ctl.torque = lambda k, q, qd: raw.append(law(k, q, qd)) or raw[-1]
        return ctl

    monkeypatch.setattr(scenarios, "controller_for", recording)
    run = run_case("delta", "pidff", 30.0, 2.65, 0.0, 1)
    assert run.complete and np.nanmax(run.residual) <= 1e-6  # the project's requirement
    # The hard case: torques at the limit 21 % of the time (measured 0.214).
    assert run.metrics().saturated_fraction > 0.1
    assert np.abs(run.tau).max() <= 23.0  # delta.toml rear_arm.torque_limit
    raw = np.array(raw)
    assert np.abs(raw).max() > 23.0
    np.testing.assert_array_equal(run.tau, np.clip(raw, -23.0, 23.0))


def test_cli_plot_writes_figures_into_a_new_directory(short_run, tmp_path, capsys):
    """Runs and a reproduce JSON through `pkm-pin plot`, into a directory that does not exist
    yet: the three PNGs are written there."""
    from pkm_pin.studies.scenarios import write_results_json

    run_file = short_run.save(tmp_path / "run.npz")
    rows = [r for ctl in ("pidff", "ff-st-smc") for r in results_for(short_run, ctl)]
    write_results_json(rows, tmp_path / "rep.json")
    out = tmp_path / "figs" / "new"
    assert main(["plot", str(run_file), "--reproduce", str(tmp_path / "rep.json"),
                 "--out", str(out)]) == 0
    for name in ("tracking.png", "torques.png", "rmse_sweep.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG", name


def results_for(run, ctl):
    """Two sweep rows of a controller built from one run (the sweep's scenario labels)."""
    from pkm_pin.studies.scenarios import ScenarioResult

    m = run.metrics()
    return [ScenarioResult(f"4 ({a:g} G, 0 g)", f"{a:g} G", ctl, m.rmse_T_mm, m.rmse_J_deg,
                           m.E_tau, m.max_T_mm, m.tau_max, m.saturated_fraction,
                           run.meta.reference_peak_torque_nm, m.joint_speed_max,
                           run.wall_time_s, run.complete) for a in (2.5, 30.0)]
