"""The vendored LinuxCNC corpus (tests/data/linuxcnc) through the planner: which programs plan,
which are refused, and why (issue 27, item 7).

    PYTHONPATH=src python tools/gcode_corpus.py            # check against EXPECTED.json
    PYTHONPATH=src python tools/gcode_corpus.py --update   # rewrite EXPECTED.json

Each program is planned as ``pkm-pin gcode FILE --machine fresh`` would, in the configuration
LinuxCNC runs it in: the tool at machine zero, a fresh configuration's data for what is not
given, and the tool table of its test (``tests/interp/<test>/test.tbl``, in inches: the
standalone ``rs274`` run without an INI file takes its machine units to be inches,
``_external_length_units = 0.03937007874016`` in ``src/emc/sai/driver.cc``) or, for
``nc_files``, of the simulator configuration that runs them (``configs/sim/axis/sim.tbl``, in
inches: ``axis.ini``'s LINEAR_UNITS). The limits are fixed
(1 m/s, 20 m/s^2, 2000 m/s^3): the corpus tests the interpreter, not a robot.

The expectation file records, per program, the plan's figures (blocks, length, duration, events;
and, for a test that has LinuxCNC's output ``expected``, whether the plan's moves are its moves),
or for a program without motion (it only prints or computes: nothing to plan, ``pkm-pin gcode``
reports its events) its events and whether its DEBUG/PRINT messages are LinuxCNC's, or the
refusal's first line and its category; ``--update`` rewrites it in one command (after a
change of behaviour, e.g. when the NGC language is merged). Without it the tool prints what
changed and exits 1 on a change (the test tests/test_gcode_corpus.py does the same check).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CORPUS = ROOT / "tests" / "data" / "linuxcnc"
EXPECTED = CORPUS / "EXPECTED.json"
#: The LinuxCNC commit the files are from (see NOTICE.md).
SOURCE_COMMIT = "5c41560ebbc3a40f84a5547bc6f7c5cd9278ba6b"

#: Refusal categories: (pattern on the message, category), the first that matches.
_CATEGORIES = [
    (r"unsupported: ([^:(]+)", None),  # the feature refused by name
    (r"cannot be reached by the tool without gouging|can't fit in without gouging|"
     r"must be straight, not an arc|not greater than the tool radius|tool radius not less",
     "cutter compensation refused as LinuxCNC refuses it"),
    (r"motion with no feed|arc with no centre|LinuxCNC refuses it too",
     "a fault LinuxCNC refuses too"),
    (r"not a G-code word: '[@^]", "unsupported: polar coordinates @ ^ (LinuxCNC's words)"),
    (r"subroutine files are not looked up", "a subroutine in another file (LinuxCNC opens "
     "<name>.ngc from its SUBROUTINE_PATH; a program here opens no file)"),
]


def category(message: str) -> str:
    """The reason a refusal belongs to (the features named in the message)."""
    for pattern, name in _CATEGORIES:
        m = re.search(pattern, message)
        if m:
            return name if name is not None else "unsupported: " + m.group(1).strip()
    return "other"


def canon_moves(expected: str) -> list[tuple]:
    """The moves of LinuxCNC's ``rs274 -g`` output (an ``expected`` file), in metres: ("L", end)
    or ("A", end, centre in the plane's (first, second) axes, turn sign, plane); moves of no
    length dropped. Lengths are in the units of the last USE_LENGTH_UNITS."""
    import numpy as np

    moves, prev, plane, unit = [], np.zeros(3), "XY", 1e-3
    for line in expected.splitlines():
        if "USE_LENGTH_UNITS(" in line:
            unit = 25.4e-3 if "INCHES" in line else 1e-3
        elif "SELECT_PLANE(CANON_PLANE_" in line:
            plane = line.split("CANON_PLANE_")[1][:2]
        m = re.search(r"(STRAIGHT_FEED|STRAIGHT_TRAVERSE|ARC_FEED)\(([^)]*)\)", line)
        if not m:
            continue
        v = [float(x) * unit for x in m.group(2).split(",")]
        if m.group(1) == "ARC_FEED":  # first end, second end, first centre, second, turn, axis
            end = [v[0], v[1], v[5]] if plane == "XY" else [v[1], v[5], v[0]]
            moves.append(("A", np.array(end), np.array(v[2:4]), int(np.sign(v[4])), plane,
                          unit))
        else:
            end = np.array(v[:3])
            if np.max(np.abs(end - prev)) < 1e-12:
                continue
            moves.append(("L", end, unit))
        prev = moves[-1][1]
    return moves


def compare_with_linuxcnc(blocks, expected: str) -> str:
    """Whether the blocks are the moves of LinuxCNC's output, each end point and arc centre
    within 5e-5 of its units (its 4 decimals): "same N moves", or where they first differ."""
    import numpy as np

    from pkm_pin.reference.paths import Line

    theirs = canon_moves(expected)
    if len(blocks) != len(theirs):
        return f"differs: {len(blocks)} moves, LinuxCNC {len(theirs)}"
    for k, (blk, exp) in enumerate(zip(blocks, theirs, strict=True)):
        seg, tol = blk.segment, 5.01e-5 * exp[-1]
        if isinstance(seg, Line) != (exp[0] == "L"):
            return f"differs at move {k + 1}: a {type(seg).__name__}, LinuxCNC an {exp[0]}"
        if np.max(np.abs(seg.end() - exp[1])) > tol:
            return f"differs at move {k + 1}: end {(seg.end() * 1e3).round(4).tolist()} mm"
        if exp[0] == "A":
            c = seg.center[[0, 1]] if exp[4] == "XY" else seg.center[[2, 0]]
            if np.max(np.abs(c - exp[2])) > tol or np.sign(seg.angle) != exp[3]:
                return f"differs at move {k + 1}: the arc's centre or direction"
    return f"same {len(theirs)} moves"


def compare_messages(events: list[dict], expected: str) -> str:
    """A program's DEBUG and PRINT output against LinuxCNC's ``rs274 -g`` output (an
    ``expected`` file): its ``MESSAGE("...")`` lines and the PRINT lines it writes to stdout
    among them, through the test's ``awk '{$1=""; print}'`` (the first word dropped, blanks
    squeezed): "same N messages", or the first that differs."""
    theirs = []
    for line in expected.splitlines():
        m = re.fullmatch(r'\s*N\.+\s+MESSAGE\("(.*)"\)\s*', line)
        if m:
            theirs.append(" ".join(m.group(1).split()))
        elif line.strip() and not line.strip().startswith("N....."):
            theirs.append(" ".join(line.split()))
    ours = [" ".join(e["message"].split()) if e["kind"] == "debug"
            else " ".join(e["message"].split()[1:]) for e in events
            if e["kind"] in ("debug", "print")]
    for k, (a, b) in enumerate(zip(ours, theirs, strict=False)):  # the lengths: below
        if a != b:
            return f"differs at message {k + 1}: {a!r}, LinuxCNC {b!r}"
    if len(ours) != len(theirs):
        return f"differs: {len(ours)} messages, LinuxCNC {len(theirs)}"
    return f"same {len(ours)} messages"


def programs() -> list[str]:
    """The vendored programs (paths relative to the corpus), sorted."""
    return sorted(p.relative_to(CORPUS).as_posix() for p in CORPUS.rglob("*.ngc"))


def _tool_table(rel: str):
    from pkm_pin.reference.gcode import INCH, read_tool_table

    test_tbl = CORPUS / Path(rel).parent / "test.tbl"
    if rel.startswith("tests/interp/") and test_tbl.exists():
        return read_tool_table(test_tbl, INCH)
    if rel.startswith("nc_files/"):
        return read_tool_table(CORPUS / "configs/sim/axis/sim.tbl", INCH)
    return None


def run(rel: str) -> dict:
    """One program's record: its plan's figures; or, for a program that runs and moves nothing
    (it only prints or computes), ``motion: false`` and its events; or its refusal and why."""
    import numpy as np

    from pkm_pin.exceptions import NoMotionError, PkmError
    from pkm_pin.reference.gcode import MachineLimits, plan_text

    data = (CORPUS / rel).read_bytes()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    record: dict = {}
    if rel.startswith("tests/interp/bad/"):  # LinuxCNC's refusal, its first line
        record["linuxcnc_refuses"] = text.splitlines()[0].lstrip(";(").rstrip(")").strip()
    settings = {"start": np.zeros(3), "machine": "fresh", "tool_table": _tool_table(rel)}
    expected = CORPUS / Path(rel).parent / "expected"
    theirs = expected.read_text() if rel.startswith("tests/interp/") and expected.exists() \
        else None
    try:
        plan = plan_text(text, MachineLimits(speed=1.0, accel=20.0, jerk=2000.0), file=rel,
                         **settings)
    except NoMotionError as exc:  # it runs and moves nothing: what it printed, no plan
        record.update(plans=False, motion=False, events=len(exc.events),
                      warnings=len(exc.warnings))
        if theirs is not None:
            record["linuxcnc_output"] = compare_messages(exc.events, theirs)
        return record
    except PkmError as exc:
        message = str(exc).splitlines()[0]
        record.update(plans=False, error=message, category=category(message))
        return record
    stats = plan.program_stats()
    record.update(plans=True, blocks=int(stats["blocks"]),
                  length_mm=round(float(stats["path_length_m"]) * 1e3, 6),
                  duration_s=round(float(stats["duration_s"]), 6), events=len(plan.events),
                  warnings=len(plan.warnings))
    if theirs is not None:  # LinuxCNC's own output
        from pkm_pin.reference.gcode import parse_program

        record["linuxcnc_output"] = compare_with_linuxcnc(parse_program(text, rel, **settings),
                                                          theirs)
    return record


def collect() -> dict:
    records = {rel: run(rel) for rel in programs()}
    refused: dict[str, int] = {}
    for r in records.values():
        if "category" in r:
            refused[r["category"]] = refused.get(r["category"], 0) + 1
    return {"source": f"LinuxCNC {SOURCE_COMMIT} (GPL-2.0-or-later; see NOTICE.md)",
            "counts": {"programs": len(records),
                       "plan": sum(r["plans"] for r in records.values()),
                       "run_without_motion": sum(r.get("motion") is False
                                                 for r in records.values()),
                       "refused": sum("category" in r for r in records.values()),
                       "refused_by_category": dict(sorted(refused.items()))},
            "programs": records}


def differences(old: dict, new: dict) -> list[str]:
    """What changed between two expectation files, one line each."""
    out = []
    a, b = old.get("programs", {}), new["programs"]
    for rel in sorted(set(a) | set(b)):
        if a.get(rel) != b.get(rel):
            out.append(f"{rel}: {a.get(rel)} -> {b.get(rel)}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite EXPECTED.json")
    args = ap.parse_args(argv)
    new = collect()
    text = json.dumps(new, indent=1, sort_keys=True, ensure_ascii=False) + "\n"
    if args.update:
        from pkm_pin.io import atomic_write_text

        atomic_write_text(EXPECTED, text)
        print(f"wrote {EXPECTED.relative_to(ROOT)}: {json.dumps(new['counts'])}")
        return 0
    old = json.loads(EXPECTED.read_text()) if EXPECTED.exists() else {}
    diff = differences(old, new)
    for line in diff:
        print(line)
    print(json.dumps(new["counts"], indent=1))
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())
