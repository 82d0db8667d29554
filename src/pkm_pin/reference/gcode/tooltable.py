"""LinuxCNC's tool table (``tool.tbl``): one tool a line, ``T1 P1 D0.125 Z+1.0 ;comment``.

The format is LinuxCNC's (``docs/src/config`` and ``tooldata_read_entry`` in
``src/emc/tooldata/tooldata_common.cc``): words separated by blanks, a letter and a number each,
in any order; ``;`` starts the remark (a line that begins with it is a comment); blank lines are
skipped. T is the tool number (an integer >= 0) and P the pocket (an integer >= 0: LinuxCNC's
default non-random tool changer stores the tools in reading order, so a pocket past 1000 is
read, as ``T99999 P99999`` of its ``sim.tbl``), both required; D is the diameter; X..W the
offsets along the axes; I, J the front and back angles
and Q the orientation (0-9) of a lathe tool. Lengths are in the table's units (LinuxCNC's
machine units; mm by default here) and kept in SI.

Stricter than LinuxCNC, which skips a line it cannot read with a message on the console: a bad
line is a located error (``file:line:column``), a repeated tool or pocket too (the format asks
both to be unique). Offsets along X, Y and the axes this robot has not (A, B, C, U, V, W) must
be 0: G43 here applies the Z length only. The table is data: at most ``MAX_BYTES`` bytes and
``MAX_TOOLS`` tools (LinuxCNC's ``CANON_POCKETS_MAX``), and it names no other file.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from ...exceptions import GCodeError, PkmError
from .lexer import INT_MAX

#: Size budget of a tool table: bytes, and tools (LinuxCNC's CANON_POCKETS_MAX = 1001).
MAX_BYTES = 1 << 20
MAX_TOOLS = 1001
_TOKEN = re.compile(r"[^ \t]+")
#: Numbers in ASCII digits only (``\\d`` and ``float`` take every Unicode digit).
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")
_LETTERS = "TPDXYZABCUVWIJQ"


@dataclass(frozen=True)
class Tool:
    """One tool of the table (SI: lengths [m], angles [deg] as written)."""

    number: int
    pocket: int
    diameter: float = 0.0  # [m]; negative: a nominal path's correction (LinuxCNC's)
    z: float = 0.0  # tool length along Z [m] (G43)
    front_angle: float = 0.0  # I [deg], lathe
    back_angle: float = 0.0  # J [deg], lathe
    orientation: int = 0  # Q, lathe (0 and 9: a mill's)
    line: int = 0  # where it is written
    remark: str = ""


@dataclass(frozen=True)
class ToolTable:
    """A tool table: tools by number, and the file it came from (for messages)."""

    tools: dict[int, Tool]
    file: str = "<tool table>"

    def lengths(self) -> dict[int, float]:
        """{tool number: Z length [m]}, what G43 H reads."""
        return {t: tool.z for t, tool in self.tools.items()}


def parse_tool_table(text: str, file: str = "<tool table>", units: float = 1e-3) -> ToolTable:
    """The tools of a LinuxCNC tool table given as text; ``units``: metres per unit of its
    lengths (1e-3: mm, 25.4e-3: inch).

    Raises:
        GCodeError: a bad line, as ``file:line:column: message: 'text'``.
        PkmError: over the size budget.
    """
    if not (isinstance(units, float | int) and math.isfinite(units) and units > 0):
        raise PkmError(f"tool table {file}: units {units!r} must be metres per unit > 0 "
                       "(1e-3: mm, 25.4e-3: inch)")
    if len(text) > MAX_BYTES:
        raise PkmError(f"tool table {file}: {len(text)} characters, over the budget of "
                       f"{MAX_BYTES} (LinuxCNC's table has at most {MAX_TOOLS} tools)")
    tools: dict[int, Tool] = {}
    pockets: dict[int, int] = {}
    for lineno, raw in enumerate(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"),
                                 start=1):
        body, _, remark = raw.partition(";")
        words: dict[str, tuple[float, int]] = {}
        for m in _TOKEN.finditer(body):
            tok, col = m.group(), m.start() + 1
            letter = tok[0].upper()
            if letter not in _LETTERS:
                raise GCodeError(file, lineno, col, tok, f"unknown tool-table word '{tok[0]}' "
                                 "(T, P, D, X, Y, Z, A, B, C, U, V, W, I, J, Q; ';' starts the "
                                 "remark)")
            if letter in words:
                raise GCodeError(file, lineno, col, tok, f"multiple {letter} words on one line "
                                 f"(the first at column {words[letter][1]})")
            num = tok[1:]
            integer = letter in "TPQ"
            if not (_INTEGER if integer else _NUMBER).fullmatch(num):
                raise GCodeError(file, lineno, col, tok, f"{letter} needs "
                                 + ("an integer" if integer else "a number") + " right after it")
            value = float(num) if not integer else int(num)
            if not math.isfinite(value):
                raise GCodeError(file, lineno, col, tok, "number out of range")
            words[letter] = (value, col)
        if not words:
            continue
        first_col = min(c for _, c in words.values())
        if "T" not in words:
            raise GCodeError(file, lineno, first_col, body.strip(), "a tool line needs T (the "
                             "tool number)")
        if "P" not in words:
            raise GCodeError(file, lineno, first_col, body.strip(), "a tool line needs P (the "
                             "pocket number)")
        (t, tcol), (p, pcol) = words["T"], words["P"]
        if not 0 <= t <= INT_MAX:
            raise GCodeError(file, lineno, tcol, f"T{t}", f"tool number must be 0 to {INT_MAX}")
        if not 0 <= p <= INT_MAX:
            raise GCodeError(file, lineno, pcol, f"P{p}", f"pocket number must be 0 to "
                             f"{INT_MAX}")
        if t in tools:
            raise GCodeError(file, lineno, tcol, f"T{t}", f"tool T{t} is already in the table "
                             f"(line {tools[t].line}): tool numbers must be unique")
        if p in pockets:
            raise GCodeError(file, lineno, pcol, f"P{p}", f"pocket P{p} is already used "
                             f"(line {pockets[p]}): pocket numbers must be unique")
        for letter in "XYABCUVW":
            if letter in words and words[letter][0] != 0:
                col = words[letter][1]
                raise GCodeError(file, lineno, col, body[col - 1:].split()[0], f"unsupported: "
                                 f"a tool offset along {letter} (G43 applies the Z length only "
                                 "here; give 0)")
        q = words.get("Q", (0, 0))
        if not 0 <= q[0] <= 9:
            raise GCodeError(file, lineno, q[1], f"Q{q[0]}", "tool orientation Q must be 0 to 9")
        if len(tools) == MAX_TOOLS:
            raise GCodeError(file, lineno, tcol, f"T{t}", f"more than {MAX_TOOLS} tools (the "
                             "budget: LinuxCNC's CANON_POCKETS_MAX)")
        tools[t] = Tool(t, p, words.get("D", (0.0, 0))[0] * units,
                        words.get("Z", (0.0, 0))[0] * units, float(words.get("I", (0.0, 0))[0]),
                        float(words.get("J", (0.0, 0))[0]), int(q[0]), lineno, remark.strip())
        pockets[p] = lineno
    return ToolTable(tools, file)


def read_tool_table(path: str | Path, units: float = 1e-3) -> ToolTable:
    """:func:`parse_tool_table` on a file (UTF-8, else latin-1: remarks may hold any byte).

    Raises:
        PkmError: the file cannot be read or is over the size budget.
        GCodeError: a bad line.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise PkmError(f"tool table {path}: {size} bytes, over the budget of {MAX_BYTES}")
        data = path.read_bytes()
    except OSError as exc:
        raise PkmError(f"tool table {path}: cannot be read ({exc.strerror})") from exc
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_tool_table(text, str(path), units)
