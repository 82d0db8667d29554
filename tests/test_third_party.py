"""The generic Mechanism/Plant on example-robot-data URDFs: with no closure the plant is
Pinocchio's ABA; with a loop closed on a serial arm, energy behaves as on the Delta."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pkm_pin.description.resources import example_robot_data_dir
from pkm_pin.description.sidefile import ClosureSpec
from pkm_pin.dynamics.mechanism import Mechanism
from pkm_pin.dynamics.plant import Plant

URDFS = {
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    # continuous joints: nq != nv, exercises the Lie-group integration path
    "double_pendulum": "double_pendulum_description/urdf/double_pendulum_continuous.urdf",
}


def _model(name):
    return pin.buildModelFromUrdf(str(example_robot_data_dir() / URDFS[name]))


@pytest.mark.parametrize("name", sorted(URDFS))
def test_open_chain_plant_is_aba(name, rng):
    model = _model(name)
    actuated = [model.names[j] for j in range(1, model.njoints)]
    plant = Plant(Mechanism(model, [], actuated))
    data = model.createData()
    for _ in range(5):
        q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq)) \
            if model.nq == model.nv else pin.normalize(model, rng.normal(size=model.nq))
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
        a_ref = pin.aba(model, data, q, v, tau)
        # No constraint: the KKT solve reduces to ABA, to round-off on O(10) accelerations.
        np.testing.assert_allclose(plant.acceleration(q, v, tau), a_ref, atol=1e-9)


def test_open_chain_step_matches_rk4_on_aba(rng):
    model = _model("double_pendulum")
    plant = Plant(Mechanism(model, [], [model.names[1], model.names[2]]))
    q0 = pin.normalize(model, rng.normal(size=model.nq))
    plant.reset(q0, np.zeros(model.nv))
    data = model.createData()

    def f(q, v):
        return pin.aba(model, data, q, v, np.zeros(model.nv))

    q, v, h = q0.copy(), np.zeros(model.nv), 1e-3
    for _ in range(200):
        plant.step(np.zeros(2), h)
        a1 = f(q, v)
        a2 = f(pin.integrate(model, q, 0.5 * h * v), v + 0.5 * h * a1)
        a3 = f(pin.integrate(model, q, 0.5 * h * (v + 0.5 * h * a1)), v + 0.5 * h * a2)
        a4 = f(pin.integrate(model, q, h * (v + 0.5 * h * a2)), v + h * a3)
        q = pin.integrate(model, q, h / 6 * (v + 2 * (v + .5 * h * a1) + 2 * (v + .5 * h * a2)
                                            + (v + h * a3)))
        v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    # Same RK4 written independently on ABA: identical to round-off accumulation (1e-10).
    np.testing.assert_allclose(plant.v, v, atol=1e-10)


def test_loop_closed_on_a_serial_arm_conserves_energy():
    """UR5 with its tool point pinned to the world (a ball joint): a 3-DOF closed chain."""
    model = _model("ur5")
    q0 = np.array([0.3, -1.2, 1.4, -0.8, 1.2, 0.4])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    tool = model.getFrameId("tool0")
    anchor = pin.Frame("anchor", 0, 0, pin.SE3(np.eye(3), data.oMf[tool].translation.copy()),
                       pin.FrameType.OP_FRAME)
    model.addFrame(anchor)
    mech = Mechanism(model, [ClosureSpec("pin", "tool0", "anchor")],
                     [model.names[j] for j in range(1, model.njoints)])
    assert mech.mobility_basis(q0).shape[1] == 3
    plant = Plant(mech, max_step=0.5e-3)
    v0 = mech.mobility_basis(q0) @ np.array([0.5, -0.3, 0.8])
    plant.reset(q0, v0)
    e0 = plant.energy()
    errs, kin_max = [], 0.0
    for _ in range(500):
        rep = plant.step(np.zeros(6), 1e-3)
        assert rep.drift <= 1e-6
        errs.append(plant.energy() - e0)
        kin_max = max(kin_max, mech.energy(plant.q, plant.v)[0])
    assert kin_max > 0.1  # it really moves (swings under gravity)
    # Same bound and reasoning as the Delta's energy test (RK4 truncation, 1e-5 of peak KE).
    assert np.abs(errs).max() < 1e-5 * kin_max
