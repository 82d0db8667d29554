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
    "05_own_controller.ipynb": [r"ff-st-smc +RMSE_T \d", r"my_ctl:PDGravity +RMSE_T \d",
                                r"6 cases", r"Kp +1600 +Kd +8\.0 +ok"],
}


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
        NotebookClient(nb, timeout=600, kernel_name="python3",
                       resources={"metadata": {"path": str(tmp_path)}}).execute()
    except CellExecutionError as exc:  # fail with the cell's own error, not a client traceback
        pytest.fail(f"{path.name}: a cell raised:\n{exc}", pytrace=False)
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs if o.output_type == "stream")
    # The notebooks hold no assertions of their own: check that each printed what it is for.
    for expected in EXPECTED_OUTPUT.get(path.name, ()):
        assert re.search(expected, text), f"{path.name}: no output matching {expected!r}"
    if path.name == "02_pidff_vs_ffstsmc.ipynb":
        rmse = {m[0]: float(m[1]) for m in re.findall(r"(\S+)\s+RMSE_T (\S+) mm", text)}
        assert set(rmse) == {"pidff", "ff-st-smc"}
        assert all(0 < v < 1.0 for v in rmse.values())  # mm: finite, a working loop
