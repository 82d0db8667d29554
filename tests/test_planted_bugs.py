"""The issue-15 audit's twelve planted bugs stay caught by their named behaviour tests
(tools/planted_bugs.py plants each in a scratch copy and runs those tests; ~30 s)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parent.parent / "tools" / "planted_bugs.py"


@pytest.mark.slow
def test_each_planted_bug_is_caught_by_its_named_behaviour_test(capsys):
    spec = importlib.util.spec_from_file_location("planted_bugs", TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    status = tool.main([])
    out = capsys.readouterr().out
    assert status == 0, out
    assert f"{len(tool.BUGS)} of {len(tool.BUGS)} planted bugs caught" in out
    assert len(tool.BUGS) == 12  # the audit's 4 missed + 8 caught only by the README numbers
