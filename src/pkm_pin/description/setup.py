"""Everything robot-specific that is not the mechanism, as data: ``urdf/<robot>.setup.toml``.

Sections (every physical value a ``{value, unit, source}`` table, converted to SI here):

* ``[control]`` period; ``[limits]`` joint speed and the parallel-singularity bound of the
  feasibility check (the torque limit is ``rear_arm.torque_limit`` of ``<robot>.toml``, which is
  also the URDF's effort limit), and (optional) ``payload_max``, the largest payload [kg] any run
  of the robot accepts (:func:`check_payload`; without it only the generic bound of
  :data:`~pkm_pin.description.quantities.MAGNITUDE` applies);
* ``[gains.<controller>]`` one table per controller: its gains (a number, or one per actuated
  joint) and their ``source``; ``[gains]`` may also say which side of a gearbox the gains act
  on, ``side = { value = "joint" | "motor", source = ... }`` (default joint), with the
  ``gear_ratio = { value = N, unit = "1", source = ... }`` (motor angle / joint angle) that
  converts motor-side gains (:func:`pkm_pin.control.gains.joint_side_gains`);
* ``[friction]`` viscous and Coulomb friction per actuated joint (lengths checked against n);
* ``[sensors]`` encoder resolution, velocity estimator and its cut-off, the alpha-beta
  observer's process noise;
* ``[workspace]`` the box of the model-error grid and of the checks, and the "up" direction of
  the cycles; ``[model_error]`` the grid counts, the cycle and its accelerations;
* ``[pick_and_place]``, ``[adept]`` (both optional), ``[gcode]`` the default reference cycles and
  programs;
* ``[scenarios]`` the conditions of the paper's experiments, ``[[scenario]]`` each one with the
  paper's table, ``[sweep]`` the acceleration sweep;
* ``[replay]`` the camera of the meshcat replay.

Names of controllers and estimators are checked where they are used (``pkm_pin.control``), with
the file and the key in the message.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterError
from .quantities import MAGNITUDE, number, points, quantity, read_toml

TIMINGS = ("double-s", "time-optimal")
#: Largest magnitude of the plain numbers of a setup file (those not in a {value, unit} table),
#: as :data:`~pkm_pin.description.quantities.MAGNITUDE` bounds the others: beyond it the models'
#: arithmetic overflows (a norm of 1e300) or the value is no robot's.
MAX_DIRECTION = 1e6  # a direction's components (normalised at load)
MAX_ACCEL_G = 1e3  # peak accelerations [G]
MAX_GAIN = 1e9  # controller gains, in their own units (Table III's are below 1e4)
MAX_REPORTED = 1e9  # the paper's figures [mm, deg, N m]
MAX_FEED_OVERRIDE = 1e3
#: Points of the model-error grid at most (a budget: each point costs the plant's inverse
#: dynamics at every acceleration; the shipped grids have 75).
MAX_GRID_POINTS = 10_000
SECTIONS = ("robot", "control", "limits", "gains", "friction", "sensors", "workspace",
            "model_error", "pick_and_place", "adept", "gcode", "scenarios", "scenario", "sweep",
            "replay", "plant")


@dataclass(frozen=True)
class GainTable:
    """The gains of one controller as the file gives them (checked by the controller's gain
    class): name -> a number or one per joint; ``source`` says where they come from."""

    controller: str
    values: dict[str, Any]
    source: str


@dataclass(frozen=True)
class Scenario:
    """One of the paper's experiments on this robot: a reference (the pick-and-place cycle at a
    peak acceleration and speed, or a G-code program at a feed override and work offset), a
    payload, the controllers compared.

    Attributes:
        id: its number in the paper.
        payload: payload on the plate, unknown to the controllers' model [kg].
        cycles: number of cycles.
        table: the paper's table.
        accel_g: peak Cartesian acceleration [G] (pick-and-place), else None.
        speed: peak speed [m/s] (pick-and-place), else None.
        program: a shipped G-code program, else None.
        feed_override: factor on the program's feeds.
        origin: the program's zero in the base frame [m], (3,), or None.
        controllers: the controllers the paper ran in it (None: the setup's list).
        timing: "double-s" (the planned law) or "time-optimal" (the path retimed to the
            fastest motion within the motors' limits, pkm_pin.reference.retiming).
        paper: controller -> (RMSE_T [mm], RMSE_J [deg], E_Γ [N m], nan if not given).
        source: where in the paper.
    """

    id: int
    payload: float
    cycles: int
    table: str
    accel_g: float | None = None
    speed: float | None = None
    program: str | None = None
    feed_override: float = 1.0
    origin: tuple[float, float, float] | None = None
    controllers: tuple[str, ...] | None = None
    paper: dict[str, tuple[float, float, float]] = field(default_factory=dict, compare=False)
    source: str = ""
    timing: str = "double-s"

    @property
    def kind(self) -> str:
        """"pick-and-place" or "gcode"."""
        return "gcode" if self.program is not None else "pick-and-place"

    @property
    def label(self) -> str:
        if self.kind == "gcode":
            return (f"{self.program} x{self.feed_override:g} feed, payload "
                    f"{self.payload * 1e3:.0f} g, {self.cycles} cycle(s)")
        return (f"{self.accel_g:g} G, {self.speed * 1e3:.0f} mm/s, payload "
                f"{self.payload * 1e3:.0f} g, {self.cycles} cycle(s)")


@dataclass(frozen=True)
class Sweep:
    """The acceleration sweep: accelerations [G], payloads [kg], cycles, and the speed limit
    [m/s] interpolated piecewise linearly through (accel [G], speed [m/s]) points."""

    accels_g: tuple[float, ...]
    payloads: tuple[float, ...]
    cycles: int
    speed_points: tuple[tuple[float, float], ...]

    def speed(self, accel_g: float) -> float:
        a, v = zip(*self.speed_points, strict=True)
        return float(np.interp(accel_g, a, v))


@dataclass(frozen=True)
class RobotSetup:
    """The robot's setup file, SI (see the module docstring).

    Attributes:
        name: robot name.
        control_period: controller period [s].
        joint_speed_limit: joint-speed limit of the feasibility check [rad/s].
        parallel_measure_min: smallest accepted σ_min/σ_max of the loop Jacobian [-].
        gains: controller name -> :class:`GainTable`.
        friction: {"viscous" [N m s/rad], "coulomb" [N m]: (n,) arrays, "smoothing" [rad/s]}.
        counts_per_rev: encoder counts per revolution (None: ideal).
        velocity_estimator: name of the velocity estimator.
        velocity_cutoff_hz: its cut-off [Hz] (None: no filter).
        observer_accel_std: the alpha-beta observer's white-acceleration std [rad/s²].
        workspace_low, workspace_high: the workspace box [m], (3,) each.
        up: unit "up" vector of the cycles (arcs rise along it).
        grid_counts: points per axis of the model-error grid.
        model_error_points: waypoints of the model-error cycle [m], (k, 3), or None.
        model_error_accels_g: its peak accelerations [G], also those of the grid.
        model_error_program: a G-code program the model error is measured along, or None.
        model_error_feed_overrides: the program's feed overrides.
        model_error_origin: the program's work offset [m] (3,), or None.
        picks, places: pick-and-place points [m], (k, 3) each (None: no such cycle).
        paper_picks, paper_places: the paper's own points where the file's differ (the "fig8"
            cycle of a :class:`~pkm_pin.sim.reading.Reading`), or None.
        arc_height: rise of the pick-and-place arcs [m] (None: no such cycle).
        adept_center: centre of the 25-305-25 cycle [m]; adept_across: its unit direction (None:
            no such cycle).
        programs: G-code programs shipped for this robot.
        gcode_limits: {"speed" [m/s], "accel" [m/s²], "jerk" [m/s³]} of the feed planner.
        scenario_controllers: the controllers the paper compares.
        model_split: forearm split of the controllers' simplified model.
        model_payload: payload the controllers' model assumes [kg].
        scenarios: id -> :class:`Scenario`.
        sweep: the acceleration sweep, or None.
        scene_offset: translation of the robot in the replay [m]; camera_position [m].
        plant_max_step: the plant integrator's largest step [s] (``[plant] max_step``, optional:
            a stiff plant needs a shorter one than the default 1 ms), or None.
        plant_integrator: the plant's integrator (``[plant] integrator``, optional: a name of
            :data:`~pkm_pin.dynamics.integrators.INTEGRATORS`, e.g. "etd4" for the compliant
            arms' stiff hinges), or None (the plant's default, "rk4").
        plant_refresh: etd4's linearisation interval [s] (``[plant] refresh``, optional: with
            ``integrator = "etd4"`` only), or None (its default, 5 ms).
        payload_max: the largest payload a run of this robot accepts [kg] (``[limits]
            payload_max``, optional), or None (no robot limit: only the generic magnitude bound).
        file: the file it was read from.
    """

    name: str
    control_period: float
    joint_speed_limit: float
    parallel_measure_min: float
    gains: dict[str, GainTable]
    friction: dict[str, Any]
    counts_per_rev: int | None
    velocity_estimator: str
    velocity_cutoff_hz: float | None
    observer_accel_std: float
    workspace_low: np.ndarray
    workspace_high: np.ndarray
    up: np.ndarray
    grid_counts: tuple[int, int, int]
    model_error_points: np.ndarray | None
    model_error_accels_g: tuple[float, ...]
    model_error_program: str | None
    model_error_feed_overrides: tuple[float, ...]
    model_error_origin: np.ndarray | None
    picks: np.ndarray | None
    places: np.ndarray | None
    paper_picks: np.ndarray | None
    paper_places: np.ndarray | None
    arc_height: float | None
    adept_center: np.ndarray | None
    adept_across: np.ndarray | None
    programs: tuple[str, ...]
    gcode_limits: dict[str, float]
    scenario_controllers: tuple[str, ...]
    model_split: float
    model_payload: float
    scenarios: dict[int, Scenario]
    sweep: Sweep | None
    scene_offset: np.ndarray
    camera_position: np.ndarray
    plant_max_step: float | None = None
    plant_integrator: str | None = None
    plant_refresh: float | None = None
    payload_max: float | None = None
    file: str | None = field(default=None, compare=False)
    #: The side of the gearbox the file's gains act on: "joint" (as the arm) or "motor".
    gains_side: str = "joint"
    #: Motor angle / joint angle of the drives (None: not given; needed by motor-side gains).
    gear_ratio: float | None = None
    #: Where the side comes from.
    gains_side_source: str = ""

    def gain_table(self, controller: str) -> GainTable:
        """The gains of ``controller`` in this file.

        Raises:
            ParameterError: the file has no gains for it (lists the ones it has).
        """
        if controller not in self.gains:
            raise ParameterError(f"gains.{controller}", None,
                                 f"missing: this robot's setup has gains for {sorted(self.gains)}",
                                 self.file)
        return self.gains[controller]

    def check_payload(self, value: float, key: str, source: str | None = None) -> float:
        """``value`` [kg] if it is in [0, ``payload_max``] (see :func:`check_payload`)."""
        return check_payload(value, key, self.payload_max, self.name, self.file, source)

    def workspace_grid(self, counts: tuple[int, int, int] | None = None) -> np.ndarray:
        """Plate positions [m]: a regular grid of the workspace box, z slowest, then x, y."""
        nx, ny, nz = self.grid_counts if counts is None else counts
        lo, hi = self.workspace_low, self.workspace_high

        def axis(k, n):
            return np.array([0.5 * (lo[k] + hi[k])]) if n == 1 else np.linspace(lo[k], hi[k], n)

        xs, ys, zs = axis(0, nx), axis(1, ny), axis(2, nz)
        return np.array([[x, y, z] for z in zs for x in xs for y in ys])


def check_payload(value: float, key: str, limit: float | None, robot: str, file: str | None,
                  source: str | None = None) -> float:
    """``value`` [kg] if it is in [0, ``limit``], else a one-line :class:`ParameterError` naming
    ``key`` (an option, an argument or a file's key), the value, the range, where the limit comes
    from (robot ``robot``'s ``limits.payload_max`` in ``file``) and the kg the value would be as
    grams (the usual slip). Without a limit (None) every value is returned: the caller's own
    checks apply."""
    if limit is None or 0.0 <= value <= limit:
        return value
    where = f"limits.payload_max of {file}" if file else "limits.payload_max"
    raise ParameterError(key, value, f"must be in [0, {limit:g}] kg, the largest payload of "
                         f"robot {robot!r} ({where}); in kg: {value:g} g is {value / 1e3:g}",
                         source)


def _section(data: dict, name: str, source: str, required: bool = True) -> dict:
    sec = data.get(name)
    if sec is None and not required:
        return {}
    if not isinstance(sec, dict):
        raise ParameterError(name, sec if sec is not None else None,
                             "is missing" if sec is None else "must be a table", source)
    return sec


def _get(sec: dict, section: str, key: str, source: str) -> Any:
    if key not in sec:
        raise ParameterError(f"{section}.{key}", None, "is missing (no default for physical "
                             "values)", source)
    return sec[key]


def _q(sec, section, key, dim, length, check, source):
    return quantity(_get(sec, section, key, source), f"{section}.{key}", dim, length, check,
                    source)


def _bounded(x: float, key: str, limit: float, unit: str, source: str, shown: Any = None
             ) -> float:
    """``x`` if its magnitude is at most ``limit``, else a :class:`ParameterError`."""
    if not abs(x) <= limit:
        raise ParameterError(key, x if shown is None else shown,
                             f"must be at most {limit:g}{unit} in magnitude", source)
    return x


def _unit_vector(value: Any, key: str, source: str) -> np.ndarray:
    allowed = (f"must be a direction: a list of 3 finite numbers of magnitude at most "
               f"{MAX_DIRECTION:g}, not all zero")
    if not isinstance(value, list) or len(value) != 3:
        raise ParameterError(key, value, allowed, source)
    v = np.array([number(x, f"{key}[{i}]", source) for i, x in enumerate(value)])
    if not np.max(np.abs(v)) <= MAX_DIRECTION:  # its norm would overflow, or lose precision
        raise ParameterError(key, value, allowed, source)
    norm = np.linalg.norm(v)
    if not norm > 0:
        raise ParameterError(key, value, allowed, source)
    return v / norm


def _string_list(value: Any, key: str, source: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(x, str) and x for x in value):
        raise ParameterError(key, value, "must be a list of non-empty strings", source)
    return tuple(value)


def _numbers(value: Any, key: str, source: str, positive: bool = True,
             limit: float = MAX_ACCEL_G, unit: str = "") -> tuple[float, ...]:
    if not isinstance(value, list) or not value:
        raise ParameterError(key, value, "must be a non-empty list of numbers", source)
    out = tuple(number(x, f"{key}[{i}]", source) for i, x in enumerate(value))
    if positive and not all(x > 0 for x in out):
        raise ParameterError(key, value, "every entry must be > 0", source)
    if not all(abs(x) <= limit for x in out):
        raise ParameterError(key, value, f"every entry must be at most {limit:g}{unit} in "
                             "magnitude", source)
    return out


def _int(value: Any, key: str, source: str, low: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ParameterError(key, value, f"must be an integer >= {low}", source)
    return value


def _unknown_keys(sec: dict, section: str, known: tuple[str, ...], source: str) -> None:
    for key in sec:
        if key not in known:
            raise ParameterError(f"{section}.{key}", sec[key],
                                 f"unknown key; known in [{section}]: {sorted(known)}", source)


def _scenario(entry: Any, k: int, source: str) -> Scenario:
    key = f"scenario[{k}]"
    if not isinstance(entry, dict):
        raise ParameterError(key, entry, "must be a table", source)
    _unknown_keys(entry, key, ("id", "accel_g", "speed_m_s", "payload_kg", "cycles", "table",
                               "paper", "source", "program", "feed_override", "origin",
                               "controllers", "timing"), source)
    paper = entry.get("paper", {})
    if not isinstance(paper, dict):
        raise ParameterError(f"{key}.paper", paper, "must be a table controller = [RMSE_T mm, "
                             "RMSE_J deg, E_tau N m]", source)
    table = {}
    for ctl, vals in paper.items():
        if not isinstance(vals, list) or len(vals) not in (1, 2, 3):
            raise ParameterError(f"{key}.paper.{ctl}", vals, "must be [RMSE_T mm], [RMSE_T mm, "
                                 "RMSE_J deg] or [RMSE_T mm, RMSE_J deg, E_tau N m]", source)
        nums = [_bounded(number(v, f"{key}.paper.{ctl}", source), f"{key}.paper.{ctl}",
                         MAX_REPORTED, "", source) for v in vals]
        table[ctl] = (*nums, *([float("nan")] * (3 - len(nums))))
    payload = _bounded(number(_get(entry, key, "payload_kg", source), f"{key}.payload_kg",
                              source), f"{key}.payload_kg", MAGNITUDE["mass"], " kg", source)
    if payload < 0:
        raise ParameterError(f"{key}.payload_kg", payload, "must be >= 0 [kg]", source)
    common = {"id": _int(_get(entry, key, "id", source), f"{key}.id", source),
              "payload": payload,
              "cycles": _int(_get(entry, key, "cycles", source), f"{key}.cycles", source),
              "table": str(entry.get("table", "")), "paper": table,
              "source": str(entry.get("source", "")),
              "controllers": None if "controllers" not in entry else
              _string_list(entry["controllers"], f"{key}.controllers", source),
              "timing": entry.get("timing", "double-s")}
    if common["timing"] not in TIMINGS:
        raise ParameterError(f"{key}.timing", common["timing"], f"allowed: {list(TIMINGS)}",
                             source)
    if "program" in entry:
        program = entry["program"]
        if not isinstance(program, str) or not program:
            raise ParameterError(f"{key}.program", program, "must be a shipped G-code program "
                                 "name", source)
        override = _bounded(number(entry.get("feed_override", 1.0), f"{key}.feed_override",
                                   source), f"{key}.feed_override", MAX_FEED_OVERRIDE, "",
                            source)
        if not override > 0:
            raise ParameterError(f"{key}.feed_override", override, "must be > 0", source)
        origin = None
        if "origin" in entry:
            origin = tuple(float(x) for x in quantity(entry["origin"], f"{key}.origin", "length",
                                                       3, "any", source))
        return Scenario(program=program, feed_override=override, origin=origin, **common)
    accel = _bounded(number(_get(entry, key, "accel_g", source), f"{key}.accel_g", source),
                     f"{key}.accel_g", MAX_ACCEL_G, " G", source)
    speed = _bounded(number(_get(entry, key, "speed_m_s", source), f"{key}.speed_m_s", source),
                     f"{key}.speed_m_s", MAGNITUDE["speed"], " m/s", source)
    for name, val in (("accel_g", accel), ("speed_m_s", speed)):
        if not val > 0:
            raise ParameterError(f"{key}.{name}", val, "must be > 0", source)
    return Scenario(accel_g=accel, speed=speed, **common)


#: The keys of ``[gains]`` that are not a controller's table.
GAINS_SIDE_KEYS = ("side", "gear_ratio")
#: The sides of a gearbox the gains may act on.
GAINS_SIDES = ("joint", "motor")


def _gains_side(sec: dict, source: str) -> tuple[str, str, float | None]:
    """``[gains] side`` and ``gear_ratio`` (see the module docstring)."""
    ratio = None
    if "gear_ratio" in sec:
        ratio = _q(sec, "gains", "gear_ratio", "count", None, "positive", source)
        ratio = float(ratio)
    entry = sec.get("side", {"value": "joint", "source": ""})
    if not isinstance(entry, dict) or "value" not in entry:
        raise ParameterError("gains.side", entry, 'must be a table { value = "joint" or '
                             '"motor", source = ... }', source)
    side, src = entry["value"], entry.get("source", "")
    if side not in GAINS_SIDES:
        raise ParameterError("gains.side", side, f"allowed: {list(GAINS_SIDES)}", source)
    if "side" in sec and (not isinstance(src, str) or not src.strip()):
        raise ParameterError("gains.side.source", src, "needs a 'source' (paper table or "
                             "'assumed: why')", source)
    if side == "motor" and ratio is None:
        raise ParameterError("gains.side", side, "motor-side gains need gains.gear_ratio "
                             "(motor angle / joint angle)", source)
    return side, src, ratio


def parse_setup(data: dict[str, Any], n_legs: int, source: str = "<dict>") -> RobotSetup:
    """Build :class:`RobotSetup` from the parsed TOML of a setup file.

    Args:
        data: the TOML document.
        n_legs: number of actuated joints of the robot (per-joint lengths are checked against it).
        source: the file, for messages.

    Raises:
        ParameterError: a key is missing, unknown, malformed or out of range (names the file, the
            key, the value and what is allowed).
    """
    for name in data:
        if name not in SECTIONS:
            raise ParameterError(name, "<table>", f"unknown section; known: {sorted(SECTIONS)}",
                                 source)
    rob = _section(data, "robot", source)
    name = rob.get("name")
    if not isinstance(name, str) or not name:
        raise ParameterError("robot.name", name, "must be a non-empty string", source)

    ctl = _section(data, "control", source)
    _unknown_keys(ctl, "control", ("period",), source)
    lim = _section(data, "limits", source)
    _unknown_keys(lim, "limits", ("joint_speed", "parallel_measure_min", "payload_max"), source)
    payload_max = (None if "payload_max" not in lim else
                   _q(lim, "limits", "payload_max", "mass", None, "positive", source))
    pm = _q(lim, "limits", "parallel_measure_min", "count", None, "positive", source)
    if not pm < 1:
        raise ParameterError("limits.parallel_measure_min", pm, "must be in (0, 1)", source)

    gains = {}
    gsec = _section(data, "gains", source)
    side, side_src, ratio = _gains_side(gsec, source)
    for ctl_name, table in gsec.items():
        if ctl_name in GAINS_SIDE_KEYS:
            continue
        key = f"gains.{ctl_name}"
        if not isinstance(table, dict):
            raise ParameterError(key, table, "must be a table of gains with a 'source'", source)
        src = table.get("source")
        if not isinstance(src, str) or not src.strip():
            raise ParameterError(f"{key}.source", src, "needs a 'source' (paper table or "
                                 "'assumed: why')", source)
        values = {}
        for g, v in table.items():
            if g == "source":
                continue
            if isinstance(v, list):
                if len(v) not in (1, n_legs):
                    raise ParameterError(f"{key}.{g}", v, f"needs 1 value or one per actuated "
                                         f"joint ({n_legs})", source)
                values[g] = [_bounded(number(x, f"{key}.{g}[{i}]", source), f"{key}.{g}",
                                      MAX_GAIN, "", source, v) for i, x in enumerate(v)]
            else:
                values[g] = _bounded(number(v, f"{key}.{g}", source), f"{key}.{g}", MAX_GAIN,
                                     "", source)
        gains[ctl_name] = GainTable(ctl_name, values, src)

    fr = _section(data, "friction", source)
    _unknown_keys(fr, "friction", ("viscous", "coulomb", "smoothing"), source)
    friction = {"viscous": _q(fr, "friction", "viscous", "viscous", n_legs, "nonnegative",
                              source),
                "coulomb": _q(fr, "friction", "coulomb", "torque", n_legs, "nonnegative", source),
                "smoothing": _q(fr, "friction", "smoothing", "angular_speed", None, "positive",
                                source)}

    sen = _section(data, "sensors", source)
    _unknown_keys(sen, "sensors", ("counts_per_rev", "velocity_estimator", "velocity_cutoff",
                                   "observer_accel_std"), source)
    counts = _q(sen, "sensors", "counts_per_rev", "count", None, "count>=1", source)
    est = _get(sen, "sensors", "velocity_estimator", source)
    if not isinstance(est, str) or not est:
        raise ParameterError("sensors.velocity_estimator", est, "must be an estimator name",
                             source)
    cutoff = _q(sen, "sensors", "velocity_cutoff", "frequency", None, "positive", source)
    observer_accel = _q(sen, "sensors", "observer_accel_std", "angular_acceleration", None,
                        "positive", source)

    ws = _section(data, "workspace", source)
    _unknown_keys(ws, "workspace", ("x", "y", "z", "up"), source)
    box = [_q(ws, "workspace", a, "length", 2, "increasing", source) for a in "xyz"]
    up = _unit_vector(_get(ws, "workspace", "up", source), "workspace.up", source)

    me = _section(data, "model_error", source)
    _unknown_keys(me, "model_error", ("grid", "cycle", "accelerations_g", "program",
                                      "feed_overrides", "origin"), source)
    grid = _get(me, "model_error", "grid", source)
    if not isinstance(grid, list) or len(grid) != 3:
        raise ParameterError("model_error.grid", grid, "must be 3 counts [nx, ny, nz]", source)
    grid_counts = tuple(_int(c, f"model_error.grid[{i}]", source) for i, c in enumerate(grid))
    if math.prod(grid_counts) > MAX_GRID_POINTS:
        raise ParameterError("model_error.grid", grid, f"at most {MAX_GRID_POINTS} points in "
                             f"all (this grid has {math.prod(grid_counts)})", source)
    if "cycle" not in me and "program" not in me:
        raise ParameterError("model_error.cycle", None, "is missing: give a cycle of points or "
                             "a G-code program", source)
    me_points = None if "cycle" not in me else points(me["cycle"], "model_error.cycle", source, 2)
    me_program = me.get("program")
    if me_program is not None and (not isinstance(me_program, str) or not me_program):
        raise ParameterError("model_error.program", me_program, "must be a G-code program name",
                             source)
    me_overrides = _numbers(me.get("feed_overrides", [1.0]), "model_error.feed_overrides",
                            source, limit=MAX_FEED_OVERRIDE)
    me_origin = None if "origin" not in me else quantity(me["origin"], "model_error.origin",
                                                         "length", 3, "any", source)
    me_accels = _numbers(_get(me, "model_error", "accelerations_g", source),
                         "model_error.accelerations_g", source, unit=" G")

    picks = places = arc_height = paper_picks = paper_places = None
    if "pick_and_place" in data:
        pp = _section(data, "pick_and_place", source)
        _unknown_keys(pp, "pick_and_place", ("picks", "places", "arc_height", "paper_picks",
                                             "paper_places"), source)
        picks = points(_get(pp, "pick_and_place", "picks", source), "pick_and_place.picks",
                       source)
        places = points(_get(pp, "pick_and_place", "places", source), "pick_and_place.places",
                        source)
        if len(picks) != len(places):
            raise ParameterError("pick_and_place.places", len(places),
                                 f"needs as many places as picks ({len(picks)})", source)
        arc_height = _q(pp, "pick_and_place", "arc_height", "length", None, "positive", source)
        if ("paper_picks" in pp) != ("paper_places" in pp):
            raise ParameterError("pick_and_place.paper_places" if "paper_picks" in pp
                                 else "pick_and_place.paper_picks", None,
                                 "paper_picks and paper_places go together", source)
        if "paper_picks" in pp:
            paper_picks = points(pp["paper_picks"], "pick_and_place.paper_picks",
                                 source).reshape(-1, 3)
            paper_places = points(pp["paper_places"], "pick_and_place.paper_places",
                                  source).reshape(-1, 3)
            if paper_picks.shape != picks.shape or paper_places.shape != picks.shape:
                raise ParameterError("pick_and_place.paper_picks", len(paper_picks),
                                     f"needs as many paper picks and places as picks "
                                     f"({len(picks)})", source)

    adept_center = adept_across = None
    if "adept" in data:
        ad = _section(data, "adept", source)
        _unknown_keys(ad, "adept", ("center", "across"), source)
        adept_center = _q(ad, "adept", "center", "length", 3, "any", source)
        adept_across = _unit_vector(_get(ad, "adept", "across", source), "adept.across", source)

    gc = _section(data, "gcode", source)
    _unknown_keys(gc, "gcode", ("programs", "speed", "accel", "jerk"), source)
    programs = _string_list(gc.get("programs", []), "gcode.programs", source)
    gcode_limits = {"speed": _q(gc, "gcode", "speed", "speed", None, "positive", source),
                    "accel": _q(gc, "gcode", "accel", "acceleration", None, "positive", source),
                    "jerk": _q(gc, "gcode", "jerk", "jerk", None, "positive", source)}

    sc = _section(data, "scenarios", source)
    _unknown_keys(sc, "scenarios", ("controllers", "model_split", "model_payload_kg"), source)
    controllers = _string_list(_get(sc, "scenarios", "controllers", source),
                               "scenarios.controllers", source)
    split = number(_get(sc, "scenarios", "model_split", source), "scenarios.model_split", source)
    if not 0 <= split <= 1:
        raise ParameterError("scenarios.model_split", split, "must be in [0, 1]", source)
    model_payload = _bounded(number(_get(sc, "scenarios", "model_payload_kg", source),
                                    "scenarios.model_payload_kg", source),
                             "scenarios.model_payload_kg", MAGNITUDE["mass"], " kg", source)
    if model_payload < 0:
        raise ParameterError("scenarios.model_payload_kg", model_payload, "must be >= 0 [kg]",
                             source)
    raw_sc = data.get("scenario", [])
    if not isinstance(raw_sc, list):
        raise ParameterError("scenario", raw_sc, "must be an array of tables [[scenario]]", source)
    scenarios = {}
    for k, entry in enumerate(raw_sc):
        s = _scenario(entry, k, source)
        if s.id in scenarios:
            raise ParameterError(f"scenario[{k}].id", s.id, "is used twice", source)
        scenarios[s.id] = s

    sweep = None
    if "sweep" in data:
        sw = _section(data, "sweep", source)
        _unknown_keys(sw, "sweep", ("accelerations_g", "payloads_kg", "cycles", "speed_points"),
                      source)
        pts = _get(sw, "sweep", "speed_points", source)
        if not isinstance(pts, list) or not pts or not all(isinstance(p, list) and len(p) == 2
                                                            for p in pts):
            raise ParameterError("sweep.speed_points", pts, "must be a list of [accel G, speed "
                                 "m/s] pairs", source)
        pairs = tuple((_bounded(number(a, "sweep.speed_points", source), "sweep.speed_points",
                                MAX_ACCEL_G, " G (accelerations)", source, pts),
                       _bounded(number(v, "sweep.speed_points", source), "sweep.speed_points",
                                MAGNITUDE["speed"], " m/s (speeds)", source, pts))
                      for a, v in pts)
        if any(b[0] <= a[0] for a, b in itertools.pairwise(pairs)) or \
                any(v <= 0 for _, v in pairs):
            raise ParameterError("sweep.speed_points", pts, "accelerations must increase and "
                                 "speeds be > 0", source)
        payloads = _numbers(_get(sw, "sweep", "payloads_kg", source), "sweep.payloads_kg",
                            source, positive=False, limit=MAGNITUDE["mass"], unit=" kg")
        if any(p < 0 for p in payloads):
            raise ParameterError("sweep.payloads_kg", list(payloads), "must be >= 0 [kg]", source)
        sweep = Sweep(_numbers(_get(sw, "sweep", "accelerations_g", source),
                               "sweep.accelerations_g", source, unit=" G"), payloads,
                      _int(_get(sw, "sweep", "cycles", source), "sweep.cycles", source), pairs)

    rp = _section(data, "replay", source)
    _unknown_keys(rp, "replay", ("scene_offset", "camera_position"), source)
    plant_max_step = plant_integrator = plant_refresh = None
    if "plant" in data:
        pl = _section(data, "plant", source)
        _unknown_keys(pl, "plant", ("max_step", "integrator", "refresh"), source)
        if "max_step" in pl:
            plant_max_step = _q(pl, "plant", "max_step", "time", None, "positive", source)
        if "refresh" in pl:  # which integrators take it: checked with the integrator's name
            plant_refresh = _q(pl, "plant", "refresh", "time", None, "positive", source)
        if "integrator" in pl:  # its name is checked against the registry where the plant is
            plant_integrator = pl["integrator"]  # built (studies.scenarios: a higher layer)
            if not isinstance(plant_integrator, str) or not plant_integrator.strip():
                raise ParameterError("plant.integrator", plant_integrator,
                                     "must be an integrator's name (a string)", source)
    own = [("scenarios.model_payload_kg", model_payload)]  # the file's own runs, checked too
    own += [(f"scenario[{k}].payload_kg", s.payload) for k, s in enumerate(scenarios.values())]
    own += [] if sweep is None else [("sweep.payloads_kg", p) for p in sweep.payloads]
    for key, value in own:
        check_payload(value, key, payload_max, name, None, source)
    return RobotSetup(
        name=name,
        control_period=_q(ctl, "control", "period", "time", None, "positive", source),
        joint_speed_limit=_q(lim, "limits", "joint_speed", "angular_speed", None, "positive",
                             source),
        parallel_measure_min=pm,
        gains=gains,
        gains_side=side,
        gains_side_source=side_src,
        gear_ratio=ratio,
        friction=friction,
        counts_per_rev=counts,
        velocity_estimator=est,
        velocity_cutoff_hz=cutoff,
        observer_accel_std=observer_accel,
        workspace_low=np.array([b[0] for b in box]),
        workspace_high=np.array([b[1] for b in box]),
        up=up,
        grid_counts=grid_counts,
        model_error_points=me_points,
        model_error_accels_g=me_accels,
        model_error_program=me_program,
        model_error_feed_overrides=me_overrides,
        model_error_origin=me_origin,
        picks=picks,
        places=places,
        paper_picks=paper_picks,
        paper_places=paper_places,
        arc_height=arc_height,
        adept_center=adept_center,
        adept_across=adept_across,
        programs=programs,
        gcode_limits=gcode_limits,
        scenario_controllers=controllers,
        model_split=split,
        model_payload=model_payload,
        scenarios=scenarios,
        sweep=sweep,
        scene_offset=_q(rp, "replay", "scene_offset", "length", 3, "any", source),
        camera_position=_q(rp, "replay", "camera_position", "length", 3, "any", source),
        plant_max_step=plant_max_step,
        plant_integrator=plant_integrator,
        plant_refresh=plant_refresh,
        payload_max=payload_max,
        file=None if source == "<dict>" else source,
    )


def load_setup(path: str | Path, n_legs: int) -> RobotSetup:
    """Load and validate a setup file (TOML).

    Raises:
        ParameterError: unreadable file, not TOML, or a value is invalid (names the file).
    """
    return parse_setup(read_toml(path), n_legs, source=str(path))
