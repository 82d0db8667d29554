"""How the newer features reach the commands that use them (issue 26): retiming (its contract on a
line, then `pkm-pin trajectory --time-optimal`), the replay's magnification of compliant arms
(`pkm-pin replay --magnify`), the workspace analysis (`pkm-pin workspace`), and the SPIDER4's
recorded internal forces and eq. 52 in `simulate`. Expected values are worked out here by hand."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pinocchio as pin
import pytest
from helpers import compliant_robot

import pkm_pin
from pkm_pin.description import naming as nm
from pkm_pin.reference.motion import G0
from pkm_pin.reference.paths import Chunk, Line
from pkm_pin.reference.timelaw import DoubleS
from pkm_pin.reference.trajectory import Plan
from pkm_pin.ui.cli import main

# -- retiming -----------------------------------------------------------------------------------

#: The smoothing's box (retime_plan's default: a tenth of each move) plus its two padding cells
#: of the 400-cell grid lengthen a move by 10 to 10.25 %; the verification asks every peak
#: <= 99.7 % of its limit and scales ṡ by k to get there (s̈ by k²): a bang-bang at its
#: acceleration cap is slowed by 1/sqrt(0.997) at least, one at its speed cap by up to
#: 1/0.996 (the scaling rule's 0.999 margin included).
_SMOOTH_LOW, _SMOOTH_HIGH = 1.1 / math.sqrt(0.997), 1.1025 / 0.996 * 1.001


@pytest.mark.parametrize("speed, accel_g", [(10.0, 1.0), (0.5, 1.0)])
def test_time_optimal_line_is_the_bang_bang_time_then_smoothed(delta, speed, accel_g):
    """A 100 mm line of the Delta with only the Cartesian caps binding (torque 7 %, joint speed
    7 % of their limits, measured): the fastest motion is the bang-bang one, T* = 2 sqrt(L/a)
    (1 G: 0.2019 s) or, when the speed cap is reached, L/v + v/a (0.5 m/s: 0.2510 s).
    TOPP-RA's own time must be T* (1e-4: its 200-point grid; a constant-acceleration ṡ² is
    linear in s, exact on the grid); the smoothed plan lasts T* x 1.10-1.11 (the smoothing and
    margins above), is rest to rest, and its sampled motion keeps |Ẍ| <= a and |Ẋ| <= v, the
    binding one within 1 % of its cap."""
    a_cap, L = accel_g * G0, 0.1
    a, b = np.array([-0.05, 0.0, -0.45]), np.array([0.05, 0.0, -0.45])
    plan = Plan.chain([Chunk([Line(a, b)])], [DoubleS.plan(L, 0.3, 5.0, 100.0)], 0.0,
                      {"name": "line"})
    new, rep = plan.retime_time_optimal(delta, speed=speed, accel=a_cap)
    cruise = speed**2 / a_cap < L
    T = L / speed + speed / a_cap if cruise else 2.0 * math.sqrt(L / a_cap)
    assert rep.pieces[0].topp_duration == pytest.approx(T, rel=1e-4)
    assert _SMOOTH_LOW * T <= new.duration <= _SMOOTH_HIGH * T
    t = np.linspace(0.0, new.duration, 20_001)
    X, Xd, Xdd, _ = new.sample_many(t)
    np.testing.assert_allclose(X[[0, -1]], [a, b], atol=1e-12)
    assert np.linalg.norm(Xd[[0, -1]], axis=1).max() < 1e-9
    acc, vel = np.linalg.norm(Xdd, axis=1).max(), np.linalg.norm(Xd, axis=1).max()
    assert acc <= a_cap and vel <= speed
    assert (vel >= 0.99 * speed) if cruise else (acc >= 0.99 * a_cap)
    assert new.spec["timing"] == "time-optimal"


def test_cli_trajectory_time_optimal_retimes_the_program(tmp_path):
    """`pkm-pin trajectory --gcode line.ngc --time-optimal --accel-g 1`: the program's 100 mm at
    F600 would take 10 s as planned; retimed it is the 1 G bang-bang of 0.2019 s, smoothed
    (x 1.10-1.11), and the JSON's duration is that cycle, to one 1 ms sample."""
    prog = tmp_path / "line.ngc"
    prog.write_text("G21 G90\nG0 X-50 Y0 Z-450\nG1 X50 F600\n")
    out = tmp_path / "t.json"
    assert main(["-q", "trajectory", "--robot", "delta", "--gcode", str(prog), "--time-optimal",
                 "--accel-g", "1", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    to = data["feasibility"]["time_optimal"]
    T = 2.0 * math.sqrt(0.1 / G0)
    assert _SMOOTH_LOW * T <= to["cycle_time_s"] <= _SMOOTH_HIGH * T
    assert abs(data["duration_s"] - to["cycle_time_s"]) <= 1e-3
    assert data["spec"]["timing"] == "time-optimal"
    assert 0.99 <= to["peak_fraction_of_limit"]["accel"] <= 1.0


@pytest.mark.slow
def test_time_optimal_retiming_keeps_each_dwell_and_moves_the_events_with_the_motion(delta):
    """Documented: retiming is piece by piece, rest to rest, dwells kept. A program with a G4
    P0.5 after its first move and an exact-stop corner later (no dwell there): the retimed plan
    waits 0.5 s after the first move and not at the corner; each event (the dwell, M30's end)
    is at the end of the retimed move it followed, as in the program (an event is a stop)."""
    from pkm_pin.reference.gcode import MachineLimits, plan_text

    text = "G21 G90\nG0 X0 Y0 Z-450\nG1 X10 F600\nG4 P0.5\nG1 Y10\nG1 X0\nM30\n"
    plan = plan_text(text, MachineLimits.from_setup(delta.setup))
    gaps = [b.t0 - a.t1 for a, b in itertools.pairwise(plan.pieces)]
    assert gaps == [pytest.approx(0.5, abs=1e-12), 0.0]  # the program's, by its own plan
    new, _ = plan.retime_time_optimal(delta)
    p = new.pieces
    assert [b.t0 - a.t1 for a, b in itertools.pairwise(p)] == \
        [pytest.approx(0.5, abs=1e-12), pytest.approx(0.0, abs=1e-12)]
    assert new.duration == pytest.approx(sum(x.law.duration for x in p) + 0.5, abs=1e-12)
    times = {e["kind"]: e["time_s"] for e in new.spec["events"]}
    assert times["dwell"] == pytest.approx(p[0].t1, abs=1e-12)
    assert times["end"] == pytest.approx(new.duration, abs=1e-12)


# -- replay --magnify (compliance) ----------------------------------------------------------------

def test_cli_replay_magnify_draws_the_run_at_that_factor(tmp_path):
    """`pkm-pin replay RUN --html OUT --magnify 50` on a compliant run: the page is the replay
    at x50 (the same bytes as export_html(..., magnify=50): scenes are deterministic) and
    differs from the true-scale page; the run file carries the arms' compliance in SI, as the
    robot's parameters give it, so that the replay can rebuild the segmented arms."""
    pytest.importorskip("meshcat")
    from pkm_pin.control.registry import controller_for
    from pkm_pin.robot import robot_setup
    from pkm_pin.sim.closed_loop import simulate
    from pkm_pin.studies.scenarios import get_scenario, scenario_reference
    from pkm_pin.ui.viz import export_html

    robot = compliant_robot(max_step=5e-5)
    setup = robot_setup("delta")
    traj = scenario_reference(robot, setup, get_scenario(setup, 3), cycles=1).head(12)
    run = simulate(robot, controller_for(robot, "pidff"), traj)
    assert run.meta.robot_params["compliance"]["youngs_modulus"] == 69e9
    assert run.meta.robot_params["compliance"]["segments"] == 3
    path = tmp_path / "flex.npz"
    run.save(path)
    assert main(["-q", "replay", str(path), "--html", str(tmp_path / "x50.html"),
                 "--magnify", "50"]) == 0
    assert main(["-q", "replay", str(path), "--html", str(tmp_path / "x1.html")]) == 0
    page = (tmp_path / "x50.html").read_bytes()
    assert page == export_html(path, tmp_path / "ref.html", magnify=50).read_bytes()
    assert page != (tmp_path / "x1.html").read_bytes()
    assert b"arm deflection magnified x50" in page


# -- workspace ---------------------------------------------------------------------------------

def test_cli_workspace_reports_the_doubled_box_and_the_first_scenarios_path(tmp_path):
    """`pkm-pin workspace delta --counts 3 3 2 --json`: the grid is the setup box doubled about
    its centre (x, y in [-0.2, 0.2] m, z in [-0.55, -0.35] m); the path placed is scenario 1's
    widened pick-and-place cycle, whose x and y extents are its picks' and places' (x -90 ...
    50 mm, y 20 ... 80 mm, the setup file) and whose lowest point is the pick plane z = -470 mm."""
    out = tmp_path / "ws.json"
    assert main(["-q", "workspace", "delta", "--counts", "3", "3", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    np.testing.assert_allclose(data["grid"]["x"], [-0.2, 0.0, 0.2], atol=1e-15)
    np.testing.assert_allclose(data["grid"]["y"], [-0.2, 0.0, 0.2], atol=1e-15)
    np.testing.assert_allclose(data["grid"]["z"], [-0.55, -0.35], atol=1e-15)
    np.testing.assert_allclose(data["path_low"][:2], [-0.09, 0.02], atol=1e-9)
    np.testing.assert_allclose(data["path_high"][:2], [0.05, 0.08], atol=1e-9)
    assert data["path_low"][2] == pytest.approx(-0.47, abs=1e-9)
    low, high = data["box_low"], data["box_high"]
    inside = all(lo - 1e-12 <= pl and ph <= hi + 1e-12 for lo, hi, pl, ph in
                 zip(low, high, data["path_low"], data["path_high"], strict=True))
    assert data["path_fits"] is inside


# -- SPIDER4: the recorded internal forces, eq. 52 in simulate --------------------------------------

def _spider4_run(project):
    from pkm_pin.control.registry import controller_for
    from pkm_pin.sim.closed_loop import simulate
    from pkm_pin.studies.scenarios import scenario_plan

    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(setup.control_period)
    tr = tr.head(8).to_joint_space(robot)
    return robot, simulate(robot, controller_for(robot, "pidff"), tr, project_redundancy=project)


def test_simulate_records_internal_rod_forces_that_put_nothing_on_the_nacelle():
    """Without eq. 52, PIDFF's antagonistic torque loads the SPIDER4's rods: the run's recorded
    internal rod forces are large (tens of N) yet, being internal, exert no net force on the
    nacelle: sum_i f_i u_i = 0 (u_i: rod i from the plate to its elbow, from the recorded tree
    configuration), to 1e-6 of their size (the proximal regularisation). With the automatic
    choice (project_redundancy None: 4 actuators > 3 DOF) eq. 52 is applied and the recorded
    internal torque is round-off."""
    robot, run = _spider4_run(False)
    m, d = robot.mechanism.model, robot.mechanism.data
    f = run.rod_force_internal
    assert np.abs(f).max() > 3.0
    for k in range(len(run.t)):
        pin.framesForwardKinematics(m, d, run.q_tree[k])
        u = []
        for i in range(robot.n):
            for j in range(2):
                end = d.oMf[m.getFrameId(nm.rod_end(i, j))].translation
                elbow = d.oMi[m.getJointId(nm.rod_joint(i, j, 1))].translation
                u.append((elbow - end) / np.linalg.norm(elbow - end))
        np.testing.assert_allclose(f[k] @ np.array(u), 0.0, atol=1e-6 * np.abs(f).max())
    _, auto = _spider4_run(None)
    assert auto.meta.redundancy_projection is True
    assert np.abs(auto.tau_internal).max() < 1e-9 < np.abs(run.tau_internal).max()


def test_replay_colours_each_rod_by_its_own_recorded_prestress():
    """`pkm-pin replay` of a SPIDER4 run without eq. 52 colours rod k (the closure named in the
    side file, body "<name>_0") from orange to red by the RMS of its recorded internal force
    (documented in ui/viz.py): the rod of the largest RMS is the hot red (0.85, 0.05, 0.05)
    and the green channel, (1 - w) 0.55 + w 0.05 with w = RMS/max, falls as the RMS grows
    (within its 8-bit rounding). With eq. 52 there is no prestress: no rod is coloured."""
    pytest.importorskip("meshcat")
    import umsgpack

    from pkm_pin.ui.viz import build_scene

    def colours(run):
        rec = build_scene(run)
        out = {}
        for path in rec.order:
            if len(path) == 4 and path[:3] == ("meshcat", "pkm", "bodies"):
                node = rec._node(path)
                if node.object is not None:
                    out[path[3]] = umsgpack.unpackb(node.object)["object"]["materials"][0]["color"]
        return out

    robot, run = _spider4_run(False)
    names = [c.name + "_0" for c in robot.mechanism.closures]
    rms = np.sqrt(np.mean(run.rod_force_internal**2, axis=0))
    col = colours(run)
    hot = int(0.85 * 255) << 16 | int(0.05 * 255) << 8 | int(0.05 * 255)
    assert col[names[int(np.argmax(rms))]] == hot
    green = np.array([(col[n] >> 8) & 0xFF for n in names])
    expect = (1 - rms / rms.max()) * 0.55 + rms / rms.max() * 0.05
    np.testing.assert_allclose(green, np.floor(expect * 255), atol=1.0)
    _, auto = _spider4_run(None)
    plain = colours(auto)
    assert hot not in {plain[n] for n in names}
    assert len({plain[n] for n in names}) == 1  # every rod its URDF colour
