"""Where the SPIDER4's Tables IV-V hold, from the two sensitivity studies (issue 21 item 5).

    pkm-pin study src/pkm_pin/studies/files/sensitivity-spider4-v.toml  --out sens --workers 2
    pkm-pin study src/pkm_pin/studies/files/sensitivity-spider4-iv.toml --out sens --workers 2
    python tools/spider4_sensitivity.py sens [--json OUT]

Reads the studies' tables (``sens/<name>.parquet``) and prints, per table:

* the verdict at every point: Table V holds when FF-ST-SMC's RMSE_T is below PIDFF's (the paper:
  44 % below); Table IV when FF-ST-SMC < PIDFF < CT-ST-SMC (the paper's order);
* how often it holds at each level of the categorical factors (gearbox side, velocity
  estimator) and in each third of the continuous ranges (Coulomb, viscous, gain scale);
* the region: the one- and two-condition rules (a level, or a threshold on a range) that best
  separate the points where it holds from the others, with their accuracy on the sample;
* SALib's moment-independent delta and first-order S1 of each factor (through
  :func:`pkm_pin.studies.designs.sensitivity`, the same estimator the study command prints) on
  the improvement of FF-ST-SMC over PIDFF [%] and, for Table IV, over CT-ST-SMC.

Nothing is fitted to the paper: the region is whatever the sample shows.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
STUDY_DIR = ROOT / "src" / "pkm_pin" / "studies" / "files"
STUDIES = {"V": "sensitivity-spider4-v", "IV": "sensitivity-spider4-iv"}
CONTINUOUS = ("setup.friction.coulomb", "setup.friction.viscous", "gains.*")
CATEGORICAL = ("gains.side", "velocity")


def _points(rows: list[dict], names: list[str]) -> list[dict]:
    """One dict per design point: its factor levels and each controller's RMSE_T [mm]."""
    by: dict[tuple, dict] = {}
    for r in rows:
        if r.get("status") != "ok":
            continue
        # A reading field is the table's column reading.<field>; an override its own name.
        vals = {n: r.get(n if "." in n else f"reading.{n}") for n in names}
        p = by.setdefault(tuple(vals.values()), vals)
        p[r["controller"]] = float(r["rmse_T_mm"])
    return list(by.values())


def _holds(table: str, p: dict) -> bool | None:
    if table == "V":
        if "pidff" not in p or "ff-st-smc" not in p:
            return None
        return p["ff-st-smc"] < p["pidff"]
    if any(c not in p for c in ("ct-st-smc", "pidff", "ff-st-smc")):
        return None
    return p["ff-st-smc"] < p["pidff"] < p["ct-st-smc"]


def _conditions(points: list[dict]) -> list[tuple[str, callable]]:
    """Candidate conditions: each categorical level, and thresholds at the continuous
    factors' sample quantiles (both sides)."""
    out = []
    names = set(points[0]) if points else set()
    for n in (n for n in CATEGORICAL if n in names):
        for lev in sorted({p[n] for p in points}):
            out.append((f"{n} = {lev}", lambda p, n=n, lev=lev: p[n] == lev))
    for n in (n for n in CONTINUOUS if n in names):
        vals = np.array([p[n] for p in points], dtype=float)
        for q in np.quantile(vals, np.linspace(0.1, 0.9, 9)):
            t = float(f"{q:.3g}")
            out.append((f"{n} < {t:g}", lambda p, n=n, t=t: p[n] < t))
            out.append((f"{n} >= {t:g}", lambda p, n=n, t=t: p[n] >= t))
    return out


def _best_rules(points: list[dict], held: list[bool], depth: int = 2) -> list[dict]:
    """Greedy: the condition c1 whose 'holds iff c1' is most accurate on the sample, then the
    c2 that best refines 'holds iff c1 and c2'. Ties go to the first candidate (levels, then
    lower thresholds), so the output is deterministic."""
    y = np.array(held, dtype=bool)
    if y.all() or not y.any():  # nothing to separate: the rule is "everywhere" or "nowhere"
        return [{"rule": "everywhere sampled" if y.all() else "nowhere sampled",
                 "accuracy": 1.0, "points_inside": int(y.sum()), "holds_inside": int(y.sum()),
                 "holds_outside": 0}]
    conds = _conditions(points)
    rules, chosen = [], []
    mask = np.ones(len(points), dtype=bool)
    for _ in range(depth):
        best = None
        for text, c in conds:
            m = mask & np.array([c(p) for p in points])
            acc = float(np.mean(m == y))
            if best is None or acc > best[1] + 1e-12:
                best = (text, acc, m)
        if best is None or (rules and best[1] <= rules[-1]["accuracy"] + 1e-12):
            break
        chosen.append(best[0])
        mask = best[2]
        inside = int(mask.sum())
        rules.append({"rule": " and ".join(chosen), "accuracy": best[1], "points_inside": inside,
                      "holds_inside": int((mask & y).sum()), "holds_outside":
                      int((~mask & y).sum())})
    return rules


def analyse(out_dir: Path) -> dict:
    from pkm_pin.studies.designs import delta_indices, sensitivity
    from pkm_pin.studies.study import load_study, read_table

    report = {}
    for table, name in STUDIES.items():
        path = out_dir / f"{name}.parquet"
        if not path.is_file():
            report[table] = {"missing": str(path)}
            continue
        rows = read_table(path)
        # The factors (ranges, levels) as the shipped study file states them.
        factors = load_study(STUDY_DIR / f"{name}.toml").design_factors
        names = [f.name for f in factors]
        pts = _points(rows, names)
        verdict = [(p, _holds(table, p)) for p in pts]
        pts = [p for p, h in verdict if h is not None]
        held = [h for _, h in verdict if h is not None]
        r: dict = {"cases": len(rows), "failed": sum(x.get("status") != "ok" for x in rows),
                   "points": len(pts), "holds": int(sum(held))}
        by = {}
        for n in (n for n in CATEGORICAL if n in names):
            by[n] = {str(lev): [int(sum(h for p, h in zip(pts, held, strict=True) if p[n] == lev)),
                                int(sum(1 for p in pts if p[n] == lev))]
                     for lev in sorted({p[n] for p in pts})}
        for n in (n for n in CONTINUOUS if n in names):
            vals = np.array([p[n] for p in pts], dtype=float)
            lo, hi = float(vals.min()), float(vals.max())
            edges = np.linspace(lo, hi, 4)
            thirds = {}
            for i in range(3):
                inside = [(v >= edges[i]) and (v <= edges[i + 1] if i == 2 else v < edges[i + 1])
                          for v in vals]
                thirds[f"[{edges[i]:.3g}, {edges[i + 1]:.3g}{']' if i == 2 else ')'}"] = [
                    int(sum(h for h, m in zip(held, inside, strict=True) if m)), int(sum(inside))]
            by[n] = thirds
        r["by_factor"] = by
        r["region"] = _best_rules(pts, held)
        # Each controller's RMSE_T [mm] where the table holds and where it does not.
        ctls = [c for c in ("ct-st-smc", "pidff", "ff-st-smc") if all(c in p for p in pts)]
        ph = list(zip(pts, held, strict=True))
        r["rmse_T_mm"] = {c: {"median_holds": _median([p[c] for p, h in ph if h]),
                              "median_fails": _median([p[c] for p, h in ph if not h])}
                          for c in ctls}
        sens = {}
        others = ["pidff"] + (["ct-st-smc"] if table == "IV" else [])
        for other in others:
            s = sensitivity(rows, factors, other=other)
            sens[f"ff-st-smc vs {other}"] = next(iter(s.values()), [])
        r["sensitivity"] = sens
        # The who-wins verdict itself (1 where the table holds) and its margin on a symmetric
        # scale, log10 of RMSE_T(PIDFF) / RMSE_T(FF-ST-SMC): the % improvement is bounded by
        # +100 and unbounded below, so its indices weigh the size of the losses most.
        if table == "V" and len(pts) >= 32:
            margin = [math.log10(p["pidff"] / p["ff-st-smc"]) for p in pts]
            r["sensitivity_verdict"] = {
                "holds (0/1)": delta_indices(factors, pts, [float(h) for h in held]),
                "log10 RMSE_T(pidff) / RMSE_T(ff-st-smc)": delta_indices(factors, pts, margin)}
        report[table] = r
    return report


def _median(v: list[float]) -> float | None:
    return float(np.median(v)) if v else None


def text(report: dict) -> str:
    lines = []
    for table, r in report.items():
        if "missing" in r:
            lines.append(f"Table {table}: no table at {r['missing']}")
            continue
        lines.append(f"Table {table}: holds at {r['holds']} of {r['points']} points "
                     f"({r['cases']} cases, {r['failed']} not ok)")
        for n, levels in r["by_factor"].items():
            lines.append(f"  {n}: " + ", ".join(f"{k} {h}/{t}" for k, (h, t) in levels.items()))
        for rule in r["region"]:
            where = rule["rule"] if rule["rule"].endswith("sampled") else f"iff {rule['rule']}"
            lines.append(f"  region: holds {where}: {100 * rule['accuracy']:.0f} % of "
                         f"the points classified right ({rule['holds_inside']} of "
                         f"{rule['points_inside']} inside hold, {rule['holds_outside']} outside)")
        for c, m in r["rmse_T_mm"].items():
            lines.append(f"  {c}: median RMSE_T {_mm(m['median_holds'])} mm where it holds, "
                         f"{_mm(m['median_fails'])} mm where it does not")
        for what, idx in r["sensitivity"].items():
            if not idx:
                lines.append(f"  sensitivity of {what}: none (fewer than 32 points)")
                continue
            lines.append(f"  sensitivity of the improvement of {what} [%] (SALib delta ± 95 %, "
                         "S1):")
            for d in idx:
                lines.append(f"    {d['factor']:<24} delta {d['delta']:.3f} ± "
                             f"{d['delta_conf']:.3f}  S1 {d['S1']:.3f} ± {d['S1_conf']:.3f}")
        for what, idx in r.get("sensitivity_verdict", {}).items():
            lines.append(f"  sensitivity of {what} (SALib delta ± 95 %, S1):")
            for d in idx:
                lines.append(f"    {d['factor']:<24} delta {d['delta']:.3f} ± "
                             f"{d['delta_conf']:.3f}  S1 {d['S1']:.3f} ± {d['S1_conf']:.3f}")
    return "\n".join(lines)


def markdown(report: dict) -> str:
    """The report as the docs page's tables (Markdown)."""
    out = []
    for table, r in report.items():
        if "missing" in r:
            continue
        out.append(f"**Table {table}** holds at {r['holds']} of {r['points']} points "
                   f"({r['cases']} runs, {r['failed']} not ok).\n")
        out.append("| factor | where it holds / points |")
        out.append("|---|---|")
        for n, levels in r["by_factor"].items():
            out.append(f"| `{n}` | " + ", ".join(f"{k}: {h}/{t}" for k, (h, t) in levels.items())
                       + " |")
        out.append("")
        for rule in r["region"]:
            where = rule["rule"] if rule["rule"].endswith("sampled") else f"iff {rule['rule']}"
            out.append(f"- Region: holds {where.replace('gains.*', '`gains.*`')}: "
                       f"{100 * rule['accuracy']:.0f} % of the points classified right "
                       f"({rule['holds_inside']} of {rule['points_inside']} inside hold, "
                       f"{rule['holds_outside']} outside).")
        meds = "; ".join(f"{c} {_mm(m['median_holds'])} / {_mm(m['median_fails'])}"
                         for c, m in r["rmse_T_mm"].items())
        out.append(f"- Median RMSE_T [mm] where it holds / where it does not: {meds}.")
        for what, idx in r["sensitivity"].items():
            if not idx:
                out.append(f"- Sensitivity of {what}: not computed (fewer than 32 points).")
                continue
            out.append(f"\nSALib's indices of the improvement of {what} [%] "
                       f"({idx[0]['points']} points):\n")
            out.append("| factor | delta (± 95 %) | S1 (± 95 %) |")
            out.append("|---|---|---|")
            for d in idx:
                out.append(f"| `{d['factor']}` | {d['delta']:.3f} ± {d['delta_conf']:.3f} | "
                           f"{d['S1']:.3f} ± {d['S1_conf']:.3f} |")
        for what, idx in r.get("sensitivity_verdict", {}).items():
            out.append(f"\nSALib's indices of {what} ({idx[0]['points']} points):\n")
            out.append("| factor | delta (± 95 %) | S1 (± 95 %) |")
            out.append("|---|---|---|")
            for d in idx:
                out.append(f"| `{d['factor']}` | {d['delta']:.3f} ± {d['delta_conf']:.3f} | "
                           f"{d['S1']:.3f} ± {d['S1_conf']:.3f} |")
        out.append("")
    return "\n".join(out)


def _mm(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.4g}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out", type=Path, help="the studies' --out directory")
    ap.add_argument("--json", type=Path, help="also write the report as JSON here")
    ap.add_argument("--markdown", action="store_true", help="print the docs page's tables")
    a = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    rep = analyse(a.out)
    print(markdown(rep) if a.markdown else text(rep))
    if a.json:
        from pkm_pin.io import atomic_write_text

        atomic_write_text(a.json, json.dumps(rep, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
