"""Figures from run files and reports (matplotlib), as the paper's: Cartesian tracking errors
per axis (Figs. 11, 15, 17, 19), joint torques (Figs. 12, 16, 18, 20), RMSE against the
acceleration (Figs. 23–24). Reports in mm and deg, as the paper."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .io import atomic_write
from .runs import Run


def _plt(headless: bool):
    import matplotlib

    if headless:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    if path is not None:
        atomic_write(path, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")
    return fig


def _label(run: Run) -> str:
    sc = run.meta.get("scenario", {})
    tail = f", scenario {sc['id']}" if sc else ""
    return f"{run.meta.get('controller', '?')}{tail}"


def _overlay(runs: list[Run], series, ylabels: list[str], title: str, path, hlines=()):
    """One subplot per component of ``series(run)`` (N, k) against t, runs overlaid."""
    plt = _plt(path is not None)
    fig, axes = plt.subplots(len(ylabels), 1, figsize=(10, 2.2 * len(ylabels) + 0.6),
                             sharex=True)
    for run in runs:
        y = series(run)
        for i, ax in enumerate(axes):
            ax.plot(run.t, y[:, i], lw=0.8, label=_label(run))
    for ax, lab in zip(axes, ylabels, strict=True):
        for h in hlines:
            ax.axhline(h, color="k", lw=0.6, ls=":")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return _save(fig, path)


def plot_tracking(runs: list[Run], path: str | Path | None = None):
    """Cartesian tracking error X_d − FK(q_meas) per axis [mm], runs overlaid."""
    return _overlay(runs, lambda r: (r.X_d - r.X_meas) * 1e3,
                    [f"e_{a} [mm]" for a in "xyz"], "Cartesian tracking errors", path)


def plot_torques(runs: list[Run], path: str | Path | None = None):
    """Applied joint torques Γ_j [N m], runs overlaid, with the saturation limit."""
    lim = runs[0].meta.get("torque_limit")
    n = runs[0].tau.shape[1]
    return _overlay(runs, lambda r: r.tau, [f"Γ{j + 1} [N m]" for j in range(n)],
                    "Control input torques", path, () if lim is None else (-lim, lim))


def plot_rmse_sweep(results, path: str | Path | None = None):
    """RMSE_T and RMSE_J against the acceleration, PIDFF vs FF-ST-SMC, without and with the
    payload (Figs. 23–24). ``results``: the list from ``reproduce_delta`` or its JSON file."""
    if isinstance(results, str | Path):
        results = json.loads(Path(results).read_text())["results"]
    rows = [r if isinstance(r, dict) else r.__dict__ for r in results]
    sweep = [r for r in rows if str(r["scenario"]).startswith("4")]
    plt = _plt(path is not None)
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    for col, payload in enumerate(("0 g", "210 g")):
        sel = [r for r in sweep if payload in str(r["scenario"])]
        accels = sorted({float(str(r["scenario"]).split("(")[1].split(" G")[0]) for r in sel})
        for row, key, unit in ((0, "rmse_T_mm", "RMSE_T [mm]"), (1, "rmse_J_deg", "RMSE_J [deg]")):
            ax = axes[row, col]
            for k, ctl in enumerate(("pidff", "ff-st-smc")):
                vals = [next((r[key] for r in sel if r["controller"] == ctl and
                              f"({a:g} G" in str(r["scenario"])), np.nan) for a in accels]
                ax.bar(np.arange(len(accels)) + 0.4 * k, vals, 0.4, label=ctl)
            ax.set_xticks(np.arange(len(accels)) + 0.2)
            ax.set_xticklabels([f"{a:g} G" for a in accels])
            ax.set_ylabel(unit)
            ax.set_yscale("log")  # the saturated 30 G runs are orders of magnitude worse
            ax.set_title(f"payload {payload}")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return _save(fig, path)


def plot_runs(runs: list[Run], out_dir: str | Path) -> list[Path]:
    """tracking.png and torques.png of the runs in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    import matplotlib.pyplot as plt

    paths = [out / "tracking.png", out / "torques.png"]
    for fn, p in zip((plot_tracking, plot_torques), paths, strict=True):
        plt.close(fn(runs, p))
    return paths
