"""The registry of controllers, and controllers built from a robot's setup file."""

from __future__ import annotations

from dataclasses import fields

from ..exceptions import ParameterError
from ..models.simplified import SimplifiedModel
from ..registry import Registry
from .base import Controller
from .gains import Gains, joint_side_gains
from .imported import build_imported, is_import_path
from .laws import CTSTSMC, FFSTSMC, PIDFF

CONTROLLERS: Registry[type[Controller]] = Registry(
    "controller", "or name your own by import path 'module:Class' (docs/controllers.md)")
for _cls in (PIDFF, CTSTSMC, FFSTSMC):
    CONTROLLERS.register(_cls.name, _cls)


def make_controller(name: str, model: SimplifiedModel, gains: Gains,
                    anti_windup: str = "off") -> Controller:
    """A controller by name with explicit gains (and anti-windup, see
    :mod:`pkm_pin.control.base`).

    Raises:
        UnknownNameError: unknown name (lists the nearest and the valid ones).
        ParameterError: gains of the wrong class.
    """
    return CONTROLLERS.get(name)(model, gains, anti_windup=anti_windup)


def file_gains_at_joint(setup, name: str) -> dict:
    """Controller ``name``'s gains in the setup file (``[gains.<name>]``) as the law takes
    them, at the joint: converted by the law's exponents when the file says ``[gains] side =
    "motor"``. Overrides and scales of these gains act on the converted values.

    Raises:
        ParameterError: motor-side gains for a law without ``MOTOR_TO_JOINT`` exponents.
    """
    values = dict(setup.gain_table(name).values)
    if setup.gains_side == "motor":  # the file's gains act at the motor: the law's exponents
        exps = getattr(CONTROLLERS.get(name), "MOTOR_TO_JOINT", None)
        if exps is None:
            raise ParameterError("gains.side", "motor", f"{name} has no MOTOR_TO_JOINT "
                                 "exponents to convert motor-side gains", setup.file)
        values = joint_side_gains(exps, values, setup.gear_ratio)
    return values


def setup_gains(robot, name: str, overrides: dict | None = None) -> Gains:
    """The joint-side gains of controller ``name`` from the robot's setup file
    (``[gains.<name>]``; converted by the law's exponents when the file says ``[gains] side =
    "motor"``), with ``overrides`` (gain -> joint-side value) replacing those gains.

    Raises:
        UnknownNameError: unknown controller.
        ParameterError: the setup has no gains for it, or they do not fit its gain class (names
            the file and the key).
    """
    cls = CONTROLLERS.get(name)
    setup = robot.require_setup(f"the {name} gains")
    table = setup.gain_table(name)
    expected = [f.name for f in fields(cls.gains_type)]
    given = sorted(table.values)
    if sorted(expected) != given:
        raise ParameterError(f"gains.{name}", given, f"{name} takes exactly {expected}",
                             setup.file)
    values = file_gains_at_joint(setup, name)
    for g, v in (overrides or {}).items():
        if g not in expected:
            raise ParameterError(f"gains.{name}.{g}", v, f"unknown gain: {name} takes "
                                 f"{expected}")
        values[g] = v
    try:
        gains = cls.gains_type(**values)
        gains.for_joints(robot.n)
    except ParameterError as exc:
        raise ParameterError(f"gains.{name}", values, exc.allowed,
                             None if overrides else setup.file) from exc
    return gains


def controller_for(robot, name: str, model: SimplifiedModel | None = None,
                   anti_windup: str = "off", gains: dict | None = None):
    """Controller ``name`` on ``model`` (default: the robot's simplified model): a registered
    one with the robot's gains (its setup file; ``gains`` replaces some of them), or an import
    path ``module:Class`` built as ``Class(**gains)`` (:mod:`pkm_pin.control.imported`)."""
    if is_import_path(name):
        return build_imported(name, gains, anti_windup)
    return make_controller(name, robot.simplified if model is None else model,
                           setup_gains(robot, name, gains), anti_windup)
