"""The vendored LinuxCNC corpus (tests/data/linuxcnc, issue 27 item 7): every program is planned
again and must give what tests/data/linuxcnc/EXPECTED.json records (it plans, with the same
blocks, length and duration; or it runs without motion with the same events; or it is refused
with the same first line and category), so a
change of behaviour shows here. After an intended change: ``PYTHONPATH=src python
tools/gcode_corpus.py --update`` rewrites the file (see docs/gcode_corpus.md)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("gcode_corpus", ROOT / "tools" / "gcode_corpus.py")
corpus = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(corpus)
EXPECTED = json.loads(corpus.EXPECTED.read_text())
#: The corpus' size budget [bytes] (docs/gcode_corpus.md: keep it small).
BUDGET = 300_000


def test_the_expectations_cover_exactly_the_vendored_programs():
    assert sorted(EXPECTED["programs"]) == corpus.programs()
    assert len(corpus.programs()) >= 30


@pytest.mark.parametrize("rel", sorted(EXPECTED["programs"]))
def test_each_program_plans_or_is_refused_as_recorded(rel):
    got, want = corpus.run(rel), EXPECTED["programs"][rel]
    assert got.keys() == want.keys(), (got, want)
    for key, value in want.items():
        if isinstance(value, float):  # rounded to 1e-6 when recorded: the last digit may move
            assert got[key] == pytest.approx(value, rel=1e-9, abs=2e-6), (key, got, want)
        else:
            assert got[key] == value, (key, got, want)


def test_the_counts_are_those_of_the_records():
    records = EXPECTED["programs"].values()
    counts = EXPECTED["counts"]
    assert counts["programs"] == len(records)
    assert counts["plan"] == sum(r["plans"] for r in records)
    assert counts["run_without_motion"] == sum(r.get("motion") is False for r in records)
    assert counts["refused"] == sum("error" in r for r in records)
    assert counts["plan"] + counts["run_without_motion"] + counts["refused"] == len(records)
    assert sum(counts["refused_by_category"].values()) == counts["refused"]


def test_programs_without_motion_print_what_linuxcnc_prints():
    """The interpreter tests that only compute and print (DEBUG, PRINT) run here without
    motion (no plan: ``pkm-pin gcode`` reports their events) and print LinuxCNC's messages, as
    its ``expected`` output has them; a changed message is seen."""
    motionless = {rel: r for rel, r in EXPECTED["programs"].items() if r.get("motion") is False}
    with_output = {rel for rel, r in motionless.items() if "linuxcnc_output" in r}
    assert {"tests/interp/do-while-break/test.ngc", "tests/interp/return-value/test.ngc",
            "tests/interp/subs-follow-main/test.ngc"} <= with_output
    assert all(motionless[rel]["linuxcnc_output"].startswith("same ") for rel in with_output)
    expected = (corpus.CORPUS / "tests/interp/subs-follow-main/expected").read_text()
    ok = [{"kind": "print", "message": "X IN O1"}]
    assert corpus.compare_messages(ok, expected) == "same 1 messages"
    assert corpus.compare_messages([{"kind": "print", "message": "X IN O2"}], expected) \
        .startswith("differs at message 1")
    assert corpus.compare_messages(ok * 2, expected) == "differs: 2 messages, LinuxCNC 1"


def test_linuxcncs_bad_programs_are_refused_and_its_cutter_comp_ones_with_its_message():
    bad = {rel: r for rel, r in EXPECTED["programs"].items() if "/bad/" in rel}
    assert bad and all(not r["plans"] for r in bad.values())
    for rel, r in bad.items():
        if "ccomp" in rel:  # our message is LinuxCNC's, lower-cased, with the location
            assert r["linuxcnc_refuses"].lower() in r["error"].lower(), (rel, r)


def test_the_corpus_is_small_and_its_notice_lists_every_file():
    folder = corpus.CORPUS
    files = [p for p in folder.rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) < BUDGET
    notice = (folder / "NOTICE.md").read_text()
    assert corpus.SOURCE_COMMIT in notice and "GPL" in notice
    for p in files:
        rel = p.relative_to(folder).as_posix()
        if rel not in ("NOTICE.md", "EXPECTED.json"):
            assert f" {rel}\n" in notice, rel


def test_the_tool_reports_a_change_and_exits_1(monkeypatch, capsys):
    changed = json.loads(json.dumps(EXPECTED))
    rel = next(iter(changed["programs"]))
    changed["programs"][rel] = {"plans": "not what it gives"}
    monkeypatch.setattr(corpus, "EXPECTED", type("P", (), {
        "exists": lambda self: True, "read_text": lambda self: json.dumps(changed)})())
    assert corpus.main([]) == 1
    assert capsys.readouterr().out.startswith(f"{rel}: ")


def test_the_programs_with_linuxcncs_output_give_its_moves():
    """The tests that have LinuxCNC's ``rs274`` output (``expected``) and plan here give its
    moves (end points and arc centres within its 4 decimals): the G81 tests (G98 and G99)
    and the cutter-compensation tests, cam-nisley's O-word loops included."""
    compared = {rel: r["linuxcnc_output"] for rel, r in EXPECTED["programs"].items()
                if "linuxcnc_output" in r}
    assert {"tests/interp/g81/g17/g98/g17-g98-g81.ngc",
            "tests/interp/g81/g17/g99/g17-g99-g81.ngc"} <= set(compared)
    assert "tests/interp/cam-nisley/cam.ngc" in compared  # G42 D#1113 from an inch table
    assert all(v.startswith("same ") for v in compared.values()), compared
    assert len(compared) >= 5


def test_the_comparison_with_linuxcncs_output_can_fail():
    import numpy as np

    from pkm_pin.reference.gcode import parse_program

    folder = corpus.CORPUS / "tests/interp/g81/g17"
    blocks = parse_program((folder / "g98/g17-g98-g81.ngc").read_text(), "g98",
                           start=np.zeros(3))
    assert corpus.compare_with_linuxcnc(blocks, (folder / "g98/expected").read_text()) == \
        "same 38 moves"
    # G99 retracts to R, not to the start: one move fewer, and the heights differ
    assert corpus.compare_with_linuxcnc(blocks, (folder / "g99/expected").read_text()) \
        .startswith("differs: 38 moves, LinuxCNC 37")
    assert corpus.compare_with_linuxcnc(blocks[:-1] + blocks[-2:-1],
                                        (folder / "g98/expected").read_text()) \
        .startswith("differs at move 38: end")
