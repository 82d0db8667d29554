"""Contracts behind ten of issue 26's reviewer-planted bugs (tools/planted_bugs.py REVIEW_BUGS)
that the suite missed: the sweep's case label, the robustness summary's key factor, G53 and G4
in G-code, the workspace's cond(A), the model-error grid and two run metrics.

Each expected value is worked out in the test from the documented contract (hand arithmetic,
RS274NGC/LinuxCNC semantics, a hand-built run); the plant's torques, where needed, come from
its inverse dynamics at accelerations written out here, and A = ∂q/∂X from finite differences
of the inverse kinematics, never from the module under test."""

from __future__ import annotations

import math

import numpy as np
import pytest

import pkm_pin
from pkm_pin.models.simplified import SimplifiedModel
from pkm_pin.reference.gcode import MachineLimits, parse_program, plan_text
from pkm_pin.sim.reading import Reading
from pkm_pin.sim.runs import Run, RunMeta
from pkm_pin.studies.model_error import model_error
from pkm_pin.studies.robustness import robustness_table, summarize
from pkm_pin.studies.study import load_study
from pkm_pin.studies.workspace import analyse_workspace

MM = 1e-3
#: The G of the reports (reference.motion.G0's docstring, ModelErrorReport.to_dict's units).
G = 9.81


# -- studies: the sweep's case label --------------------------------------------------------

def test_sweep_case_label_prints_the_payload_in_grams(tmp_path):
    """CaseSpec.label is the scenario point as the tables print it, "4 (20 G, 210 g)": a
    sweep point at 20 G with sweep_payloads_kg = [0.21] reads 0.21 kg x 1000 = 210 g (the
    Delta's sweep is scenario 4, one after its three scenarios)."""
    p = tmp_path / "s.toml"
    p.write_text("""
[study]
name = "s"
robot = "delta"
scenarios = ["sweep"]
controllers = ["pidff"]
design = "one-at-a-time"
cycles = 1
sweep_accels_g = [20.0]
sweep_payloads_kg = [0.21]

[factors]
delay = [1]
""")
    st = load_study(p)
    assert {c.label for c in st.cases} == {"4 (20 G, 210 g)"}
    assert {c.payload_kg for c in st.cases} == {0.21}


# -- studies: the robustness summary's key factor -----------------------------------------------

def _row(ctl, rmse, **reading):
    r = {"label": "2", "controller": ctl, "rmse_T_mm": rmse, "status": "ok"}
    r.update({f"reading.{k}": v for k, v in Reading(**reading).to_dict().items()})
    return r


def test_key_factor_is_the_largest_shift_in_magnitude_whatever_its_sign():
    """"Moves it most (alone)": improvement 100 (a − b)/a. Default 2.0 -> 1.0: +50 %.
    velocity=exact alone 2.0 -> 0.9: +55 % (shift +5 pts); delay=1 alone 2.0 -> 1.6: +20 %
    (shift −30 pts). The factor that moves it most is delay=1, by 30 pts, though its shift is
    negative (velocity's, listed first, is the larger signed one)."""
    rows = [_row("pidff", 2.0), _row("ff-st-smc", 1.0),
            _row("pidff", 2.0, velocity="exact"), _row("ff-st-smc", 0.9, velocity="exact"),
            _row("pidff", 2.0, delay=1), _row("ff-st-smc", 1.6, delay=1)]
    s, = summarize(rows)
    assert s.default == pytest.approx(50.0, abs=1e-12)
    assert (s.key_factor, s.key_level) == ("delay", "1")
    assert s.key_shift == pytest.approx(30.0, abs=1e-9)  # |20 − 50|, float rounding only
    assert "delay=1 (±30.0 pts)" in robustness_table([s])


# -- G-code: G53 and G4 -------------------------------------------------------------------------

def test_g53_coordinates_are_machine_coordinates_with_no_offset():
    """RS274NGC/LinuxCNC: G53 moves in the machine (here: robot base frame) coordinates, the
    work offset and the G92 offset not applied; non-modal, the next line is in G55 again.
    G55 offset (200, 50, -400) mm, G54 (the origin) (100, 0, -300) mm:
    G0 X0 Y0 Z0 (G54)      -> machine (100, 0, -300) mm, the start;
    G55 G1 X10             -> X 200 + 10 = 210 mm (Y, Z unprogrammed: stay);
    G53 G1 X5 Z-20         -> machine (5, 0, -20) mm;
    G1 X10 (G55 again)     -> X 210 mm, Z stays -20 mm;
    G92 X0 there, G1 X1    -> X 211 mm;
    G53 G0 Y3              -> machine Y 3 mm (not 50 + 3), X stays 211 mm."""
    text = ("G21 G90\nG0 X0 Y0 Z0\nG55\nG1 X10 F600\nG53 G1 X5 Z-20\nG1 X10\nG92 X0\nG1 X1\n"
            "G53 G0 Y3\n")
    blocks = parse_program(text, "t.ngc", origin=np.array([0.1, 0.0, -0.3]),
                           work_offsets={"G55": [0.2, 0.05, -0.4]})
    ends = np.array([b.segment.end() for b in blocks])
    expect = np.array([[210, 0, -300], [5, 0, -20], [210, 0, -20], [211, 0, -20],
                       [211, 3, -20]]) * MM
    np.testing.assert_allclose(ends, expect, rtol=0, atol=1e-15)  # sums of exact mm: rounding


def test_two_g4_dwells_at_one_stop_add_up():
    """LinuxCNC executes each G4 P in turn: G4 P1 then G4 P2 at one stop rest the tool 1 + 2 =
    3 s. Program: G1 X10 (from X0), the two dwells, an M0 pause, G1 X20 at the same feed. The
    pause comes 3 s after the first dwell starts, the tool sits at X = 10 mm until then, and
    the two moves (same length, feed and limits, rest to rest) take the same time T, so the
    plan lasts 2 T + 3 s with T the first dwell's start time."""
    limits = MachineLimits(speed=1.0, accel=2 * G, jerk=2000.0)
    text = "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600\nG4 P1\nG4 P2\nM0\nG1 X20\n"
    plan = plan_text(text, limits, "t.ngc")
    ev = {e["kind"] + str(e["line"]): e for e in plan.events}
    t_move = ev["dwell4"]["time_s"]
    assert ev["pause6"]["time_s"] - t_move == pytest.approx(3.0, abs=1e-9)
    assert plan.duration == pytest.approx(2 * t_move + 3.0, abs=1e-9)
    t = t_move + np.array([0.0, 1.5, 2.9, 3.0])
    X = plan.sample_many(t)[0]
    np.testing.assert_allclose(X[:, 0], 10 * MM, rtol=0, atol=1e-12)  # at rest at X10


# -- workspace: cond(A) --------------------------------------------------------------------------

def _fd_inverse_jacobian(kin, X, h=1e-6):
    """A = ∂q/∂X by central differences of the inverse kinematics (error ~h² q''' ~1e-12)."""
    return np.column_stack([(kin.ik(X + h * e) - kin.ik(X - h * e)) / (2 * h)
                            for e in np.eye(3)])


def test_workspace_cond_is_sigma_max_over_sigma_min_of_dq_dx():
    """cond(A) = σ_max/σ_min of A = ∂q/∂X, so >= 1 everywhere, equal to the ratio of the
    singular values of A from finite differences of the IK at each grid point (2 x 2 x 2 grid
    of the Delta's box, off its symmetry axis); with bound = 1 (only an isotropic point would
    pass) no grid point qualifies and there is no box."""
    rob = pkm_pin.load_robot("delta")
    low, high = np.array([0.02, 0.01, -0.47]), np.array([0.06, 0.05, -0.43])
    rep = analyse_workspace(rob, low=low, high=high, counts=(2, 2, 2), bound=1.0)
    assert rep.reachable.all()
    for i, x in enumerate(rep.axes[0]):
        for j, y in enumerate(rep.axes[1]):
            for k, z in enumerate(rep.axes[2]):
                sv = np.linalg.svd(_fd_inverse_jacobian(rob.kin, np.array([x, y, z])),
                                   compute_uv=False)
                # FD error ~1e-10 relative (rounding eps |q|/h); 1e-7 is ample.
                assert rep.cond[i, j, k] == pytest.approx(sv[0] / sv[-1], rel=1e-7)
    assert np.all(rep.cond > 1.0)
    assert rep.box_low is None and rep.summary()["cond_A"]["min"] > 1.0


# -- model error: the grid -----------------------------------------------------------------------

X_GRID = np.array([0.03, 0.02, -0.45])
DIRS = {"rest": np.zeros(3), "+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0]),
        "+y": np.array([0, 1.0, 0]), "-y": np.array([0, -1.0, 0]),
        "+z": np.array([0, 0, 1.0]), "-z": np.array([0, 0, -1.0])}


def _grid(rep, split=None):
    return [r for r in rep.rows if r.case == "grid" and (split is None or r.split == split)]


def test_model_error_rms_plant_is_the_plants_whatever_the_split():
    """rms_plant is the RMS of τ_plant, the constrained plant's torque: the same samples give
    the same plant torques whatever the simplified model's forearm split, so the 1/2 and 2/3
    rows of one case report the same rms_plant (the models differ: their errors do not), and
    rel_rms = rms_err / rms_plant, rel_max = max_err / rms_plant."""
    rep = model_error("delta", accels_g=[1.0], payloads=[0.21], grid=X_GRID[None, :],
                      dt=0.05, progress=False)
    for case in ("cycle", "grid"):
        half, two3 = [r for r in rep.rows if r.case == case]
        assert (half.split, two3.split) == (0.5, pytest.approx(2.0 / 3.0, rel=1e-15))
        np.testing.assert_allclose(half.rms_plant, two3.rms_plant, rtol=1e-12)
        assert not np.allclose(half.rms_err, two3.rms_err, rtol=1e-3)
        for r in (half, two3):
            np.testing.assert_allclose(r.rel_rms, np.array(r.rms_err) / r.rms_plant, rtol=1e-12)
            np.testing.assert_allclose(r.rel_max, np.array(r.max_err) / r.rms_plant, rtol=1e-12)


def test_model_error_grid_directions_are_symmetric_pairs():
    """The grid's samples are rest and ±a along x, y and z. At zero velocity both torques are
    affine in the acceleration (τ = M q̈ + g, q̈ = A Ẍ), τ(d) = τ0 + a B d, so over the seven
    samples Σ τ² = 7 τ0² + 2 a² Σ_k (B e_k)²: the RMS² is even in a, f(a) = α + β a², and
    3 (f(3) − f(1)) = 8 (f(2) − f(1)) (f(2) − f(1) = 3β, f(3) − f(1) = 8β). A lone +z in place
    of −z adds a term linear in a and breaks it."""
    rep = model_error("delta", accels_g=[1.0, 2.0, 3.0], payloads=[0.21],
                      grid=X_GRID[None, :], dt=0.05, progress=False)
    rows = {r.accel_g: r for r in _grid(rep, split=0.5)}
    for attr in ("rms_plant", "rms_err"):
        f = {a: np.array(getattr(rows[a], attr)) ** 2 for a in (1.0, 2.0, 3.0)}
        gap = 3 * (f[3.0] - f[1.0]) - 8 * (f[2.0] - f[1.0])
        # Rounding only: ~1e-15 of f(3) per term, a few terms.
        np.testing.assert_allclose(gap, 0.0, atol=1e-11 * np.max(f[3.0]))


def test_model_error_grid_acceleration_is_in_g_of_9_81_m_s2():
    """At a = 1 G the grid's rms_plant is the RMS over the seven samples of the plant's inverse
    dynamics at zero velocity with Ẍ = 9.81 m/s² along each direction (q̈ = A Ẍ, A = ∂q/∂X
    from finite differences of the IK), and the worst case is where |τ_plant − τ_simp| is
    largest among those samples."""
    payload = 0.21
    rep = model_error("delta", accels_g=[1.0], payloads=[payload], grid=X_GRID[None, :],
                      dt=0.05, progress=False)
    row = _grid(rep, split=0.5)[0]
    rob = pkm_pin.load_robot("delta", payload=payload)
    simp = SimplifiedModel(rob.params, rob.kin, split=0.5, payload=payload)
    q, A = rob.kin.ik(X_GRID), _fd_inverse_jacobian(rob.kin, X_GRID)
    zero = np.zeros(3)
    tp = np.array([rob.plant.inverse_dynamics(q, zero, A @ (G * d)) for d in DIRS.values()])
    ts = np.array([simp.inverse_dynamics(q, zero, A @ (G * d)) for d in DIRS.values()])
    # q̈ from finite differences: ~1e-10 relative; the torques follow to ~1e-9.
    np.testing.assert_allclose(row.rms_plant, np.sqrt(np.mean(tp**2, axis=0)), rtol=1e-6)
    err = np.abs(tp - ts)
    k, j = np.unravel_index(np.argmax(err), err.shape)
    np.testing.assert_allclose(row.max_err, err.max(axis=0), rtol=1e-6)
    assert (row.worst["direction"], row.worst["joint"]) == (list(DIRS)[k], j + 1)


# -- metrics of a hand-built run -----------------------------------------------------------------

def _hand_run(X_d, qd, qd_meas):
    n = len(X_d)
    z3 = np.zeros((n, 3))
    meta = RunMeta(robot="delta", robot_params={}, payload_kg=0.0, controller="pidff",
                   gains={}, controller_model={}, scenario=None,
                   trajectory={"n_cycles": 1}, control_period_s=1e-3, sensors={}, seeds={},
                   friction=None, plant={}, torque_limit=23.0, redundancy_projection=False,
                   reference_peak_torque_nm=math.nan, replay=None, versions={},
                   complete=True, error=None)
    return Run(t=np.arange(n) * 1e-3, q=z3, qd=np.asarray(qd, float), q_meas=z3,
               qd_meas=np.asarray(qd_meas, float), q_d=z3, qd_d=z3, tau=z3 + 1.0, X=z3,
               X_meas=z3, X_d=np.asarray(X_d, float), residual=np.zeros(n),
               q_tree=np.zeros((n, 4)), rod_force=np.zeros((n, 1)),
               rod_force_internal=np.zeros((n, 1)), tau_internal=np.zeros((n, 0)), meta=meta)


def test_max_cartesian_error_is_the_largest_error_norm():
    """max_T_mm: the largest Cartesian error |X_d − X_meas| [mm]. Errors (3, 4, 0) mm and
    (0, 0, 4.5) mm: norms 5 and 4.5 mm, so 5 mm (the largest component is only 4.5 mm)."""
    run = _hand_run([[3 * MM, 4 * MM, 0], [0, 0, 4.5 * MM]], np.zeros((2, 3)), np.zeros((2, 3)))
    m = run.metrics()
    assert m.max_T_mm == pytest.approx(5.0, rel=1e-12)  # sqrt(9 + 16), rounding only
    assert m.rmse_T_mm == pytest.approx(math.sqrt((25 + 4.5**2) / 2), rel=1e-12)


def test_joint_speed_max_is_the_true_joint_speed():
    """joint_speed_max: the largest true joint speed |q̇| [rad/s], not the estimator's. True
    speeds peak at |−2.0| rad/s; the estimate overshoots to 3.5 rad/s: the figure is 2.0."""
    qd = [[0.5, -2.0, 1.0], [1.5, 0.0, -0.25]]
    qd_meas = [[0.5, -2.2, 1.0], [3.5, 0.0, -0.25]]
    run = _hand_run(np.zeros((2, 3)), qd, qd_meas)
    assert run.metrics().joint_speed_max == 2.0
