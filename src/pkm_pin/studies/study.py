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
import re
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
#: The most cases a study may expand to. The largest shipped study has 476; at ~5 kB of spec,
#: row and cache entry per case this keeps a study's bookkeeping near 250 MB, and 50,000 runs of
#: a few seconds each are already days of one core. Counted before anything is expanded.
MAX_CASES = 50_000
#: The largest study file read [bytes]: 100,000 numeric levels fit; tomllib's parse of it stays
#: a few hundred MB at most.
MAX_STUDY_BYTES = 4 * 1024 * 1024
#: A study's name is the table's file name in --out: a plain name, never a path.
NAME_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}", re.ASCII)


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
    seen = set()  # (type, level): a set, so that the check stays linear in the levels
    for v in values:
        try:
            Reading(**{name: v})
        except ParameterError as exc:
            raise _fail(key, v, exc.allowed, source) from None
        if (type(v), v) in seen:
            raise _fail(key, v, "is listed twice", source)
        seen.add((type(v), v))
        out.append(v)
    return out


def count_readings(design: str, factors: dict[str, list], baseline: Reading,
                   cases: list[Reading]) -> int | None:
    """The number of readings :func:`readings_of` gives, computed without expanding them (None
    for a design it does not know)."""
    if design == "list":
        return len(cases)
    if design == "full-factorial":
        return math.prod(len(v) for v in factors.values())
    if design == "one-at-a-time":
        return 1 + sum(v != getattr(baseline, n) for n, v_list in factors.items()
                       for v in v_list)
    return None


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
    try:
        size = Path(path).stat().st_size
    except OSError:
        size = 0  # read_toml names the file and the reason
    if size > MAX_STUDY_BYTES:
        raise _fail("file", source, f"is {size} bytes: a study file is at most "
                    f"{MAX_STUDY_BYTES} bytes", source)
    try:
        data = read_toml(path)
    except RecursionError:
        raise _fail("file", source, "nests arrays or tables too deeply to be read",
                    source) from None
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
    # The name is the table's file name in --out: never a path, a control character or a dot.
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise _fail("study.name" if "name" in st else "study.name (the file's stem)", name,
                    "must be 1-100 ASCII letters, digits, '.', '_' or '-', starting with a "
                    "letter or a digit (it names the table in --out)", source)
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
    for k, p in enumerate(sw_pay or []):  # the robot's limits.payload_max, where it has one
        setup.check_payload(float(p), f"study.sweep_payloads_kg[{k}]", source)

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
    if points is None:
        # Count before expanding: a few kB of levels can multiply to billions of cases.
        n_read = count_readings(design, factors, baseline, listed)
        if n_read is not None:
            per_reading = 0
            for s in scs:
                if s == "sweep":
                    sw = setup.sweep
                    per_reading += (len(sw.payloads if sw_pay is None else sw_pay)
                                    * len(sw.accels_g if sw_acc is None else sw_acc)
                                    * len(ctls or setup.scenario_controllers))
                else:
                    per_reading += len(ctls or scenario_controllers(setup, setup.scenarios[s]))
            if n_read * per_reading > MAX_CASES:
                raise _fail("study", f"{n_read} readings x {per_reading} runs each",
                            f"expands to {n_read * per_reading} cases, more than the "
                            f"{MAX_CASES} a study may have: fewer levels, or split the study",
                            source)
        readings = readings_of(design, factors, baseline, listed)
        points, design_factors = [(r, None) for r in readings], []
    else:
        readings = list(dict.fromkeys(r for r, _ in points))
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
    if len(cases) > MAX_CASES:  # a design count_readings does not know, counted here
        raise _fail("study", f"{len(cases)} cases", f"more than the {MAX_CASES} a study may "
                    "have: fewer levels, or split the study", source)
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


#: The statuses a stored row may have ("lost" rows are never stored).
STORED_STATUS = ("ok", "incomplete", "error")
#: The longest error message a stored row may carry [characters].
MAX_ERROR_CHARS = 10_000
_INT64 = 2**63


def row_problem(row: Any, spec: CaseSpec, key: str) -> str | None:
    """Why ``row`` is not a row of ``spec`` under ``key`` as :func:`run_case_spec` writes it
    (None: it is one): the fields of :func:`_row` exactly, the case's own fields equal to the
    spec's (same type), numbers in the float columns, an integer or null ``n_cycles``, a stored
    status and a one-line error. A cached or a worker's row that fails is recomputed, not
    trusted."""
    if not isinstance(row, dict):
        return f"not a table but {type(row).__name__}"
    want = _row(spec, key)
    if row.keys() != want.keys():
        missing, extra = sorted(want.keys() - row.keys()), sorted(map(str, row.keys() - want))
        return f"fields missing {missing}, unknown {extra}"
    free = {*METRIC_COLUMNS, "wall_s", "status", "error"}
    for k, v in want.items():
        got = row[k]
        if k not in free:
            if type(got) is not type(v) or got != v:
                return f"'{k}' = {got!r:.80}, the case has {v!r}"
        elif k == "n_cycles":
            nan = isinstance(got, float) and math.isnan(got)  # an error row's, before JSON
            if got is not None and not nan and (type(got) is not int or not 0 <= got < _INT64):
                return f"'n_cycles' = {got!r:.80}: not an integer"
        elif k == "status":
            if got not in STORED_STATUS or type(got) is not str:
                return f"'status' = {got!r:.80}: allowed {list(STORED_STATUS)}"
        elif k == "error":
            if type(got) is not str or "\n" in got or len(got) > MAX_ERROR_CHARS:
                return f"'error' = {got!r:.80}: not a one-line message"
        elif got is not None and not (isinstance(got, float)
                                      or (type(got) is int and abs(got) <= 2**53)):
            return f"'{k}' = {got!r:.80}: not a number"
    return None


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
