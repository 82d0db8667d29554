"""Workspace analysis, the SPIDER4's model error along its G-code path, the replay of a
horizontal machine."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

import pkm_pin
from pkm_pin.studies.model_error import model_error
from pkm_pin.studies.scenarios import scenario_plan
from pkm_pin.studies.workspace import analyse_workspace, largest_box
from pkm_pin.ui.cli import main


def _brute_force(mask):
    best = 0
    nx, ny, nz = mask.shape
    for i0, i1 in itertools.combinations_with_replacement(range(nx), 2):
        for j0, j1 in itertools.combinations_with_replacement(range(ny), 2):
            for k0, k1 in itertools.combinations_with_replacement(range(nz), 2):
                if mask[i0:i1 + 1, j0:j1 + 1, k0:k1 + 1].all():
                    best = max(best, (i1 - i0 + 1) * (j1 - j0 + 1) * (k1 - k0 + 1))
    return best


def test_largest_box_is_the_largest(rng):
    for _ in range(25):
        mask = rng.random((5, 6, 4)) < 0.8
        box = largest_box(mask)
        vol = 0 if box is None else np.prod([b - a + 1 for a, b in box])
        if box is not None:
            (i0, i1), (j0, j1), (k0, k1) = box
            assert mask[i0:i1 + 1, j0:j1 + 1, k0:k1 + 1].all()
        assert vol == _brute_force(mask)


def test_spider4_workspace_holds_fig7_at_its_offset():
    sp = pkm_pin.load_robot("spider4")
    plan = scenario_plan(sp, sp.setup, sp.setup.scenarios[1])
    path = plan.sample_many(np.linspace(0.0, plan.duration, 500))[0]
    rep = analyse_workspace(sp, counts=(9, 9, 7), bound=2.5, path_points=path)
    assert rep.path_fits and rep.box_low is not None
    inside = [np.all((X >= rep.box_low - 1e-12) & (X <= rep.box_high + 1e-12))
              for X in itertools.product(*rep.axes)]
    cond = rep.cond.reshape(-1)
    assert np.all(cond[np.array(inside)] <= 2.5)  # every grid point of the box meets the bound
    # Fig. 7's path spans 375 x 200 mm in the plane z = -750 mm.
    np.testing.assert_allclose(rep.path_high - rep.path_low, [0.375, 0.2, 0.0], atol=2e-3)


def test_cli_workspace(tmp_path, capsys):
    out, png = tmp_path / "ws.json", tmp_path / "ws.png"
    assert main(["workspace", "delta", "--counts", "5", "5", "4", "--json", str(out),
                 "--plot", str(png)]) == 0
    data = json.loads(out.read_text())
    assert data["reachable_fraction"] == 1.0 and data["path_fits"] in (True, False)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "largest box" in capsys.readouterr().out


@pytest.mark.slow
def test_spider4_model_error_along_the_gcode_path():
    """Both minimum-norm (eq. 52 on the model): at the feeds of Fig. 7 the paper's split-1/2
    model is within 1 % RMS of the plant (measured 0.1 % at F2540, 0.9 % at F15240), split 2/3
    is worse here (gravity dominates; measured 6.5 %)."""
    sp = pkm_pin.load_robot("spider4")
    rep = model_error("spider4", accels_g=(0.5,), grid=sp.setup.workspace_grid((2, 2, 1)))
    path = {(r.feed_override, round(r.split, 3)): r for r in rep.rows if r.case == "path"}
    assert set(path) == {(1.0, 0.5), (6.0, 0.5), (1.0, 0.667), (6.0, 0.667)}
    assert max(path[(1.0, 0.5)].rel_rms) < 0.003
    assert max(path[(6.0, 0.5)].rel_rms) < 0.015
    assert max(path[(1.0, 0.667)].rel_rms) > 5 * max(path[(1.0, 0.5)].rel_rms)
    assert "path F×6" in rep.markdown()


def test_replay_turns_a_horizontal_machine_upright():
    from pkm_pin.ui.viz import _rotation_to_z

    for g in ([0, 0, -9.81], [0, -9.81, 0], [3.0, 1.0, 2.0], [0, 0, 9.81]):
        R = _rotation_to_z(-np.asarray(g, dtype=float))
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        np.testing.assert_allclose(R @ (-np.asarray(g)) / np.linalg.norm(g), [0, 0, 1],
                                   atol=1e-12)
    np.testing.assert_allclose(_rotation_to_z(np.array([0, 0, 9.81])), np.eye(3))
