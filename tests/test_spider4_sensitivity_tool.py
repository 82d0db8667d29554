"""tools/spider4_sensitivity.py: the verdict of each table and the region it reports, on
synthetic study rows whose answer is known by construction (no simulation)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

TOOL = Path(__file__).resolve().parent.parent / "tools" / "spider4_sensitivity.py"
spec = importlib.util.spec_from_file_location("spider4_sensitivity", TOOL)
tool = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tool)


def test_the_tables_verdicts_are_the_papers_orders():
    # Table V: FF-ST-SMC below PIDFF; Table IV: FF-ST-SMC < PIDFF < CT-ST-SMC, strictly.
    assert tool._holds("V", {"pidff": 2.0, "ff-st-smc": 1.0})
    assert not tool._holds("V", {"pidff": 1.0, "ff-st-smc": 1.0})
    assert tool._holds("V", {"pidff": 1.0}) is None  # a failed run gives no verdict
    assert tool._holds("IV", {"ct-st-smc": 3.0, "pidff": 2.0, "ff-st-smc": 1.0})
    assert not tool._holds("IV", {"ct-st-smc": 1.5, "pidff": 2.0, "ff-st-smc": 1.0})
    assert not tool._holds("IV", {"ct-st-smc": 3.0, "pidff": 0.5, "ff-st-smc": 1.0})


def test_the_region_is_the_rule_the_rows_were_made_with():
    """Holds exactly where side = motor and Coulomb < 6 N m (a grid of 2 x 4 x 4 x 2 x 2
    points): the greedy two-condition search must find that rule, classifying every point."""
    pts = []
    for side in ("joint", "motor"):
        for c in (1.0, 4.0, 8.0, 12.0):
            for v in (0.0, 2.0, 4.0, 6.0):
                for s in (0.5, 2.0):
                    for vel in ("exact", "difference"):
                        pts.append({"gains.side": side, "setup.friction.coulomb": c,
                                    "setup.friction.viscous": v, "gains.*": s,
                                    "velocity": vel})
    held = [p["gains.side"] == "motor" and p["setup.friction.coulomb"] < 6.0 for p in pts]
    rules = tool._best_rules(pts, held)
    assert rules[-1]["accuracy"] == 1.0
    assert "gains.side = motor" in rules[-1]["rule"]
    assert "setup.friction.coulomb <" in rules[-1]["rule"]
    assert rules[-1]["holds_inside"] == sum(held) and rules[-1]["holds_outside"] == 0


def test_points_pair_the_controllers_of_one_design_point_from_table_rows():
    """A study table's rows: the reading's velocity is the column reading.velocity; rows of
    the same point pair up, a failed row is left out."""
    base = {"setup.friction.coulomb": 3.0, "setup.friction.viscous": 1.0, "gains.*": 1.0,
            "gains.side": "motor", "reading.velocity": "exact"}
    rows = [{**base, "controller": "pidff", "status": "ok", "rmse_T_mm": 2.0},
            {**base, "controller": "ff-st-smc", "status": "ok", "rmse_T_mm": 1.0},
            {**base, "gains.*": 2.0, "controller": "pidff", "status": "error",
             "rmse_T_mm": float("nan")}]
    pts = tool._points(rows, list(tool.CONTINUOUS + tool.CATEGORICAL))
    assert len(pts) == 1  # the point of the failed run has no row of its own
    p = pts[0]
    assert p["velocity"] == "exact" and p["pidff"] == 2.0 and p["ff-st-smc"] == 1.0
    assert tool._holds("V", p)
