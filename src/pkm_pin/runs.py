"""Recorded runs: the self-describing run file and the metrics of the paper (eqs. 53–54).

Run file format (version 1): a ``.npz`` archive, readable with numpy alone::

    data = numpy.load("run.npz")
    meta = json.loads(str(data["meta"]))   # robot, payload, controller + gains, trajectory spec,
                                           # sensor settings, seed, friction, versions,
                                           # format_version, complete (bool), error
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

Sample k holds the state measured at t_k and the torque applied over [t_k, t_k+1). The archive
is written atomically and deterministically (fixed zip timestamps, no wall-clock time inside):
same inputs and seed, same bytes.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exceptions import PkmError
from .io import atomic_write_bytes

FORMAT_VERSION = 1
ARRAYS = ("t", "q", "qd", "q_meas", "qd_meas", "q_d", "qd_d", "tau", "X", "X_meas", "X_d",
          "residual", "q_tree")


class RunFileError(PkmError, ValueError):
    """A run file is missing, corrupt, or of an unsupported format version."""


@dataclass
class Metrics:
    """Tracking and effort figures of a run (paper eqs. 53–54 and more).

    Attributes:
        rmse_T_mm: Cartesian RMSE from the FK of the measured joints [mm] (eq. 53).
        rmse_J_deg: joint RMSE [deg] (eq. 53).
        E_tau: sum over samples and joints of |Γ| [N m] (eq. 54).
        max_T_mm: largest Cartesian error [mm].
        max_J_deg: largest joint error [deg].
        tv_tau: total variation of the torque, sum |Γ(i+1) − Γ(i)| [N m] (chattering).
        tau_max: largest |Γ| [N m].
        saturated_fraction: fraction of samples with a saturated joint.
    """

    rmse_T_mm: float
    rmse_J_deg: float
    E_tau: float
    max_T_mm: float
    max_J_deg: float
    tv_tau: float
    tau_max: float
    saturated_fraction: float


@dataclass
class Run:
    """A recorded closed-loop simulation: time series (see module docstring) and metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict = field(default_factory=dict)

    def __getattr__(self, name):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    @property
    def complete(self) -> bool:
        return bool(self.meta.get("complete", False))

    def metrics(self) -> Metrics:
        """Figures of the paper, recomputed from the stored series."""
        ex = self.X_d - self.X_meas
        ej = self.q_d - self.q_meas
        tau = self.tau
        lim = self.meta.get("torque_limit", np.inf)
        return Metrics(
            rmse_T_mm=float(np.sqrt(np.mean(np.sum(ex**2, axis=1))) * 1e3),
            rmse_J_deg=float(np.rad2deg(np.sqrt(np.mean(np.sum(ej**2, axis=1))))),
            E_tau=float(np.sum(np.abs(tau))),
            max_T_mm=float(np.max(np.linalg.norm(ex, axis=1)) * 1e3),
            max_J_deg=float(np.rad2deg(np.max(np.abs(ej)))),
            tv_tau=float(np.sum(np.abs(np.diff(tau, axis=0)))),
            tau_max=float(np.max(np.abs(tau))),
            saturated_fraction=float(np.mean(np.any(np.abs(tau) >= lim * (1 - 1e-12), axis=1))),
        )

    def plot(self, path: str | Path | None = None, others: list[Run] | None = None):
        """Tracking errors and torques of this run (and ``others`` overlaid); returns the two
        matplotlib figures, or writes ``<path>_tracking.png`` / ``<path>_torques.png``."""
        from .plots import plot_torques, plot_tracking

        runs = [self, *(others or [])]
        if path is None:
            return plot_tracking(runs), plot_torques(runs)
        stem = Path(path)
        return (plot_tracking(runs, stem.with_name(stem.name + "_tracking.png")),
                plot_torques(runs, stem.with_name(stem.name + "_torques.png")))

    # -- file ---------------------------------------------------------------------------------
    def to_bytes(self) -> bytes:
        """The run file's bytes (deterministic)."""
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            def put(name, arr):
                b = io.BytesIO()
                np.lib.format.write_array(b, np.asarray(arr), allow_pickle=False)
                info = zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                zf.writestr(info, b.getvalue())

            meta = {**self.meta, "format_version": FORMAT_VERSION}
            put("meta", np.array(json.dumps(meta, sort_keys=True)))
            for name in ARRAYS:
                put(name, self.arrays[name])
        return buf.getvalue()

    def save(self, path: str | Path) -> Path:
        """Write the run file atomically."""
        return atomic_write_bytes(path, self.to_bytes())

    @classmethod
    def load(cls, path: str | Path) -> Run:
        """Read a run file.

        Raises:
            RunFileError: missing, not a run file, corrupt, or written by a newer format.
        """
        path = Path(path)
        if not path.is_file():
            raise RunFileError(f"run file {path}: no such file")
        try:
            with np.load(path, allow_pickle=False) as data:
                if "meta" not in data.files:
                    raise RunFileError(f"run file {path}: not a pkm_pin run (no 'meta' entry)")
                meta = json.loads(str(data["meta"]))
                version = meta.get("format_version")
                if not isinstance(version, int) or version > FORMAT_VERSION:
                    raise RunFileError(f"run file {path}: format version {version!r} is newer "
                                       f"than this pkm_pin reads ({FORMAT_VERSION}); upgrade "
                                       "pkm_pin")
                missing = [a for a in ARRAYS if a not in data.files]
                if missing:
                    raise RunFileError(f"run file {path}: missing arrays {missing}")
                arrays = {a: data[a] for a in ARRAYS}
        except RunFileError:
            raise
        except (OSError, ValueError, zipfile.BadZipFile, json.JSONDecodeError, EOFError) as exc:
            raise RunFileError(f"run file {path}: corrupt or not a run file ({exc})") from exc
        return cls(arrays, meta)
