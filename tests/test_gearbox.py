"""The side of the gearbox Table III's gains act on: each law's motor-to-joint conversion, the
setup file's [gains] side, and the study factor gains.side."""

from __future__ import annotations

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from pkm_pin.control import CTSTSMC, FFSTSMC, PIDFF, JointReference, PIDGains, STSMCGains
from pkm_pin.control.gains import joint_side_gains
from pkm_pin.control.registry import setup_gains
from pkm_pin.description.quantities import read_toml
from pkm_pin.description.resources import robot_file
from pkm_pin.description.setup import parse_setup
from pkm_pin.exceptions import ParameterError

N = 22.0  # the SPIDER4's gear ratio


class _MotorKin:
    def __init__(self, kin):
        self.kin, self.n = kin, kin.n

    def fk(self, theta, tol=1e-9):
        return self.kin.fk(np.asarray(theta) / N, tol=tol)


class MotorSideModel:
    """The simplified model seen from the motors: θ = N q, Γ_m = Γ / N, so M_m = M / N²,
    C_m = C / N² (C_m θ̇ = C q̇ / N) and G_m = G / N."""

    def __init__(self, model):
        self.m, self.kin = model, _MotorKin(model.kin)

    def M_C_G(self, theta, thetad, X):
        M, C, G = self.m.M_C_G(np.asarray(theta) / N, np.asarray(thetad) / N, X)
        return M / N**2, C / N**2, G / N


TABLE_III = {  # the SPIDER4's gains, read as motor-side here
    PIDFF: PIDGains, FFSTSMC: STSMCGains, CTSTSMC: STSMCGains}
VALUES = {PIDFF: {"Kp": 3500.0, "Kd": 40.0, "Ki": 1500.0},
          FFSTSMC: {"Lambda": 90.0, "K1": 7.5, "K2": 5.0, "K3": 25.0},
          CTSTSMC: {"Lambda": 80.0, "K1": 3.0, "K2": 2.0, "K3": 18.0}}


@pytest.mark.parametrize("law", [PIDFF, FFSTSMC, CTSTSMC])
def test_motor_side_law_on_motor_signals_is_the_converted_law_on_joint_signals(delta, law):
    """Each law run with motor-side gains on motor-side signals (θ = N q, the model seen from
    the motor, the feedforward Γ_ff / N) gives N times less torque than the same law with the
    converted gains on the joint-side signals, at every sample, integrators included. The
    signals are random errors around a moving reference, so s changes sign and |s|^½ and the
    sign terms are exercised; the tolerance is round-off of sums of ~1e3-N m terms."""
    rng = np.random.default_rng(22)
    model = delta.simplified
    k_n, dt = 60, 4e-4
    t = np.arange(k_n) * dt
    q0 = delta.ik(np.array([0.02, -0.01, -0.45]))
    qd_ = q0 + 0.05 * np.sin(2 * np.pi * 3 * t)[:, None] * np.array([1.0, -0.5, 0.3])
    vd = np.gradient(qd_, dt, axis=0)
    ad = np.gradient(vd, dt, axis=0)
    q = qd_ + rng.normal(scale=2e-4, size=qd_.shape)
    v = vd + rng.normal(scale=2e-2, size=vd.shape)
    ff = model.inverse_dynamics_many(qd_, vd, ad)
    gains_type = TABLE_III[law]
    joint = law(model, gains_type(**joint_side_gains(law.MOTOR_TO_JOINT, VALUES[law], N)))
    motor = law(MotorSideModel(model), gains_type(**VALUES[law]))
    joint.reset(JointReference(qd_, vd, ad), dt, feedforward=ff if law is not CTSTSMC else None)
    motor.reset(JointReference(N * qd_, N * vd, N * ad), dt,
                feedforward=ff / N if law is not CTSTSMC else None)
    tj = np.array([joint.torque(k, q[k], v[k]) for k in range(k_n)])
    tm = np.array([motor.torque(k, N * q[k], N * v[k]) for k in range(k_n)])
    assert np.abs(tj).max() > 0.1  # a real torque, not zeros (the Delta: ~1 N m)
    np.testing.assert_allclose(tj, N * tm, rtol=1e-10, atol=1e-9 * np.abs(tj).max())


def _spider_setup(side: str | None, ratio: bool = True):
    data = copy.deepcopy(read_toml(robot_file("spider4", "setup")))
    if side is None:
        del data["gains"]["side"]
    else:
        data["gains"]["side"]["value"] = side
    if not ratio:
        del data["gains"]["gear_ratio"]
    return parse_setup(data, 4, "spider4.setup.toml")


def test_the_setup_file_says_the_side_and_motor_side_gains_are_converted():
    """[gains] side = "motor": the gains the laws get are Table III's times 22², 22^1.5, 22 (or,
    for eq. 19, / √22 and / 22), computed here by hand."""
    joint, motor = _spider_setup("joint"), _spider_setup("motor")
    assert joint.gains_side == "joint" and motor.gains_side == "motor" and motor.gear_ratio == N
    assert "assumed" in joint.gains_side_source

    def gains(setup, name):
        return setup_gains(SimpleNamespace(require_setup=lambda what: setup, n=4), name)

    assert gains(joint, "pidff").Kp[0] == 3500.0
    p = gains(motor, "pidff")
    np.testing.assert_allclose([p.Kp[0], p.Kd[0], p.Ki[0]], [1694000.0, 19360.0, 726000.0])
    f = gains(motor, "ff-st-smc")
    np.testing.assert_allclose([f.Lambda[0], f.K1[0], f.K2[0], f.K3[0]],
                               [90.0, 3630.0, 5.0 * 103.18914671611546, 550.0])
    c = gains(motor, "ct-st-smc")
    np.testing.assert_allclose([c.Lambda[0], c.K1[0], c.K2[0], c.K3[0]],
                               [80.0, 3.0, 2.0 / 4.69041575982343, 18.0 / 22.0])
    assert _spider_setup(None).gains_side == "joint"  # default
    with pytest.raises(ParameterError, match=r"gains\.side.*allowed: \['joint', 'motor'\]"):
        _spider_setup("arm")
    with pytest.raises(ParameterError, match=r"motor-side gains need gains\.gear_ratio"):
        _spider_setup("motor", ratio=False)


def test_gains_side_is_a_study_factor(tmp_path):
    """A study over gains.side: its cases carry the side, the case's setup is converted, and a
    robot without a gear ratio (the direct-drive Delta) refuses the factor."""
    from pkm_pin.studies.scenarios import _case_files
    from pkm_pin.studies.study import load_study

    def study(robot):
        f = tmp_path / f"{robot}.toml"
        f.write_text(f'[study]\nrobot = "{robot}"\nscenarios = [1]\ncontrollers = ["pidff"]\n'
                     'design = "full-factorial"\ncycles = 1\n[factors]\n'
                     '"gains.side" = ["joint", "motor"]\n')
        return f

    st = load_study(study("spider4"))
    assert [c.overrides for c in st.cases] == [{"gains.side": "joint"}, {"gains.side": "motor"}]
    setup, _, _ = _case_files("spider4", "pidff", None, {"gains.side": "motor"})
    assert setup.gains_side == "motor"
    robot = SimpleNamespace(require_setup=lambda what: setup, n=4)
    assert setup_gains(robot, "pidff").Kp[0] == pytest.approx(3500.0 * 484)
    with pytest.raises(ParameterError, match=r"factors\.gains\.side.*needs gains\.gear_ratio"):
        load_study(study("delta"))
