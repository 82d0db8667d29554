"""The notebooks run (short settings) and are committed without outputs."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
#: What each notebook must print (regular expressions on its stream outputs).
EXPECTED_OUTPUT = {
    "01_model_error.ipynb": [r"plant +\[N m\]: \[", r"simplified \[N m\]: \[", r"cycle",
                             r"grid", r"30\.0G"],
    "02_pidff_vs_ffstsmc.ipynb": [r"pidff +RMSE_T \d", r"ff-st-smc +RMSE_T \d"],
    "04_studies.ipynb": [r"10 cases, 5 readings", r"FF-ST-SMC better", r"change \(alone\)"],
    "05_delta_explorer.ipynb": [r"pidff, 30 G, 0 g, torque_limit=unlimited: RMSE_T \d",
                                r"pidff, 30 G, 0 g, default: RMSE_T \d"],
    "06_model_error_explorer.ipynb": [r"split 0\.500: plant - model at 30 G -x",
                                      r"split 0\.667: plant - model"],
    "07_spider4_explorer.ipynb": [r"eq\. 52 off, noise 0 rad: internal torque RMS \d",
                                  r"eq\. 52 on, noise 0 rad: internal torque RMS"],
    "08_own_controller.ipynb": [r"ff-st-smc +RMSE_T \d", r"my_ctl:PDGravity +RMSE_T \d",
                                r"6 cases", r"Kp +1600 +Kd +8\.0 +ok"],
}
#: A cell that draws a figure (a ``plot_*``/``.plot`` call, a ``Figure``, an explorer's
#: ``.show()``) or a replay.
FIGURE_CELL = re.compile(r"\bplot(_\w+)?\(|\bFigure\(|\bexplorer\.show\(")
REPLAY_CELL = re.compile(r"\bjupyter_replay\(|\b(Delta|Spider4)Explorer\(.*\.show\(", flags=re.S)
WIDGET_VIEW = "application/vnd.jupyter.widget-view+json"


def _outputs(cell, nb) -> list[dict]:
    """A cell's outputs; for a cell that displays widgets, also what its Image and HTML widgets
    show (an explorer draws its figures and replay there), from the stored widget state."""
    outs = list(cell.outputs)
    if any(WIDGET_VIEW in o.get("data", {}) for o in outs):
        state = nb.metadata.get("widgets", {}).get(
            "application/vnd.jupyter.widget-state+json", {}).get("state", {})
        for m in state.values():
            if m.get("model_name") == "ImageModel" and m.get("state", {}).get("format") == "png":
                outs.append({"data": {"image/png": "(in the widget's buffer)"}})
            if m.get("model_name") == "HTMLModel":
                outs.append({"data": {"text/html": m.get("state", {}).get("value", "")}})
    return outs


def _missing_figures(nb) -> list[str]:
    """The figure cells of an executed notebook without an image output, and the replay cells
    without the replay's page (their first line each)."""
    missing = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        outs = _outputs(cell, nb)
        if FIGURE_CELL.search(cell.source) and not any("image/png" in o.get("data", {})
                                                       for o in outs):
            missing.append(cell.source.splitlines()[0])
        if REPLAY_CELL.search(cell.source) and not any(
                "<iframe" in o.get("data", {}).get("text/html", "") for o in outs):
            missing.append(cell.source.splitlines()[0])
    return missing


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, path.name


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, monkeypatch, tmp_path):
    monkeypatch.setenv("PKM_PIN_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    try:
        NotebookClient(nb, timeout=600, kernel_name="python3", store_widget_state=True,
                       resources={"metadata": {"path": str(tmp_path)}}).execute()
    except CellExecutionError as exc:  # fail with the cell's own error, not a client traceback
        pytest.fail(f"{path.name}: a cell raised:\n{exc}", pytrace=False)
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")
    # The notebooks hold no assertions of their own: check that each printed what it is for.
    for expected in EXPECTED_OUTPUT.get(path.name, ()):
        assert re.search(expected, text), f"{path.name}: no output matching {expected!r}"
    # Every figure the notebook builds is shown (a figure assigned and never displayed is not).
    assert any(FIGURE_CELL.search(c.source) for c in nb.cells), f"{path.name} draws nothing"
    assert not _missing_figures(nb), f"{path.name}: no image from {_missing_figures(nb)}"
    if path.name == "02_pidff_vs_ffstsmc.ipynb":
        rmse = {m[0]: float(m[1]) for m in re.findall(r"(\S+)\s+RMSE_T (\S+) mm", text)}
        assert set(rmse) == {"pidff", "ff-st-smc"}
        assert all(0 < v < 1.0 for v in rmse.values())  # mm: finite, a working loop
