"""Studies as data: a TOML file names a robot, its scenarios, the controllers, the factors of
the reading (:mod:`pkm_pin.sim.reading`) with their levels, and a design; each case is a pure
function of its spec, cached under a content hash.

A study file::

    [study]
    name = "delta-oat"                    # a name for the table
    robot = "delta"
    scenarios = [1, 2, 3, "sweep"]        # [[scenario]] ids of the setup, "sweep" for its points
    controllers = ["pidff", "ff-st-smc"]  # default: the setup's scenarios.controllers
    design = "one-at-a-time"              # or "full-factorial", "list"
    cycles = 2                            # optional: cycles of every run instead of the setup's
    sweep_accels_g = [5.0, 20.0, 30.0]    # optional: the sweep points' accelerations
    sweep_payloads_kg = [0.0]             # optional: and payloads

    [baseline]                            # one-at-a-time: the reading varied around
    velocity = "lowpass-difference"

    [factors]                             # full-factorial and one-at-a-time: field -> levels
    torque_limit = ["paper", "unlimited"]
    velocity = ["lowpass-difference", "difference", "alpha-beta", "exact"]

    [[case]]                              # design = "list": one reading per table
    torque_limit = "unlimited"

Every name and level is checked when the file is read (the file, the key, the value and the
allowed values), before anything runs.

A case's key is the SHA-256 of its spec, the bytes of the robot's files (and of the G-code
programs its scenarios run), the package version and the hash of the package's source: a rerun
computes only the cases whose key has no result yet, and any change of code or robot files
recomputes.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from .._version import __version__
from ..description.quantities import read_toml
from ..description.resources import ROBOT_FILES, available_robots, robot_file
from ..exceptions import ParameterError, PkmError, UnknownNameError
from ..sim.reading import LEVELS, Reading
from . import designs

DESIGNS = ("full-factorial", "one-at-a-time", "list", "latin-hypercube", "sobol")
STUDY_KEYS = ("name", "robot", "scenarios", "controllers", "design", "cycles", "sweep_accels_g",
              "sweep_payloads_kg", "description", "samples", "seed")
TOP_KEYS = ("study", "baseline", "factors", "case", "gains")
#: Columns of the results table, in order (the reading's fields come after "controller").
METRIC_COLUMNS = ("rmse_T_mm", "rmse_J_deg", "E_tau", "E_tau_per_cycle", "E_tau_per_s",
                  "max_T_mm", "tau_max", "saturated_fraction", "joint_speed_max",
                  "reference_peak_torque_nm", "cycle_s", "n_cycles", "duration_s")
STATUS = ("ok", "incomplete", "error", "lost")


@dataclass(frozen=True)
class CaseSpec:
    """One run of a study: a scenario point, a controller and a reading.

    Attributes:
        robot: robot name.
        scenario: the [[scenario]] id, or the sweep's number (one after the last scenario).
        label: the scenario point as the tables print it ("3", "4 (20 G, 210 g)").
        controller: controller name.
        reading: the :class:`~pkm_pin.sim.reading.Reading` as a dict.
        accel_g, speed_m_s, payload_kg: a sweep point's peaks and payload (None: the scenario's).
        cycles: cycles of the run (None: the scenario's or the sweep's).
        gains: the controller's gains from the study file (an import path's keyword
            arguments), or None.
        overrides: gain and robot-fact factors -> value (:mod:`pkm_pin.studies.factors`), or
            None.
    """

    robot: str
    scenario: int
    label: str
    controller: str
    reading: dict
    accel_g: float | None = None
    speed_m_s: float | None = None
    payload_kg: float | None = None
    cycles: int | None = None
    gains: dict | None = None
    overrides: dict | None = None

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Study:
    """A parsed, validated study file: its cases in a fixed order."""

    name: str
    robot: str
    design: str
    cases: list[CaseSpec]
    readings: list[Reading]
    file: str | None = None
    description: str = ""
    factors: dict[str, list] = field(default_factory=dict)
    baseline: Reading = field(default_factory=Reading)
    #: The factors of a design with gain or robot-fact factors, or a sampled one
    #: (:class:`~pkm_pin.studies.designs.Factor`), else empty.
    design_factors: list = field(default_factory=list)


def _fail(key: str, value: Any, allowed: str, source: str) -> ParameterError:
    return ParameterError(key, value, allowed, source)


def _levels(name: str, values: Any, source: str) -> list:
    key = f"factors.{name}"
    if name not in {f for f in Reading.__dataclass_fields__}:
        raise _fail(key, values, f"unknown factor: allowed {list(Reading.__dataclass_fields__)}",
                    source)
    if not isinstance(values, list) or not values:
        raise _fail(key, values, "must be a non-empty list of levels", source)
    out = []
    for v in values:
        try:
            Reading(**{name: v})
        except ParameterError as exc:
            raise _fail(key, v, exc.allowed, source) from None
        if any(v == o and type(v) is type(o) for o in out):
            raise _fail(key, v, "is listed twice", source)
        out.append(v)
    return out


def readings_of(design: str, factors: dict[str, list], baseline: Reading,
                cases: list[Reading]) -> list[Reading]:
    """The design's readings, in a fixed order: the full factorial (the first factor slowest),
    the baseline then each factor's other levels one at a time, or the list."""
    if design == "list":
        return list(cases)
    if design == "full-factorial":
        names = list(factors)
        base = baseline.to_dict()
        return [Reading(**{**base, **dict(zip(names, combo, strict=True))})
                for combo in itertools.product(*(factors[n] for n in names))]
    out = [baseline]
    for name, levels in factors.items():
        for v in levels:
            r = Reading(**{**baseline.to_dict(), name: v})
            if r != baseline:
                out.append(r)
    return out


def load_study(path: str | Path, allow_imports: bool = False) -> Study:
    """Read and validate a study file.

    Args:
        allow_imports: whether controllers named by import path (``module:Class``, the user's
            own code on the user's path) may be imported; a study file is data, so naming one
            without this opt-in is refused (``pkm-pin study --allow-import``).

    Raises:
        ParameterError: names the file, the key, the value and what is allowed.
        UnknownNameError: an unknown robot or controller (lists the known ones).
    """
    source = str(path)
    data = read_toml(path)
    for k in data:
        if k not in TOP_KEYS:
            raise _fail(k, data[k], f"unknown table: allowed {list(TOP_KEYS)}", source)
    st = data.get("study")
    if not isinstance(st, dict):
        raise _fail("study", st, "the [study] table is required", source)
    for k in st:
        if k not in STUDY_KEYS:
            raise _fail(f"study.{k}", st[k], f"unknown key: allowed {list(STUDY_KEYS)}", source)
    robot = st.get("robot")
    if robot not in available_robots():
        raise UnknownNameError("robot", robot, available_robots(),
                               "study.robot names a robot of the search path", source)
    name = st.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise _fail("study.name", name, "must be a non-empty string", source)
    design = st.get("design")
    if design not in DESIGNS:
        raise _fail("study.design", design, f"allowed: {list(DESIGNS)}", source)

    from ..robot import robot_setup
    from .scenarios import scenario_controllers, sweep_id

    setup = robot_setup(robot)
    sweep_no = sweep_id(setup) if setup.sweep is not None else None
    allowed_sc = [*sorted(setup.scenarios), *(["sweep"] if sweep_no is not None else [])]
    scs = st.get("scenarios", allowed_sc)
    if not isinstance(scs, list) or not scs:
        raise _fail("study.scenarios", scs, f"must be a non-empty list of {allowed_sc}", source)
    for s in scs:
        if isinstance(s, bool) or s not in allowed_sc:
            raise _fail("study.scenarios", s, f"allowed: {allowed_sc}", source)
    from ..control.registry import CONTROLLERS

    ctls = st.get("controllers")
    if ctls is not None:
        if not isinstance(ctls, list) or not ctls:
            raise _fail("study.controllers", ctls, "must be a non-empty list of names", source)
        for c in ctls:
            if designs.is_import_path(c):
                designs.check_import(c, allow_imports, source)
                continue
            if c not in CONTROLLERS or c not in setup.gains:
                known = sorted(set(CONTROLLERS.names()) & set(setup.gains))
                raise UnknownNameError("controller", c, known,
                                       f"study.controllers: the controllers with gains in "
                                       f"{robot}'s setup", source)
    cycles = st.get("cycles")
    if cycles is not None and (isinstance(cycles, bool) or not isinstance(cycles, int)
                               or not 1 <= cycles <= 1000):
        raise _fail("study.cycles", cycles, "must be an integer in [1, 1000]", source)
    sw_acc, sw_pay = st.get("sweep_accels_g"), st.get("sweep_payloads_kg")
    for key, val in (("sweep_accels_g", sw_acc), ("sweep_payloads_kg", sw_pay)):
        if val is not None:
            if sweep_no is None:
                raise _fail(f"study.{key}", val, f"robot '{robot}' has no [sweep]", source)
            if not isinstance(val, list) or not val or not all(
                    isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)
                    and x >= 0 for x in val):
                raise _fail(f"study.{key}", val, "must be a non-empty list of numbers >= 0",
                            source)

    fac = data.get("factors", {})
    study_gains = designs.study_gains(data.get("gains"), ctls, source)
    points = designs.design_points(st, data, design, robot, ctls or list(
        setup.scenario_controllers), study_gains, source)
    if points is not None:
        design_factors, points = points
        factors = {}
    elif design != "list":
        if not isinstance(fac, dict) or not fac:
            raise _fail("factors", fac, f"design '{design}' needs a [factors] table of "
                        f"field = [levels], fields: {list(LEVELS)} and the numeric ones", source)
        factors = {n: _levels(n, v, source) for n, v in fac.items()}
    elif "factors" in data:
        raise _fail("factors", fac, "design 'list' takes [[case]] tables, not [factors]", source)
    else:
        factors = {}
    # One at a time varies around the baseline; a full factorial takes its unvaried fields from it.
    baseline = Reading.from_dict(data.get("baseline", {}), source, "baseline")
    listed = []
    if design == "list":
        raw = data.get("case")
        if not isinstance(raw, list) or not raw:
            raise _fail("case", raw, "design 'list' needs [[case]] tables", source)
        listed = [Reading.from_dict(c, source, f"case[{i}]") for i, c in enumerate(raw)]
    elif "case" in data:
        raise _fail("case", data["case"], f"[[case]] tables need design = 'list', not "
                    f"'{design}'", source)
    readings = readings_of(design, factors, baseline, listed) if points is None else list(
        dict.fromkeys(r for r, _ in points))
    if points is None:
        points, design_factors = [(r, None) for r in readings], []
    # Readings that do not apply to a scenario are refused here, not at run time.
    for r in readings:
        if r.cycle != "widened":
            for s in scs:
                if s != "sweep" and setup.scenarios[s].kind == "gcode":
                    raise _fail("factors.cycle" if design != "list" else "case.cycle", r.cycle,
                                f"applies to pick-and-place scenarios only: scenario {s} runs "
                                "a G-code program", source)
            if r.cycle == "fig8" and setup.paper_picks is None:
                raise _fail("factors.cycle", r.cycle, f"robot '{robot}' has no "
                            "pick_and_place.paper_picks", source)
        if r.encoder_noise > 0 and setup.counts_per_rev is None:
            raise _fail("factors.encoder_noise", r.encoder_noise,
                        "needs an encoder (sensors.counts_per_rev)", source)
    cases = []
    for s in scs:
        if s == "sweep":
            sw = setup.sweep
            sweep_points = [(a, p) for p in (sw.payloads if sw_pay is None else sw_pay)
                            for a in (sw.accels_g if sw_acc is None else sw_acc)]
            ctl_list = ctls or list(setup.scenario_controllers)
            for r, ov in points:
                for a, p in sweep_points:
                    for c in ctl_list:
                        cases.append(CaseSpec(robot, sweep_no, f"{sweep_no} ({a:g} G, "
                                              f"{p * 1e3:.0f} g)", c, r.to_dict(),
                                              accel_g=float(a), speed_m_s=float(sw.speed(a)),
                                              payload_kg=float(p),
                                              cycles=cycles or sw.cycles,
                                              gains=study_gains.get(c), overrides=ov))
            continue
        ctl_list = ctls or list(scenario_controllers(setup, setup.scenarios[s]))
        for r, ov in points:
            for c in ctl_list:
                cases.append(CaseSpec(robot, s, str(s), c, r.to_dict(), cycles=cycles,
                                      gains=study_gains.get(c), overrides=ov))
    desc = st.get("description", "")
    return Study(name=name, robot=robot, design=design, cases=cases, readings=readings,
                 file=source, description=desc if isinstance(desc, str) else "",
                 factors=factors, baseline=baseline, design_factors=design_factors)


# -- content hash --------------------------------------------------------------------------------

_SOURCE_HASH: str | None = None


def source_hash() -> str:
    """SHA-256 of the package's Python sources (path and bytes, sorted), the UI layer left out
    (it does not change a result)."""
    global _SOURCE_HASH
    if _SOURCE_HASH is None:
        root = Path(__file__).resolve().parent.parent
        h = hashlib.sha256()
        for p in sorted(root.rglob("*.py")):
            if p.relative_to(root).parts[0] == "ui":
                continue
            h.update(p.relative_to(root).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
        _SOURCE_HASH = h.hexdigest()
    return _SOURCE_HASH


def robot_files_hash(robot: str) -> str:
    """SHA-256 of the robot's files and of the G-code programs its scenarios run."""
    from ..reference.gcode import program_path
    from ..robot import robot_setup

    h = hashlib.sha256()
    for kind in sorted(ROBOT_FILES):
        h.update(kind.encode() + b"\0" + robot_file(robot, kind).read_bytes() + b"\0")
    for sc in sorted(robot_setup(robot).scenarios.values(), key=lambda s: s.id):
        if sc.kind == "gcode":
            h.update(program_path(sc.program).read_bytes())
    return h.hexdigest()


def case_key(spec: CaseSpec, files_hash: str, controller_hash: str | None = None) -> str:
    """The case's content hash (hex, 24 characters); ``controller_hash``: the source file's
    hash of a controller named by import path."""
    key = {"spec": spec.to_dict(), "robot_files": files_hash, "version": __version__,
           "source": source_hash()}
    if controller_hash is not None:
        key["controller_source"] = controller_hash
    blob = json.dumps(key, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:24]


# -- one case ----------------------------------------------------------------------------------

def _row(spec: CaseSpec, key: str) -> dict:
    row = {"key": key, "robot": spec.robot, "scenario": spec.scenario, "label": spec.label,
           "accel_g": spec.accel_g, "payload_kg": spec.payload_kg, "controller": spec.controller}
    row.update({f"reading.{k}": v for k, v in spec.reading.items()})
    row.update(spec.overrides or {})
    row.update({m: math.nan for m in METRIC_COLUMNS})
    row.update({"wall_s": math.nan, "status": "error", "error": ""})
    return row


def run_case_spec(spec: CaseSpec, key: str = "", keep_run: bool = False) -> dict:
    """Run one case and return its table row (and, with ``keep_run``, the run file's bytes
    under ``"run_bytes"``). Never raises for a failing case: the row has status "error" and the
    one-line error."""
    from ..description.setup import Scenario
    from .scenarios import _run, get_scenario

    row = _row(spec, key)
    t0 = time.perf_counter()
    try:
        reading = Reading(**spec.reading)
        from ..robot import robot_setup

        setup = robot_setup(spec.robot)
        if spec.accel_g is not None:
            sc = Scenario(id=0, payload=spec.payload_kg, cycles=spec.cycles, table="",
                          accel_g=spec.accel_g, speed=spec.speed_m_s)
            run = _run(spec.robot, spec.controller, sc, None, None, None, record=False,
                       reading=reading, gains=spec.gains, overrides=spec.overrides)
        else:
            sc = get_scenario(setup, spec.scenario)
            run = _run(spec.robot, spec.controller, sc, spec.cycles, None, None, record=True,
                       reading=reading, gains=spec.gains, overrides=spec.overrides)
        m = run.metrics()
        row.update({k: getattr(m, k) for k in METRIC_COLUMNS if hasattr(m, k)})
        row["reference_peak_torque_nm"] = float(run.meta.reference_peak_torque_nm)
        row["cycle_s"] = float(run.meta.trajectory.get("cycle_duration_s", math.nan))
        row["n_cycles"] = int(run.meta.trajectory.get("n_cycles", 0))
        row["duration_s"] = float(len(run.t) * run.meta.control_period_s)
        row["status"] = "ok" if run.complete else "incomplete"
        row["error"] = run.meta.error or ""
        if keep_run:
            row["run_bytes"] = run.to_bytes()
    except PkmError as exc:
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
    except Exception as exc:  # a bug: recorded with where it happened, the study goes on
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        row["error"] = (f"{type(exc).__name__}: {exc} ({Path(tb.filename).name}:{tb.lineno})"
                        .splitlines()[0])
    row["wall_s"] = time.perf_counter() - t0
    return row


# -- the results table -------------------------------------------------------------------------

def table_columns(rows: list[dict]) -> list[str]:
    """The columns in order: the case, the reading, the metrics, wall time and status."""
    head = ["key", "robot", "scenario", "label", "accel_g", "payload_kg", "controller"]
    reading = sorted({k for r in rows for k in r if k.startswith("reading.")},
                     key=lambda k: list(Reading.__dataclass_fields__).index(k.split(".", 1)[1]))
    return [*head, *reading, *designs.columns(rows), *METRIC_COLUMNS, "wall_s", "status",
            "error"]


#: Column types of the table ("float" when not listed).
COLUMN_TYPES = {"key": "str", "robot": "str", "scenario": "int", "label": "str",
                "controller": "str", "reading.torque_limit": "str",
                "reading.payload_known": "bool", "reading.velocity": "str",
                "reading.feedforward": "str", "reading.delay": "int",
                "reading.anti_windup": "str", "reading.split": "str", "reading.cycle": "str",
                "reading.noise_seed": "int", "n_cycles": "int", "status": "str", "error": "str",
                "gains.side": "str"}


def _cell(v: Any, kind: str) -> Any:
    if v is None or (kind != "float" and isinstance(v, float) and math.isnan(v)):
        return None
    return v


def write_table(rows: list[dict], path: str | Path, csv: bool = False) -> list[Path]:
    """Write the rows as Parquet (and CSV beside it with ``csv``), atomically; returns the
    paths. One row per run, in the study's order."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from ..io import atomic_write

    arrow = {"str": pa.string(), "int": pa.int64(), "bool": pa.bool_(), "float": pa.float64()}
    cols = table_columns(rows)
    table = pa.table({c: pa.array([_cell(r.get(c), COLUMN_TYPES.get(c, "float")) for r in rows],
                                  type=arrow[COLUMN_TYPES.get(c, "float")]) for c in cols})
    path = Path(path)
    out = [atomic_write(path, lambda p: pq.write_table(table, p, compression="zstd"),
                        suffix=".parquet")]
    if csv:
        out.append(atomic_write(path.with_suffix(".csv"),
                                lambda p: pacsv.write_csv(table, p), suffix=".csv"))
    return out


def read_table(path: str | Path) -> list[dict]:
    """The rows of a results table written by :func:`write_table`."""
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pylist()
