"""Issue 26, wave 3, area ``lead``: the contracts the first measurement of
tools/planted_wave3_lead.py found unasserted (docs/planted_wave3_lead.json).

- ``[plant] max_step`` of a setup file (docs/guide/robots.md: "sets the integrator's step",
  optional beside ``[plant] integrator``) is the step of the robot's runs.
- ``control.base.controller_torque``: an exception of ANY kind from a controller's own code is
  one ControllerError line naming the call and the time t [s] of its sample (not the sample
  index), through ``simulate`` (the paper's loop), ``pkm-pin simulate`` and ``track`` (the
  any-robot tracker).
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pytest
from helpers import delta_with_setup_section

import pkm_pin
from pkm_pin.exceptions import ControllerError

URDF = Path(__file__).resolve().parent.parent / "urdf"


#: A [plant] section with only a 0.5 ms max_step (the default is 1 ms: the two tell apart).
HALF_MS = '[plant]\nmax_step = { value = 0.5, unit = "ms", source = "t" }'


# -- [plant] max_step -------------------------------------------------------------------------

def test_plant_max_step_alone_is_read_from_the_plant_section(tmp_path):
    # 0.5 ms written in the file is 5e-4 s (SI inside); no integrator key: none is passed on
    # (the plant keeps its default). Exact up to the ms -> s conversion's rounding (rel 1e-12).
    from pkm_pin.description.setup import load_setup
    from pkm_pin.studies.scenarios import plant_options

    path = delta_with_setup_section(tmp_path, HALF_MS)
    opts = plant_options(load_setup(path, 3))
    assert set(opts) == {"max_step"} and opts["max_step"] == pytest.approx(5e-4, rel=1e-12)


def test_plant_max_step_of_a_setup_file_is_the_simulate_runs_step(tmp_path, monkeypatch):
    # Wiring: pkm-pin simulate builds the robot's plant with the setup's [plant] max_step; the
    # run file records it (meta.plant.max_step_s). The default is 1 ms: 0.5 ms tells them apart.
    from pkm_pin.sim.runs import Run
    from pkm_pin.ui.cli import main

    delta_with_setup_section(tmp_path, HALF_MS)
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    out = tmp_path / "r.npz"
    assert main(["simulate", "delta", "--scenario", "1", "--controller", "pidff", "--cycles",
                 "1", "--out", str(out), "-q"]) == 0
    assert Run.load(out).meta.plant["max_step_s"] == pytest.approx(5e-4, rel=1e-12)


# -- controller_torque: any exception of the controller's code, and the time it names ----------

class _RaisesAt:
    """Zero torque, then at sample ``at`` an exception a user's code really raises: a per-joint
    gain list one short (IndexError) or a dict key missing (KeyError)."""

    name = "raises-at"

    def __init__(self, at: int, kind: str):
        self.at, self.kind = at, kind
        self.kp = [800.0, 800.0]  # two gains for three joints

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        if k < self.at:
            return np.zeros(len(q))
        if self.kind == "index":
            return np.array([self.kp[i] * q[i] for i in range(len(q))])
        return np.zeros(len(q)) + {"Kp": 1.0}["Kd"]


def test_a_controllers_index_error_is_one_line_with_the_time_of_its_sample(delta):
    # Sample 3 at the setup's 1 kHz control period (urdf/delta.setup.toml: 1 ms, the paper's
    # §VI-A1b) is t = 3 ms from the reference's start at 0: "t = 0.003000 s", not "3.000000 s".
    from pkm_pin.studies.scenarios import scenario_plan

    setup = delta.setup
    assert setup.control_period == pytest.approx(1e-3, rel=1e-12)
    tr = scenario_plan(delta, setup, setup.scenarios[1]).discretize(
        setup.control_period).head(10).to_joint_space(delta)
    with pytest.raises(ControllerError) as err:
        pkm_pin.simulate(delta, _RaisesAt(3, "index"), tr)
    msg = str(err.value)
    assert "\n" not in msg
    assert "torque(3, q, qd) at t = 0.003000 s raised IndexError" in msg, msg


def test_the_any_robot_trackers_key_error_is_one_line_with_the_time_of_its_sample():
    # track() along t = 0.5 s + k ms: sample 2 is at 0.502 s (hand arithmetic).
    from pkm_pin.robot import load_closed_loop
    from pkm_pin.sim.generic_loop import track

    robot = load_closed_loop(URDF / "collection" / "gepetto" / "5bar_linkage_iso3d" / "robot.urdf")
    z = np.zeros((4, robot.n))
    with pytest.raises(ControllerError) as err:
        track(robot, _RaisesAt(2, "key"), 0.5 + np.arange(4) * 1e-3, z, z, z)
    assert "torque(2, q, qd) at t = 0.502000 s raised KeyError" in str(err.value), err.value


def test_pkm_pin_simulate_says_a_user_controllers_index_error_in_one_line(tmp_path, monkeypatch,
                                                                          capsys):
    # Wiring: a user's controller by import path whose torque() indexes a gain list one short
    # (an IndexError, not numpy's ValueError): exit 2 (bad input) and one line naming its
    # module:Class, the call and the time of sample 0, never a traceback.
    from pkm_pin.ui.cli import main

    mod = f"lead_ctl_{zlib.crc32(str(tmp_path).encode()):08x}"
    (tmp_path / f"{mod}.py").write_text(
        "class Short:\n"
        "    name = 'short'\n"
        "    def reset(self, ctx):\n"
        "        self.kp = [800.0, 800.0]\n"
        "    def torque(self, k, q, qd):\n"
        "        return [self.kp[i] * q[i] for i in range(len(q))]\n", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    code = main(["-q", "simulate", "delta", "--controller", f"{mod}:Short", "--cycles", "1",
                 "--out", str(tmp_path / "x.npz")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err and "Traceback" not in err, err
    assert f"({mod}:Short)" in err and "torque(0, q, qd) at t = 0.000000 s raised IndexError" \
        in err, err


def test_a_torque_of_bools_is_refused_naming_the_controller(delta):
    # "a torque that is not len(q) real numbers" is refused: True is not 1 N m (bool is not a
    # real number in pkm_pin.checks.is_real_number's contract).
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.studies.scenarios import scenario_plan

    class Bools:
        def reset(self, ctx):
            pass

        def torque(self, k, q, qd):
            return [True, False, True]

    setup = delta.setup
    tr = scenario_plan(delta, setup, setup.scenarios[1]).discretize(
        setup.control_period).head(5).to_joint_space(delta)
    with pytest.raises(ParameterError) as err:
        pkm_pin.simulate(delta, Bools(), tr)
    assert "controller Bools" in str(err.value) and "torque(0, q, qd)" in str(err.value)
    assert "of real numbers" in str(err.value)


def test_the_explorers_plant_is_the_setup_files_plant(tmp_path, monkeypatch):
    # The explorer's cycle runs the plant the setup's [plant] section describes, as every
    # scenario run does (a stiff compliant arm's 0.05 ms step; here rk2 and 0.5 ms, which no
    # default has: rk4 and 1 ms). Found while reviewing: the explorer built its plant with the
    # defaults.
    from pkm_pin.ui import explorer as ex

    delta_with_setup_section(tmp_path, '[plant]\nintegrator = "rk2"\n'
                             'max_step = { value = 0.5, unit = "ms", source = "t" }')
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(tmp_path))
    e = ex.DeltaExplorer(controller="pidff", accel_g=2.5)
    run = e.update(accel_g=2.5)
    assert run.meta.plant["integrator"] == "rk2"
    assert run.meta.plant["max_step_s"] == pytest.approx(5e-4, rel=1e-12)
