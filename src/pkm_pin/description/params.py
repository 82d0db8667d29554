"""Robot parameters as data: loading and validating the per-robot TOML files.

A parameter file holds, for every physical value, a table ``{value, unit, source}``. The unit is
converted to SI here, at the edge; everything downstream is SI ([m], [kg], [kg m^2], [rad], [N m]).
No physical value has a default: a missing key is an error that names it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterError
from .quantities import MAGNITUDE, number, quantity, read_toml

#: A robot's name names its files and URDF elements.
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
#: Smallest azimuth between two legs [rad] (1 deg).
MIN_LEG_SEPARATION = np.pi / 180.0

# (section, key) -> (dimension, shape, check); shape None = scalar, int = vector length,
# "n_legs" = one value per leg. check: "positive", "nonnegative", "any", "count>=3".
_SCHEMA: dict[tuple[str, str], tuple[str, Any, str]] = {
    ("base", "n_legs"): ("count", None, "count>=3"),
    ("base", "radius"): ("length", None, "positive"),
    ("base", "leg_azimuths"): ("angle", "n_legs", "any"),
    ("base", "gravity"): ("acceleration", 3, "any"),
    ("rear_arm", "length"): ("length", None, "positive"),
    ("rear_arm", "mass"): ("mass", None, "positive"),
    ("rear_arm", "com_distance"): ("length", None, "nonnegative"),
    ("rear_arm", "inertia_motor_axis"): ("inertia", None, "positive"),
    ("rear_arm", "inertia_along_arm"): ("inertia", None, "positive"),
    ("rear_arm", "actuator_inertia"): ("inertia", None, "nonnegative"),
    ("rear_arm", "torque_limit"): ("torque", None, "positive"),
    ("forearm", "length"): ("length", None, "positive"),
    ("forearm", "mass"): ("mass", None, "positive"),
    ("forearm", "rod_spacing"): ("length", None, "positive"),
    ("forearm", "rod_radius"): ("length", None, "positive"),
    ("plate", "mass"): ("mass", None, "positive"),
    ("plate", "attachment_radius"): ("length", None, "nonnegative"),
    ("plate", "inertia"): ("inertia", 3, "positive"),
    ("plate", "payload_mass"): ("mass", None, "nonnegative"),
}


#: Field of :class:`RobotParams` -> its (section, key) of the file (the dimension and check of
#: :data:`_SCHEMA`), so that a value set in Python (``with_``) is checked as the file's would be.
_FIELDS: dict[str, tuple[str, str]] = {
    "n_legs": ("base", "n_legs"), "base_radius": ("base", "radius"),
    "leg_azimuths": ("base", "leg_azimuths"), "gravity": ("base", "gravity"),
    "arm_length": ("rear_arm", "length"), "arm_mass": ("rear_arm", "mass"),
    "arm_com": ("rear_arm", "com_distance"), "arm_inertia_axis": ("rear_arm", "inertia_motor_axis"),
    "arm_inertia_long": ("rear_arm", "inertia_along_arm"),
    "actuator_inertia": ("rear_arm", "actuator_inertia"),
    "torque_limit": ("rear_arm", "torque_limit"), "forearm_length": ("forearm", "length"),
    "forearm_mass": ("forearm", "mass"), "rod_spacing": ("forearm", "rod_spacing"),
    "rod_radius": ("forearm", "rod_radius"), "plate_mass": ("plate", "mass"),
    "plate_radius": ("plate", "attachment_radius"), "plate_inertia": ("plate", "inertia"),
    "payload_mass": ("plate", "payload_mass"),
}


#: A value set from Python may exceed the file's bound (:data:`MAGNITUDE`, which states a robot)
#: by this factor: room for numerical devices (a motor locked by a 1e6 kg m² rotor), while every
#: product of the models stays finite.
PYTHON_MAGNITUDE_FACTOR = 1e6


def _check_field(params: RobotParams, name: str, src: str) -> Any:
    """One field, SI, checked as :func:`~pkm_pin.description.quantities.quantity` checks the
    file's value: real, finite, of the schema's sign, within the dimension's magnitude (times
    :data:`PYTHON_MAGNITUDE_FACTOR`); the value in its canonical type (int count, float, float
    array)."""
    section, key = _FIELDS[name]
    dim, shape, check = _SCHEMA[(section, key)]
    full, value = f"{section}.{key}", getattr(params, name)
    limit = MAGNITUDE[dim] * PYTHON_MAGNITUDE_FACTOR
    if shape is None:
        x = number(value.item() if isinstance(value, np.generic) else value, full, src)
        if abs(x) > limit:
            raise ParameterError(full, value, f"must be at most {limit:g} in SI units of {dim} "
                                 "in magnitude", src)
        if check.startswith("count>="):
            if not x.is_integer() or x < int(check[len("count>="):]):
                raise ParameterError(full, value, f"must be an integer "
                                     f"{check[len('count'):]}", src)
            return int(x)
        if (check == "positive" and not x > 0) or (check == "nonnegative" and not x >= 0):
            raise ParameterError(full, value, "must be > 0" if check == "positive" else
                                 "must be >= 0", src)
        return x
    arr = np.asarray(value)
    shown = arr.tolist() if isinstance(value, np.ndarray) else value
    if arr.dtype.kind not in "iuf" or arr.ndim != 1:
        raise ParameterError(full, shown, "must be a list of finite real numbers", src)
    arr = arr.astype(float)
    if not (np.all(np.isfinite(arr)) and np.all(np.abs(arr) <= limit)):
        raise ParameterError(full, shown, f"every entry must be finite and at most {limit:g} "
                             f"in SI units of {dim} in magnitude", src)
    if check == "positive" and not np.all(arr > 0):
        raise ParameterError(full, shown, "every entry must be > 0", src)
    return arr


#: The optional ``[arm_compliance]`` section: a compliant rear arm in the plant only (the
#: analytic kinematics and the simplified model stay rigid), see :mod:`pkm_pin.models.beam`.
_COMPLIANCE_SCHEMA: dict[str, tuple[str, str]] = {
    "segments": ("count", "count>=1"),
    "outer_diameter": ("length", "positive"),
    "wall": ("length", "positive"),
    "youngs_modulus": ("pressure", "positive"),
    "density": ("density", "positive"),
    "loss_factor": ("count", "nonnegative"),
}


@dataclass(frozen=True)
class ArmCompliance:
    """A rear arm that bends (SI): N segments with spring-damper hinges from an Euler–Bernoulli
    tube (outer diameter, wall, E, density) with a structural loss factor."""

    segments: int
    outer_diameter: float
    wall: float
    youngs_modulus: float
    density: float
    loss_factor: float
    #: Hinges welded (fixed joints): the segmented tree as a rigid arm (a cross-check).
    welded: bool = False


@dataclass(frozen=True)
class RobotParams:
    """Geometric and inertial parameters of a Delta-like PKM, all SI.

    Attributes:
        name: robot name (file stem).
        n_legs: number of legs (>= 3).
        base_radius: distance from the base centre to each motor axis [m].
        leg_azimuths: azimuth φ_i of each leg in the base x-y plane [rad].
        gravity: gravity vector in the base frame [m/s^2].
        arm_length: rear-arm length L [m].
        arm_mass: rear-arm mass m_r [kg].
        arm_com: distance from the motor axis to the rear-arm COM [m].
        arm_inertia_axis: rear-arm inertia about the motor axis [kg m^2] (includes m_r arm_com²).
        arm_inertia_long: rear-arm principal inertia about its long axis at the COM [kg m^2].
        actuator_inertia: rotor inertia I_act, modelled as joint armature [kg m^2].
        torque_limit: motor torque limit [N m].
        forearm_length: rod length l [m].
        forearm_mass: mass of one forearm (both rods) m_f [kg].
        rod_spacing: distance between the two rods of a parallelogram [m].
        rod_radius: visual radius of a rod [m].
        plate_mass: own mass of the travelling plate m_p [kg].
        plate_radius: radius of the plate attachment points r [m].
        plate_inertia: principal inertia of the plate at its centre [kg m^2].
        payload_mass: nominal payload of the paper's payload scenario [kg].
        compliance: the rear arms' compliance in the plant (None: rigid arms).
        sources: "section.key" -> source text from the file.
        file: the parameter file it was read from (None: built in memory), for messages.
    """

    name: str
    n_legs: int
    base_radius: float
    leg_azimuths: np.ndarray
    gravity: np.ndarray
    arm_length: float
    arm_mass: float
    arm_com: float
    arm_inertia_axis: float
    arm_inertia_long: float
    actuator_inertia: float
    torque_limit: float
    forearm_length: float
    forearm_mass: float
    rod_spacing: float
    rod_radius: float
    plate_mass: float
    plate_radius: float
    plate_inertia: np.ndarray
    payload_mass: float
    compliance: ArmCompliance | None = None
    sources: dict[str, str] = field(default_factory=dict, compare=False)
    file: str | None = field(default=None, compare=False)

    @property
    def rod_mass(self) -> float:
        """Mass of one rod of a parallelogram [kg]."""
        return 0.5 * self.forearm_mass

    @property
    def arm_inertia_com(self) -> tuple[float, float, float]:
        """Principal inertia of the rear arm at its COM (along arm, motor axis, normal) [kg m^2].

        The axial value keeps the paper's inertia about the motor axis (parallel-axis theorem);
        the normal one equals it (a flat arm in the plane swept by its rotation), so the tensor
        satisfies the triangle inequality for any ``arm_inertia_long`` <= 2 * axial.
        """
        i_axis = self.arm_inertia_axis - self.arm_mass * self.arm_com**2
        return (self.arm_inertia_long, i_axis, i_axis)

    def with_(self, **changes: Any) -> RobotParams:
        """Copy with some fields replaced (validated again)."""
        out = replace(self, **changes)
        out.validate()
        return out

    def validate(self) -> None:
        """Check the cross-field physical consistency; raise :class:`ParameterError`."""
        src = self.file or self.name
        if not isinstance(self.name, str) or not NAME_PATTERN.fullmatch(self.name):
            raise ParameterError("robot.name", self.name, f"must match {NAME_PATTERN.pattern} (it "
                                 "names files and URDF elements)", src if self.file else None)
        for name in _FIELDS:  # each value as the file's is checked (a with_() from Python)
            object.__setattr__(self, name, _check_field(self, name, src))
        if self.leg_azimuths.shape != (self.n_legs,):
            raise ParameterError("base.leg_azimuths", self.leg_azimuths.tolist(),
                                 f"needs one azimuth per leg ({self.n_legs})", src)
        if self.arm_com > self.arm_length:
            raise ParameterError("rear_arm.com_distance", self.arm_com,
                                 f"must be within the arm length [0, {self.arm_length}] m", src)
        i_long, i_axis, i_norm = self.arm_inertia_com
        if i_axis <= 0.0:
            raise ParameterError(
                "rear_arm.inertia_motor_axis", self.arm_inertia_axis,
                f"must exceed mass * com_distance^2 = {self.arm_mass * self.arm_com**2:.6g} "
                "kg m^2 (the inertia about the motor axis includes the COM offset)", src)
        if i_long > i_axis + i_norm:
            raise ParameterError("rear_arm.inertia_along_arm", i_long,
                                 f"violates the triangle inequality: must be <= {2 * i_axis:.6g}"
                                 " kg m^2", src)
        a, b, c = self.plate_inertia
        if a > b + c or b > a + c or c > a + b:
            raise ParameterError("plate.inertia", self.plate_inertia.tolist(),
                                 "principal moments must satisfy the triangle inequality", src)
        if self.rod_spacing >= self.forearm_length:
            raise ParameterError("forearm.rod_spacing", self.rod_spacing,
                                 f"must be smaller than the forearm length {self.forearm_length} m",
                                 src)
        c = self.compliance
        if c is not None:
            if c.wall > c.outer_diameter / 2:
                raise ParameterError("arm_compliance.wall", c.wall,
                                     f"must be <= half the outer diameter ({c.outer_diameter / 2}"
                                     " m): a wall cannot be thicker than the tube's radius", src)
            if c.loss_factor >= 1:
                raise ParameterError("arm_compliance.loss_factor", c.loss_factor,
                                     "must be in [0, 1)", src)
            if abs(self.arm_com - self.arm_length / 2) > 1e-9 * self.arm_length:
                raise ParameterError("rear_arm.com_distance", self.arm_com,
                                     f"a compliant arm is a uniform tube: must be L/2 = "
                                     f"{self.arm_length / 2} m", src)
            if self.arm_inertia_axis < self.arm_mass * self.arm_length**2 / 3:
                raise ParameterError("rear_arm.inertia_motor_axis", self.arm_inertia_axis,
                                     f"a compliant arm is a uniform tube (m L²/3 = "
                                     f"{self.arm_mass * self.arm_length**2 / 3:.6g} kg m^2) plus "
                                     "a hub: must be at least that", src)
        if not np.all(np.isfinite(self.gravity)):
            raise ParameterError("base.gravity", self.gravity.tolist(), "must be finite", src)
        # Coincident legs: the loop Jacobian loses rank and the kinematics cannot serve.
        phi = np.mod(self.leg_azimuths, 2.0 * np.pi)
        for i in range(self.n_legs):
            for j in range(i):
                gap = abs((phi[i] - phi[j] + np.pi) % (2.0 * np.pi) - np.pi)
                if gap < MIN_LEG_SEPARATION:
                    raise ParameterError(
                        "base.leg_azimuths", np.rad2deg(self.leg_azimuths).round(6).tolist(),
                        f"legs {j} and {i} are {np.rad2deg(gap):.3g} deg apart: legs must be at "
                        f"least {np.rad2deg(MIN_LEG_SEPARATION):g} deg apart (coincident legs "
                        "make the kinematics singular)", src)


def leg_frames(p: RobotParams, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Radial unit vector u_i and motor-axis unit vector t_i of leg ``i`` in the base frame."""
    phi = p.leg_azimuths[i]
    return np.array([np.cos(phi), np.sin(phi), 0.0]), np.array([-np.sin(phi), np.cos(phi), 0.0])


def _convert(entry: Any, section: str, key: str, n_legs: int | None, source: str) -> Any:
    dim, shape, check = _SCHEMA[(section, key)]
    length = n_legs if shape == "n_legs" else shape
    return quantity(entry, f"{section}.{key}", dim, length, check, source)


def parse_params(data: dict[str, Any], source: str = "<dict>") -> RobotParams:
    """Build :class:`RobotParams` from the parsed TOML tables.

    Args:
        data: the TOML document as a dict.
        source: name of the file, for error messages.

    Raises:
        ParameterError: a key is missing, non-numeric, negative or out of range.
    """
    for section, table in data.items():
        if not isinstance(table, dict):
            raise ParameterError(section, table, "must be a table [section]", source)
    name = data.get("robot", {}).get("name")
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise ParameterError("robot.name", name, f"must match {NAME_PATTERN.pattern} (it names "
                             "files and URDF elements)", source)
    values: dict[tuple[str, str], Any] = {}
    n_legs_entry = data.get("base", {}).get("n_legs")
    if n_legs_entry is None:
        raise ParameterError("base.n_legs", None, "is missing (no default for physical values)",
                             source)
    n_legs = _convert(n_legs_entry, "base", "n_legs", None, source)
    for (section, key) in _SCHEMA:
        table = data.get(section)
        if not isinstance(table, dict) or key not in table:
            raise ParameterError(f"{section}.{key}", None,
                                 "is missing (no default for physical values)", source)
        values[(section, key)] = _convert(table[key], section, key, n_legs, source)
    known = {s for s, _ in _SCHEMA} | {"robot", "arm_compliance"}
    compliance = None
    if "arm_compliance" in data:
        tab = data["arm_compliance"]
        for key in tab:
            if key not in _COMPLIANCE_SCHEMA:
                raise ParameterError(f"arm_compliance.{key}", tab[key], f"unknown key; known in "
                                     f"[arm_compliance]: {sorted(_COMPLIANCE_SCHEMA)}", source)
        vals = {}
        for key, (dim, check) in _COMPLIANCE_SCHEMA.items():
            if key not in tab:
                raise ParameterError(f"arm_compliance.{key}", None,
                                     "is missing (no default for physical values)", source)
            vals[key] = quantity(tab[key], f"arm_compliance.{key}", dim, None, check, source)
        compliance = ArmCompliance(segments=int(vals["segments"]), **{
            k: float(v) for k, v in vals.items() if k != "segments"})
    for section, table in data.items():
        if section == "arm_compliance":
            continue
        if section not in known:
            raise ParameterError(section, "<table>", f"unknown section; known: {sorted(known)}",
                                 source)
        if section != "robot":
            for key in table:
                if (section, key) not in _SCHEMA:
                    allowed = sorted(k for s, k in _SCHEMA if s == section)
                    raise ParameterError(f"{section}.{key}", table[key],
                                         f"unknown key; known in [{section}]: {allowed}", source)
    sources = {f"{s}.{k}": str(data[s][k]["source"]) for s, k in _SCHEMA}
    if compliance is not None:
        sources.update({f"arm_compliance.{k}": str(data["arm_compliance"][k]["source"])
                        for k in _COMPLIANCE_SCHEMA})
    p = RobotParams(
        name=name,
        n_legs=n_legs,
        base_radius=values[("base", "radius")],
        leg_azimuths=values[("base", "leg_azimuths")],
        gravity=values[("base", "gravity")],
        arm_length=values[("rear_arm", "length")],
        arm_mass=values[("rear_arm", "mass")],
        arm_com=values[("rear_arm", "com_distance")],
        arm_inertia_axis=values[("rear_arm", "inertia_motor_axis")],
        arm_inertia_long=values[("rear_arm", "inertia_along_arm")],
        actuator_inertia=values[("rear_arm", "actuator_inertia")],
        torque_limit=values[("rear_arm", "torque_limit")],
        forearm_length=values[("forearm", "length")],
        forearm_mass=values[("forearm", "mass")],
        rod_spacing=values[("forearm", "rod_spacing")],
        rod_radius=values[("forearm", "rod_radius")],
        plate_mass=values[("plate", "mass")],
        plate_radius=values[("plate", "attachment_radius")],
        plate_inertia=values[("plate", "inertia")],
        payload_mass=values[("plate", "payload_mass")],
        compliance=compliance,
        sources=sources,
        file=None if source == "<dict>" else source,
    )
    p.validate()
    return p


def load_params(path: str | Path) -> RobotParams:
    """Load and validate a robot parameter file (TOML).

    Raises:
        ParameterError: the file is unreadable, not TOML, or a value is invalid.
    """
    return parse_params(read_toml(path), source=str(path))
