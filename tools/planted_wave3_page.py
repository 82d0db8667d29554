#!/usr/bin/env python3
"""Regenerate the tables of docs/planted_wave3.md (between its <!-- name --> markers) from each
area's before/after JSON and CATCHERS (tools/planted_wave3_<area>.py).

    python tools/planted_wave3_page.py [--check]

``--check``: write nothing, exit 1 if the page is not what the JSONs give (the suite runs it).
"""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGE = ROOT / "docs" / "planted_wave3.md"


def _tool():
    spec = importlib.util.spec_from_file_location("planted_bugs", ROOT / "tools" / "planted_bugs.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def _put(page: str, tag: str, lines: list[str]) -> str:
    a = page.index(f"<!-- {tag} -->\n") + len(f"<!-- {tag} -->\n")
    b = page.index(f"<!-- end {tag} -->")
    return page[:a] + "\n".join(lines) + "\n" + page[b:]


def render(page: str) -> str:
    """The page with its four generated tables replaced by what the JSONs give."""
    tool = _tool()
    catchers, _ = tool.wave3_catchers()
    areas = [a for a in tool.WAVE3_AREAS if (ROOT / "docs" / f"planted_wave3_{a}.json").is_file()]
    summary = ["| area | planted | caught before | caught after | CPU of the before run |",
               "|---|---|---|---|---|"]
    features = ["| area | feature | planted | caught before |", "|---|---|---|---|"]
    missed: list[str] = []
    per_bug: list[str] = []
    total = [0, 0, 0]
    for area in areas:
        before = _json(f"planted_wave3_{area}.json")
        after = _json(f"planted_wave3_{area}_after.json")
        n = len(before)
        caught = sum(r["result"] == "caught" for r in before)
        caught_after = None if after is None else sum(r["result"] == "caught" for r in after)
        total[0] += n
        total[1] += caught
        total[2] += caught_after or 0
        cpu = sum(r["seconds"] for r in before)
        summary.append(f"| {area} | {n} | **{caught} ({100 * caught / n:.0f} %)** | "
                       f"{'not measured' if caught_after is None else caught_after} | "
                       f"{cpu:.0f} s |")
        tally: dict[str, list[int]] = {}
        for r in before:
            t = tally.setdefault(r["feature"], [0, 0])
            t[0] += 1
            t[1] += r["result"] == "caught"
        for feature, (k, c) in tally.items():
            features.append(f"| {area} | {feature} | {k} | {f'**{c}**' if c <= k / 2 else c} |")
        missed += ["", f"**{area}**", "", "| feature | missed bug | now caught by |",
                   "|---|---|---|"]
        for r in before:
            if r["result"] != "caught":
                _, test_file, name = catchers[r["bug"]]
                bug = r["bug"].replace("|", "\\|")
                missed.append(f"| {r['feature']} | {bug} | "
                              f"`{test_file.split('/')[-1]}::{name}` |")
        per_bug += [f"### {area}", "", tool.markdown(before).rstrip(), ""]
    summary.append(f"| **all** | **{total[0]}** | **{total[1]} ({100 * total[1] / total[0]:.0f} "
                   f"%)** | **{total[2]}** | |")
    for tag, lines in (("summary", summary), ("features", features), ("missed", missed),
                       ("per bug", per_bug)):
        page = _put(page, tag, lines)
    return page


def _json(name: str) -> list[dict] | None:
    path = ROOT / "docs" / name
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    page = PAGE.read_text(encoding="utf-8")
    new = render(page)
    if "--check" in argv:
        if new != page:
            print(f"{PAGE}: its tables are not what the JSONs give: run tools/planted_wave3_page.py")
            return 1
        return 0
    PAGE.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
