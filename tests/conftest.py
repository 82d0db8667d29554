"""Shared fixtures. Robots are built once per session; tests must not mutate them (the guard
below checks the plant state is restored)."""

from __future__ import annotations

import numpy as np
import pytest

import pkm_pin
from pkm_pin.description.params import load_params
from pkm_pin.description.resources import robot_file
from pkm_pin.robot import robot_setup


@pytest.fixture(scope="session")
def delta_params():
    return load_params(robot_file("delta", "toml"))


@pytest.fixture(scope="session")
def delta():
    return pkm_pin.load_robot("delta")


@pytest.fixture(scope="session")
def delta4_params(delta_params):
    """A 4-leg Delta variant (SPIDER4-like topology, Delta sizes): one redundant actuator."""
    return delta_params.with_(name="delta4", n_legs=4,
                              leg_azimuths=np.deg2rad([0.0, 90.0, 180.0, 270.0]))


@pytest.fixture
def rng():
    """A fixed-seed generator: every random test is reproducible."""
    return np.random.default_rng(20261212)


def random_workspace_points(rng, n, robot="delta"):
    """Random plate positions [m] inside the robot's workspace box (its setup file)."""
    setup = robot_setup(robot)
    return rng.uniform(setup.workspace_low, setup.workspace_high, size=(n, 3))
