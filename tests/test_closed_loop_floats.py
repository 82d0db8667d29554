"""The closed loop's float shortcuts (sim/closed_loop.py) against the array operations they
replace: the finiteness test by one sum, the saturation skipped where nothing is beyond the
limit, and N @ c for the SPIDER4's one internal direction."""

import numpy as np
import pytest

import pkm_pin
from pkm_pin.models.kinematics import left_null_space
from pkm_pin.reference.trajectory import pick_and_place
from pkm_pin.sim.closed_loop import _dot, simulate
from pkm_pin.sim.reading import Reading


def bits(x):
    return np.asarray(x, dtype=float).view(np.uint64)


def test_the_float_dot_and_products_are_numpys_to_the_bit():
    """N from left_null_space of random 4 x 3 matrices (the loop's arrays, its layout)."""
    rng = np.random.default_rng(5)
    for _ in range(20000):
        N = left_null_space(rng.normal(size=(4, 3)))
        tau = rng.normal(size=4) * 10.0 ** rng.integers(-6, 6, 4)
        n_l = N[:, 0].tolist()
        c = N.T @ tau
        assert bits(_dot(n_l, tau.tolist())) == bits(c[0])
        np.testing.assert_array_equal(bits([x * c[0] for x in n_l]), bits(N @ c))
        np.testing.assert_array_equal(
            bits([t - x * c[0] for t, x in zip(tau.tolist(), n_l, strict=True)]),
            bits(tau - N @ c))
    assert bits(_dot([-1.0, -1.0], [0.0, 0.0])) == bits(np.array([-1.0, -1.0]) @ np.zeros(2))


LIM = 2.0  # [N m], the run's limit
#: The torques the controller returns, one row a period: inside, beyond either side, exactly at
#: the limit, zeros' signs, and finite values whose sum overflows (the one-sum finiteness test
#: must fall back to the element test there, not stop the run).
SCHEDULE = np.array([[0.5, -0.25, 0.0], [3.0, -0.1, 0.2], [-7.0, 9.0, 1.0], [LIM, -LIM, 1.9],
                     [1e308, 1e308, -0.0], [-1e308, -1e308, 0.3], [0.1, 0.2, -0.3],
                     [2.0000000000000004, -1.0, 0.0]] * 3)


class BufferController:
    """Returns its own array, overwritten at each call (allowed: the loop must copy it)."""

    def __init__(self, bad_at=None):
        self.buf = np.zeros(3)
        self.bad_at = bad_at

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        self.buf[:] = SCHEDULE[k]
        if k == self.bad_at:
            self.buf[0] = np.inf
        return self.buf


@pytest.fixture(scope="module")
def delta_ref():
    robot = pkm_pin.load_robot("delta")
    tr = pick_and_place(2.5, 1.5, robot.setup).discretize(1e-3, robot).head(len(SCHEDULE))
    return robot, tr


@pytest.mark.parametrize("delay", [0, 1])
def test_the_applied_torque_is_the_clipped_command_to_the_bit(delta_ref, delay):
    robot, tr = delta_ref
    run = simulate(robot, BufferController(), tr, torque_limit=LIM, reading=Reading(delay=delay))
    assert run.complete, run.meta.error
    clipped = np.clip(SCHEDULE, -LIM, LIM)  # np.clip, independent of the loop's code
    expected = clipped if delay == 0 else np.vstack([clipped[:1], clipped[:-1]])
    np.testing.assert_array_equal(bits(run.tau), bits(expected))


def test_a_non_finite_torque_still_ends_the_run_with_its_line(delta_ref):
    robot, tr = delta_ref
    run = simulate(robot, BufferController(bad_at=5), tr, torque_limit=LIM)
    assert not run.complete and len(run.t) == 5
    assert run.meta.error == ("controller BufferController returned a non-finite torque "
                              "[inf, -1e+308, 0.3] N m at t = 0.005000 s")


def test_plate_position_is_the_plate_poses_translation_in_its_own_array(delta_ref):
    robot = delta_ref[0]
    rng = np.random.default_rng(2)
    q0 = robot.plant.q.copy()
    for _ in range(50):
        q1, q2 = (q0 + rng.normal(0.0, 0.1, q0.shape) for _ in range(2))
        a = robot.plate_position(q1)
        kept = a.copy()
        np.testing.assert_array_equal(bits(a), bits(robot.plate_pose(q1).translation))
        robot.plate_position(q2)  # the data moved on: a is not a view of it
        np.testing.assert_array_equal(bits(a), bits(kept))


class Returns:
    """A controller returning a given value (a float64 array of one shape or another, float32,
    integers, a list)."""

    def __init__(self, value):
        self.value = value

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        return self.value


def test_controller_torque_keeps_its_checks_and_conversions():
    from pkm_pin.control.base import controller_torque
    from pkm_pin.exceptions import ParameterError

    q = np.zeros(3)
    ok = np.array([1.0, -2.0, 0.5])
    assert controller_torque(Returns(ok), 0, q, q, 0.0) is ok  # a float64 (3,) array as is
    for value in (ok.astype(np.float32), np.array([1, -2, 0]), [1.0, -2.0, 0.5], (1, 2, 3)):
        out = controller_torque(Returns(value), 0, q, q, 0.0)
        assert out.dtype == np.float64 and out.shape == (3,)
        np.testing.assert_array_equal(out, np.asarray(value, dtype=float))
    for value, shown in ((np.zeros(4), "(4,)"), (np.zeros((3, 1)), "(3, 1)"),
                         (np.zeros((1, 3)), "(1, 3)"), (np.array(1.0), "()")):
        with pytest.raises(ParameterError) as err:
            controller_torque(Returns(value), 4, q, q, 0.0)
        assert str(err.value).count("\n") == 0
        assert "controller Returns" in str(err.value) and "torque(4, q, qd)" in str(err.value)
        assert shown in str(err.value) and "must return an array of shape (3,)" in str(err.value)


def test_spider4_eq52_and_internal_part_are_the_matrix_forms_to_the_bit():
    """The SPIDER4 (4 actuators, 3 DOF), a controller of known torques: the applied torque is
    np.clip(τ - N (Nᵀ τ)) and the recorded internal part Nᵀ τ_applied, N from the recorded
    measured pose, both by numpy's matrix products."""
    from pkm_pin.studies.scenarios import scenario_plan

    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(
        setup.control_period).head(12)
    tr.to_joint_space(robot)
    sched = np.random.default_rng(4).normal(0.0, 3.0, (12, 4))
    sched[3] = [1e308, -1e308, 1e308, 0.0]  # beyond the limit after the projection too

    class Known:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return sched[k].copy()

    lim = 4.0
    run = simulate(robot, Known(), tr, torque_limit=lim)
    assert run.complete, run.meta.error
    for k in range(len(run.t)):
        N = left_null_space(robot.kin.inverse_jacobian(run.q_meas[k], run.X_meas[k]))
        s = sched[k]
        np.testing.assert_array_equal(bits(run.tau[k]), bits(np.clip(s - N @ (N.T @ s), -lim, lim)))
        np.testing.assert_array_equal(bits(run.tau_internal[k]), bits(N.T @ run.tau[k]))


def test_the_generic_loop_applies_the_clipped_command_to_the_bit():
    from pkm_pin.description.resources import robots_dir
    from pkm_pin.robot import load_closed_loop
    from pkm_pin.sim.generic_loop import track

    robot = load_closed_loop(str(robots_dir() / "collection" / "gepetto" / "5bar_linkage_iso3d"
                                 / "robot.urdf"))
    n = robot.n
    q0 = robot.plant.q_act
    sched = np.array([[0.01, -0.02], [3.0, -0.01], [-7.0, 0.05], [0.1, -0.1], [1e308, -1e308],
                      [0.0, -0.0]])[:, :n]

    class Buffer:
        buf = np.zeros(n)

        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            self.buf[:] = sched[k]
            return self.buf

    t = np.arange(len(sched)) * 1e-3
    q_d = np.tile(q0, (len(t), 1))
    z = np.zeros_like(q_d)
    run = track(robot, Buffer(), t, q_d, z, z, torque_limit=0.1)
    assert run.error is None, run.error
    np.testing.assert_array_equal(bits(run.tau), bits(np.clip(sched, -0.1, 0.1)))
