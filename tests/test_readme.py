"""The README's promises: the CI script runs its test command; and the result pages of the docs
that hold the README's former tables (docs/results/) show what the code computes (generated
tables do not drift from their generator)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text(encoding="utf-8")
RESULTS = REPO / "docs" / "results"


def _page(name: str) -> str:
    return (RESULTS / name).read_text(encoding="utf-8")


def _bash_blocks(text):
    return re.findall(r"```bash\n(.*?)```", text, flags=re.S)


def test_ci_runs_the_readme_test_command():
    blocks = _bash_blocks(README)
    test_cmd = next(b.strip() for b in blocks if "pytest" in b)
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert test_cmd in ci.splitlines()


def _numeric_cells(table):
    lines = [line for line in table.strip().splitlines() if line.startswith("|")]
    rows = [line.split("|")[1:-2] for line in lines[2:]]
    return [[c.strip() for c in r] for r in rows]  # drop "worst at": ± directions can tie


@pytest.mark.slow
def test_readme_model_error_table_is_current():
    from pkm_pin.studies.model_error import model_error

    m = re.search(r"<!-- model-error table:.*?-->\n(.*?)\n<!-- end model-error table -->",
                  _page("model_error.md"), flags=re.S)
    assert m, "docs/results/model_error.md lost its model-error table markers"
    assert _numeric_cells(m.group(1)) == _numeric_cells(model_error().markdown())


@pytest.mark.slow
def test_readme_spider4_model_error_table_is_current():
    from pkm_pin.studies.model_error import model_error

    m = re.search(r"<!-- spider4 model-error table:.*?-->\n(.*?)\n<!-- end spider4 model-error "
                  r"table -->", _page("spider4.md"), flags=re.S)
    assert m, "docs/results/spider4.md lost its SPIDER4 model-error table markers"
    assert _numeric_cells(m.group(1)) == _numeric_cells(model_error("spider4").markdown())


@pytest.mark.slow
def test_readme_scenario_3_rows_are_current():
    """The reproduced table of docs/results/paper_tables.md is what the code computes (scenario
    3, 2 cycles)."""
    from pkm_pin.studies.reproduce import reproduce

    results = reproduce("delta", scenarios=(3,))
    for r in results:
        row = next(line for line in _page("paper_tables.md").splitlines()
                   if line.startswith(f"| 3 | {r.controller} |"))
        cells = [c.strip() for c in row.split("|")[1:-1]]
        assert cells[2] == f"{r.rmse_T_mm:.4f}" and cells[3] == f"{r.rmse_J_deg:.4f}", cells
