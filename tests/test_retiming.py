"""The fastest feasible motion: TOPP-RA under the torque and speed limits, smoothed to a C²
motion that the sampled motion shows inside every limit."""

from __future__ import annotations

import numpy as np
import pytest

import pkm_pin
from pkm_pin.exceptions import ParameterError, TrajectoryInfeasible
from pkm_pin.reference.motion import G0
from pkm_pin.reference.retiming import active_constraints
from pkm_pin.reference.trajectory import adept_cycle, pick_and_place


@pytest.fixture(scope="module")
def delta():
    return pkm_pin.load_robot("delta")


@pytest.fixture(scope="module")
def fastest(delta):
    return pick_and_place(1.0, 0.3, delta.setup).retime_time_optimal(delta)


def test_time_optimal_cycle_keeps_every_limit_on_the_sampled_motion(delta, fastest):
    plan, rep = fastest
    tr = plan.discretize(1e-4, delta)  # 10x finer than the verification's samples
    c = active_constraints(tr, delta, rep.limits)
    # Torque is the active limit (the motors are what stops the Delta): within 1 of 23 N m...
    assert 0.99 <= np.max(c["torque"]) <= 1.0
    # ... and nothing else is near its limit at the motors' torque.
    assert max(np.max(c[k]) for k in ("joint_speed", "speed", "accel")) < 0.9
    tr.check(delta)  # the project's feasibility check agrees (simplified-model torque)


def test_time_optimal_cycle_is_rest_to_rest_and_c2(delta, fastest):
    plan, rep = fastest
    for p in plan.pieces:
        for t in (p.t0, p.t1):
            _, Xd, Xdd, _ = plan.sample(t)
            assert np.linalg.norm(Xd) < 1e-9 and np.linalg.norm(Xdd) < 1e-6
    # C²: the acceleration moves by at most peak jerk x dt between samples (no jumps).
    dt = 2e-6
    t = np.arange(0.0, plan.duration, dt)
    _, _, Xdd, _ = plan.sample_many(t)
    jump = np.max(np.linalg.norm(np.diff(Xdd, axis=0), axis=1))
    assert jump <= 1.01 * rep.peaks["jerk_m_s3"] * dt


def test_time_optimal_beats_the_largest_feasible_double_s(delta, fastest):
    """The largest double-S peak that fits the motors on this path is ~17 G
    (tools/fastest_motion.py: 17.1 G, a 0.867 s cycle); the time-optimal cycle is 0.59 s."""
    plan, _ = fastest
    ds = pick_and_place(17.0, 1.8, delta.setup).discretize(1e-3, delta)
    ds.check(delta)  # feasible
    assert plan.duration < 0.7 * ds.duration


def test_plant_model_timing_is_within_the_plant_torque(delta):
    plan, rep = adept_cycle(1.0, 0.3, delta.setup).retime_time_optimal(delta, model="plant")
    tr = plan.discretize(5e-4, delta)
    tau = np.array([delta.plant.inverse_dynamics(q, qd, qdd)
                    for q, qd, qdd in zip(tr.q, tr.qd, tr.qdd, strict=True)])
    assert np.max(np.abs(tau)) <= 23.0
    assert rep.model == "plant"


def test_cartesian_caps_are_respected(delta):
    plan, _ = pick_and_place(1.0, 0.3, delta.setup).retime_time_optimal(
        delta, speed=1.0, accel=5 * G0)
    tr = plan.discretize(1e-4)
    assert tr.peak_speed <= 1.0 and tr.peak_accel <= 5 * G0
    assert tr.peak_speed > 0.9  # the speed cap is what binds on the long arcs


def test_impossible_limits_are_refused(delta):
    with pytest.raises(TrajectoryInfeasible, match="time-optimal"):
        pick_and_place(1.0, 0.3, delta.setup).retime_time_optimal(delta, torque_limit=0.05)
    with pytest.raises(ParameterError, match="model"):
        pick_and_place(1.0, 0.3, delta.setup).retime_time_optimal(delta, model="guess")
    with pytest.raises(ParameterError, match="speed"):
        pick_and_place(1.0, 0.3, delta.setup).retime_time_optimal(delta, speed=-1.0)


def test_cli_time_optimal_reports_the_cycle_and_the_torque(tmp_path, capsys):
    from pkm_pin.ui.cli import main

    out, png = tmp_path / "t.json", tmp_path / "t.png"
    rc = main(["trajectory", "--robot", "delta", "--cycle", "pick-place", "--time-optimal",
               "--json", str(out), "--plot", str(png)])
    import json

    data = json.loads(out.read_text())
    to = data["feasibility"]["time_optimal"]
    assert rc == 0 and data["feasibility"]["feasible"]
    # 4 picks per cycle: picks/min = 240 / cycle time.
    assert to["picks_per_min"] == pytest.approx(240.0 / to["cycle_time_s"], rel=1e-12)
    assert max(to["peak_torque_per_joint_nm"]) <= to["torque_limit_nm"] == 23.0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "picks/min" in capsys.readouterr().out
