"""Contracts of the study designs, the readings and the robustness summary (issue 26): the
readings a design expands to, worked out by hand from the file; the summary's figures on
hand-made rows; and that `pkm-pin study` applies every field of a reading to the runs it makes
(not only to the table's columns)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pkm_pin.robot import robot_setup
from pkm_pin.sim.reading import Reading
from pkm_pin.sim.runs import Run
from pkm_pin.studies.robustness import oat_table, robustness_table, summarize
from pkm_pin.studies.study import load_study, read_table
from pkm_pin.ui.cli import main

HEAD = """
[study]
name = "s"
robot = "delta"
scenarios = [3]
controllers = ["pidff"]
design = "{design}"
cycles = 1
"""


def _load(tmp_path, design, body):
    p = tmp_path / "s.toml"
    p.write_text(HEAD.format(design=design) + body)
    return load_study(p)


# -- designs ------------------------------------------------------------------------------

def test_full_factorial_takes_every_unvaried_field_from_the_baseline(tmp_path):
    """[baseline] torque_limit = "unlimited", anti_windup = "clamp", delay = 1 and factors
    velocity x delay: four readings, the first factor slowest (documented), each with the
    baseline's torque limit and anti-windup; delay, varied, takes the factor's levels (the
    baseline's 1 is overridden, so delay = 0 appears). The rest is the default reading."""
    st = _load(tmp_path, "full-factorial", """
[baseline]
torque_limit = "unlimited"
anti_windup = "clamp"
delay = 1

[factors]
velocity = ["exact", "difference"]
delay = [0, 1]
""")
    base = dict(torque_limit="unlimited", anti_windup="clamp")
    expect = [Reading(**base, velocity=v, delay=d)
              for v in ("exact", "difference") for d in (0, 1)]
    assert st.readings == expect
    assert [c.reading for c in st.cases] == [r.to_dict() for r in expect]
    assert all(c.reading["torque_limit"] == "unlimited" for c in st.cases)


def test_one_at_a_time_varies_each_factor_alone_around_the_baseline(tmp_path):
    """One at a time around [baseline] velocity = "exact": the baseline, then each factor's
    levels that differ from it, each with the baseline's velocity unless velocity is the
    factor (its level "exact" is the baseline itself: not repeated)."""
    st = _load(tmp_path, "one-at-a-time", """
[baseline]
velocity = "exact"

[factors]
torque_limit = ["paper", "unlimited"]
velocity = ["exact", "difference"]
""")
    assert st.readings == [Reading(velocity="exact"),
                           Reading(velocity="exact", torque_limit="unlimited"),
                           Reading(velocity="difference")]
    assert [r.label() for r in st.readings] == ["velocity=exact",
                                                "torque_limit=unlimited, velocity=exact",
                                                "velocity=difference"]


def test_reading_changes_label_and_split_on_hand_values():
    """changes(): the fields that differ from the default reading, in field order; split_value:
    the reading's split, else the setup's; encoder noise 1 and 1.0 are one reading."""
    r = Reading(delay=1, split="2/3", encoder_noise=1)
    assert r.changes() == {"delay": 1, "split": "2/3", "encoder_noise": 1.0}
    assert r.label() == "delay=1, split=2/3, encoder_noise=1.0"
    assert r.split_value(0.5) == pytest.approx(2.0 / 3.0, rel=1e-15)
    assert Reading().split_value(0.6) == 0.6 and Reading(split="1/2").split_value(0.6) == 0.5
    assert Reading(encoder_noise=1) == Reading(encoder_noise=1.0)
    assert Reading().label() == "default"


# -- the robustness summary ---------------------------------------------------------------------

def _row(label, ctl, rmse, status="ok", **reading):
    r = {"label": label, "controller": ctl, "rmse_T_mm": rmse, "status": status}
    r.update({f"reading.{k}": v for k, v in Reading(**reading).to_dict().items()})
    return r


def test_summary_leaves_out_failed_and_unpaired_runs_and_formats_the_figures():
    """Point "2": default 2.0 -> 1.0 (+50 %), delay=1 2.0 -> 2.5 (-25 %), velocity=exact has
    FF-ST-SMC only (unpaired), torque_limit=unlimited's PIDFF failed: 2 readings count, 1 win;
    the median of (+50, -25) is +12.5 %; delay=1 flips the ranking (and shifts it by 75 pts);
    1 failed run is reported. Point "1": one reading, equal RMSE: a tie is no win (0 %)."""
    rows = [_row("2", "pidff", 2.0), _row("2", "ff-st-smc", 1.0),
            _row("2", "pidff", 2.0, delay=1), _row("2", "ff-st-smc", 2.5, delay=1),
            _row("2", "ff-st-smc", 0.5, velocity="exact"),
            _row("2", "pidff", math.nan, status="error", torque_limit="unlimited"),
            _row("2", "ff-st-smc", 0.1, torque_limit="unlimited"),
            _row("1", "pidff", 1.0), _row("1", "ff-st-smc", 1.0)]
    two, one = summarize(rows)
    assert (two.label, two.n_readings, two.wins, two.failed) == ("2", 2, 1, 1)
    assert two.median == pytest.approx(12.5) and two.default == pytest.approx(50.0)
    assert (two.low, two.high) == (pytest.approx(-25.0), pytest.approx(50.0))
    assert two.oat == {"delay": {"1": pytest.approx(-25.0)}}
    assert two.flips == [("delay", "1")] and two.key_shift == pytest.approx(75.0)
    assert (one.n_readings, one.wins, one.win_fraction) == (1, 0, 0.0)
    table = robustness_table([two, one])
    assert "2 (1 failed)" in table and "1/2 (50 %)" in table and "+12.5 %" in table
    assert "delay=1 (±75.0 pts)" in table and "0/1 (0 %)" in table
    oat = oat_table([two]).splitlines()
    assert oat[2].split()[:2] == ["default", "reading"] and "+50.0 %" in oat[2]
    assert oat[3].startswith("delay=1") and "-25.0 % ⇄" in oat[3]


# -- wiring: `pkm-pin study` applies the reading to the runs ----------------------------------------

@pytest.mark.slow
def test_cli_study_runs_every_case_under_its_reading_baseline_included(tmp_path):
    """A full factorial over delay with a [baseline] of six other fields, on the 30 G sweep
    point with the 210 g payload, one cycle, PIDFF: both runs (kept with --keep-runs) were made
    under the baseline — the torque limit lifted (the 30 G cycle asks ~40 N m of the 23 N m
    motors, README), the controllers' model with the payload and split 2/3, the alpha-beta
    estimator, 2 counts of noise (std 2 x 2π/131072 rad, the setup's 17-bit encoder) with seed
    5 — and each under its own delay."""
    p = tmp_path / "ff.toml"
    p.write_text("""
[study]
name = "ff"
robot = "delta"
scenarios = ["sweep"]
controllers = ["pidff"]
design = "full-factorial"
cycles = 1
sweep_accels_g = [30.0]
sweep_payloads_kg = [0.21]

[baseline]
torque_limit = "unlimited"
payload_known = true
split = "2/3"
velocity = "alpha-beta"
encoder_noise = 2.0
noise_seed = 5

[factors]
delay = [0, 1]
""")
    out = tmp_path / "out"
    assert main(["-q", "study", str(p), "--out", str(out), "--workers", "0", "--keep-runs"]) == 0
    rows = read_table(out / "ff.parquet")
    assert [r["reading.delay"] for r in rows] == [0, 1]
    counts = robot_setup("delta").counts_per_rev
    assert counts == 131072
    for r in rows:
        assert r["status"] == "ok" and r["reading.torque_limit"] == "unlimited"
        assert r["tau_max"] > 1.3 * 23.0  # the limit is lifted in the run, not only the column
        run = Run.load(out / "runs" / f"{r['key']}.npz")
        assert run.meta.torque_limit == math.inf
        assert run.meta.controller_model == {"split": pytest.approx(2.0 / 3.0, rel=1e-15),
                                             "payload_kg": 0.21}
        assert run.meta.payload_kg == 0.21
        assert run.meta.sensors["velocity_estimator"] == "alpha-beta"
        assert run.meta.sensors["noise_std"] == pytest.approx(2 * 2 * np.pi / counts, rel=1e-12)
        assert run.meta.sensors["seed"] == 5
        assert run.meta.reading == {**Reading().to_dict(), **{
            k.split(".", 1)[1]: v for k, v in r.items() if k.startswith("reading.")}}
    assert rows[0]["rmse_T_mm"] != rows[1]["rmse_T_mm"]  # the delay reached the runs


@pytest.mark.slow
def test_cli_reproduce_summarises_the_studies_it_ran(tmp_path, monkeypatch, capsys):
    """`pkm-pin reproduce delta --scenarios 3`: with the shipped studies replaced by a small
    one-at-a-time study (delay 1 around the default, 1 cycle, both controllers), it writes that
    study's table, prints the robustness table of exactly those rows (the improvement
    100 (a - b)/a of FF-ST-SMC on PIDFF, worked out here from the table, at the default
    reading and with delay = 1) and draws the figure. ~10 s: six runs of one cycle and the figure."""
    import pkm_pin.studies.reproduce as reproduce

    p = tmp_path / "tiny.toml"
    p.write_text(HEAD.format(design="one-at-a-time").replace('controllers = ["pidff"]\n', "")
                 .replace('name = "s"', 'name = "tiny"') + "\n[factors]\ndelay = [1]\n")
    monkeypatch.setattr(reproduce, "robustness_studies", lambda robot: [load_study(p)])
    default_cases = reproduce.default_cases  # the default reading's runs: 1 cycle too
    monkeypatch.setattr(reproduce, "default_cases",
                        lambda *a, **k: default_cases(*a, **{**k, "cycles_override": 1}))
    out, fig = tmp_path / "out", tmp_path / "r.png"
    # --markdown: the full robustness table (the default output is the 100-column summary)
    main(["reproduce", "delta", "--scenarios", "3", "--out", str(out), "--figure", str(fig),
          "--workers", "0", "--markdown"])
    text = capsys.readouterr().out
    rows = read_table(out / "tiny.parquet")
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"pidff", "ff-st-smc"}
    rmse = {(r["reading.delay"], r["controller"]): r["rmse_T_mm"] for r in rows}
    imp = {d: 100 * (rmse[d, "pidff"] - rmse[d, "ff-st-smc"]) / rmse[d, "pidff"] for d in (0, 1)}
    line = next(x for x in text.split("Robustness over")[1].splitlines()
                if x.lstrip("| ").startswith("3 "))  # the Markdown table's row of scenario 3
    assert f"{imp[0]:+.1f} %" in line and " 2 " in line
    wins = sum(v > 0 for v in imp.values())
    assert f"{wins}/2 ({100 * wins / 2:.0f} %)" in line
    assert "delay=1" in line
    assert fig.read_bytes()[:4] == b"\x89PNG"
