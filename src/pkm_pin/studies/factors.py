"""Study factors beyond the reading: the gains and the robot's own facts.

A factor name is one of

* a field of the reading (:mod:`pkm_pin.sim.reading`), e.g. ``velocity``;
* ``gains.<controller>.<gain>``: one gain of one controller (e.g. ``gains.ff-st-smc.K1``,
  ``gains.my_ctl:PDGravity.Kp``), its value in the gain's unit;
* ``gains.<controller>.*``: a factor on every gain of that controller (1: as given);
* ``gains.*``: a factor on every gain of every controller of the study (the tuning level,
  the same for all; combined with a controller's own ``gains.<controller>.*`` by product);
* ``gains.side``: the side of the gearbox the setup's gains act on, ``"joint"`` or
  ``"motor"`` (``[gains] side`` of the setup file; converted by each law's exponents);
* ``setup.<key>`` or ``robot.<key>``: a numeric value of the robot's setup file
  (``<robot>.setup.toml``) or parameter file (``<robot>.toml``), by its dotted key as it stands
  in the file (``setup.friction.coulomb``, ``robot.plate.payload_mass``), *in the file's unit*
  (the ``unit`` beside it: mm stays mm); a number for a per-joint list sets every joint.

Every key is checked against the robot's files when the study is read (an unknown key lists the
nearest names; a non-numeric value is refused with its key). A case carries its overrides
(``CaseSpec.overrides``: factor -> value): they are part of its cache key and of the table's
columns. :func:`apply` builds the case's setup and parameters from the files with the overrides
set, then validated as the files are (:func:`~pkm_pin.description.setup.parse_setup`,
:func:`~pkm_pin.description.params.parse_params`); the robot is then built from the parameters
in memory (its URDF generated) when a ``robot.`` key is overridden.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from ..description.quantities import read_toml
from ..description.resources import robot_file
from ..exceptions import ParameterError, did_you_mean
from ..sim.reading import Reading

#: The gearbox-side factor and its levels.
SIDE_FACTOR = "gains.side"
#: The factor on every controller's gains.
ALL_SCALE = "gains.*"
SIDES = ("joint", "motor")
#: Prefixes of the override factors and the robot file each addresses.
FILE_PREFIXES = {"setup": "setup", "robot": "toml"}


def is_override(name: str) -> bool:
    """Whether a factor name is an override (a gain or a robot fact), not a reading field."""
    return isinstance(name, str) and name.split(".", 1)[0] in ("gains", *FILE_PREFIXES) \
        and "." in name


def _numeric(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _leaves(data: dict, prefix: str) -> dict[str, Any]:
    """Every dotted key of a TOML document -> its value (a quantity table's ``value``)."""
    out = {}
    for k, v in data.items():
        key = f"{prefix}.{k}"
        if isinstance(v, dict) and "value" not in v:
            out.update(_leaves(v, key))
        else:
            out[key] = v["value"] if isinstance(v, dict) else v
    return out


def _is_number_or_numbers(v: Any) -> bool:
    return _numeric(v) or (isinstance(v, list) and bool(v) and all(_numeric(x) for x in v))


def file_keys(robot: str, prefix: str) -> dict[str, Any]:
    """The dotted keys of one of the robot's files (``prefix`` "setup" or "robot")."""
    return _leaves(read_toml(robot_file(robot, FILE_PREFIXES[prefix])), prefix)


def check_fact(robot: str, key: str, source: str | None = None) -> None:
    """Check a ``setup.``/``robot.`` key against the robot's file.

    Raises:
        ParameterError: unknown key (the nearest names), or not a number / list of numbers.
    """
    prefix = key.split(".", 1)[0]
    keys = file_keys(robot, prefix)
    fkey = f"factors.{key}"
    if key not in keys:
        numeric = [k for k, v in keys.items() if _is_number_or_numbers(v)]
        raise ParameterError(fkey, key, f"not a key of {robot_file(robot, FILE_PREFIXES[prefix])}"
                             f"{did_you_mean(key, numeric)}", source)
    if not _is_number_or_numbers(keys[key]):
        raise ParameterError(fkey, keys[key], "not a numeric value of the robot's file: only "
                             "numbers (or per-joint lists of numbers) can be a factor", source)


def check_level(key: str, value: Any, source: str | None = None) -> float | str:
    """A level of an override factor: a finite number (``gains.side``: a side)."""
    if key == SIDE_FACTOR:
        if value not in SIDES:
            raise ParameterError(f"factors.{key}", value, f"allowed: {list(SIDES)}", source)
        return value
    if not _numeric(value):
        raise ParameterError(f"factors.{key}", value, "levels of a gain or robot fact must be "
                             "finite numbers", source)
    if key.endswith(".*") and not value > 0:
        raise ParameterError(f"factors.{key}", value, "a scale of the gains must be > 0", source)
    return float(value)


def check_gearbox(robot: str, source: str | None = None) -> None:
    """``gains.side`` needs the robot's gear ratio (``[gains] gear_ratio`` of its setup)."""
    from ..robot import robot_setup

    if robot_setup(robot).gear_ratio is None:
        raise ParameterError(f"factors.{SIDE_FACTOR}", robot, "needs gains.gear_ratio in the "
                             "robot's setup file (a direct-drive robot has no gearbox side)",
                             source)


def split_gain_key(key: str) -> tuple[str, str]:
    """``gains.<controller>.<gain>`` -> (controller, gain); the gain is the last dotted part
    (``*`` for a scale)."""
    body = key[len("gains."):]
    ctl, sep, gain = body.rpartition(".")
    if not sep or not ctl or not gain:
        raise ParameterError(f"factors.{key}", key, "a gain factor is gains.<controller>.<gain> "
                             "or gains.<controller>.*")
    return ctl, gain


def check_gain_factor(key: str, controllers: list[str], gain_names: dict[str, list[str]],
                      source: str | None = None) -> None:
    """Check ``gains.<controller>.<gain>``: the controller is one of the study's, the gain one
    of its gains (``gain_names``: controller -> its gains). ``gains.*`` is always valid."""
    if key == ALL_SCALE:
        return
    ctl, gain = split_gain_key(key)
    if ctl not in controllers:
        raise ParameterError(f"factors.{key}", ctl, f"not a controller of the study"
                             f"{did_you_mean(ctl, controllers)}: {controllers}", source)
    if gain != "*" and gain not in gain_names.get(ctl, []):
        names = gain_names.get(ctl, [])
        raise ParameterError(f"factors.{key}", gain, f"not a gain of {ctl}"
                             f"{did_you_mean(gain, names)}: {names}", source)


# -- applying the overrides to one case ----------------------------------------------------------

@dataclass
class CaseFacts:
    """What a case's overrides make of the robot's files: the setup and parameter documents
    (None: the file as it is) and the gain changes per controller."""

    setup_data: dict | None
    params_data: dict | None
    gains: dict[str, dict[str, float]]
    scales: dict[str, float]


def _set(data: dict, dotted: str, value: float, source: str) -> None:
    parts = dotted.split(".")
    node = data
    for p in parts[:-1]:
        node = node[p]
    leaf = node[parts[-1]]
    holder, k = (leaf, "value") if isinstance(leaf, dict) else (node, parts[-1])
    old = holder[k]
    holder[k] = [value] * len(old) if isinstance(old, list) else value


def facts(robot: str, overrides: dict[str, float] | None) -> CaseFacts:
    """Sort a case's overrides into the documents of the robot's files (copied, the values
    set) and the gain changes."""
    out = CaseFacts(None, None, {}, {})
    for key, value in (overrides or {}).items():
        prefix = key.split(".", 1)[0]
        if key == SIDE_FACTOR:
            path = robot_file(robot, "setup")
            if out.setup_data is None:
                out.setup_data = copy.deepcopy(read_toml(path))
            out.setup_data.setdefault("gains", {})["side"] = {
                "value": value, "source": "a study's factor gains.side"}
            continue
        if key == ALL_SCALE:
            out.scales["*"] = float(value)
            continue
        if prefix == "gains":
            ctl, gain = split_gain_key(key)
            if gain == "*":
                out.scales[ctl] = float(value)
            else:
                out.gains.setdefault(ctl, {})[gain] = float(value)
            continue
        attr = "setup_data" if prefix == "setup" else "params_data"
        path = robot_file(robot, FILE_PREFIXES[prefix])
        if getattr(out, attr) is None:
            setattr(out, attr, copy.deepcopy(read_toml(path)))
        _set(getattr(out, attr), key.split(".", 1)[1], value, str(path))
    return out


def case_gains(controller: str, base: dict[str, Any] | None, f: CaseFacts) -> dict | None:
    """The gains to build ``controller`` with: ``base`` (the setup's for a registered
    controller, the study's for an import path) with the case's gain overrides, scaled."""
    ov, scale = f.gains.get(controller, {}), f.scales.get(controller)
    if "*" in f.scales:
        scale = f.scales["*"] * (1.0 if scale is None else scale)
    if not ov and scale is None:
        return None
    g = {**(base or {}), **ov}
    if scale is not None:
        g = {k: ([x * scale for x in v] if isinstance(v, list) else v * scale)
             for k, v in g.items()}
    return g


def columns(rows: list[dict]) -> list[str]:
    """The override columns of a table, sorted."""
    return sorted({k for r in rows for k in r if is_override(k)})


def reading_and_overrides(point: dict[str, Any], baseline: Reading
                          ) -> tuple[Reading, dict[str, float]]:
    """A design point (factor -> level) as its reading and its overrides."""
    fields = {k: v for k, v in point.items() if not is_override(k)}
    ov = {k: (v if k == SIDE_FACTOR else float(v)) for k, v in point.items() if is_override(k)}
    return Reading(**{**baseline.to_dict(), **fields}), ov
