"""Reference trajectories: the paper's Delta cycles hit their requested peaks, are smooth,
map into joint space consistently, and infeasible ones are refused with time, quantity, limit."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import TrajectoryError, TrajectoryInfeasible
from pkm_pin.reference.motion import G0
from pkm_pin.reference.trajectory import (
    adept_cycle,
    pick_and_place,
    pick_and_place_waypoints,
)
from pkm_pin.robot import robot_setup
from pkm_pin.ui.cli import main

SETUP = robot_setup("delta")
#: The paper's Delta scenarios: (peak acceleration [G], speed limit [m/s]), from the robot's file.
PAPER_DELTA_CYCLES = {i: (s.accel_g, s.speed) for i, s in SETUP.scenarios.items()}


@pytest.fixture(scope="module")
def plans():
    return {sc: pick_and_place(g, v, SETUP) for sc, (g, v) in PAPER_DELTA_CYCLES.items()}


def _assert_smooth(plan, dt=2e-5):
    """Position, velocity and acceleration continuous: their increments over dt are bounded by
    the next derivative's peak (a jump would not shrink with dt)."""
    tr = plan.discretize(dt)
    vmax = np.linalg.norm(tr.Xd, axis=1).max()
    amax = np.linalg.norm(tr.Xdd, axis=1).max()
    jmax = np.linalg.norm(tr.Xddd, axis=1).max()
    dX = np.linalg.norm(np.diff(tr.X, axis=0), axis=1).max()
    dV = np.linalg.norm(np.diff(tr.Xd, axis=0), axis=1).max()
    dA = np.linalg.norm(np.diff(tr.Xdd, axis=0), axis=1).max()
    assert dX <= 1.01 * vmax * dt
    assert dV <= 1.01 * amax * dt
    assert dA <= 1.01 * jmax * dt
    return tr


@pytest.mark.parametrize("scenario", sorted(PAPER_DELTA_CYCLES))
def test_paper_cycles_hit_requested_peaks(plans, scenario):
    g, v = PAPER_DELTA_CYCLES[scenario]
    tr = plans[scenario].discretize(2e-5)
    # The brief: achieved peak acceleration and speed within 1 % of the request.
    assert tr.peak_accel == pytest.approx(g * G0, rel=0.01)
    assert tr.peak_speed == pytest.approx(v, rel=0.01)


@pytest.mark.parametrize("scenario", [1, 3])
def test_paper_cycles_are_smooth_and_rest_to_rest(plans, scenario):
    plan = plans[scenario]
    _assert_smooth(plan)
    pts = pick_and_place_waypoints(SETUP)
    for k, piece in enumerate(plan.pieces):
        for t, P in ((piece.t0, pts[k]), (piece.t1, pts[(k + 1) % len(pts)])):
            X, Xd, Xdd, _ = plan.sample(t)
            np.testing.assert_allclose(X, P, atol=1e-9)  # arc-length table accuracy
            assert np.linalg.norm(Xd) < 1e-9 and np.linalg.norm(Xdd) < 1e-6
        # Each move rises 40 mm at mid-arc.
        mid = piece.chunk.eval(piece.chunk.length / 2)[0]
        assert mid[2] == pytest.approx(-0.470 + 0.040, abs=1e-9)


def test_joint_space_is_consistent(delta, plans):
    tr = plans[3].discretize(1e-4)
    tr.to_joint_space(delta)
    for k in range(0, len(tr.t), 97):
        J = delta.jacobian(tr.q[k])
        np.testing.assert_allclose(J @ tr.qd[k], tr.Xd[k], atol=1e-10)
    # q̈ is the time derivative of q̇. The jerk is piecewise constant, so a central difference
    # errs by up to a quarter of q̈'s own one-sample increment at a jerk switch: bound by that.
    qdd_fd = (tr.qd[2:] - tr.qd[:-2]) / (2e-4)
    step = np.abs(np.diff(tr.qdd, axis=0)).max()
    assert np.abs(qdd_fd - tr.qdd[1:-1]).max() <= 0.5 * step


def test_30g_cycle_needs_more_torque_than_the_motors(delta, plans):
    """The paper's 30 G cycle asks the simplified model for > 23 N m on the Table II robot: the
    check refuses it and says when, what and the limit."""
    tr = plans[3].discretize(1e-3)
    with pytest.raises(TrajectoryInfeasible) as err:
        tr.check(delta)
    e = err.value
    assert e.quantity.startswith("torque") and e.limit == 23.0 and e.value > 23.0
    assert 0 < e.t < tr.duration and "t = " in str(e)
    # With the limit lifted it passes the other checks and reports its margins.
    margins = tr.check(delta, torque_limit=100.0)
    assert margins["torque_max"] > 23.0 and margins["parallel_measure_min"] > 0.05


def test_other_limits_refuse(delta, plans):
    tr = plans[1].discretize(1e-3)
    with pytest.raises(TrajectoryInfeasible, match="joint speed"):
        tr.check(delta, joint_speed_limit=1.0)
    with pytest.raises(TrajectoryInfeasible, match="singularity"):
        tr.check(delta, parallel_min=0.99)
    far = pick_and_place(2.5, 1.5, SETUP).discretize(1e-2)
    far.X = far.X + np.array([0.0, 0.0, -0.3])  # 300 mm lower: out of reach
    with pytest.raises(TrajectoryInfeasible, match="reach"):
        far.check(delta)


def test_unreachable_speed_is_explained():
    with pytest.raises(TrajectoryError, match=r"cannot reach 5000 mm/s"):
        pick_and_place(2.5, 5.0, SETUP)


def test_adept_cycle_geometry():
    plan = adept_cycle(5.0, 2.0, SETUP)
    assert plan.length == pytest.approx(2 * (0.025 + 0.305 + 0.025), abs=1e-12)
    tr = _assert_smooth(plan)
    assert tr.peak_accel <= 5 * G0 * (1 + 1e-9)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(accel_g=st.floats(3.0, 30.0), speed=st.floats(0.3, 2.65))
def test_random_cycle_parameters(accel_g, speed):
    try:
        plan = pick_and_place(accel_g, speed, SETUP)
    except TrajectoryError:
        assume(False)
    tr = _assert_smooth(plan, dt=5e-5)
    assert tr.peak_accel == pytest.approx(accel_g * G0, rel=0.01)
    assert tr.peak_speed == pytest.approx(speed, rel=0.01)
    # Planned path length equals the sampled path's polyline length (1e-6 relative).
    poly = np.linalg.norm(np.diff(tr.X, axis=0), axis=1).sum()
    assert poly == pytest.approx(plan.length, rel=1e-6)


def test_cli_trajectory_json(tmp_path, capsys):
    out = tmp_path / "t.json"
    rc = main(["trajectory", "--robot", "delta", "--cycle", "pick-place", "--accel-g", "20",
               "--speed", "2.15", "--json", str(out), "--plot", str(tmp_path / "t.png")])
    data = json.loads(out.read_text())
    assert data["peak_accel_m_s2"] == pytest.approx(20 * G0, rel=0.01)
    assert data["peak_speed_m_s"] == pytest.approx(2.15, rel=0.01)
    assert data["duration_s"] > 0 and "feasible" in data["feasibility"]
    assert rc == (0 if data["feasibility"]["feasible"] else 1)
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"
