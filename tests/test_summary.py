"""What ``pkm-pin reproduce`` prints: the paper's claims in at most 100 columns, each failed
case named with its reason, the full tables in a file."""

from __future__ import annotations

from pkm_pin.sim.reading import Reading
from pkm_pin.studies.robustness import PointSummary
from pkm_pin.studies.scenarios import ScenarioResult
from pkm_pin.studies.summary import WIDTH, claims_table, failed_cases, full_tables
from pkm_pin.ui.cli import main

#: Table IX's RMSE_T [mm] (paper): PIDFF 1.0732, FF-ST-SMC 0.8058 -> +24.9 % improvement.
PAPER_IX = {"pidff": (1.0732, 0.2916, 11556.0), "ff-st-smc": (0.8058, 0.2074, 9798.7)}


def _result(ctl, rmse, complete=True):
    return ScenarioResult(3, "30 G", ctl, rmse, 0.1, 1e4, 2.0, 23.0, 0.2, 40.0, 11.0, 0.5,
                          complete, PAPER_IX[ctl])


def _row(label, ctl, status, error, **reading):
    return {"label": label, "controller": ctl, "status": status, "error": error,
            "key": f"{label}-{ctl}-{sorted(reading.items())}",
            **{f"reading.{k}": v for k, v in Reading(**reading).to_dict().items()}}


def test_claims_name_the_paper_our_figure_and_the_readings():
    results = [_result("pidff", 1.0), _result("ff-st-smc", 1.5)]
    summary = [PointSummary("3", n_readings=53, wins=8, median=-60.0, low=-100.0, high=14.0,
                            default=-50.0, failed=1)]
    text = claims_table("delta", results, summary)
    line = next(ln for ln in text.splitlines() if ln.startswith("3 Table IX"))
    # paper 100 (1.0732 - 0.8058) / 1.0732 = +24.9 %; ours 100 (1.0 - 1.5) / 1.0 = -50.0 %.
    assert "+24.9 %" in line and "-50.0 %" in line and "8/53 readings, 1 failed" in line
    assert "30 G, 2650 mm/s, 0 g" in line and "pidff" in line
    assert all(len(ln) <= WIDTH for ln in text.splitlines())
    # Without studies the claim is judged at the default reading only.
    alone = claims_table("delta", results)
    assert "default reading only: no" in alone
    assert "the run failed" in claims_table("delta", [_result("pidff", 1.0, complete=False),
                                                      _result("ff-st-smc", 1.5)])


def test_each_failed_case_is_named_with_its_reason_once():
    reason = "DivergenceError: closure drift 2.3e-06 m > 1e-06 m at t = 0.41 s " + "x" * 80
    rows = [_row("4 (25 G, 210 g)", "pidff", "incomplete", reason, delay=1),
            _row("4 (25 G, 210 g)", "pidff", "incomplete", reason, delay=1),  # the same case
            _row("4 (30 G, 210 g)", "ff-st-smc", "ok", ""),
            _row("4 (30 G, 210 g)", "pidff", "lost", "KilledWorker: worker died", delay=1)]
    lines = failed_cases(rows)
    assert len(lines) == 2 and all(len(ln) <= WIDTH for ln in lines)
    assert lines[0].startswith("  4 (25 G, 210 g) pidff [delay=1]: incomplete: DivergenceError")
    assert "KilledWorker: worker died" in lines[1]
    full = full_tables("delta", [_result("pidff", 1.0), _result("ff-st-smc", 1.5)], None, rows)
    assert reason in full  # the file keeps the whole reason


def test_reproduce_prints_a_summary_within_100_columns_and_writes_the_tables(tmp_path, capsys):
    rc = main(["reproduce", "delta", "--scenarios", "3", "--default-only", "--workers", "0",
               "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    # The output directory's path is the user's (pytest's, under xdist, is ~20 columns
    # longer): the summary's own lines are what must fit, so the path counts as "OUT".
    own = out.replace(str(tmp_path), "OUT").splitlines()
    assert all(len(ln) <= WIDTH for ln in own), max(own, key=len)
    assert any(ln.startswith("3 Table IX") and "+24.9 %" in ln for ln in out.splitlines())
    table = (tmp_path / "reproduce-delta.md").read_text(encoding="utf-8")
    assert "| scenario | controller | RMSE_T [mm]" in table and "| 3 | ff-st-smc |" in table
    assert str(tmp_path / "reproduce-delta.md") in out
