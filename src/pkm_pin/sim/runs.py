"""Recorded runs: the self-describing run file and the metrics of the paper (eqs. 53–54).

Run file format (version 2): a ``.npz`` archive, readable with numpy alone::

    data = numpy.load("run.npz")
    meta = json.loads(str(data["meta"]))   # the fields of RunMeta (robot, controller + gains,
                                           # scenario, trajectory, sensors, seeds, limits,
                                           # versions, complete, error), schema_version and
                                           # format_version
    data["t"]          # (N,)   sample times [s] (controller period)
    data["q"]          # (N, n) true actuated angles [rad]
    data["qd"]         # (N, n) true actuated velocities [rad/s]
    data["q_meas"]     # (N, n) measured angles (encoder) [rad]
    data["qd_meas"]    # (N, n) estimated velocities [rad/s]
    data["q_d"], data["qd_d"]  # (N, n) desired joint trajectory [rad, rad/s]
    data["tau"]        # (N, n) applied torques (after saturation) [N m]
    data["X"]          # (N, 3) true plate position from the plant [m]
    data["X_meas"]     # (N, 3) forward kinematics of q_meas [m] (what the paper measures)
    data["X_d"]        # (N, 3) desired plate position [m]
    data["residual"]   # (N,)   loop-closure residual after each step [m]
    data["q_tree"]     # (N, nq) the plant's whole tree configuration (every body, for replay)
    data["rod_force"]  # (N, k) axial force of each rod (closure) under the applied torque [N],
                       #        tension > 0, in the side file's closure order
    data["rod_force_internal"]  # (N, k) the part of it the internal torque causes [N]
    data["tau_internal"]        # (N, n - 3) the applied torque's coordinates in the internal
                                #        (null-space) basis of Aᵀ [N m]; width 0 without
                                #        actuation redundancy

Sample k holds the state measured at t_k and the torque applied over [t_k, t_k+1). The archive
is written atomically and deterministically (fixed zip timestamps, no wall-clock time inside):
same inputs and seed, same bytes.

:meth:`Run.load` checks what it reads (:meth:`Run.validate`, :meth:`RunMeta.validate`): every
array of the list above, of a real dtype (read as float64), of its rank and of consistent
lengths; no other entry (the layout is versioned); ``t`` finite and strictly increasing; the
meta's fields of their types, names (robot, controller, robot_params.name) matching
:data:`NAME_PATTERN`, ``torque_limit`` > 0. Anything else is a one-line :class:`RunFileError`
naming the file.
"""

from __future__ import annotations

import io
import json
import math
import numbers
import re
import tokenize
import zipfile
import zlib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import RunFileError
from ..io import atomic_write_bytes

#: Version of the archive layout; 1 was an untyped meta dict (pkm_pin 0.1).
FORMAT_VERSION = 2
#: Version of the RunMeta schema stored in ``meta``.
META_SCHEMA_VERSION = 1
ARRAYS = ("t", "q", "qd", "q_meas", "qd_meas", "q_d", "qd_d", "tau", "X", "X_meas", "X_d",
          "residual", "q_tree", "rod_force", "rod_force_internal", "tau_internal")
#: Degrees of freedom of the platform of the robots run files describe (three translations).
PLATFORM_DOF = 3
#: Rank and width of each array: "N" the samples, "n" the actuated joints, "nq" the tree.
ARRAY_SHAPES: dict[str, tuple[str | int, ...]] = {
    "t": ("N",), "q": ("N", "n"), "qd": ("N", "n"), "q_meas": ("N", "n"),
    "qd_meas": ("N", "n"), "q_d": ("N", "n"), "qd_d": ("N", "n"), "tau": ("N", "n"),
    "X": ("N", 3), "X_meas": ("N", 3), "X_d": ("N", 3), "residual": ("N",), "q_tree": ("N", "nq"),
    "rod_force": ("N", "k"), "rod_force_internal": ("N", "k"), "tau_internal": ("N", "r"),
}
#: Names stored in a run that reach a URDF, an HTML page or a figure (robot, controller, ...).
NAME_PATTERN = r"^[A-Za-z0-9_.+-]{1,64}$"
_NAME_RE = re.compile(NAME_PATTERN)
#: Fields of RunMeta that must be JSON objects (or, for the second set, null).
_DICT_FIELDS = ("robot_params", "gains", "controller_model", "trajectory", "sensors", "seeds",
                "plant", "versions")
_OPTIONAL_DICT_FIELDS = ("scenario", "friction", "replay", "reading")
#: Fields added after files were written: absent in older files, None when read back.
_LATER_FIELDS = ("reading",)


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters (hostile values can be huge)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # pragma: no cover - ints beyond str() limits
        text = f"<{type(value).__name__}>"
    text = text.replace("\n", " ").replace("\r", " ")
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:200]


def is_name(value: Any) -> bool:
    """Whether ``value`` is a string matching :data:`NAME_PATTERN`."""
    return isinstance(value, str) and _NAME_RE.fullmatch(value) is not None


def is_real(value: Any) -> bool:
    """A JSON number (int or float, not bool) that converts to a float (huge ints do not)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


@dataclass(frozen=True)
class RunMeta:
    """What a run was: enough to repeat it and to replay it without the robot's files.

    Attributes:
        robot: robot name.
        robot_params: the mechanism's parameters (SI; the replay rebuilds the URDF from them).
        payload_kg: payload on the plant's plate [kg].
        controller: controller name; gains: its gains (per-joint lists).
        controller_model: the controllers' simplified model ({"split", "payload_kg"}).
        scenario: the paper's scenario (id, accel_g, speed, payload, cycles, table), or None.
        trajectory: the reference's spec (name, peaks, period, cycles, ...).
        control_period_s: controller period [s].
        sensors: the sensor model (counts, estimator, cut-off, noise, seed).
        seeds: every seed of the run by use ({"sensors": ...}).
        friction: the plant's actuated-joint friction, or None.
        plant: plant settings (max_step_s, residual_bound_m, integrator).
        torque_limit: saturation [N m].
        redundancy_projection: whether eq. 52 was applied.
        reference_peak_torque_nm: largest feedforward torque the reference asks [N m] (nan: none).
        replay: the replay camera ({"scene_offset_m", "camera_position_m"}) or None.
        versions: package versions.
        complete: False if the plant diverged; error: its message.
        reading: the reading of the paper's unstated settings
            (:class:`~pkm_pin.sim.reading.Reading` as a dict), or None (not recorded).
        schema_version: :data:`META_SCHEMA_VERSION`.
    """

    robot: str
    robot_params: dict
    payload_kg: float
    controller: str
    gains: dict
    controller_model: dict
    scenario: dict | None
    trajectory: dict
    control_period_s: float
    sensors: dict
    seeds: dict
    friction: dict | None
    plant: dict
    torque_limit: float
    redundancy_projection: bool
    reference_peak_torque_nm: float
    replay: dict | None
    versions: dict
    complete: bool
    error: str | None
    reading: dict | None = None
    schema_version: int = META_SCHEMA_VERSION

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Any, where: str) -> RunMeta:
        """Validate a stored meta object.

        Raises:
            RunFileError: not an object, a missing field, or an unknown schema version.
        """
        if not isinstance(data, dict):
            raise RunFileError(f"{where}: meta is {type(data).__name__}, not a JSON object")
        version = data.get("schema_version")
        if isinstance(version, bool) or not isinstance(version, int) or version < 1:
            raise RunFileError(f"{where}: meta schema_version {version!r} is not a positive "
                               "integer")
        if version != META_SCHEMA_VERSION:
            rel = "newer" if version > META_SCHEMA_VERSION else "older"
            raise RunFileError(f"{where}: meta schema version {version} is {rel} than the one "
                               f"this pkm_pin reads ({META_SCHEMA_VERSION})")
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in data and n not in _LATER_FIELDS]
        if missing:
            raise RunFileError(f"{where}: meta lacks {missing}")
        meta = cls(**{n: data[n] for n in names if n in data})
        meta.validate(where)
        return meta

    def validate(self, where: str = "run") -> None:
        """Check the type (and, where a consumer needs it, the range) of every field; keys
        not in RunMeta are ignored by :meth:`from_dict`.

        Raises:
            RunFileError: names the key, its value and what is allowed.
        """
        def bad(key: str, value: Any, allowed: str) -> RunFileError:
            return RunFileError(f"{where}: meta '{key}' = {short_repr(value)}: {allowed}")

        for key in ("robot", "controller"):
            if not is_name(getattr(self, key)):
                raise bad(key, getattr(self, key), f"must be a string matching {NAME_PATTERN}")
        for key in _DICT_FIELDS:
            if not isinstance(getattr(self, key), dict):
                raise bad(key, getattr(self, key), "must be a JSON object")
        # The replay writes it into a URDF (<robot name="...">).
        if "name" in self.robot_params and not is_name(self.robot_params["name"]):
            raise bad("robot_params.name", self.robot_params["name"],
                      f"must be a string matching {NAME_PATTERN}")
        for key in _OPTIONAL_DICT_FIELDS:
            if getattr(self, key) is not None and not isinstance(getattr(self, key), dict):
                raise bad(key, getattr(self, key), "must be a JSON object or null")
        for key in ("redundancy_projection", "complete"):
            if not isinstance(getattr(self, key), bool):
                raise bad(key, getattr(self, key), "must be true or false")
        if self.error is not None and not isinstance(self.error, str):
            raise bad("error", self.error, "must be a string or null")
        for key, allowed, ok in (
                ("torque_limit", "must be a number > 0 [N m] (inf: no saturation)",
                 lambda v: v > 0),
                ("control_period_s", "must be a finite number > 0 [s]",
                 lambda v: math.isfinite(v) and v > 0),
                ("payload_kg", "must be a finite number >= 0 [kg]",
                 lambda v: math.isfinite(v) and v >= 0),
                ("reference_peak_torque_nm", "must be a number >= 0 [N m] or NaN (none)",
                 lambda v: math.isnan(v) or v >= 0)):
            value = getattr(self, key)
            if not is_real(value) or not ok(float(value)):
                raise bad(key, value, allowed)
        if isinstance(self.scenario, dict) and "id" in self.scenario:
            sid = self.scenario["id"]
            if not (is_name(sid) or (isinstance(sid, int) and not isinstance(sid, bool)
                                     and abs(sid) < 10**9)):
                raise bad("scenario.id", sid, f"must be an integer or match {NAME_PATTERN}")
        if self.replay is not None:
            for key in ("scene_offset_m", "camera_position_m"):
                v = self.replay.get(key)
                if not (isinstance(v, list) and len(v) == 3 and all(is_real(x) for x in v)
                        and all(math.isfinite(float(x)) for x in v)):
                    raise bad(f"replay.{key}", v, "must be a list of 3 finite numbers [m]")


def _regenerate_hint(meta: dict) -> str:
    """The command that writes a current run file like an old one (as far as it says)."""
    sc = meta.get("scenario") if isinstance(meta.get("scenario"), dict) else {}
    parts = ["pkm-pin simulate", str(meta.get("robot", "ROBOT"))]
    if isinstance(meta.get("controller"), str):
        parts += ["--controller", meta["controller"]]
    if "id" in sc:
        parts += ["--scenario", str(sc["id"])]
    return " ".join([*parts, "--out", "RUN.npz"])


@dataclass
class Metrics:
    """Tracking and effort figures of a run (paper eqs. 53–54 and more).

    Attributes:
        rmse_T_mm: Cartesian RMSE from the FK of the measured joints [mm] (eq. 53).
        rmse_J_deg: joint RMSE [deg] (eq. 53).
        E_tau: sum over samples and joints of |Γ| [N m] (eq. 54).
        E_tau_per_cycle: E_tau over the run's reference cycles [N m] (compares runs whatever
            the number of cycles; nan when the reference does not say).
        E_tau_per_s: E_tau over the run's duration, N samples x period [N m/s] (compares runs
            whatever the cycle length; at 1 kHz the mean sum over joints of |Γ| x 1000).
        max_T_mm: largest Cartesian error [mm].
        max_J_deg: largest joint error [deg].
        tv_tau: total variation of the torque, sum |Γ(i+1) − Γ(i)| [N m] (chattering).
        tau_max: largest |Γ| [N m].
        saturated_fraction: fraction of samples with a saturated joint.
        joint_speed_max: largest true joint speed |q̇| [rad/s].
        internal_torque_rms: RMS of the internal (null-space of Aᵀ) part of the applied torque
            [N m] (0 without actuation redundancy).
        rod_force_max: largest rod force magnitude [N].
        internal_rod_force_rms: RMS over samples and rods of the rod forces the internal
            torque causes (the prestress) [N].
        internal_rod_force_max: their largest magnitude [N].
    """

    rmse_T_mm: float
    rmse_J_deg: float
    E_tau: float
    E_tau_per_cycle: float
    E_tau_per_s: float
    max_T_mm: float
    max_J_deg: float
    tv_tau: float
    tau_max: float
    saturated_fraction: float
    joint_speed_max: float
    internal_torque_rms: float
    rod_force_max: float
    internal_rod_force_rms: float
    internal_rod_force_max: float


@dataclass
class Run:
    """A recorded closed-loop simulation: the time series of the module docstring, its
    :class:`RunMeta`, and the wall time it took (not stored: determinism)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_meas: np.ndarray
    qd_meas: np.ndarray
    q_d: np.ndarray
    qd_d: np.ndarray
    tau: np.ndarray
    X: np.ndarray
    X_meas: np.ndarray
    X_d: np.ndarray
    residual: np.ndarray
    q_tree: np.ndarray
    rod_force: np.ndarray
    rod_force_internal: np.ndarray
    tau_internal: np.ndarray
    meta: RunMeta
    wall_time_s: float = field(default=math.nan, compare=False)
    #: The file it was loaded from (None: made in memory), for error messages.
    source: str | None = field(default=None, compare=False, repr=False)

    @property
    def where(self) -> str:
        """How error messages name this run: its file, or the robot and controller."""
        if self.source is not None:
            return f"run file {self.source}"
        robot = getattr(self.meta, "robot", "?")
        controller = getattr(self.meta, "controller", "?")
        return f"run of {short_repr(robot)} {short_repr(controller)}"

    def validate(self, where: str | None = None) -> None:
        """Check the meta and that every series has its rank, a real dtype and consistent
        lengths (:data:`ARRAY_SHAPES`), and that ``t`` is finite and strictly increasing.

        Raises:
            RunFileError: names the run (its file), the array, its shape or dtype and what is
                allowed.
        """
        where = where or self.where
        if not isinstance(self.meta, RunMeta):
            raise RunFileError(f"{where}: meta is {type(self.meta).__name__}, not a RunMeta")
        self.meta.validate(where)
        sizes: dict[str, int] = {}
        for name, spec in ARRAY_SHAPES.items():
            arr = getattr(self, name)
            if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "fiu":
                kind = arr.dtype if isinstance(arr, np.ndarray) else type(arr).__name__
                raise RunFileError(f"{where}: array '{name}' has dtype {kind}: must be real "
                                   "numbers (float or int)")
            shape_txt = "(" + ", ".join(str(d) for d in spec) + ")"
            if arr.ndim != len(spec):
                raise RunFileError(f"{where}: array '{name}' has shape {arr.shape}: must be "
                                   f"{shape_txt}")
            for dim, want in zip(arr.shape, spec, strict=True):
                if isinstance(want, int):
                    ok = dim == want
                else:
                    ok = sizes.setdefault(want, dim) == dim
                if not ok:
                    raise RunFileError(f"{where}: array '{name}' has shape {arr.shape}: must be "
                                       f"{shape_txt} with {sizes} (from the arrays before it)")
        if sizes["N"] < 1:
            raise RunFileError(f"{where}: the run has no samples (t has shape {self.t.shape})")
        if sizes["r"] != sizes["n"] - PLATFORM_DOF:
            raise RunFileError(f"{where}: array 'tau_internal' has width {sizes['r']}: must be "
                               f"n - {PLATFORM_DOF} = {sizes['n'] - PLATFORM_DOF} (the degree of "
                               "actuation redundancy)")
        # n >= 3 already follows from r = n - 3 >= 0.
        for dim in ("nq", "k"):
            if sizes[dim] < 1:
                raise RunFileError(f"{where}: arrays of width {dim} = 0: need at least 1")
        t = self.t
        if not np.all(np.isfinite(t)):
            raise RunFileError(f"{where}: array 't' has non-finite values: sample times must "
                               "be finite")
        rising = np.diff(t.astype(np.float64)) > 0  # (one sample: nothing to compare)
        if not np.all(rising):
            k = int(np.argmin(rising))
            raise RunFileError(f"{where}: array 't' is not strictly increasing (t[{k}] = "
                               f"{float(t[k])!r}, t[{k + 1}] = {float(t[k + 1])!r})")

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """The stored series by name (:data:`ARRAYS`)."""
        return {name: getattr(self, name) for name in ARRAYS}

    @property
    def complete(self) -> bool:
        return bool(self.meta.complete)

    def metrics(self) -> Metrics:
        """Figures of the paper, recomputed from the stored series."""
        ex = self.X_d - self.X_meas
        ej = self.q_d - self.q_meas
        tau = self.tau
        lim = self.meta.torque_limit
        cycles = self.meta.trajectory.get("n_cycles") if isinstance(self.meta.trajectory, dict) \
            else None
        cycles = cycles if isinstance(cycles, int) and not isinstance(cycles, bool) \
            and cycles > 0 else None
        return Metrics(
            rmse_T_mm=float(np.sqrt(np.mean(np.sum(ex**2, axis=1))) * 1e3),
            rmse_J_deg=float(np.rad2deg(np.sqrt(np.mean(np.sum(ej**2, axis=1))))),
            E_tau=float(np.sum(np.abs(tau))),
            E_tau_per_cycle=float(np.sum(np.abs(tau))) / cycles if cycles else float("nan"),
            E_tau_per_s=float(np.sum(np.abs(tau))) / (len(tau) * self.meta.control_period_s),
            max_T_mm=float(np.max(np.linalg.norm(ex, axis=1)) * 1e3),
            max_J_deg=float(np.rad2deg(np.max(np.abs(ej)))),
            tv_tau=float(np.sum(np.abs(np.diff(tau, axis=0)))),
            tau_max=float(np.max(np.abs(tau))),
            saturated_fraction=float(np.mean(np.any(np.abs(tau) >= lim * (1 - 1e-12), axis=1))),
            joint_speed_max=float(np.max(np.abs(self.qd))),
            internal_torque_rms=float(np.sqrt(np.mean(np.sum(self.tau_internal**2, axis=1)))),
            rod_force_max=float(np.max(np.abs(self.rod_force))),
            internal_rod_force_rms=float(np.sqrt(np.mean(self.rod_force_internal**2))),
            internal_rod_force_max=float(np.max(np.abs(self.rod_force_internal))),
        )

    def plot(self, path: str | Path | None = None, others: list[Run] | None = None,
             label: str | list[str] | None = None):
        """Tracking errors and torques of this run (and ``others`` overlaid): the two figures,
        and with ``path`` = ``x.png`` (or ``x``) the files ``x_tracking.png`` and
        ``x_torques.png``; ``label``: the legend's (a string: this run's; a list: one per run,
        this one first; default: controller and scenario). See
        :func:`pkm_pin.ui.plots.plot_run`."""
        from ..ui.plots import plot_run

        return plot_run(self, path, others, label)

    # -- file ---------------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The run file's bytes (deterministic)."""
        buf = io.BytesIO()
        # Each member's ZipInfo sets its compression (ZipFile's own default is not used).
        with zipfile.ZipFile(buf, "w") as zf:
            def put(name, arr):
                b = io.BytesIO()
                np.lib.format.write_array(b, np.asarray(arr), allow_pickle=False)
                info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, b.getvalue())

            meta = {**self.meta.to_dict(), "format_version": FORMAT_VERSION}
            put("meta", np.array(json.dumps(meta, sort_keys=True)))
            for name in ARRAYS:
                put(name, getattr(self, name))
        return buf.getvalue()

    def save(self, path: str | Path) -> Path:
        """Write the run file atomically."""
        return atomic_write_bytes(path, self.to_bytes())

    @classmethod
    def load(cls, path: str | Path) -> Run:
        """Read a run file.

        Raises:
            RunFileError: missing, not a run file, corrupt, or of another format version (says
                whether newer or older, and how to regenerate an old one).
        """
        path = Path(path)
        where = f"run file {path}"
        if not path.is_file():
            raise RunFileError(f"{where}: no such file")
        try:
            loaded = np.load(path, allow_pickle=False)
            if not isinstance(loaded, np.lib.npyio.NpzFile):
                raise RunFileError(f"{where}: not a pkm_pin run (a single .npy array, not an "
                                   ".npz archive)")
            with loaded as data:
                if "meta" not in data.files:
                    raise RunFileError(f"{where}: not a pkm_pin run (no 'meta' entry)")
                raw = json.loads(str(data["meta"]))
                if not isinstance(raw, dict):
                    raise RunFileError(f"{where}: meta is {type(raw).__name__}, not a JSON "
                                       "object")
                version = raw.get("format_version")
                if isinstance(version, bool) or not isinstance(version, int) or version < 1:
                    raise RunFileError(f"{where}: format_version {version!r} is not a positive "
                                       "integer")
                if version > FORMAT_VERSION:
                    raise RunFileError(f"{where}: format version {version} is newer than this "
                                       f"pkm_pin reads ({FORMAT_VERSION}); upgrade pkm_pin")
                if version < FORMAT_VERSION:
                    raise RunFileError(f"{where}: format version {version} is older than this "
                                       f"pkm_pin reads ({FORMAT_VERSION}); regenerate it: "
                                       f"{_regenerate_hint(raw)}")
                meta = RunMeta.from_dict({k: v for k, v in raw.items()
                                          if k != "format_version"}, where)
                missing = [a for a in ARRAYS if a not in data.files]
                if missing:
                    raise RunFileError(f"{where}: missing arrays {missing}")
                # The layout is versioned: an entry this version does not write is refused
                # (a round trip would silently drop it).
                extra = sorted(set(data.files) - {"meta", *ARRAYS})
                if extra:
                    raise RunFileError(f"{where}: unknown entries {short_repr(extra)}; format "
                                       f"version {FORMAT_VERSION} holds only 'meta' and {list(ARRAYS)}")
                arrays = {a: data[a] for a in ARRAYS}
        except RunFileError:
            raise
        except (OSError, ValueError, TypeError, KeyError, zipfile.BadZipFile, EOFError,
                zlib.error, NotImplementedError, MemoryError, RecursionError,
                OverflowError, SyntaxError, tokenize.TokenError) as exc:
            # (numpy parses a .npy header with ast.literal_eval: a flipped byte there can leave
            # a bracket open, a TokenError, or make it invalid Python, a SyntaxError.)
            raise RunFileError(f"{where}: corrupt or not a run file ({type(exc).__name__}: "
                               f"{_one_line(exc)})") from None
        run = cls(**arrays, meta=meta, source=str(path))
        run.validate(where)
        # Real numbers of any width are read as float64 (what the models compute in).
        for name in ARRAYS:
            arr = getattr(run, name)
            if arr.dtype != np.float64:
                setattr(run, name, arr.astype(np.float64))
        return run
