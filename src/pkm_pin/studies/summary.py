"""What ``pkm-pin reproduce`` prints at a glance: each of the paper's claims, our figure at the
default reading, and under how many readings the claim holds (lines of at most :data:`WIDTH`
columns); each failed case with its one-line reason; and the full tables as one Markdown text
(written to a file beside the cache, and the source of the docs' result pages).

Plain text in, plain text out: the command line prints and writes it.
"""

from __future__ import annotations

import math

from ..robot import robot_setup
from .robustness import PointSummary, _reading_of, improvement, oat_table, robustness_table
from .scenarios import ScenarioResult, results_table

#: The widest line of the summary [columns].
WIDTH = 100


def _cut(text: str, width: int = WIDTH) -> str:
    return text if len(text) <= width else text[: width - 1] + "…"


def _pct(x: float) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:+.1f} %"


def _claim_name(robot: str, scenario) -> str:
    """"1 Table VII: 2.5 G, 1500 mm/s, 0 g" for a scenario, "4 sweep: 5 G, 0 g" for a point of
    the sweep."""
    setup = robot_setup(robot)
    if isinstance(scenario, int) and scenario in setup.scenarios:
        sc = setup.scenarios[scenario]
        label = ", ".join(p.replace("payload ", "") for p in sc.label.split(", ")
                          if "cycle" not in p)
        return f"{scenario} Table {sc.table}: {label}" if sc.table else f"{scenario}: {label}"
    no, _, point = str(scenario).partition(" ")
    return f"{no} sweep: {point.strip('()')}" if point else str(scenario)


def claims_table(robot: str, results: list[ScenarioResult],
                 summary: list[PointSummary] | None = None, proposed: str = "ff-st-smc",
                 other: str = "pidff") -> str:
    """One line per claim of the paper (the proposed controller tracks better than each other
    one, in RMSE_T): the paper's improvement, ours at the default reading, and in how many
    readings of the studies it holds (``summary``; the studies compare ``other`` only)."""
    by_point = {str(s.label): s for s in summary or ()}
    by: dict = {}
    for r in results:
        by.setdefault(r.scenario, {})[r.controller] = r
    title = f"The paper's claims: {proposed} tracks better (improvement in RMSE_T; +: better)"
    head = f"{'scenario':<40} {'vs':<10} {'paper':>9} {'ours':>9}  holds in"
    lines = [title, head, "-" * WIDTH]
    for sc, ctls in by.items():
        if proposed not in ctls:
            continue
        mine = ctls[proposed]
        for name, r in ctls.items():
            if name == proposed:
                continue
            paper = (improvement(r.paper[0], mine.paper[0])
                     if r.paper is not None and mine.paper is not None else math.nan)
            done = r.complete and mine.complete
            ours = improvement(r.rmse_T_mm, mine.rmse_T_mm) if done else math.nan
            s = by_point.get(str(sc)) if name == other else None
            if s is not None:
                holds = f"{s.wins}/{s.n_readings} readings"
                if s.failed:
                    holds += f", {s.failed} failed"
            elif not done:
                holds = "the run failed"
            else:
                holds = "default reading only: " + ("yes" if ours > 0 else "no")
            lines.append(f"{_cut(_claim_name(robot, sc), 40):<40} {_cut(name, 10):<10} "
                         f"{_pct(paper):>9} {_pct(ours):>9}  {holds}")
    return "\n".join(_cut(line) for line in lines)


def failed_cases(rows: list[dict]) -> list[str]:
    """Each run that did not complete, once per distinct case: its scenario point, controller,
    the reading's changes from the default, and its one-line reason."""
    seen, out = set(), []
    for r in rows:
        if r["status"] == "ok" or r.get("key") in seen:
            continue
        seen.add(r.get("key"))
        reading = _reading_of(r).label()
        reason = (r.get("error") or "no reason recorded").splitlines()[0]
        out.append(_cut(f"  {r['label']} {r['controller']} [{reading}]: {r['status']}: {reason}"))
    return out


def full_tables(robot: str, results: list[ScenarioResult],
                summary: list[PointSummary] | None, rows: list[dict]) -> str:
    """The full tables, Markdown: the default reading beside the paper's, the robustness over
    the readings, one factor at a time, and the failed cases with their whole reasons."""
    parts = [f"# pkm-pin reproduce {robot}", "",
             "## The paper's scenarios at the default reading", "",
             results_table(results, markdown=True)]
    if summary:
        parts += ["", "## Robustness over the readings", "", robustness_table(summary, True),
                  "", "## One factor at a time (improvement of FF-ST-SMC on PIDFF in RMSE_T; "
                  "⇄: the ranking flips)", "", oat_table(summary, markdown=True)]
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        parts += ["", "## Failed runs", ""]
        parts += [f"- {r['label']} {r['controller']} [{_reading_of(r).label()}]: "
                  f"{r['status']}: {r.get('error') or ''}" for r in bad]
    return "\n".join(parts) + "\n"
