"""The G-code lexer: a line's words with their columns, comments removed.

The lexer is ours (30 lines) rather than a package's: the one maintained lexer on the index
(``gcodeparser``) does not report columns, and the errors must name them.

Lines end at \\n, \\r\\n or \\r only (form feeds and the other Unicode line breaks of
``str.splitlines`` are blanks, so line numbers stay right); a number that is not finite is a
located error; in a file read as latin-1 (not UTF-8) a byte >= 0x80 outside a comment names its
line and column.
"""

from __future__ import annotations

import math
import re
import unicodedata
from typing import NamedTuple

from ...exceptions import GCodeError

#: Numbers: one way only to match digits (no backtracking blow-up on long digit strings); ASCII
#: digits only (``\\d`` and ``float`` take every Unicode digit: 'X١٢' would be 12).
_WORD = re.compile(r"([A-Za-z])\s*([+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+))")
#: A line made only of words separated by blanks (the common case: no regex loop per character).
_PLAIN_LINE = re.compile(r"(?:[ \t]*[A-Za-z][ \t]*[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+))*[ \t\r]*")
#: G-code line ends: \n, \r\n, \r (not the other Unicode line breaks of ``str.splitlines``).
_LINE_END = re.compile(r"\r\n|\r|\n")
#: Blanks: the other characters that ``str.splitlines`` takes for line breaks are blanks here.
_BLANKS = frozenset(" \t\r\n\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029\ufeff")  # + BOM


#: The NGC language is not plain words: :func:`lex_line` names it (the interpreter reads those
#: lines with the grammar of :mod:`.ngc_grammar`).
_MACRO = {"o": "O-words (NGC language)", "O": "O-words (NGC language)",
          "#": "# parameters (NGC language)", "[": "[...] expressions (NGC language)"}


class Word(NamedTuple):
    letter: str
    value: float
    column: int  # 1-based
    text: str


def _split_lines(text: str) -> list[str]:
    """Lines of a program: only \\n, \\r\\n and \\r end a line (line numbers stay right)."""
    return _LINE_END.split(text)


def _iter_lines(text: str):
    """:func:`_split_lines`, one line at a time (no list of a million strings)."""
    pos = 0
    for m in _LINE_END.finditer(text):
        yield text[pos:m.start()]
        pos = m.end()
    yield text[pos:]


def _word(m: re.Match, file: str, lineno: int) -> Word:
    value = float(m.group(2))
    if not math.isfinite(value):
        raise GCodeError(file, lineno, m.start() + 1, m.group(0),
                         "number out of range (not a finite number)")
    return Word(m.group(1).upper(), value, m.start() + 1, m.group(0))


_NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)")
#: Largest integer word (T, H): LinuxCNC reads them into a C int (``read_integer_value``).
INT_MAX = 2**31 - 1


def word_integer(w: Word) -> int | None:
    """The integer a word writes (``T007``, ``H2.000``), read from its text, not through a
    float (``T99999999999999999999999`` stays that number); None if it is not an integer.
    More than 18 digits read as 10**18 (out of every range here) without converting them."""
    num = w.text[1:].strip()
    if not _NUMBER.fullmatch(num):  # an NGC value (T#1, H[2*3]): LinuxCNC's read_integer_value
        n = math.floor(w.value)
        if w.value - n > 0.9999:
            n += 1
        elif w.value - n > 0.0001:
            return None
        return int(n) if abs(n) <= 10**18 else int(math.copysign(10**18, n))
    sign = -1 if num.startswith("-") else 1
    whole, _, frac = num.lstrip("+-").partition(".")
    if frac.strip("0"):
        return None
    whole = whole.lstrip("0") or "0"
    return sign * (10**18 if len(whole) > 18 else int(whole))


def lex_line(raw: str, file: str, lineno: int) -> list[Word]:
    """Words of one line, comments removed; errors name the column."""
    if _PLAIN_LINE.fullmatch(raw):
        return [_word(m, file, lineno) for m in _WORD.finditer(raw)]
    words: list[Word] = []
    i, n = 0, len(raw)
    while i < n:
        ch = raw[i]
        if ch in _BLANKS:
            i += 1
        elif ch == ";":
            break
        elif ch == "(":
            j = raw.find(")", i)
            if j < 0:
                raise GCodeError(file, lineno, i + 1, raw[i:].rstrip(), "unclosed comment")
            if "(" in raw[i + 1:j]:
                raise GCodeError(file, lineno, i + 1, raw[i:j + 1], "nested comment")
            i = j + 1
        else:
            m = _WORD.match(raw, i)
            if ch in "oO":
                raise GCodeError(file, lineno, i + 1, raw.strip(), f"not plain words: {_MACRO[ch]}, "
                                 "read by the interpreter's NGC grammar")
            nxt = raw[i + 1:].lstrip(" \t")[:1]
            if not m and (ch in "#[" or (ch.isalpha() and nxt and nxt in "#[")):
                end = i + 1
                while end < n and raw[end] not in " \t;(":
                    end += 1
                raise GCodeError(file, lineno, i + 1, raw[i:end], "not plain words: "
                                 f"{_MACRO[ch if ch in '#[' else nxt]}, read by the "
                                 "interpreter's NGC grammar")
            if not m:
                end = i + 1
                while end < n and raw[end] not in " \t;(":
                    end += 1
                for j in range(i, end):
                    c = raw[j]
                    if c.isdigit() and not "0" <= c <= "9":
                        raise GCodeError(file, lineno, j + 1, raw[i:end], "only ASCII digits "
                                         f"0-9 in numbers: {c!r} is U+{ord(c):04X} "
                                         f"{unicodedata.name(c, '')}".rstrip())
                raise GCodeError(file, lineno, i + 1, raw[i:end], "not a G-code word")
            words.append(_word(m, file, lineno))
            i = m.end()
    return words


def _lex(raw, file, lineno, latin1: bool) -> list[Word]:
    """:func:`lex_line`; in a file read as latin-1, an error at a byte >= 0x80 names that byte."""
    try:
        return lex_line(raw, file, lineno)
    except GCodeError as exc:
        if latin1 and 0 < exc.column <= len(raw):
            for col in range(exc.column, exc.column + max(len(exc.text), 1)):
                if col <= len(raw) and ord(raw[col - 1]) >= 0x80:
                    bad = raw[col - 1].encode("latin-1").hex()
                    raise GCodeError(file, lineno, col, bad, "not UTF-8 text: byte outside a "
                                     "comment (only comments may hold other bytes)") from None
        raise
