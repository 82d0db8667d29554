"""Speed changes of issue 23 that must not change a result (no timing here: tools/bench_*.py)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import pkm_pin
from pkm_pin.robot import robot_setup
from pkm_pin.studies import scenarios as sc_mod


def _arrays(tr):
    return {k: getattr(tr, k) for k in sc_mod._TRAJ_ARRAYS}


def test_cached_reference_is_the_planned_one_and_keyed_by_every_input(monkeypatch):
    """A study's worker plans each distinct reference once (studies.scenarios._cached_reference).
    The cached one must be the planned one to the bit, not shared with a run that changes it,
    and a change of any input the reference depends on (the reading's cycle, the scenario's
    payload, the robot's geometry) must plan anew."""
    monkeypatch.setattr(sc_mod, "_REFERENCES", type(sc_mod._REFERENCES)())
    setup = robot_setup("delta")
    sc = sc_mod.get_scenario(setup, 1)
    robot = pkm_pin.load_robot("delta")
    planned = sc_mod.scenario_reference(robot, setup, sc, 1, "widened")
    for _ in range(2):  # planned, then from the cache
        got = sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
        got.q[:] = 0.0  # a run that writes into its reference must not reach the cache
        got.spec["n_cycles"] = -1
    third = sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
    assert len(sc_mod._REFERENCES) == 1 and third.spec == planned.spec
    for k, a in _arrays(planned).items():
        assert np.array_equal(a, getattr(third, k)), k
    calls = []
    real = sc_mod.scenario_reference

    def counting(*args, **kw):
        calls.append(args[2:])
        return real(*args, **kw)

    monkeypatch.setattr(sc_mod, "scenario_reference", counting)
    sc_mod._cached_reference("delta", robot, setup, sc, 1, "widened")
    assert calls == []  # the same inputs: from the cache
    fig8 = sc_mod._cached_reference("delta", robot, setup, sc, 1, "fig8")
    heavy = replace(sc, payload=sc.payload + 0.1)
    sc_mod._cached_reference("delta", pkm_pin.load_robot("delta", payload=heavy.payload), setup,
                        heavy, 1, "widened")
    longer = robot.params.with_(arm_length=robot.params.arm_length * 1.01)
    other = sc_mod._cached_reference("delta", pkm_pin.load_robot(params=longer, setup=setup), setup,
                                sc, 1, "widened")
    assert len(calls) == 3 and len(sc_mod._REFERENCES) == 4
    assert not np.array_equal(fig8.X, planned.X)
    assert not np.array_equal(other.q, planned.q)  # same path, other joints
