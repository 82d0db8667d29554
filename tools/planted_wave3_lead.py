# ruff: noqa: E501  (the probes are scripts kept as data, and a planted line stays one line)
"""Issue 26, item 3, wave 3, area ``lead``: realistic one-line bugs in two features the lead
added in session 7 (a setup file's ``[plant] integrator`` key with ``[plant] max_step`` now
optional, and ``control.base.controller_torque``'s one refusal of a torque that is not
``len(q)`` real numbers), written by a reviewer who read only their code and docs
(src/pkm_pin, docs/guide/robots.md, docstrings), never the tests. Loaded by
:func:`tools.planted_bugs.wave3`::

    python tools/planted_bugs.py --verify --wave 3 --features "plant integrator key" "torque refusal"
    python tools/planted_bugs.py --review --wave 3 --features "plant integrator key" "torque refusal" --timeout 600 --json docs/planted_wave3_lead.json
"""

#: (feature, bug, file under src/pkm_pin, the line's text (exactly once there), the planted text).
BUGS = [
    # -- [plant] integrator / max_step in a setup file, checked in studies.scenarios.plant_options --
    ("plant integrator key", "[plant] max_step looked up in the whole document, not the section (a setup's max_step ignored)",
     "description/setup.py",
     'if "max_step" in pl:',
     'if "max_step" in data:'),
    ("plant integrator key", "integrator left out of [plant]'s allowed keys (the documented key refused as unknown)",
     "description/setup.py",
     '_unknown_keys(pl, "plant", ("max_step", "integrator", "refresh"), source)',
     '_unknown_keys(pl, "plant", ("max_step", "refresh"), source)'),
    ("plant integrator key", "the string check's or written and (a number is a traceback, an empty name reaches the registry)",
     "description/setup.py",
     "if not isinstance(plant_integrator, str) or not plant_integrator.strip():",
     "if not isinstance(plant_integrator, str) and not plant_integrator.strip():"),
    ("plant integrator key", "an unregistered integrator's refusal does not name the setup file",
     "studies/scenarios.py",
     "f\"one of {', '.join(INTEGRATORS.names())}\", setup.file)",
     "f\"one of {', '.join(INTEGRATORS.names())}\", None)"),
    # -- controller_torque: a controller's exception -> ControllerError, a bad torque -> ParameterError --
    ("torque refusal", "only TypeError/ValueError of a controller become a ControllerError (an IndexError, the gain list of the wrong length, is a traceback)",
     "control/base.py",
     "except Exception as exc:\n        raise ControllerError(controller_label(controller),\n",
     "except (TypeError, ValueError) as exc:\n        raise ControllerError(controller_label(controller),\n"),
    ("torque refusal", "the torque's ControllerError names the run name only, not the user's module:Class",
     "control/base.py",
     'raise ControllerError(controller_label(controller),\n                              f"torque(',
     'raise ControllerError(controller_name(controller),\n                              f"torque('),
    ("torque refusal", "the torque's ControllerError prints the sample index as the time in s",
     "control/base.py",
     'f"torque({k}, q, qd) at t = {t:.6f} s", exc) from None',
     'f"torque({k}, q, qd) at t = {k:.6f} s", exc) from None'),
    ("torque refusal", "a torque of bools is taken as real numbers (True -> 1 N m)",
     "checks.py",
     'if arr.dtype.kind in "iuf":',
     'if arr.dtype.kind in "biuf":'),
]

#: The test files run on a feature's bugs, chosen by file NAME only (the reviewer had not read them).
TESTS = {
    "plant integrator key": ["tests/test_integrators_etd.py", "tests/test_robots.py", "tests/test_hardening.py"],
    "torque refusal": ["tests/test_own_controller.py", "tests/test_controllers.py", "tests/test_hardening_api.py"],
}

_PLANT = r'''
import copy
from pkm_pin.description.resources import robot_file
from pkm_pin.description.setup import parse_setup
from pkm_pin.exceptions import PkmError
from pkm_pin.description.quantities import read_toml
from pkm_pin.robot import load_robot
from pkm_pin.studies.scenarios import plant_options
path = str(robot_file("delta", "setup"))
base = read_toml(path)


def MS(x):
    return {"value": x, "unit": "s", "source": "probe"}


for plant in ({"max_step": MS(2e-4)}, {"integrator": "rk2"}, {"max_step": MS(5e-4), "integrator": "etd4"},
              {"integrator": 4}, {"integrator": ""}, {"integrator": "euler"}, {}):
    data = copy.deepcopy(base)
    data["plant"] = plant
    try:
        setup = parse_setup(data, 3, source=path)
        opts = plant_options(setup)
        print(plant, "->", opts)
    except PkmError as exc:
        print(plant, "refused:", type(exc).__name__, str(exc).replace(path, "<FILE>"))
    except Exception as exc:
        print(plant, "TRACEBACK", type(exc).__name__)
data = copy.deepcopy(base)
data["plant"] = {"integrator": "rk2", "max_step": MS(2.5e-4)}
setup = parse_setup(data, 3, source=path)
rob = load_robot("delta", setup=setup, **plant_options(setup))
print("plant", rob.plant.integrator, rob.plant.max_step)
'''
_TORQUE = r'''
import numpy as np
from pkm_pin.control.base import controller_torque
from pkm_pin.exceptions import PkmError


class Mine:
    name = "mine"

    def __init__(self, out=None, exc=None):
        self.out, self.exc = out, exc

    def reset(self, ctx):
        pass

    def torque(self, k, q, qd):
        if self.exc is not None:
            raise self.exc
        return self.out


q = np.zeros(3)
cases = [Mine(exc=IndexError("list index out of range")), Mine(exc=ZeroDivisionError("x")),
         Mine(exc=ValueError("bad")), Mine(out=[True, False, True]), Mine(out=[1.0, None, 2.0]),
         Mine(out="abc"), Mine(out=[1.0, 2.0]), Mine(out=[1, 2, 3]), Mine(out=np.array([0.5, -0.5, 1.0]))]
for c in cases:
    try:
        print("ok", controller_torque(c, 7, q, q, 0.0035).tolist())
    except PkmError as exc:
        print(type(exc).__name__, exc)
    except Exception as exc:
        print("TRACEBACK", type(exc).__name__, exc)
'''

PROBES = {"plant integrator key": _PLANT, "torque refusal": _TORQUE}

_NEW = "tests/test_contracts_wave3_lead.py"
#: For every bug, the one test that catches it: (written after the first measurement?, file, test).
CATCHERS = {
    "[plant] max_step looked up in the whole document, not the section (a setup's max_step ignored)":
        (True, _NEW, "test_plant_max_step_alone_is_read_from_the_plant_section"),
    "integrator left out of [plant]'s allowed keys (the documented key refused as unknown)":
        (False, "tests/test_integrators_etd.py", "test_setup_files_plant_integrator_is_the_runs_integrator"),
    "the string check's or written and (a number is a traceback, an empty name reaches the registry)":
        (False, "tests/test_integrators_etd.py", "test_an_unknown_plant_integrator_is_one_line_naming_the_file_and_key"),
    "an unregistered integrator's refusal does not name the setup file":
        (False, "tests/test_integrators_etd.py", "test_an_unknown_plant_integrator_is_one_line_naming_the_file_and_key"),
    "only TypeError/ValueError of a controller become a ControllerError (an IndexError, the gain list of the wrong length, is a traceback)":
        (True, _NEW, "test_a_controllers_index_error_is_one_line_with_the_time_of_its_sample"),
    "the torque's ControllerError names the run name only, not the user's module:Class":
        (False, "tests/test_own_controller.py", "test_a_controller_that_raises_is_one_line_naming_its_class"),
    "the torque's ControllerError prints the sample index as the time in s":
        (True, _NEW, "test_a_controllers_index_error_is_one_line_with_the_time_of_its_sample"),
    "a torque of bools is taken as real numbers (True -> 1 N m)":
        (False, "tests/test_hardening_api.py", "test_kinematics_arguments_that_are_not_real_numbers_name_the_parameter"),
}
