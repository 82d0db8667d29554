"""The NGC language's grammar: one line of LinuxCNC G-code with parameters, expressions and
O-words, read by a Lark LALR parser into a small tuple tree (:mod:`.expressions` evaluates it,
:mod:`~pkm_pin.reference.gcode.control` runs the O-words).

As LinuxCNC's reader (``interp_read.cc``, ``close_and_downcase``): blanks outside comments are
removed and letters downcased before the line is read (``G1 X [ # 1 + 2 ]`` is ``g1x[#1+2]``,
``#<My Name>`` is ``#<myname>``), so the grammar reads the squeezed text and every column is
mapped back to the line as written. The binary operators have LinuxCNC's six precedence levels
(``interp_internal.cc``: ``precedence``), left to right within a level (``2**3**2`` is 64): ``**``
> ``* / MOD`` > ``+ -`` > ``EQ NE GT GE LT LE`` > ``AND OR XOR``. A sign belongs to the value it
precedes (``read_real_value``: ``[-2**2]`` is 4). There is no ``^`` operator (LinuxCNC's
``read_operation`` has none: ``^`` is refused naming ``**``). A parameter is ``#`` followed by a
value (``#1+2`` is ``[#1]+2``, ``##2`` the parameter whose number is in #2) or by a name
``#<name>``. Functions: ``ABS ACOS ASIN COS EXP FIX FUP LN ROUND SIN SQRT TAN`` of ``[expr]``,
``ATAN[y]/[x]``, ``EXISTS[#<name>]`` and ``EXISTS[#n]`` (``n`` a value: ``EXISTS[##1]``; as
LinuxCNC's ``read_parameter``, 1 if ``n`` is a parameter number, 1 to 5601, else 0).

Trees: ``("n", value)`` a number, ``("#", index_tree, col)`` a numbered parameter, ``("<", name,
col)`` a named one, ``("-", tree)`` a negation, ``("b", op, left, right, col)`` a binary
operation, ``("f", name, tree, col)`` a function, ``("atan", y, x, col)``, ``("?", name)``
EXISTS of a named parameter, ``("?#", index_tree, col)`` of a numbered one. Columns are
1-based in the line as written.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from ...exceptions import GCodeError
from .lexer import _BLANKS

#: Deepest nesting of brackets, signs and '#' in one value (a data file's budget: LinuxCNC's
#: 256-character lines allow about 128; a real program uses a handful).
MAX_NESTING = 64

_GRAMMAR = r"""
block: item*
?item: word | setting | COMMENT -> comment | SEMI -> comment
word: LETTER value
setting: HASH pindex EQUALS value
pindex: value | NAME

oline: LNUM? "o" oname OKW oarg* ocomment*
oname: NAME | value
oarg: LSQB expr "]"
ocomment: COMMENT | SEMI

?expr: expr LOGIC cmp | cmp
?cmp: cmp CMP sum | sum
?sum: sum ADD prod | prod
?prod: prod MUL pow | pow
?pow: pow POW value | value

?value: NUMBER -> num
      | LSQB expr "]" -> group
      | HASH pindex -> param
      | ADD value -> sign
      | FN LSQB expr "]" -> func
      | ATAN LSQB expr "]" MUL LSQB expr "]" -> atan
      | EXISTS LSQB HASH pindex "]" -> exists

LETTER: /[a-z]/
NUMBER: /[0-9]+\.?[0-9]*|\.[0-9]+/
NAME: /<[^>]*>/
HASH: "#"
EQUALS: "="
LSQB: "["
LNUM: /n[0-9]*\.?[0-9]*/
OKW: /endsub|endwhile|endrepeat|endif|elseif|else|sub|call|do|while|repeat|if|break|continue|return/
LOGIC: "and" | "xor" | "or"
CMP: "eq" | "ne" | "gt" | "ge" | "lt" | "le"
ADD: "+" | "-"
MUL: "*" | "/" | "mod"
POW.3: "**"
FN: "abs" | "acos" | "asin" | "cos" | "exp" | "fix" | "fup" | "ln" | "round" | "sin" | "sqrt" | "tan"
ATAN.2: "atan"
EXISTS.2: "exists"
COMMENT: /\([^)]*\)/
SEMI: /;.*/
"""

_parser = None
_KEYWORDS = frozenset("endsub endwhile endrepeat endif elseif else sub call do while repeat if "
                      "break continue return".split())


def _lark():
    """The parser, built once on the first NGC line (plain programs never build it)."""
    global _parser
    if _parser is None:
        from lark import Lark

        _parser = Lark(_GRAMMAR, parser="lalr", start=["block", "oline"],
                       maybe_placeholders=False)
    return _parser


@dataclass
class NgcLine:
    """One line read: a block (words, parameter settings, the last comment) or an O-word."""

    kind: str  # "block" or "o"
    words: list = field(default_factory=list)  # (LETTER, tree, column, text)
    settings: list = field(default_factory=list)  # (("#", tree) | ("<", name), tree, col, text)
    comment: tuple | None = None  # (text inside the parentheses, column) of the last comment
    oname: object = None  # str "<name>" or a tree (numbered O-word)
    okind: str = ""
    args: list = field(default_factory=list)  # trees of the [..] after the keyword
    column: int = 1
    text: str = ""


def squeeze(raw: str, file: str, lineno: int) -> tuple[str, list[int], list[tuple]]:
    """The line as LinuxCNC reads it: blanks outside comments removed, letters downcased
    (comments kept as written); the 1-based column in ``raw`` of each character; and the
    comments (text, column)."""
    out: list[str] = []
    cols: list[int] = []
    comments: list[tuple] = []
    i, n = 0, len(raw)
    while i < n:
        ch = raw[i]
        if ch in _BLANKS:
            i += 1
        elif ch == ";":
            comments.append((raw[i + 1:], i + 1))
            out.append(raw[i:])
            cols.extend(range(i + 1, n + 1))
            break
        elif ch == "(":
            j = raw.find(")", i)
            if j < 0:
                raise GCodeError(file, lineno, i + 1, raw[i:].rstrip(), "unclosed comment")
            if "(" in raw[i + 1:j]:
                raise GCodeError(file, lineno, i + 1, raw[i:j + 1], "nested comment")
            comments.append((raw[i + 1:j], i + 1))
            out.append(raw[i:j + 1])
            cols.extend(range(i + 1, j + 2))
            i = j + 1
        else:
            out.append(ch.lower() if "A" <= ch <= "Z" else ch)
            cols.append(i + 1)
            i += 1
    cols.append(n + 1)
    return "".join(out), cols, comments


_FANUC = re.compile(r"o[0-9]+")


def _plain(text: str) -> str:
    """The squeezed text without its comments."""
    return re.sub(r"\([^)]*\)|;.*", "", text)


def _excerpt(raw: str, col: int) -> str:
    text = raw[col - 1:].strip() or raw.strip()
    return text if len(text) <= 40 else text[:37] + "..."


class _Reader:
    """Lark's tree of one line into tuple trees, columns mapped back to the raw line."""

    def __init__(self, raw, cols, file, lineno):
        self.raw, self.cols, self.file, self.lineno = raw, cols, file, lineno

    def col(self, squeezed_col: int) -> int:
        k = squeezed_col - 1
        return self.cols[k] if 0 <= k < len(self.cols) else len(self.raw) + 1

    def first_col(self, node) -> int:
        """Column of the first token of a tree."""
        while hasattr(node, "data"):
            node = node.children[0]
        return self.col(node.column)

    def span(self, start: int, end: int) -> tuple[int, str]:
        """Column and original text of the squeezed characters start..end (1-based,
        inclusive), blanks at the end left out."""
        c0, c1 = self.col(start), self.col(end)
        return c0, self.raw[c0 - 1:c1].rstrip()

    def error(self, col: int, message: str, text: str | None = None) -> GCodeError:
        return GCodeError(self.file, self.lineno, col, text if text is not None else
                          _excerpt(self.raw, col), message)

    def value(self, t, depth: int = 0):
        if depth > MAX_NESTING:
            col = self.first_col(t)
            raise self.error(col, f"value nested deeper than {MAX_NESTING} levels (brackets, "
                             "signs and '#')")
        if not hasattr(t, "data"):  # a bare token cannot be a value
            raise self.error(self.col(t.column), "bad value")
        kind = t.data
        ch = t.children
        if kind == "num":
            try:
                return ("n", float(ch[0].value))
            except ValueError:  # pragma: no cover - the NUMBER pattern is a float's
                raise self.error(self.col(ch[0].column), "bad number") from None
        if kind == "group":
            return self.value(ch[1], depth + 1)
        if kind == "sign":
            inner = self.value(ch[1], depth + 1)
            return ("-", inner) if ch[0].value == "-" else inner
        if kind == "param":
            col = self.col(ch[0].column)
            return self.pref(ch[1], col, depth + 1)
        if kind == "func":
            return ("f", ch[0].value, self.value(ch[2], depth + 1), self.col(ch[0].column))
        if kind == "atan":
            if ch[3].value != "/":
                raise self.error(self.col(ch[3].column), "ATAN needs '/' between its two "
                                 "arguments: ATAN[y]/[x]")
            return ("atan", self.value(ch[2], depth + 1), self.value(ch[5], depth + 1),
                    self.col(ch[0].column))
        if kind == "exists":  # LinuxCNC's read_bracketed_parameter(check_exists=true)
            sub = ch[3].children[0]
            if not hasattr(sub, "data"):  # NAME token
                return ("?", _name(sub.value))
            return ("?#", self.value(sub, depth + 1), self.col(ch[2].column))
        if kind in ("expr", "cmp", "sum", "prod", "pow"):
            left, op, right = ch
            return ("b", op.value, self.value(left, depth + 1), self.value(right, depth + 1),
                    self.col(op.column))
        raise self.error(self.first_col(t), "bad value")  # pragma: no cover

    def pref(self, t, col: int, depth: int):
        """What follows '#': a name or a value (the parameter number)."""
        sub = t.children[0]
        if not hasattr(sub, "data"):  # NAME token
            return ("<", _name(sub.value), col)
        return ("#", self.value(sub, depth), col)


def _name(token_text: str) -> str:
    """A parameter or O-word name without its brackets (already downcased, blanks removed)."""
    return token_text[1:-1]


def parse_line(raw: str, file: str, lineno: int) -> NgcLine:
    """One line of NGC into an :class:`NgcLine`; a located :class:`GCodeError` if it is not
    NGC."""
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    text, cols, comments = squeeze(raw, file, lineno)
    rd = _Reader(raw, cols, file, lineno)
    body = text
    k = 0
    if body.startswith("n"):
        k = 1
        while k < len(body) and (body[k].isdigit() or body[k] == "."):
            k += 1
    is_o = body[k:k + 1] == "o"
    if is_o and _FANUC.fullmatch(_plain(body[k:])):
        raise rd.error(rd.col(k + 1), "unsupported: Fanuc-style numbered programs (a bare "
                       "O-number with M98/M99; use 'o100 sub' ... 'o100 endsub')",
                       raw.strip())
    try:
        tree = _lark().parse(text, start="oline" if is_o else "block")
    except UnexpectedCharacters as exc:
        col = rd.col(exc.column)
        ch = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else ""
        raise rd.error(col, (_after_keyword(text, k, exc.pos_in_stream) if is_o else None)
                       or _unexpected(ch, text, exc.pos_in_stream)) from None
    except UnexpectedEOF:
        raise rd.error(len(raw.rstrip()) or 1, "the line ends inside an expression (a '[' "
                       "without its ']')", raw.strip()) from None
    except UnexpectedToken as exc:
        tok = exc.token
        if "EQUALS" in exc.expected:  # '#' at the start of an item: a setting
            k = text.rfind("#", 0, tok.start_pos if tok.type != "$END" else len(text))
            col = rd.col(k + 1)
            raise rd.error(col, "a parameter setting needs '=' and a value (#1 = 2): a '#' "
                           "value alone is not a word") from None
        if tok.type == "$END":
            raise rd.error(len(raw.rstrip()) or 1, "the line ends inside an expression or "
                           "an O-word (a '[' without its ']', or a value missing)",
                           raw.strip()) from None
        col = rd.col(tok.column)
        raise rd.error(col, (_after_keyword(text, k, tok.start_pos) if is_o else None)
                       or _unexpected(tok.value[:1], text, tok.start_pos)) from None
    line = NgcLine("o" if is_o else "block")
    if comments:
        line.comment = comments[-1]
    if is_o:
        _oline(rd, tree, line, k)
        return line
    items = tree.children
    starts = [_first_token(item).column for item in items] + [len(text) + 1]
    for k, item in enumerate(items):
        if not hasattr(item, "data") or item.data == "comment":
            continue
        if item.data == "word":
            letter_tok, val = item.children
            col, wtext = rd.span(starts[k], starts[k + 1] - 1)
            if letter_tok.value == "o":
                raise rd.error(col, "an O-word must begin its line (after an optional N "
                               "number)")
            line.words.append((letter_tok.value.upper(), rd.value(val), col, wtext))
        elif item.data == "setting":
            _hash, pindex, _eq, val = item.children
            col, stext = rd.span(starts[k], starts[k + 1] - 1)
            target = rd.pref(pindex, col, 1)
            line.settings.append((target, rd.value(val), col, stext))
    return line


def _first_token(node):
    while hasattr(node, "data"):
        node = node.children[0]
    return node


def _oline(rd: _Reader, tree, line: NgcLine, k: int) -> None:
    ch = [c for c in tree.children if not (hasattr(c, "type") and c.type == "LNUM")]
    oname, okw = ch[0], ch[1]
    line.column = rd.col(k + 1)
    line.text = rd.raw.strip()
    sub = oname.children[0]
    line.oname = _name(sub.value) if not hasattr(sub, "data") else rd.value(sub, 1)
    line.okind = okw.value
    for c in ch[2:]:
        if hasattr(c, "data") and c.data == "oarg":
            line.args.append(rd.value(c.children[1], 1))


_OKW = re.compile(r"o(?:<[^>]*>|[0-9#\[\]+\-*/.]*)(endsub|endwhile|endrepeat|endif|elseif|else|"
                  r"sub|call|do|while|repeat|if|break|continue|return)")


def _after_keyword(text: str, k: int, pos: int) -> str | None:
    """The message for what follows an O-word's keyword, outside its brackets, and is neither
    an ``[argument]`` nor a comment (``o<x> callsub``: LinuxCNC's ``read_o`` takes ``call``,
    and ``read_items`` then refuses the rest); None if the error is not there."""
    m = _OKW.match(text, k)
    if m is None or pos < m.end():
        return None
    between = _plain(text[m.end():pos])
    if between.count("[") != between.count("]"):  # inside an argument: the expression's error
        return None
    what = re.compile(r"[a-z]+[0-9.]*|.").match(text, pos).group()  # a word, or one character
    return (f"unexpected '{what}' after the O-word's '{m.group(1)}': only [arguments] and "
            "comments may follow it (LinuxCNC refuses it too: 'Unexpected character after "
            "O-word')")


def _unexpected(ch: str, text: str, pos: int) -> str:
    if ch == "^":
        return "unknown operation '^' (LinuxCNC has no '^' operator: a power is '**'; a '^' " \
               "word is a polar coordinate, refused)"
    if ch == "<":
        return "named parameter not terminated (a '<' without its '>')"
    if ch == "=":
        return "'=' only follows a parameter at the start of a setting (#1 = ...)"
    if ch == "]":
        return "unexpected ']' (a value is missing, or a ']' without its '[')"
    if ch.isalpha():
        j = pos
        while j < len(text) and text[j].isalpha():
            j += 1
        if text[pos:j] in _KEYWORDS:
            return f"'{text[pos:j]}' of an O-word: an O-word must begin its line (after an " \
                   "optional N number)"
        return f"unknown word or operation '{text[pos:j]}'"
    if ch == "":
        return "the line ends inside an expression"
    return f"unexpected '{ch}'"
