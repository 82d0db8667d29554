"""The Delta explorer driven as a person drives it: set a widget's value, a cycle is re-run with
that setting and the outputs are redrawn; without ipywidgets it shows the static figures with a
one-line hint."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from pkm_pin.ui import explorer as ex


@pytest.fixture(scope="module")
def explorer():
    pytest.importorskip("ipywidgets")
    e = ex.DeltaExplorer(controller="ff-st-smc", accel_g=5.0)
    e.update()
    e.widget()
    return e


def _lim_lines(fig):
    """The horizontal limit lines (±limit) of a torque figure's first panel."""
    ys = [ln.get_ydata() for ln in fig.axes[0].get_lines()]
    return sorted({float(y[0]) for y in ys if len(y) == 2 and y[0] == y[1]})


def test_each_widget_reruns_one_cycle_with_its_setting(explorer):
    c = explorer.controls
    n = explorer.runs
    c["accel_g"].value = 20.0
    assert explorer.runs == n + 1 and explorer.settings["accel_g"] == 20.0
    # The same cycle as the project's own run_case at 20 G (the sweep's speed for 20 G): the
    # explorer runs what the studies run, deterministically (the same bytes, so equal figures).
    from pkm_pin.robot import robot_setup
    from pkm_pin.studies.scenarios import run_case

    ref = run_case("delta", "ff-st-smc", 20.0, robot_setup("delta").sweep.speed(20.0),
                   payload=0.0, cycles=1, progress=False)
    np.testing.assert_array_equal(explorer.run.tau, ref.tau)
    c["controller"].value = "pidff"
    assert explorer.run.meta.controller == "pidff" and set(c["gains"]) == {"Kp", "Kd", "Ki"}
    c["gains"]["Kp"].value = 1440.0
    assert explorer.settings["gains"]["Kp"] == pytest.approx(1440.0)
    c["payload_g"].value = 210
    assert explorer.settings["payload_kg"] == pytest.approx(0.21)
    c["reading.torque_limit"].value = "unlimited"
    assert explorer.run.meta.torque_limit is None or not np.isfinite(explorer.run.meta.torque_limit)
    assert _lim_lines(explorer.figures[1]) == []  # no limit drawn without a limit
    c["reading.torque_limit"].value = "paper"
    assert _lim_lines(explorer.figures[1]) == [-23.0, 23.0]  # the Delta's motors (robot file)
    c["reading.velocity"].value = "exact"
    assert explorer.settings["reading"].velocity == "exact"
    assert explorer.runs == n + 7
    text = explorer._outputs[0].value
    assert "pidff, 20 G, 210 g" in text and "velocity=exact" in text


def test_without_ipywidgets_the_static_figures_and_a_hint(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ipywidgets", None)  # import fails
    monkeypatch.delenv("PKM_PIN_DOCS", raising=False)
    assert not ex.widgets_available()
    e = ex.DeltaExplorer(controller="pidff", accel_g=2.5)
    page = e.show()
    out = capsys.readouterr().out
    assert out.splitlines()[0] == ex.HINT
    assert "<iframe" in page.data and len(e.figures) == 2


def test_model_error_explorer_splits_gravity_from_inertia():
    pytest.importorskip("ipywidgets")
    e = ex.ModelErrorExplorer("delta")
    e.widget()
    n = e.runs
    e.controls["accel_g"].value = 0.0  # at rest: gravity alone
    t = e.last
    # With the split 1/2 the model's gravity is exact (a uniform rod's potential is that of
    # half its mass at each end): equal to round-off, as tests/test_simplified.py asserts.
    np.testing.assert_allclose(t["model"]["gravity"], t["plant"]["gravity"], atol=1e-12)
    np.testing.assert_allclose(t["plant"]["inertial"], 0.0, atol=1e-12)
    e.controls["split"].value = 0.7  # more forearm mass at the elbow: the gravity term moves
    assert np.max(np.abs(e.last["model"]["gravity"] - e.last["plant"]["gravity"])) > 1e-3
    e.controls["accel_g"].value = 30.0
    e.controls["direction"].value = "-z"
    e.controls["X0"].value = 50.0
    assert e.settings["X_mm"] == [50.0, 0.0, -450.0] and e.runs == n + 5
    # The three panels (gravity, inertial, total) each with a plant and a model bar per joint.
    assert [len(ax.patches) for ax in e.figure.axes] == [6, 6, 6]
    t = e.last["plant"]
    np.testing.assert_allclose(t["gravity"] + t["inertial"], t["total"], atol=1e-12)


def test_spider4_explorer_eq52_removes_the_internal_force():
    pytest.importorskip("ipywidgets")
    e = ex.Spider4Explorer("pidff", scenario=2, seconds=0.1)
    e.widget()
    m = e.run.metrics()
    # Without eq. 52 the arms' gravity torques carry an internal part (17-30 N m RMS measured
    # on whole scenarios; > 1 N m here), loading the rods.
    assert m.internal_torque_rms > 1.0 and m.internal_rod_force_rms > 1.0
    e.controls["eq52"].value = True
    m = e.run.metrics()
    # eq. 52 leaves round-off and the KKT solve's regularisation (notebook 03's bounds).
    assert m.internal_torque_rms < 1e-9 and m.internal_rod_force_rms < 1e-5
    assert "eq. 52 on" in e._outputs[0].value and "<iframe" in e._outputs[2].value
    assert e.runs == 2


def test_spider4_explorer_prestress_loads_the_rods_and_moves_nothing():
    """A chosen prestress λ adds N(q) λ to the controller's torque (N: the orthonormal
    internal-force basis, r = 1): the recorded internal torque changes by |λ| at every sample,
    the plate's motion does not (the closures absorb it; the KKT solve's 1e-8 regularisation
    aside), and eq. 52 projects it away again."""
    pytest.importorskip("ipywidgets")
    e = ex.Spider4Explorer("pidff", scenario=2, seconds=0.05)
    e.widget()
    base = e.run
    e.controls["prestress"].value = 10.0
    loaded = e.run
    d = np.abs(np.abs(loaded.tau_internal - base.tau_internal))
    assert np.allclose(d, 10.0, rtol=1e-6)
    assert abs(loaded.metrics().rmse_T_mm - base.metrics().rmse_T_mm) < 1e-6
    assert loaded.metrics().internal_rod_force_rms > base.metrics().internal_rod_force_rms
    assert "prestress 10 N m" in e._outputs[0].value
    e.controls["eq52"].value = True
    assert e.run.metrics().internal_torque_rms < 1e-9
