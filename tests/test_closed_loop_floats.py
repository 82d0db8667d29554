"""The closed loops' float shortcuts (sim/closed_loop.py, sim/generic_loop.py) against the array
operations they replace: the torque's finiteness test by one sum of its floats, and the
saturation's array operations only where an element is beyond the limit; and the checks around
them (controller_torque's conversions and refusals, eq. 52 and the internal part on the SPIDER4)."""

import numpy as np
import pytest
from helpers import Returns

import pkm_pin
from pkm_pin.models.kinematics import left_null_space
from pkm_pin.reference.trajectory import pick_and_place
from pkm_pin.sim.closed_loop import simulate
from pkm_pin.sim.reading import Reading


def bits(x):
    return np.asarray(x, dtype=float).view(np.uint64)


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
    measured pose, both by numpy's matrix products. The saturation is decided on the projected
    torque: sample 5's command is within the limit and its projection beyond, sample 6's the
    reverse (a command along N alone)."""
    from pkm_pin.studies.scenarios import scenario_plan

    robot = pkm_pin.load_robot("spider4")
    setup = robot.setup
    tr = scenario_plan(robot, setup, setup.scenarios[1]).discretize(
        setup.control_period).head(12)
    tr.to_joint_space(robot)
    rng = np.random.default_rng(4)
    sched = rng.normal(0.0, 1.0, (12, 4))
    sched[3] = [1e308, -1e308, 1e308, 0.0]  # beyond the limit after the projection too
    lim = 4.0

    class Known:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return sched[k].copy()

    def null_space(run, k):
        return left_null_space(robot.kin.inverse_jacobian(run.q_meas[k], run.X_meas[k]))

    # The measured pose at k depends on the torques before k only: set sample k's command
    # from a run of the schedule so far.
    N = null_space(simulate(robot, Known(), tr, torque_limit=lim), 5)
    cands = rng.uniform(-0.97 * lim, 0.97 * lim, (20000, 4))
    proj = cands - (cands @ N) @ N.T
    sched[5] = cands[np.argmax(np.abs(proj).max(axis=1))]
    N = null_space(simulate(robot, Known(), tr, torque_limit=lim), 6)
    sched[6] = 1.2 * lim * N[:, 0] / np.abs(N[:, 0]).max()
    run = simulate(robot, Known(), tr, torque_limit=lim)
    assert run.complete, run.meta.error
    projected = []
    for k in range(len(run.t)):
        N = null_space(run, k)
        s = sched[k]
        projected.append(s - N @ (N.T @ s))
        np.testing.assert_array_equal(bits(run.tau[k]), bits(np.clip(projected[k], -lim, lim)))
        np.testing.assert_array_equal(bits(run.tau_internal[k]), bits(N.T @ run.tau[k]))
    assert np.abs(sched[5]).max() < lim < np.abs(projected[5]).max()
    assert np.abs(projected[6]).max() < lim < np.abs(sched[6]).max()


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
