"""The robustness of the paper's claims over the readings of a study: per scenario point, in how
many readings the proposed controller beats the other on RMSE_T, by how much, and which factor,
changed alone, moves the result most (the one-at-a-time rows).

Input: the rows of :func:`pkm_pin.studies.executor.run_cases` (one per run); output: plain data
(the tables are formatted here, the figure is drawn by :func:`pkm_pin.ui.plots.plot_robustness`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..sim.reading import Reading

#: Table columns of the readings in the rows.
READING_COLUMNS = tuple(f"reading.{f}" for f in Reading.__dataclass_fields__)


def _reading_of(row: dict) -> Reading:
    return Reading(**{c.split(".", 1)[1]: row[c] for c in READING_COLUMNS})


def improvement(a: float, b: float) -> float:
    """100 (a − b)/a [%]: the improvement of b on a (positive: b is better)."""
    return 100.0 * (a - b) / a if a > 0 else math.nan


@dataclass
class PointSummary:
    """One scenario point across the readings.

    Attributes:
        label: the scenario point ("1", "4 (20 G, 210 g)").
        n_readings: readings with both controllers' runs complete.
        wins: readings in which the proposed controller has the lower RMSE_T.
        median, low, high: the improvement [%] of the proposed controller (median and range).
        default: the improvement at the default reading [%] (nan: not in the study).
        oat: factor -> level -> improvement [%], the one-at-a-time changes from the default.
        key_factor: the factor whose change alone moves the improvement most (None: no OAT
            rows), key_level: its level, key_shift: by how much [% points].
        flips: the (factor, level) whose change alone flips the ranking of the default.
        per_reading: (reading label, improvement [%]) of every reading.
        failed: runs not complete (error, diverged or lost).
    """

    label: str
    n_readings: int
    wins: int
    median: float
    low: float
    high: float
    default: float
    oat: dict[str, dict[str, float]] = field(default_factory=dict)
    key_factor: str | None = None
    key_level: str | None = None
    key_shift: float = math.nan
    flips: list[tuple[str, str]] = field(default_factory=list)
    per_reading: list[tuple[Reading, float]] = field(default_factory=list)
    failed: int = 0

    @property
    def win_fraction(self) -> float:
        return self.wins / self.n_readings if self.n_readings else math.nan


def summarize(rows: list[dict], proposed: str = "ff-st-smc", other: str = "pidff",
              metric: str = "rmse_T_mm") -> list[PointSummary]:
    """Per scenario point (in the order of first appearance): the summary above."""
    by: dict[str, dict[Reading, dict[str, dict]]] = {}
    failed: dict[str, int] = {}
    for r in rows:
        lab = r["label"]
        by.setdefault(lab, {})
        failed.setdefault(lab, 0)
        if r["status"] != "ok":
            failed[lab] += 1
            continue
        by[lab].setdefault(_reading_of(r), {})[r["controller"]] = r
    out = []
    default = Reading()
    for lab, per in by.items():
        imps = [(rd, improvement(c[other][metric], c[proposed][metric]))
                for rd, c in per.items() if proposed in c and other in c]
        vals = np.array([v for _, v in imps if np.isfinite(v)])
        base = next((v for rd, v in imps if rd == default), math.nan)
        s = PointSummary(label=lab, n_readings=len(vals), wins=int(np.sum(vals > 0)),
                         median=float(np.median(vals)) if len(vals) else math.nan,
                         low=float(np.min(vals)) if len(vals) else math.nan,
                         high=float(np.max(vals)) if len(vals) else math.nan,
                         default=base, per_reading=imps, failed=failed[lab])
        for rd, v in imps:
            ch = rd.changes()
            if len(ch) == 1:
                (f, lv), = ch.items()
                s.oat.setdefault(f, {})[str(lv)] = v
        if np.isfinite(base):
            best = None
            for f, levels in s.oat.items():
                for lv, v in levels.items():
                    if np.isfinite(v) and (best is None or abs(v - base) > best[2]):
                        best = (f, lv, abs(v - base))
                    if np.isfinite(v) and (v > 0) != (base > 0):
                        s.flips.append((f, lv))
            if best is not None:
                s.key_factor, s.key_level, s.key_shift = best
        out.append(s)
    return out


def robustness_table(summary: list[PointSummary], markdown: bool = False) -> str:
    """Per scenario point: readings, FF-ST-SMC wins, median improvement and range, the default
    reading's, the factor that moves it most and the single changes that flip the ranking."""
    head = ["scenario", "readings", "FF-ST-SMC better", "median impr.", "range",
            "default reading", "moves it most (alone)", "flips the ranking alone"]
    rows = []
    for s in summary:
        rows.append([s.label, str(s.n_readings) + (f" ({s.failed} failed)" if s.failed else ""),
                     f"{s.wins}/{s.n_readings} ({100 * s.win_fraction:.0f} %)",
                     f"{s.median:+.1f} %", f"{s.low:+.1f} … {s.high:+.1f} %",
                     f"{s.default:+.1f} %",
                     "—" if s.key_factor is None else
                     f"{s.key_factor}={s.key_level} ({s.key_shift:+.1f} pts)".replace("+", "±", 1),
                     ", ".join(f"{f}={lv}" for f, lv in s.flips) or "none"])
    return _format(head, rows, markdown)


def oat_table(summary: list[PointSummary], markdown: bool = False) -> str:
    """One row per one-at-a-time change (factor=level), one column per scenario point: the
    improvement [%] of FF-ST-SMC with that change alone; the first row is the default."""
    changes: list[tuple[str, str]] = []
    for s in summary:
        for f, levels in s.oat.items():
            for lv in levels:
                if (f, lv) not in changes:
                    changes.append((f, lv))
    head = ["change (alone)", *(s.label for s in summary)]
    rows = [["default reading", *(f"{s.default:+.1f} %" for s in summary)]]
    for f, lv in changes:
        cells = []
        for s in summary:
            v = s.oat.get(f, {}).get(lv, math.nan)
            flip = np.isfinite(v) and np.isfinite(s.default) and (v > 0) != (s.default > 0)
            cells.append("—" if not np.isfinite(v) else f"{v:+.1f} %" + (" ⇄" if flip else ""))
        rows.append([f"{f}={lv}", *cells])
    return _format(head, rows, markdown)


def _format(head: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    fmt = "  ".join(f"{{:{w}}}" for w in widths)
    return "\n".join([fmt.format(*head), fmt.format(*("-" * w for w in widths))]
                     + [fmt.format(*r) for r in rows])
