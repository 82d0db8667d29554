"""The issue-15 audit's twelve planted bugs stay caught by their named behaviour tests
(tools/planted_bugs.py plants each in a scratch copy and runs those tests; ~30 s), and the
wave-2 reviewer bugs (issue 26, item 3) by their catching tests (WAVE2_CATCHERS)."""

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


def _tool():
    spec = importlib.util.spec_from_file_location("planted_bugs_w2", TOOL)
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    return tool


def test_every_wave2_bug_has_a_catching_test_that_exists():
    # The map and the named exceptions cover the 93 bugs exactly, and each named test is a
    # function of its file.
    tool = _tool()
    assert set(tool.WAVE2_CATCHERS) | set(tool.WAVE2_UNCAUGHT) == {b[1] for b in tool.WAVE2_BUGS}
    assert not set(tool.WAVE2_CATCHERS) & set(tool.WAVE2_UNCAUGHT)
    assert len(tool.WAVE2_BUGS) == 93
    root = TOOL.parent.parent
    for bug, (_, test_file, name) in tool.WAVE2_CATCHERS.items():
        assert f"def {name}(" in (root / test_file).read_text(), (bug, test_file, name)


#: The suite's planted bugs run in this many parts, so that pytest-xdist's two workers share them
#: (one part was ~7 minutes of one worker on a loaded machine).
PARTS = 4


@pytest.mark.slow
@pytest.mark.parametrize("part", range(PARTS))
def test_each_wave2_bug_in_the_suite_is_caught_by_its_catching_test(tmp_path, part):
    # Each bug planted alone in a scratch copy; only its catching test runs (-x). The set:
    # the 33 the new contract tests catch plus every 4th of the 59 others (wave2_in_suite:
    # all 93 cost more than the ~3 minutes this check may take); this part takes every
    # PARTS-th of them.
    tool = _tool()
    bugs = tool.wave2_in_suite()
    assert len(bugs) == 33 + 15
    _assert_caught(tool, tmp_path, bugs[part::PARTS])


def _assert_caught(tool, scratch, bugs, catchers=None):
    """Plant each bug alone in a copy of the project at ``scratch``, run only its catching test
    (planted_bugs.run_catchers), and require every one caught."""
    tool._copy_all(scratch)
    rows = tool.run_catchers(scratch, bugs, catchers=catchers)
    for r in sorted(rows, key=lambda r: -r["seconds"])[:8]:  # shown with -s: where time goes
        print(f"{r['seconds']:6.1f} s  {r['bug']}")
    bad = [(r["bug"], r["node"], r["result"]) for r in rows if r["result"] != "caught"]
    assert not bad, bad


def test_every_wave3_bug_has_a_catching_test_that_exists():
    # Issue 26, item 3, for session 6's features: every reviewer's bug (one data module per
    # reviewer, tools/planted_wave3_<area>.py) has a catching test or a stated reason why no
    # test can catch it, and each named test is a function of its file.
    tool = _tool()
    bugs, tests, probes = tool.wave3()
    catchers, uncaught = tool.wave3_catchers()
    names = [b[1] for b in bugs]
    assert len(names) == len(set(names)), "two wave-3 bugs share a description"
    assert set(catchers) | set(uncaught) == set(names)
    assert not set(catchers) & set(uncaught)
    assert {b[0] for b in bugs} == set(tests) == set(probes)  # every feature has both
    assert len(bugs) >= 3 * len(tests)  # at least three bugs a feature (the habit)
    root = TOOL.parent.parent
    for bug, (_, test_file, name) in catchers.items():
        assert f"def {name}(" in (root / test_file).read_text(), (bug, test_file, name)


@pytest.mark.slow
@pytest.mark.parametrize("part", range(PARTS))
def test_each_wave3_bug_in_the_suite_is_caught_by_its_catching_test(tmp_path, part):
    # As wave 2's: every bug a new contract test was written for (the first measurement missed
    # it), and every 3rd of those an existing test caught first (wave3_in_suite); this part
    # takes every PARTS-th of them.
    tool = _tool()
    bugs = tool.wave3_in_suite()
    _assert_caught(tool, tmp_path, bugs[part::PARTS], tool.wave3_catchers()[0])


def test_the_wave3_page_shows_what_its_json_records_give():
    # docs/planted_wave3.md's tables are generated (tools/planted_wave3_page.py) from each
    # area's before/after records and CATCHERS: the page is what its generator gives now.
    spec = importlib.util.spec_from_file_location("planted_wave3_page",
                                                  TOOL.parent / "planted_wave3_page.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    assert page.render(page.PAGE.read_text(encoding="utf-8")) == \
        page.PAGE.read_text(encoding="utf-8"), "run python tools/planted_wave3_page.py"


def test_every_planted_bug_still_finds_its_line():
    # A bug whose line the code no longer has is planted nowhere and silently measures nothing
    # (two first-wave review bugs went stale that way when session 7 moved the rod forces):
    # every wave's old text is in its file exactly once (planted_bugs._target's rule).
    tool = _tool()
    src = TOOL.parent.parent / "src"
    bugs = ([(b[0], b[1], b[2]) for b in tool.BUGS]
            + [(b[1], b[2], b[3]) for b in tool.REVIEW_BUGS]
            + [(b[1], b[2], b[3]) for b in tool.WAVE2_BUGS]
            + [(b[1], b[2], b[3]) for b in tool.wave3()[0]])
    stale = [(bug, why) for bug, rel, old in bugs
             for path, why in [tool._target(src, rel, old)] if path is None]
    assert not stale, stale
