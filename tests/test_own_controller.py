"""A controller of the user's own: the public protocol (reset(ctx), torque(k, q, qd)), the
optional Controller helper, controllers by import path 'module:Class' in simulate, reproduce and
studies, and the cache key that follows the controller's source file."""

from __future__ import annotations

import numpy as np
import pytest

import pkm_pin
from pkm_pin.control import PIDFF, Controller, PIDGains
from pkm_pin.robot import setup_friction
from pkm_pin.studies.scenarios import scenario_plan


class PlainPDFF:
    """No base class, no registration: PD + the context's feedforward."""

    def __init__(self, Kp, Kd):
        self.Kp, self.Kd = np.asarray(Kp, float), np.asarray(Kd, float)
        self.gains = {"Kp": Kp, "Kd": Kd}

    def reset(self, ctx):
        self.ref, self.ff = ctx.reference, ctx.feedforward
        assert ctx.reference.t is not None and ctx.reference.X.shape[1] == 3
        assert ctx.period > 0 and ctx.torque_limit > 0 and ctx.model is not None

    def torque(self, k, q, qd):
        return self.ff[k] + self.Kp * (self.ref.q[k] - q) + self.Kd * (self.ref.qd[k] - qd)


def _short(robot, sc_id, seconds):
    setup = robot.setup
    k = int(round(seconds / setup.control_period))
    tr = scenario_plan(robot, setup, setup.scenarios[sc_id]).discretize(setup.control_period)
    return tr.head(k).to_joint_space(robot)


def _same_record(a, b):
    """Everything the loop records from the torque on, bit for bit."""
    for name in ("tau", "q", "X", "rod_force", "rod_force_internal", "tau_internal"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.metrics() == b.metrics()
    assert a.meta.reference_peak_torque_nm == b.meta.reference_peak_torque_nm
    assert a.meta.controller_model == b.meta.controller_model


@pytest.mark.parametrize("robot_name, seconds", [("delta", 0.3), ("spider4", 0.08)])
def test_a_plain_object_is_recorded_as_the_shipped_law_it_equals(robot_name, seconds):
    """PD + feedforward written as a plain object equals PIDFF with Ki = 0 term for term
    (Ki·∫e adds exactly 0.0), so the loop must record the same run bit for bit: the torques, the
    states, E_Γ, saturation, the feedforward's peak and, on the redundant SPIDER4 (eq. 52 after
    torque()), the internal torque and the rod forces it causes."""
    robot = pkm_pin.load_robot(robot_name, friction=setup_friction(
        pkm_pin.robot.robot_setup(robot_name)))
    tr = _short(robot, 1 if robot_name == "delta" else 2, seconds)
    kp, kd = (800.0, 4.0) if robot_name == "delta" else (3500.0, 40.0)
    shipped = pkm_pin.simulate(robot, PIDFF(robot.simplified, PIDGains(Kp=kp, Kd=kd, Ki=0.0)),
                               tr)
    own = pkm_pin.simulate(robot, PlainPDFF(kp, kd), tr)
    assert own.complete and shipped.complete
    _same_record(own, shipped)
    assert own.meta.controller == "PlainPDFF"
    assert own.meta.gains == {"Kp": kp, "Kd": kd}
    if robot_name == "spider4":
        assert own.meta.redundancy_projection and own.metrics().internal_torque_rms < 1e-9


def test_the_controller_helper_needs_no_private_hook_and_gives_the_feedforward(delta):
    """Subclassing Controller: only torque() is written; has_feedforward = True fills self.ff
    with the context's feedforward (the model's torque along the reference)."""

    class FFOnly(Controller):
        name = "ff-only"
        has_feedforward = True

        def torque(self, k, q, qd):
            return self.ff[k]

    tr = _short(delta, 1, 0.1)
    ctl = FFOnly()
    run = pkm_pin.simulate(delta, ctl, tr)
    hand = delta.simplified.inverse_dynamics_many(tr.q, tr.qd, tr.qdd)
    np.testing.assert_allclose(ctl.ff, hand, rtol=0, atol=1e-12)  # same call: round-off only
    # Open loop: the applied torque is the feedforward itself (unsaturated at the Delta's 23 N m).
    np.testing.assert_array_equal(run.tau, ctl.ff)
    assert run.meta.controller == "ff-only" and ctl.model is delta.simplified


def test_a_torque_of_the_wrong_shape_is_one_line(delta):
    class Bad:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return np.zeros(2)

    with pytest.raises(pkm_pin.exceptions.ParameterError, match=r"controller Bad.*shape \(3,\)"):
        pkm_pin.simulate(delta, Bad(), _short(delta, 1, 0.01))
