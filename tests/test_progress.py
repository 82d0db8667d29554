"""The ``progress=`` option of the long calls: a bar where a person watches, quiet elsewhere,
a callable called as documented, and a one-line error for anything else."""

from __future__ import annotations

import io
import sys
import types

import pytest

from pkm_pin.exceptions import ParameterError
from pkm_pin.progress import interactive, resolve_progress
from pkm_pin.robot import robot_setup
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.executor import run_cases
from pkm_pin.studies.model_error import model_error
from pkm_pin.studies.study import CaseSpec


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def no_kernel(monkeypatch):
    """As a script: no Jupyter kernel running (IPython's shell, if any, is not a kernel's)."""
    monkeypatch.delitem(sys.modules, "IPython", raising=False)


def _row(spec, key, keep_run):
    """A case function that runs nothing (the bar is under test, not the plant)."""
    return {"key": key, "status": "ok", "label": spec.label, "controller": spec.controller}


def _cases(n):
    return [CaseSpec("delta", 3, "3", f"c{i}", Reading().to_dict()) for i in range(n)]


def test_progress_values(no_kernel):
    def cb(*a):
        return None

    assert resolve_progress(None, "x") is None and resolve_progress(False, "x") is None
    assert resolve_progress(cb, "x") is cb
    assert not interactive()  # pytest captures stderr: not a terminal
    assert resolve_progress("auto", "x") is None
    assert callable(resolve_progress(True, "x"))
    for bad in ("yes", 3, 1.0):
        with pytest.raises(ParameterError, match="progress") as exc:
            resolve_progress(bad, "x")
        assert "'auto'" in str(exc.value) and "\n" not in str(exc.value)


def test_auto_draws_a_bar_in_a_terminal_only(monkeypatch, no_kernel):
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    rows = run_cases(_cases(3), workers=0, fn=_row)  # progress="auto" by default
    assert len(rows) == 3
    assert "cases" in term.getvalue() and "3/3" in term.getvalue()
    pipe = io.StringIO()  # not a terminal: quiet
    monkeypatch.setattr(sys, "stderr", pipe)
    run_cases(_cases(3), workers=0, fn=_row)
    assert pipe.getvalue() == ""


def test_auto_draws_a_bar_in_a_kernel(monkeypatch):
    class ZMQInteractiveShell:  # the class name of a Jupyter kernel's IPython shell
        pass

    shell = ZMQInteractiveShell()
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: shell))
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a kernel's stderr is no terminal
    assert interactive()


def test_run_cases_calls_progress_and_on_done(no_kernel):
    seen, done = [], []
    run_cases(_cases(4), workers=0, fn=_row, on_done=lambda d, t, r: done.append(d),
              progress=lambda d, t, r: seen.append((d, t, r["controller"])))
    assert done == [1, 2, 3, 4]
    assert seen == [(k + 1, 4, f"c{k}") for k in range(4)]


def test_model_error_reports_each_case(no_kernel):
    calls = []
    model_error(accels_g=(2.5,), payloads=(0.0,),
                grid=robot_setup("delta").workspace_grid(counts=(2, 1, 1)),
                progress=lambda d, t, label: calls.append((d, t, label)))
    # The Delta: the cycle then the grid, for one acceleration and one payload.
    assert [(d, t) for d, t, _ in calls] == [(1, 2), (2, 2)]
    assert "cycle 2.5 G" in calls[0][2] and "grid 2.5 G" in calls[1][2]


def test_run_case_with_progress_true_draws_its_steps(capsys):
    from pkm_pin.studies.scenarios import run_case

    run = run_case("delta", "pidff", 5.0, 1.59, payload=0.0, cycles=1, progress=True)
    err = capsys.readouterr().err
    assert "pidff, 5 G" in err and f"/{len(run.t)}" in err


def test_a_bar_goes_to_stderr_when_ipykernel_is_merely_imported(capsys):
    """A test suite that executes notebooks has ipykernel imported, but no kernel runs here:
    the bar is tqdm's text bar on stderr, not a notebook widget (the suite's order once sent it
    to a widget nobody saw)."""
    import ipykernel  # noqa: F401

    from pkm_pin.progress import in_jupyter_kernel, resolve_progress

    assert not in_jupyter_kernel()
    bar = resolve_progress(True, "probe", "step")
    bar(1, 2)
    bar(2, 2)
    assert "probe" in capsys.readouterr().err
