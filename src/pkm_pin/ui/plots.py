"""Figures from runs, trajectories and reports (matplotlib), as the paper's: Cartesian tracking
errors per axis (Figs. 11, 15, 17, 19), joint torques (Figs. 12, 16, 18, 20), RMSE against the
acceleration (Figs. 23–24), the reference path (Figs. 7–8), the model-error bars. Reports in mm
and deg, as the paper.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot: no global backend is
switched, nothing is registered with pyplot (no figure to close); importing this module in
Jupyter registers the PNG display of figures (pyplot's inline backend is not there to).
Every file is written atomically, by :func:`save_figure`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..exceptions import ParameterError, PkmError
from ..io import atomic_write
from ..reference.motion import G0
from ..sim.runs import Run


def _figure_png(fig: Figure) -> bytes:
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return buf.getvalue()


def _show_figures_in_jupyter() -> None:
    """Let Jupyter show a ``Figure`` as a PNG. Without pyplot (whose inline backend registers
    that display on its import) a figure shows only as ``<Figure size ...>`` text."""
    import sys

    ipython = sys.modules.get("IPython")  # loaded by every Jupyter kernel; absent elsewhere
    shell = ipython.get_ipython() if ipython is not None else None
    if shell is not None and hasattr(shell, "display_formatter"):
        shell.display_formatter.formatters["image/png"].for_type(Figure, _figure_png)


_show_figures_in_jupyter()


def save_figure(fig: Figure, path: str | Path | None) -> Figure:
    """Write ``fig`` as a PNG at ``path`` atomically (nothing without a path); returns it."""
    if path is not None:
        atomic_write(path, lambda p: fig.savefig(p, dpi=110, format="png"), suffix=".png")
    return fig


def _label(run: Run) -> str:
    sc = run.meta.scenario or {}
    tail = f", scenario {sc['id']}" if "id" in sc else ""
    # A '$' would start matplotlib's mathtext (a parse error when the figure is drawn).
    return f"{run.meta.controller}{tail}".replace("$", r"\$")


def _labels(runs: list[Run], label) -> list[str]:
    """The legend's label of each run: ``label`` (a string: the first run's; a list: one per
    run) or the controller and scenario of each; '$' shown as typed (no mathtext)."""
    default = [_label(r) for r in runs]
    if label is None:
        return default
    if isinstance(label, str):
        given = [label]
    elif isinstance(label, list | tuple) and all(isinstance(x, str) for x in label) \
            and len(label) == len(runs):
        given = list(label)
    else:
        raise ParameterError("label", label, f"must be a string (the first run's label) or a "
                             f"list of {len(runs)} strings, one per run")
    return [x.replace("$", r"\$") for x in given] + default[len(given):]


def _checked(runs: list[Run]) -> list[Run]:
    """The runs, each validated (ranks, dtypes, lengths, meta types: Run.validate), with one
    torque width for the overlay.

    Raises:
        RunFileError: a run is malformed (names its file); PkmError: no runs, or runs of
            different widths.
    """
    runs = list(runs)
    if not runs:
        raise PkmError("no run to plot")
    for run in runs:
        run.validate()
    widths = sorted({run.tau.shape[1] for run in runs})
    if len(widths) > 1:
        raise PkmError(f"runs of {widths} joints cannot be overlaid: plot runs of one robot")
    return runs


def _overlay(runs: list[Run], series, ylabels: list[str], title: str, path, hlines=(),
             labels=None):
    """One subplot per component of ``series(run)`` (N, k) against t, runs overlaid."""
    names = _labels(runs, labels)
    fig = Figure(figsize=(10, 2.2 * len(ylabels) + 0.6))
    axes = fig.subplots(len(ylabels), 1, sharex=True, squeeze=False)[:, 0]
    for run, name in zip(runs, names, strict=True):
        y = series(run)
        for i, ax in enumerate(axes):
            ax.plot(run.t, y[:, i], lw=0.8, label=name)
    for ax, lab in zip(axes, ylabels, strict=True):
        for h in hlines:
            ax.axhline(h, color="k", lw=0.6, ls=":")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_tracking(runs: list[Run], path: str | Path | None = None,
                  labels: str | list[str] | None = None):
    """Cartesian tracking error X_d − FK(q_meas) per axis [mm], runs overlaid; ``labels``: the
    legend's (a string: the first run's; a list: one per run; default: controller, scenario)."""
    runs = _checked(runs)
    return _overlay(runs, lambda r: (r.X_d - r.X_meas) * 1e3,
                    [f"e_{a} [mm]" for a in "xyz"], "Cartesian tracking errors", path,
                    labels=labels)


def plot_torques(runs: list[Run], path: str | Path | None = None,
                 labels: str | list[str] | None = None):
    """Applied joint torques Γ_j [N m], runs overlaid, with the saturation limit (if finite);
    ``labels`` as :func:`plot_tracking`'s."""
    runs = _checked(runs)
    lim = runs[0].meta.torque_limit
    n = runs[0].tau.shape[1]
    shown = lim is not None and bool(np.isfinite(lim))
    return _overlay(runs, lambda r: r.tau, [f"Γ{j + 1} [N m]" for j in range(n)],
                    "Control input torques", path, (-lim, lim) if shown else (),
                    labels=labels)


def _sweep_point(scenario: str) -> tuple[float, str]:
    """(acceleration [G], payload label) of a sweep row's scenario "N (a G, p g)"."""
    inner = scenario.split("(", 1)[1].rstrip(")")
    accel, payload = (x.strip() for x in inner.split(","))
    return float(accel.split(" G")[0]), payload


def plot_rmse_sweep(results, path: str | Path | None = None):
    """RMSE_T and RMSE_J against the acceleration, controller against controller, one column
    per payload of the sweep (Figs. 23–24). ``results``: the list from
    :func:`pkm_pin.studies.scenarios.reproduce` or its JSON file."""
    if isinstance(results, str | Path):
        results = json.loads(Path(results).read_text())["results"]
    rows = [r if isinstance(r, dict) else r.__dict__ for r in results]
    sweep = [(r, *_sweep_point(r["scenario"])) for r in rows if isinstance(r["scenario"], str)]
    payloads = list(dict.fromkeys(p for _, _, p in sweep))
    controllers = list(dict.fromkeys(r["controller"] for r, _, _ in sweep))
    fig = Figure(figsize=(12, 7))
    axes = fig.subplots(2, max(len(payloads), 1), squeeze=False)
    width = 0.8 / max(len(controllers), 1)
    for col, payload in enumerate(payloads):
        sel = [(r, a) for r, a, p in sweep if p == payload]
        accels = sorted({a for _, a in sel})
        for row, key, unit in ((0, "rmse_T_mm", "RMSE_T [mm]"), (1, "rmse_J_deg", "RMSE_J [deg]")):
            ax = axes[row, col]
            for k, ctl in enumerate(controllers):
                vals = [next((r[key] for r, a2 in sel if r["controller"] == ctl and a2 == a),
                             np.nan) for a in accels]
                ax.bar(np.arange(len(accels)) + width * k, vals, width, label=ctl)
            ax.set_xticks(np.arange(len(accels)) + width * (len(controllers) - 1) / 2)
            ax.set_xticklabels([f"{a:g} G" for a in accels])
            ax.set_ylabel(unit)
            ax.set_yscale("log")  # the saturated 30 G runs are orders of magnitude worse
            ax.set_title(f"payload {payload}")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_runs(runs: list[Run], out_dir: str | Path) -> list[Path]:
    """tracking.png and torques.png of the runs in ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "tracking.png", out / "torques.png"]
    for fn, p in zip((plot_tracking, plot_torques), paths, strict=True):
        fn(runs, p)
    return paths


def run_plot_paths(path: str | Path) -> tuple[Path, Path]:
    """The two files :func:`plot_run` writes for ``path``: ``x.png`` (or the stem ``x``) gives
    ``x_tracking.png`` and ``x_torques.png`` beside it.

    Raises:
        ParameterError: a suffix other than .png (the figures are PNG).
    """
    p = Path(path)
    if p.suffix.lower() == ".png":
        p = p.with_suffix("")
    elif p.suffix:
        raise ParameterError("path", str(path), "must be a PNG path (x.png: written as "
                             "x_tracking.png and x_torques.png) or a stem without suffix (x)")
    if not p.name:
        raise ParameterError("path", str(path), "must name a file (x.png or x), not a directory")
    return p.with_name(p.name + "_tracking.png"), p.with_name(p.name + "_torques.png")


def plot_run(run: Run, path: str | Path | None = None, others: list[Run] | None = None,
             label: str | list[str] | None = None):
    """Tracking errors and torques of ``run`` (and ``others`` overlaid): the two figures; with a
    path ``x.png`` (or ``x``) also written as ``x_tracking.png`` and ``x_torques.png``
    (:func:`run_plot_paths`). ``label``: the legend's (a string: this run's; a list: one per
    run, this one first)."""
    runs = [run, *(others or [])]
    _labels(runs, label)  # a bad label is refused before any file is written
    if path is None:
        return plot_tracking(runs, labels=label), plot_torques(runs, labels=label)
    tracking, torques = run_plot_paths(path)
    return (plot_tracking(runs, tracking, labels=label),
            plot_torques(runs, torques, labels=label))


def plot_trajectory(traj, path: str | Path | None = None, constraints: dict | None = None
                    ) -> Figure:
    """3D view of a reference's path (mm, as Figs. 7–8) and its speed/acceleration against t;
    with ``constraints`` (name -> fraction of its limit per sample, e.g. from
    :func:`pkm_pin.reference.retiming.active_constraints`) a third panel shows which is active."""
    rows = 2 if constraints is None else 3
    fig = Figure(figsize=(12, 4.6 if constraints is None else 6.4))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    Xmm = traj.X * 1e3
    ax.plot(Xmm[:, 0], Xmm[:, 1], Xmm[:, 2], lw=1.2)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_title(traj.spec.get("name", "trajectory")
                 + ("" if constraints is None else " (time-optimal)"))
    ax2 = fig.add_subplot(rows, 2, 2)
    ax2.plot(traj.t, np.linalg.norm(traj.Xd, axis=1) * 1e3)
    ax2.set_ylabel("speed [mm/s]")
    ax3 = fig.add_subplot(rows, 2, 4, sharex=ax2)
    ax3.plot(traj.t, np.linalg.norm(traj.Xdd, axis=1) / G0)
    ax3.set_ylabel("|acceleration| [G]")
    last = ax3
    if constraints is not None:
        last = fig.add_subplot(rows, 2, 6, sharex=ax2)
        for name, frac in constraints.items():
            last.plot(traj.t, frac, lw=0.9, label=name)
        last.axhline(1.0, color="k", lw=0.6, ls=":")
        last.set_ylabel("fraction of limit")
        last.legend(fontsize=7, ncol=4)
    last.set_xlabel("t [s]")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_model_error(report, path: str | Path | None = None) -> Figure:
    """Bars of the simplified model's relative RMS torque error against the acceleration (of
    the cycle; of the G-code path, per feed override, on a robot without a cycle, as the
    SPIDER4), and the fastest cycle's (path's) torques, plant and model."""
    fig = Figure(figsize=(13, 4.8))
    axes = fig.subplots(1, 2)
    case = "cycle" if any(r.case == "cycle" for r in report.rows) else "path"
    rows = [r for r in report.rows if r.case == case]
    combos = sorted({(r.payload, r.split) for r in rows})
    # The bars' x: the peak acceleration (cycle) or the feed override (path; its peak in G).
    xs = sorted({r.accel_g if case == "cycle" else r.feed_override for r in rows})

    def x_of(r):
        return r.accel_g if case == "cycle" else r.feed_override

    width = 0.8 / max(len(combos), 1)
    for k, (pl, sp) in enumerate(combos):
        vals = [100 * max(r.rel_rms) for x in xs for r in rows
                if x_of(r) == x and r.payload == pl and r.split == sp]
        axes[0].bar(np.arange(len(xs)) + k * width, vals, width,
                    label=f"payload {pl * 1e3:.0f} g, split {sp:.2f}")
    axes[0].set_xticks(np.arange(len(xs)) + 0.4 - width / 2)
    if case == "cycle":
        axes[0].set_xticklabels([f"{a:g} G" for a in xs])
    else:
        peak = {x_of(r): r.accel_g for r in rows}
        axes[0].set_xticklabels([f"F×{x:g} ({peak[x]:.2g} G)" for x in xs])
    axes[0].set_ylabel("RMS(τ_plant − τ_simp) / RMS(τ_plant) [%] (worst joint)")
    axes[0].set_title(f"Simplified-model torque error along the {case}")
    if combos:
        axes[0].legend(fontsize=8)
    if report.series:
        key = sorted(report.series)[0]
        s = report.series[key]
        t = np.asarray(s["t"])
        for j in range(np.asarray(s["tau_plant"]).shape[1]):
            axes[1].plot(t, np.asarray(s["tau_plant"])[:, j], color=f"C{j}",
                         label=f"plant q{j + 1}")
            axes[1].plot(t, np.asarray(s["tau_simp"])[:, j], "--", color=f"C{j}",
                         label=f"simplified q{j + 1}")
        axes[1].set_title(f"Torques along the {case}, {key}")
        axes[1].set_xlabel("t [s]")
        axes[1].set_ylabel("τ [N m]")
        axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_workspace(report, path: str | Path | None = None) -> Figure:
    """cond(A) over three z-slices of the grid (bottom, middle, top of the box found), the box
    (dashed) and the program's path bounding box (red), in mm."""
    from matplotlib.patches import Rectangle

    ax_x, ax_y, ax_z = (np.asarray(a) * 1e3 for a in report.axes)
    if report.box_low is not None:
        ks = sorted({int(np.argmin(np.abs(ax_z - report.box_low[2] * 1e3))),
                     int(np.argmin(np.abs(ax_z - 0.5e3 * (report.box_low[2] + report.box_high[2])))),
                     int(np.argmin(np.abs(ax_z - report.box_high[2] * 1e3)))})
    else:
        ks = sorted({0, len(ax_z) // 2, len(ax_z) - 1})
    fig = Figure(figsize=(4.6 * len(ks), 4.4))
    axes = fig.subplots(1, len(ks), squeeze=False)[0]
    ext = [ax_x[0], ax_x[-1], ax_y[0], ax_y[-1]]
    for ax, k in zip(axes, ks, strict=True):
        c = np.where(np.isfinite(report.cond[:, :, k]), report.cond[:, :, k], np.nan)
        im = ax.imshow(c.T, origin="lower", extent=ext, vmin=1.0, vmax=2 * report.bound,
                       cmap="viridis", aspect="equal")
        if report.box_low is not None and report.box_low[2] * 1e3 - 1e-6 <= ax_z[k] \
                <= report.box_high[2] * 1e3 + 1e-6:
            lo, hi = report.box_low * 1e3, report.box_high * 1e3
            ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=False,
                                   ls="--", color="w", lw=1.5,
                                   label=f"cond(A) <= {report.bound:g}"))
        if report.path_low is not None:
            lo, hi = report.path_low * 1e3, report.path_high * 1e3
            ax.add_patch(Rectangle((lo[0], lo[1]), max(hi[0] - lo[0], 1.0),
                                   max(hi[1] - lo[1], 1.0), fill=False, color="r", lw=1.2,
                                   label=f"path (z {lo[2]:.0f}..{hi[2]:.0f} mm)"))
        ax.set_title(f"{report.robot}: cond(A) at z = {ax_z[k]:.0f} mm")
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        fig.colorbar(im, ax=ax, shrink=0.8)
        if ax.patches:
            ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_program(plan, title: str, path: str | Path | None = None) -> Figure:
    """A G-code program's planned path in its XY plane (mm) and its speed against time."""
    t = np.linspace(0.0, plan.duration, 4000)
    X, Xd, _, _ = plan.sample_many(t)
    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(X[:, 0] * 1e3, X[:, 1] * 1e3)
    ax1.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal", title=title)
    ax2.plot(t, np.linalg.norm(Xd, axis=1) * 1e3)
    ax2.set(xlabel="t [s]", ylabel="speed [mm/s]")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_robustness(summary, path: str | Path | None = None):
    """The improvement of FF-ST-SMC on PIDFF in RMSE_T [%] per scenario point, one dot per
    reading of the study, coloured by the level of the factor that moves that point most when
    changed alone; the default reading is a black diamond. ``summary``: the list of
    :func:`pkm_pin.studies.robustness.summarize`."""
    fig = Figure(figsize=(max(8.0, 0.75 * len(summary) + 5.0), 5.2))
    ax = fig.subplots()
    cmap = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    legend = {}
    for x, s in enumerate(summary):
        n = len(s.per_reading)
        # A deterministic spread of the dots (no random jitter: same input, same bytes).
        offs = np.linspace(-0.3, 0.3, n) if n > 1 else np.zeros(n)
        order = sorted(range(n), key=lambda i: s.per_reading[i][1])
        for j, i in enumerate(order):
            rd, v = s.per_reading[i]
            if not np.isfinite(v):
                continue
            if s.key_factor is None:
                color, lab = "tab:gray", "reading"
            else:
                lv = getattr(rd, s.key_factor)
                levels = list(dict.fromkeys(
                    str(getattr(r, s.key_factor)) for r, _ in s.per_reading))
                color = cmap[levels.index(str(lv)) % len(cmap)]
                lab = f"{s.key_factor}={lv}"
            ax.scatter(x + offs[j], v, s=12, color=color, alpha=0.75, linewidths=0)
            legend.setdefault(lab, color)
        if np.isfinite(s.default):
            ax.scatter(x, s.default, marker="D", s=40, color="black", zorder=3)
        if s.key_factor is not None:
            ax.annotate(s.key_factor, (x, 1.0), xycoords=("data", "axes fraction"),
                        textcoords="offset points", xytext=(0, -4), ha="center", va="top",
                        fontsize=7, rotation=90)
    ax.axhline(0.0, color="0.3", lw=0.8)
    # Linear within ±100 % (the claims), logarithmic beyond (a controller that loses the path).
    ax.set_yscale("symlog", linthresh=100.0)
    ax.set_xticks(range(len(summary)))
    ax.set_xticklabels([s.label.replace("$", r"\$") for s in summary], rotation=45, ha="right",
                       fontsize=8)
    ax.set_ylabel("RMSE_T improvement of FF-ST-SMC on PIDFF [%]")
    ax.set_title("FF-ST-SMC against PIDFF over the readings of the unstated settings\n(diamond: "
                 "default reading; colour: the level of the factor, named at the top, that moves "
                 "the point most when changed alone)", fontsize=9)
    handles = [Line2D([], [], marker="o", ls="", color=c, label=lab.replace("$", r"\$"))
               for lab, c in sorted(legend.items())]
    handles.append(Line2D([], [], marker="D", ls="", color="black", label="default reading"))
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_error_spectrum(runs: list[Run], labels: list[str] | None = None,
                        path: str | Path | None = None):
    """Amplitude spectrum of the Cartesian tracking error |X_d − X_meas| per axis (mm), one line
    per run: where the error's energy sits in frequency (a structural mode shows as a peak)."""
    runs = _checked(runs)
    labels = [_label(r) for r in runs] if labels is None else labels
    fig = Figure(figsize=(10, 6))
    axes = fig.subplots(3, 1, sharex=True)
    for run, lab in zip(runs, labels, strict=True):
        dt = float(run.meta.control_period_s)
        e = (run.X_d - run.X_meas) * 1e3
        f = np.fft.rfftfreq(len(e), dt)
        amp = 2.0 * np.abs(np.fft.rfft(e - e.mean(axis=0), axis=0)) / len(e)
        for k, ax in enumerate(axes):
            ax.semilogy(f[1:], amp[1:, k], lw=0.8, label=lab.replace("$", r"\$"))
    for k, ax in enumerate(axes):
        ax.set_ylabel(f"|E_{'xyz'[k]}| [mm]")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("frequency [Hz]")
    fig.suptitle("Spectrum of the Cartesian tracking error")
    fig.tight_layout()
    return save_figure(fig, path)
