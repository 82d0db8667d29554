"""Readings of the unstated settings, studies as data, and their execution (cache, Dask)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from pkm_pin.control.sensors import AlphaBeta, SensorModel, Sensors, alpha_beta_gains
from pkm_pin.exceptions import ParameterError, SchedulerUnreachableError, UnknownNameError
from pkm_pin.robot import load_robot, robot_setup
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.executor import CaseCache, run_cases
from pkm_pin.studies.robustness import summarize
from pkm_pin.studies.scenarios import get_scenario, hold_feedforward, run_scenario, scenario_reference
from pkm_pin.studies.study import CaseSpec, load_study, read_table, run_case_spec, write_table
from pkm_pin.ui.cli import main

REPO = Path(__file__).resolve().parent.parent
STUDY_DIR = REPO / "src" / "pkm_pin" / "studies" / "files"

SMALL = """
[study]
name = "small"
robot = "delta"
scenarios = [3, "sweep"]
design = "one-at-a-time"
cycles = 1
sweep_accels_g = [30.0]
sweep_payloads_kg = [0.0]

[factors]
torque_limit = ["paper", "unlimited"]
velocity = ["exact"]
"""


def _study(tmp_path, text=SMALL, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _no_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


# -- readings -------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value", [
    ("torque_limit", "none"), ("payload_known", 1), ("velocity", "kalman"),
    ("feedforward", "mean"), ("delay", True), ("delay", 2), ("anti_windup", "on"),
    ("split", 0.5), ("cycle", "fig9"), ("encoder_noise", -1.0), ("encoder_noise", float("nan")),
    ("noise_seed", -1), ("noise_seed", 1.5)])
def test_reading_rejects_a_bad_level_naming_key_value_and_levels(field, value):
    with pytest.raises(ParameterError) as exc:
        Reading(**{field: value})
    msg = str(exc.value)
    assert f"reading.{field}" in msg and "allowed" in msg and "\n" not in msg


def test_reading_from_dict_names_an_unknown_field_and_the_source():
    with pytest.raises(ParameterError, match=r"case\[0\]\.speed.*in f\.toml.*allowed \["):
        Reading.from_dict({"speed": 1}, "f.toml", "case[0]")


def _scenario3(reading, controller="pidff", cycles=1):
    return run_scenario("delta", 3, controller, cycles=cycles, reading=reading)


@pytest.mark.slow
def test_unlimited_torque_exceeds_the_paper_limit_and_the_paper_limit_holds():
    lim = load_robot("delta").params.torque_limit
    paper, free = _scenario3(Reading()), _scenario3(Reading(torque_limit="unlimited"))
    assert np.max(np.abs(paper.tau)) <= lim  # clipped at the limit, exactly
    # The 30 G cycle asks 40.5 N m of the model (README table): well over the 23 N m limit.
    assert np.max(np.abs(free.tau)) > 1.3 * lim
    assert np.isinf(free.meta.torque_limit) and free.meta.reading["torque_limit"] == "unlimited"


class _Recorder:
    """Wraps a controller and keeps every torque it commands."""

    def __init__(self, ctl):
        self.ctl, self.out = ctl, []

    def __getattr__(self, name):
        return getattr(self.ctl, name)

    def reset(self, *a, **k):
        self.ctl.reset(*a, **k)

    def torque(self, k, q, qd):
        tau = self.ctl.torque(k, q, qd)
        self.out.append(np.array(tau))
        return tau


def test_delay_of_one_period_applies_the_previous_command():
    from pkm_pin.control.registry import controller_for
    from pkm_pin.sim.closed_loop import simulate

    robot = load_robot("delta")
    setup = robot.setup
    traj = scenario_reference(robot, setup, get_scenario(setup, 1), cycles=1)
    traj = traj.head(300)
    rec = _Recorder(controller_for(robot, "pidff"))
    run = simulate(robot, rec, traj, reading=Reading(delay=1))
    cmd = np.clip(np.array(rec.out), -23.0, 23.0)
    # Applied torque k = the command of period k-1 (and the first command at k = 0), exactly.
    np.testing.assert_array_equal(run.tau[1:], cmd[:-1])
    np.testing.assert_array_equal(run.tau[0], cmd[0])


def test_exact_velocity_is_the_plants():
    run = _scenario3(Reading(velocity="exact"))
    np.testing.assert_array_equal(run.qd_meas, run.qd)


def test_alpha_beta_gains_are_the_steady_state_kalman_gains():
    """Kalata's closed form against the discrete Riccati equation of the constant-velocity
    model (x = [q, q̇], white acceleration σ_a, measurement σ_v): the two must agree to
    round-off (1e-9 relative covers the DARE solver's)."""
    dt, sa, sv = 1e-3, 1000.0, 1.4e-5
    F = np.array([[1.0, dt], [0.0, 1.0]])
    G = np.array([[dt**2 / 2], [dt]])
    H = np.array([[1.0, 0.0]])
    P = scipy.linalg.solve_discrete_are(F.T, H.T, sa**2 * G @ G.T, np.array([[sv**2]]))
    K = P @ H.T / (H @ P @ H.T + sv**2)
    alpha, beta = alpha_beta_gains(sa * dt**2 / sv)
    np.testing.assert_allclose([alpha, beta], [K[0, 0], K[1, 0] * dt], rtol=1e-9)


def test_alpha_beta_observer_tracks_a_ramp_without_lag():
    """A constant-velocity model has no steady-state error on a ramp: on the 17-bit encoder the
    estimate jitters by the quantisation (±0.05 rad/s measured) but its mean over 1.8 s is the
    slope: the mean error telescopes to one count over the window, 4.8e-5 rad / 1.8 s =
    2.7e-5 rad/s; 1e-4 rad/s bounds it (a lagging filter would be off by a constant)."""
    sm = SensorModel(counts_per_rev=2**17, velocity_cutoff_hz=None,
                     velocity_estimator="alpha-beta", observer_accel_std=100.0)
    s = Sensors(sm, 1e-3)
    assert isinstance(s.estimator, AlphaBeta)
    # λ = 100 x 1e-6 / (2π/2^17/√12) = 7.2: α = 0.966, β = 1.331 (Kalata's formulas).
    np.testing.assert_allclose([s.estimator.alpha, s.estimator.beta], [0.96607, 1.33107],
                               atol=1e-5)
    s.reset(np.zeros(3), np.zeros(3))
    errs = []
    for k in range(1, 2000):
        errs.append(s.measure(np.full(3, 2.0 * k * 1e-3) + np.array([0.0, 1e-5, 2e-5]))[1] - 2.0)
    assert np.max(np.abs(np.mean(errs[200:], axis=0))) < 1e-4


def test_hold_feedforward_is_the_model_at_the_hold_times():
    robot = load_robot("delta")
    setup = robot.setup
    traj = scenario_reference(robot, setup, get_scenario(setup, 3), cycles=1)
    dt = setup.control_period
    model = robot.simplified
    mid = hold_feedforward(model, traj, robot, "hold-mid")
    mean = hold_feedforward(model, traj, robot, "hold-mean")
    assert hold_feedforward(model, traj, robot, "sample") is None
    sample = model.inverse_dynamics_many(traj.q, traj.qd, traj.qdd)
    for k in (10, 200, 400):
        X, Xd, Xdd, _ = traj.plan.sample(traj.t[k] + dt / 2)
        q, qd, qdd = robot.kin.joint_motion(X, Xd, Xdd)
        np.testing.assert_allclose(mid[k], model.inverse_dynamics(q, qd, qdd), rtol=1e-9,
                                   atol=1e-9)
        # The 3-point Gauss mean against a 201-point Simpson mean of the same period. Where the
        # torque is smooth they agree to 1e-8 N m (measured at k = 10, 200); across a jerk switch
        # (a kink of the torque, k = 400) Gauss is off by 3.7e-3 N m, still 780x closer than the
        # value at t_k (2.9 N m off): 1 % of the latter bounds the error everywhere.
        taus = []
        for t in traj.t[k] + np.linspace(0.0, dt, 201):
            X, Xd, Xdd, _ = traj.plan.sample(t)
            taus.append(model.inverse_dynamics(*robot.kin.joint_motion(X, Xd, Xdd)))
        w = np.ones(201)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
        ref = (w @ np.array(taus)) / w.sum()
        assert np.max(np.abs(mean[k] - ref)) < 0.01 * np.max(np.abs(sample[k] - ref))
        if k != 400:
            np.testing.assert_allclose(mean[k], ref, atol=1e-6)


def test_anti_windup_changes_nothing_unsaturated_and_bounds_the_integral_saturated():
    # Scenario 1 never saturates (README: peak 3.3 N m of 23): clamp = off, exactly.
    a = run_scenario("delta", 1, "pidff", cycles=1)
    b = run_scenario("delta", 1, "pidff", cycles=1, reading=Reading(anti_windup="clamp"))
    np.testing.assert_array_equal(a.tau, b.tau)
    from pkm_pin.control.base import JointReference
    from pkm_pin.control.registry import controller_for

    robot = load_robot("delta")
    n = 200
    ref = JointReference(np.full((n, 3), 0.5), np.zeros((n, 3)), np.zeros((n, 3)))
    outs = {}
    for mode in ("off", "clamp"):
        ctl = controller_for(robot, "pidff", anti_windup=mode)
        ctl.reset(ref, 1e-3, torque_limit=5.0)
        for k in range(n):  # a constant 0.1 rad error that the drives cannot correct
            ctl.torque(k, np.full(3, 0.4), np.zeros(3))
        outs[mode] = ctl.integral.copy()
    # Off: ∫e = 0.1 rad x 0.2 s; clamp: the first period's Kp e already exceeds 5 N m, so the
    # integral never moves.
    np.testing.assert_allclose(outs["off"], 0.02, rtol=1e-9)
    np.testing.assert_array_equal(outs["clamp"], 0.0)


@pytest.mark.slow
def test_reading_sets_the_model_sensors_and_cycle():
    r = run_scenario("delta", 2, "ff-st-smc", cycles=1,
                     reading=Reading(payload_known=True, split="2/3", encoder_noise=1.0,
                                     noise_seed=4))
    assert r.meta.controller_model == {"split": 2.0 / 3.0, "payload_kg": 0.21}
    counts = robot_setup("delta").counts_per_rev
    assert r.meta.sensors["noise_std"] == pytest.approx(2 * np.pi / counts)
    assert r.meta.sensors["seed"] == 4
    setup = robot_setup("delta")
    robot = load_robot("delta")
    sc1 = get_scenario(setup, 1)
    fig8 = scenario_reference(robot, setup, sc1, 1, cycle="fig8")
    np.testing.assert_allclose(fig8.spec["waypoints_m"][0], setup.paper_picks[0])
    # 1.5 m/s is out of reach on Fig. 8's spans at 2.5 G: the shortest move (158.7 mm) reaches
    # 1363 mm/s at most (bisection; 1.36 plans, 1.37 does not).
    assert 1.36 <= fig8.spec["speed_m_s"] < 1.37
    one = scenario_reference(robot, setup, sc1, 1, cycle="1s")
    # Two of the four pairs at 2.5 G: 4 moves of 0.234 s (the widened cycle is 1.862 s).
    assert abs(one.spec["cycle_duration_s"] - 1.0) < 0.1 and len(one.spec["waypoints_m"]) == 4


def test_a_reading_that_does_not_apply_is_refused():
    with pytest.raises(ParameterError, match="pick-and-place scenarios only"):
        run_scenario("spider4", 1, "pidff", cycles=1, reading=Reading(cycle="fig8"))


# -- batched kinematics ------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["delta", "spider4"])
def test_batched_kinematics_equal_the_scalar_ones(name):
    robot = load_robot(name)
    k, setup = robot.kin, robot.setup
    rng = np.random.default_rng(1)
    X = setup.workspace_low + rng.uniform(0, 1, (50, 3)) * (setup.workspace_high
                                                             - setup.workspace_low)
    Xd, Xdd = rng.normal(0, 1, (50, 3)), rng.normal(0, 50, (50, 3))
    q, qd, qdd = k.joint_motion_many(X, Xd, Xdd)
    for i in range(50):
        # Same formulas, other summation order: round-off only (q̈ ~ 1e3 rad/s² here).
        for a, b in zip((q[i], qd[i], qdd[i]), k.joint_motion(X[i], Xd[i], Xdd[i]), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(k.fk_many(q), X, atol=1e-12)
    tau = robot.simplified.inverse_dynamics_many(q, qd, qdd)
    for i in range(0, 50, 7):
        np.testing.assert_allclose(tau[i], robot.simplified.inverse_dynamics(q[i], qd[i], qdd[i]),
                                   rtol=1e-11, atol=1e-9)


def test_batched_ik_raises_the_scalar_error_of_the_first_failing_sample():
    from pkm_pin.exceptions import UnreachableError

    k = load_robot("delta").kin
    X = np.array([[0.0, 0.0, -0.45], [0.0, 0.0, -2.0], [0.0, 0.0, -3.0]])
    with pytest.raises(UnreachableError) as batched:
        k.ik_many(X)
    with pytest.raises(UnreachableError) as scalar:
        k.ik(X[1])
    assert str(batched.value) == str(scalar.value)


# -- study files ----------------------------------------------------------------------------

@pytest.mark.parametrize("edit, key, value", [
    (("velocity = [\"exact\"]", "speed = [1]"), "factors.speed", "[1]"),
    (("velocity = [\"exact\"]", "velocity = [\"kalman\"]"), "factors.velocity", "kalman"),
    (("scenarios = [3, \"sweep\"]", "scenarios = [9]"), "study.scenarios", "9"),
    (("design = \"one-at-a-time\"", "design = \"latin\""), "study.design", "latin"),
    (("cycles = 1", "cycles = 0"), "study.cycles", "0"),
    (("[factors]", "[factor]"), "factor", ""),
    (("velocity = [\"exact\"]", "velocity = []"), "factors.velocity", "[]"),
])
def test_bad_study_file_is_one_line_naming_file_key_and_value(tmp_path, capsys, edit, key, value):
    p = _study(tmp_path, SMALL.replace(*edit))
    assert main(["study", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(p) in err and key in err and value in err, err
    assert "allowed" in err or "must" in err or "needs" in err, err
    assert not (tmp_path / "o").exists()  # nothing ran


def test_unknown_controller_lists_the_known_ones(tmp_path):
    p = _study(tmp_path, SMALL.replace('design =', 'controllers = ["pidf"]\ndesign ='))
    with pytest.raises(UnknownNameError, match=r"'pidf'.*pidff"):
        load_study(p)


def test_designs_expand_to_their_counts(tmp_path):
    oat = load_study(_study(tmp_path))
    # Baseline + 1 (torque) + 1 (velocity): 3 readings x (scenario 3 + one sweep point) x 2.
    assert len(oat.readings) == 3 and len(oat.cases) == 12
    ff = load_study(_study(tmp_path, SMALL.replace("one-at-a-time", "full-factorial")
                           .replace('velocity = ["exact"]', 'velocity = ["exact", "difference"]'
                                    '\ndelay = [0, 1]')))
    assert len(ff.readings) == 2 * 2 * 2 and len({r for r in ff.readings}) == 8
    lst = load_study(_study(tmp_path, SMALL.split("[factors]")[0].replace("one-at-a-time", "list")
                            + '[[case]]\ndelay = 1\n[[case]]\nvelocity = "exact"\n'))
    assert [r.label() for r in lst.readings] == ["delay=1", "velocity=exact"]
    shipped = [load_study(p) for p in sorted(STUDY_DIR.glob("*.toml"))]
    assert {s.name for s in shipped} >= {"delta-oat", "delta-factorial"}


# -- execution ------------------------------------------------------------------------------

_CALLS = []


def _counting(spec, key, keep_run):
    _CALLS.append(key)
    return run_case_spec(spec, key, keep_run)


def test_cache_reruns_only_what_is_missing(tmp_path):
    st = load_study(_study(tmp_path))
    cache = CaseCache(tmp_path / "out")
    _CALLS.clear()
    first = run_cases(st.cases[:4], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 4
    _CALLS.clear()
    both = run_cases(st.cases[:6], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 2  # the first four come from the cache
    assert _no_wall(both[:4]) == _no_wall(first)
    damaged = next((tmp_path / "out" / "cases").glob("*.json"))
    damaged.write_text("{not json")
    _CALLS.clear()
    run_cases(st.cases[:6], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 1  # a damaged entry is recomputed


def test_case_key_follows_spec_and_robot_files(tmp_path, monkeypatch):
    from pkm_pin.studies.executor import case_keys

    st = load_study(_study(tmp_path))
    keys = case_keys(st.cases)
    assert len(set(keys)) == len(keys)
    robots = tmp_path / "robots"
    robots.mkdir()
    for f in (REPO / "urdf").glob("delta.*"):
        (robots / f.name).write_bytes(f.read_bytes())
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(robots))
    assert case_keys(st.cases) == keys  # the same bytes: the same keys
    setup = robots / "delta.setup.toml"
    setup.write_text(setup.read_text().replace("Kp = 720.0", "Kp = 721.0"))
    assert not set(case_keys(st.cases)) & set(keys)  # one gain changed: every key changes


def test_a_failing_case_is_recorded_and_the_study_goes_on():
    # 50 m/s at 2.5 G: no move of the cycle is long enough (the planner raises).
    bad = CaseSpec("delta", 4, "4 (2.5 G, 0 g)", "pidff", Reading().to_dict(), accel_g=2.5,
                   speed_m_s=50.0, payload_kg=0.0, cycles=1)
    good = CaseSpec("delta", 3, "3", "pidff", Reading().to_dict(), cycles=1)
    rows = run_cases([bad, good], workers=0)
    assert rows[0]["status"] == "error" and "\n" not in rows[0]["error"]
    assert rows[0]["error"].startswith("TrajectoryError: a move of")
    assert rows[1]["status"] == "ok" and rows[1]["rmse_T_mm"] > 0


def test_table_is_parquet_and_csv_with_one_row_per_run_and_same_bytes(tmp_path):
    st = load_study(_study(tmp_path))
    rows = run_cases(st.cases[:4], workers=0)
    for r in rows:
        r["wall_s"] = 1.0  # the only column that is not a function of the spec
    a = write_table(rows, tmp_path / "a.parquet", csv=True)
    b = write_table(rows, tmp_path / "b.parquet", csv=True)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    back = read_table(a[0])
    assert len(back) == 4 and back[0]["reading.torque_limit"] == "paper"
    assert back[0]["rmse_T_mm"] == rows[0]["rmse_T_mm"]
    assert a[1].read_text().count("\n") == 5  # header + 4 rows


@pytest.mark.slow
def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    st = load_study(_study(tmp_path))
    one = run_cases(st.cases, workers=0)
    two = run_cases(st.cases, workers=2)
    assert _no_wall(one) == _no_wall(two)


def _crash_once(spec, key, keep_run):
    marker = Path(os.environ["PKM_PIN_TEST_MARKER"]) / key
    if not marker.exists():
        marker.write_text("crashed")
        os._exit(1)  # the worker process dies mid-case
    return run_case_spec(spec, key, keep_run)


def _crash_always(spec, key, keep_run):
    os._exit(1)


@pytest.mark.slow
def test_a_lost_worker_is_retried_once_then_recorded(tmp_path, monkeypatch):
    monkeypatch.setenv("PKM_PIN_TEST_MARKER", str(tmp_path))
    case = CaseSpec("delta", 3, "3", "pidff", Reading().to_dict(), cycles=1)
    rows = run_cases([case], workers=1, fn=_crash_once)
    assert rows[0]["status"] == "ok"  # the second attempt, on a fresh worker
    rows = run_cases([case], workers=1, fn=_crash_always)
    assert rows[0]["status"] == "lost" and "KilledWorker" in rows[0]["error"]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_one_line_within_10_s(tmp_path, capsys):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    assert main(["study", str(_study(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler",
                 addr]) == 2
    # 10 s of connection timeout, plus the client's shutdown.
    assert time.perf_counter() - t0 < 14.0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and addr in err and "unreachable" in err


@pytest.mark.slow
def test_study_through_a_real_dask_scheduler_and_two_workers(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, the CLI sent to them:
    the same table as in-process."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        p = _study(tmp_path)
        assert main(["-q", "study", str(p), "--out", str(tmp_path / "remote"), "--scheduler",
                     addr]) == 0
        assert main(["-q", "study", str(p), "--out", str(tmp_path / "local"), "--workers",
                     "0"]) == 0
        remote = read_table(tmp_path / "remote" / "small.parquet")
        local = read_table(tmp_path / "local" / "small.parquet")
        assert len(remote) == 12 and _no_wall(remote) == _no_wall(local)
    finally:
        for pr in procs:
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(20)
            except subprocess.TimeoutExpired:
                pr.kill()


@pytest.mark.slow
def test_interrupting_keeps_every_finished_case(tmp_path):
    p = _study(tmp_path, SMALL.replace("cycles = 1", "cycles = 2"))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "pkm_pin.ui.cli", "study", str(p), "--out",
                             str(out), "--workers", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / "cases").glob("*.json"))
                                         if (out / "cases").is_dir() else []) < 2:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    kept = len(list((out / "cases").glob("*.json")))
    assert 2 <= kept < 12 and "interrupted" in err and f"{kept} of 12" in err
    _CALLS.clear()
    rows = run_cases(load_study(p).cases, cache=CaseCache(out), workers=0, fn=_counting)
    assert len(_CALLS) == 12 - kept and all(r["status"] == "ok" for r in rows)


# -- robustness -----------------------------------------------------------------------------

def _row(label, ctl, rmse, **reading):
    r = {"label": label, "controller": ctl, "rmse_T_mm": rmse, "status": "ok"}
    r.update({f"reading.{k}": v for k, v in Reading(**reading).to_dict().items()})
    return r


def test_summary_counts_wins_and_finds_the_factor_that_flips():
    rows = [_row("1", "pidff", 1.0), _row("1", "ff-st-smc", 0.8),  # default: +20 %
            _row("1", "pidff", 1.0, delay=1), _row("1", "ff-st-smc", 1.5, delay=1),  # -50 %
            _row("1", "pidff", 1.0, velocity="exact"),
            _row("1", "ff-st-smc", 0.7, velocity="exact"),  # +30 %
            _row("1", "pidff", 1.0, delay=1, velocity="exact"),
            _row("1", "ff-st-smc", 0.9, delay=1, velocity="exact")]  # +10 %, not OAT
    (s,) = summarize(rows)
    assert (s.n_readings, s.wins) == (4, 3)
    assert s.default == pytest.approx(20.0) and s.median == pytest.approx(15.0)
    assert (s.low, s.high) == (pytest.approx(-50.0), pytest.approx(30.0))
    assert (s.key_factor, s.key_level) == ("delay", "1") and s.key_shift == pytest.approx(70.0)
    assert s.flips == [("delay", "1")]


def test_robustness_figure_is_deterministic(tmp_path):
    from pkm_pin.ui.plots import plot_robustness

    rows = [_row("1", "pidff", 1.0), _row("1", "ff-st-smc", 0.8),
            _row("1", "pidff", 1.0, delay=1), _row("1", "ff-st-smc", 1.5, delay=1)]
    s = summarize(rows)
    plot_robustness(s, tmp_path / "a.png")
    plot_robustness(s, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_energy_per_cycle_and_per_second():
    run = _scenario3(Reading(), cycles=2)
    m = run.metrics()
    assert m.E_tau_per_cycle == pytest.approx(m.E_tau / 2, rel=1e-15)
    assert m.E_tau_per_s == pytest.approx(m.E_tau / (len(run.t) * 1e-3), rel=1e-15)


def test_scheduler_unreachable_error_names_the_address():
    e = SchedulerUnreachableError("tcp://10.0.0.1:8786", "timed out")
    assert "tcp://10.0.0.1:8786" in str(e) and "10 s" in str(e)
