"""The cross-check report and the CLI around it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pkm_pin.robot import robot_setup
from pkm_pin.studies.model_error import model_error
from pkm_pin.ui.cli import main


@pytest.fixture(scope="module")
def report():
    return model_error(accels_g=(2.5, 30.0),
                       grid=robot_setup("delta").workspace_grid(counts=(2, 2, 1)))


def test_report_structure_and_physics(report):
    rows = report.rows
    assert {r.case for r in rows} == {"cycle", "grid"}
    assert sorted({round(r.split, 12) for r in rows}) == [0.5, round(2 / 3, 12)]
    for r in rows:
        assert np.all(np.isfinite(r.rms_err)) and len(r.rms_err) == 3
        assert all(m >= s for m, s in zip(r.max_err, r.rms_err, strict=True))
    cyc = {(r.accel_g, r.payload, round(r.split, 3)): r for r in rows if r.case == "cycle"}
    # With split ½ the static gravity is exact, so the error is the rods' inertia alone; on the
    # time-scaled cycle both the q̈ and the q̇² terms scale with the peak acceleration, so the
    # error is linear in it: 12x the acceleration, 12x the error. Measured 11.9865 on every
    # joint (the 0.11 % is the fixed 1 ms sampling of two differently timed cycles); tolerance
    # 1.5x that deviation. (With split ⅔ the gravity error does not scale: 8.8x measured.)
    ratio = np.array(cyc[(30.0, 0.0, 0.5)].rms_err) / np.array(cyc[(2.5, 0.0, 0.5)].rms_err)
    np.testing.assert_allclose(ratio, 12.0, rtol=1.7e-3)
    # The rod-inertia error does not depend on the payload (same rods), the relative one drops.
    np.testing.assert_allclose(cyc[(30.0, 0.21, 0.5)].rms_err, cyc[(30.0, 0.0, 0.5)].rms_err,
                               rtol=1e-9)
    assert max(cyc[(30.0, 0.21, 0.5)].rel_rms) < max(cyc[(30.0, 0.0, 0.5)].rel_rms)


def test_table_and_json(report, tmp_path):
    text = report.table()
    assert "cycle" in text and "grid" in text and "30.0G" in text
    path = report.write_json(tmp_path / "me.json")
    data = json.loads(path.read_text())
    assert data["units"]["torque"] == "N m" and len(data["rows"]) == len(report.rows)


def test_cli_model_error_writes_json_and_plot(tmp_path, capsys):
    out_json, out_png = tmp_path / "me.json", tmp_path / "me.png"
    rc = main(["model-error", "delta", "--accel", "10", "--quick", "--json", str(out_json),
               "--plot", str(out_png)])
    assert rc == 0
    assert "rel RMS" in capsys.readouterr().out
    assert json.loads(out_json.read_text())["rows"]
    assert out_png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_user_error_is_one_line_exit_2(capsys):
    assert main(["model-error", "nosuchrobot"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nosuchrobot" in err[0] and "'delta'" in err[0]


def test_cli_info(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert "pinocchio" in out and "delta.urdf" in out


def _drawn(fig):
    """(bars of the left panel, lines of the right panel) of a model-error figure."""
    left, right = fig.axes[:2]
    return len(left.patches), len(right.get_lines())


def test_model_error_plot_draws_a_robot_without_a_cycle(tmp_path):
    """The SPIDER4's setup has a G-code path and no point-to-point cycle: the figure shows the
    path's error bars and the fastest path's torques (it drew two empty panels)."""
    sp = robot_setup("spider4")
    rep = model_error("spider4", accels_g=(0.5,), payloads=(0.0,),
                      grid=sp.workspace_grid((2, 2, 1)))
    fig = rep.plot(tmp_path / "me.png")
    n_over = len(sp.model_error_feed_overrides)  # a bar per feed override and split
    # One solid (plant) and one dashed (model) line per actuator: 4 actuators.
    assert _drawn(fig) == (n_over * 2, 2 * 4)
    assert (tmp_path / "me.png").read_bytes()[:4] == b"\x89PNG"


def test_model_error_plot_draws_the_delta_cycle(report):
    fig = report.plot()
    # Bars: 2 accelerations x (2 payloads x 2 splits); lines: plant and model for 3 joints.
    assert _drawn(fig) == (2 * 4, 2 * 3)
