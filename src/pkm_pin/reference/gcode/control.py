"""The NGC language run as LinuxCNC's interpreter runs it: the lines with parameters,
expressions, active comments or O-words, and the control flow of the O-words
(``interp_o_word.cc``: ``convert_control_functions``, ``execute_call``, ``execute_return``).

The program is read line by line; the control flow moves the reading position, as LinuxCNC
seeks in its file: a false ``if``, a subroutine's definition, a ``break`` skip the lines up to
the O-word of the same label (only O-words are read while skipping; the others are not
evaluated); ``endwhile``/``endrepeat``/``do ... while`` and ``call``/``endsub``/``return`` jump to
a line already read. Control-flow labels are local to the subroutine that holds them
(LinuxCNC's ``sub#label``), subroutine names are global. A call of a subroutine not yet defined
reads ahead to its definition (``control_back_to``); there is no search for subroutine files:
a program is data and never opens another file.

Order on a line (LinuxCNC's ``read`` then ``execute``): every value of the line is evaluated
with the parameters as they were before the line; then the parameter settings take effect, in
their order on the line (``#3=6 G1 X#3`` moves to the old #3 and sets #3 to 6); then the last
comment, if it is ``(DEBUG,...)`` or ``(PRINT,...)``, becomes an event with the parameters
substituted (as LinuxCNC's ``convert_param_comment``: ``%lf`` by default, ``%d``, ``%f``,
``%.Nf``; ``######`` for an undefined one); then the block executes.

Bounds (a data file's budget; both errors name them): at most :data:`MAX_CALL_LEVELS` call
levels, LinuxCNC's own ``INTERP_SUB_ROUTINE_LEVELS`` (the main program is level 0, so nine
nested calls; recursion deeper is refused as LinuxCNC refuses it), and at most
:data:`MAX_JUMPED_LINES` lines read again through the jumps of loops and calls (an endless
loop is refused within seconds).
"""

from __future__ import annotations

import math
import re

from ...exceptions import GCodeError
from .expressions import Evaluator
from .lexer import Word, _lex
from .ngc_grammar import NgcLine, parse_line, squeeze
from .parameters import SUB_PARAMS, Parameters

#: LinuxCNC's INTERP_SUB_ROUTINE_LEVELS: call levels, the main program's included.
MAX_CALL_LEVELS = 10
#: Lines read after a loop's or a call's jump, in all (the first pass through the file is not
#: counted): a real program's loops read far fewer; an endless loop stops here in seconds.
MAX_JUMPED_LINES = 1_000_000
#: Lines whose reading is kept (by their text) so that a loop reads each once.
_CACHE_SIZE = 50_000

#: A line that may hold NGC (a superset: '#', '[', an O-word, an active comment).
NGC_HINT = re.compile(r"[#\[oO]|(?i:debug|print)")
#: An O-word line (after an optional N number), for the lines skipped.
_O_LINE = re.compile(r"[ \t]*(?:[nN][ \t0-9.]*)?[oO]")
_ACTIVE = re.compile(r"\s*(debug|print),", re.IGNORECASE)
_ONE_ARG = ("if", "elseif", "while", "repeat")


class NgcRunner:
    """The NGC state of one program run; the interpreter's line loop calls :meth:`line` for
    the lines :data:`NGC_HINT` matches and :meth:`skip_line` for every line while
    :attr:`skipping`; after each call, :attr:`jump` is None or (position, line number) of
    the line to read next."""

    def __init__(self, st, cfg, prog, file: str):
        self.file, self.prog, self.latin1 = file, prog, cfg.latin1
        self.params = Parameters(st, cfg, prog, file)
        self._cache: dict[str, NgcLine] = {}
        self.skipping: str | None = None  # the label skipped to
        self._skip_from: tuple | None = None  # (line, column, text, what) for the EOF error
        self.defining: str | None = None  # the subroutine being defined (skipped)
        self.to_sub: str | None = None  # a call's subroutine read ahead to
        self.subs: dict[str, tuple[int, int]] = {}  # name -> (position, line) of its 'sub'
        self.labels: dict[str, tuple[str, int, int]] = {}  # key -> (kind, position, line)
        self.frames: list[tuple[str, int, int]] = []  # (sub, return position, return line)
        self.repeats: list[dict[str, int]] = [{}]  # per call level: repeat counts left
        self.executed_if: dict[str, bool] = {}
        self.doing_break = self.doing_continue = False
        self.jump: tuple[int, int] | None = None
        self.jumped_lines = 0
        self._segment: int | None = None  # first line of the current stretch after a jump

    # -- reading --------------------------------------------------------------------------------
    def _read(self, raw: str, lineno: int) -> NgcLine:
        line = self._cache.get(raw)
        if line is None:
            text, _cols, comments = squeeze(raw, self.file, lineno)
            if any(c in _strip_comments(text) for c in "#[o"):
                line = parse_line(raw, self.file, lineno)
            else:
                line = NgcLine("plain", comment=comments[-1] if comments else None)
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            self._cache[raw] = line
        return line

    def _error(self, line: NgcLine, lineno: int, message: str) -> GCodeError:
        return GCodeError(self.file, lineno, line.column, line.text, message)

    def _eval(self, raw: str, lineno: int) -> Evaluator:
        self.params.lineno, self.params.raw = lineno, raw
        return Evaluator(self.params, self.file, lineno, raw)

    # -- a line -------------------------------------------------------------------------------
    def line(self, raw: str, lineno: int, pos: int, next_pos: int) -> list[Word] | None:
        """A line that may hold NGC, not skipped: its words for the block's execution (None
        for an O-word line or a line of settings only)."""
        self.jump = None
        line = self._read(raw, lineno)
        if line.kind == "plain":  # no NGC outside its comments: the plain lexer's words
            words = _lex(raw, self.file, lineno, self.latin1)
            if line.comment is not None:
                self._comment(line.comment, raw, lineno)
            return words
        ev = self._eval(raw, lineno)
        if line.kind == "o":
            self._oword(line, ev, lineno, pos, next_pos)
            return None
        values = [(L, ev.value(tree, col), col, wtext) for L, tree, col, wtext in line.words]
        sets = []
        p = self.params
        for target, tree, col, _stext in line.settings:
            if target[0] == "#":
                index = ev.integer(target[1], col, "a parameter number")
                p.check_numbered(index, col)
                sets.append((index, None, ev.value(tree, col)))
            else:
                p.check_named(target[1], col)
                sets.append((None, target[1], ev.value(tree, col)))
        for index, name, value in sets:  # after the whole line is read
            if name is None:
                p.set_numbered(index, value)
            else:
                p.set_named(name, value)
        if line.comment is not None:
            self._comment(line.comment, raw, lineno)
        return [Word(L, v, col, wtext) for L, v, col, wtext in values]

    def skip_line(self, raw: str, lineno: int, pos: int, next_pos: int) -> None:
        """A line while skipping: only an O-word line is read (the others are not
        evaluated, as LinuxCNC's ``read_items``)."""
        self.jump = None
        if not _O_LINE.match(raw):
            return
        line = self._read(raw, lineno)
        if line.kind != "o":
            return
        self._oword(line, self._eval(raw, lineno), lineno, pos, next_pos)

    def finish(self) -> None:
        """The end of the file: a skip still open is an error at the O-word that began it."""
        if self.skipping is not None:
            lineno, col, text, what = self._skip_from
            raise GCodeError(self.file, lineno, col, text, f"{what} before the end of the file")

    # -- active comments --------------------------------------------------------------------------
    def _comment(self, comment: tuple, raw: str, lineno: int) -> None:
        body, col = comment
        m = _ACTIVE.match(body)
        if m is None:
            return
        kind = m.group(1).lower()
        self.params.lineno, self.params.raw = lineno, raw
        message = _expand(body[m.end():], self.params, col + 1 + m.end())
        if kind == "debug" and not self.params.num[5599] > 0.0:
            return
        self.prog.event(kind, lineno, stop=False, message=message)

    # -- O-words --------------------------------------------------------------------------------
    def _oname(self, line: NgcLine, ev: Evaluator) -> str:
        t = line.oname
        if isinstance(t, str):
            return t
        if t[0] == "n" and math.isfinite(t[1]) and t[1] == int(t[1]):  # o100: no evaluation
            return str(int(t[1]))
        return str(ev.integer(t, line.column, "an O-word number"))

    def _scope(self) -> str:
        if self.frames:
            return self.frames[-1][0]
        return self.defining or ""

    def _start_skip(self, key: str, lineno: int, line: NgcLine, what: str) -> None:
        self.skipping = key
        self._skip_from = (lineno, line.column, line.text, what)

    def _jump_to(self, pos: int, target_line: int, lineno: int, line: NgcLine) -> None:
        """Read next from ``pos`` (line ``target_line``); counts the lines read since the last
        jump against the cap."""
        if self._segment is not None:
            self.jumped_lines += max(lineno - self._segment + 1, 1)
            if self.jumped_lines > MAX_JUMPED_LINES:
                raise self._error(line, lineno, f"more than {MAX_JUMPED_LINES:,} lines read "
                                  "again through loops and calls (the cap of a program's "
                                  "loops: an endless loop?)")
        self._segment = target_line
        self.jump = (pos, target_line)

    def _label(self, key: str, kind: str, line: NgcLine, lineno: int, pos: int) -> None:
        """Record the O-word's position; the same label on another line is refused."""
        old = self.labels.get(key)
        if old is None:
            self.labels[key] = (kind, pos, lineno)
        elif old[2] != lineno and not (old[0] == "do" and kind == "while"):
            raise self._error(line, lineno, f"duplicate O-word label o{_show(key)} (already "
                              f"at line {old[2]})")

    def _matching(self, key: str, kinds: tuple, line: NgcLine, lineno: int) -> tuple:
        old = self.labels.get(key)
        if old is None or old[0] not in kinds:
            found = "" if old is None else f" (found 'o{_show(key)} {old[0]}' at line {old[2]})"
            raise self._error(line, lineno, f"no matching '{' or '.join(kinds)}' for "
                              f"'o{_show(key)} {line.okind}'{found}")
        return old

    def _oword(self, line: NgcLine, ev: Evaluator, lineno: int, pos: int,
               next_pos: int) -> None:
        kind = line.okind
        nargs = len(line.args)
        name = self._oname(line, ev)
        glob = kind in ("sub", "endsub", "call", "return")
        key = name if glob else f"{self._scope()}#{name}"
        if self.defining is not None:  # in a definition only its end matters (read_o)
            if kind == "sub":
                raise self._error(line, lineno, f"nested subroutine definition: "
                                  f"'o{_show(name)} sub' inside the definition of "
                                  f"o{_show(self.defining)}")
            if kind == "endsub" and name == self.defining:
                self.defining = self.skipping = None
            return
        if self.to_sub is not None:  # a call reading ahead to its subroutine (control_back_to)
            if kind != "sub" or key != self.to_sub:
                return
            self.subs[name] = (pos, lineno)
            self.to_sub = self.skipping = None
            return  # the call arrived at its subroutine
        if self.skipping is not None and self.skipping != key:
            return
        if (kind in _ONE_ARG and nargs != 1) or ((kind == "endsub" or kind == "return") and \
                nargs > 1) or (kind not in _ONE_ARG and kind not in ("call", "endsub", "return")
                              and nargs):
            raise self._error(line, lineno, f"'o... {kind}' takes " + (
                "one [condition]" if kind in _ONE_ARG else "at most one [value]" if kind in
                ("endsub", "return") else "no [...]") + f", not {nargs}")
        p = self.params
        if kind == "sub":
            if self.frames:
                if self.frames[-1][0] != name:
                    raise self._error(line, lineno, f"nested subroutine definition: 'o{_show(name)} "
                                      f"sub' inside the called subroutine o{_show(self.frames[-1][0])}")
                return  # the call arrived at its subroutine
            old = self.subs.get(name)
            if old is not None and old[1] != lineno:
                raise self._error(line, lineno, f"subroutine o{_show(name)} defined twice (first at "
                                  f"line {old[1]})")
            self.subs[name] = (pos, lineno)
            self.defining = name
            self._start_skip(name, lineno, line, f"subroutine o{_show(name)} has no 'o{_show(name)} endsub'")
        elif kind in ("endsub", "return"):
            if not self.frames:
                raise self._error(line, lineno, f"not in a subroutine: 'o{_show(name)} {kind}'")
            if nargs:
                p.value, p.value_returned = ev.value(line.args[0], line.column), 1.0
            else:
                p.value, p.value_returned = 0.0, 0.0
            _sub, ret_pos, ret_line = self.frames.pop()
            p.leave()
            self.repeats.pop()
            self._jump_to(ret_pos, ret_line, lineno, line)
        elif kind == "call":
            if nargs > SUB_PARAMS:
                raise self._error(line, lineno, f"too many subroutine arguments: {nargs} (at "
                                  f"most {SUB_PARAMS})")
            args = [ev.value(a, line.column) for a in line.args]
            target = self.subs.get(name)
            if len(self.frames) + 1 >= MAX_CALL_LEVELS:
                raise self._error(line, lineno, f"too many subroutine levels: the call would "
                                  f"be level {len(self.frames) + 1} (LinuxCNC's limit: "
                                  f"{MAX_CALL_LEVELS} levels with the main program's, so "
                                  f"{MAX_CALL_LEVELS - 1} nested calls)")
            self.frames.append((name, next_pos, lineno + 1))
            p.enter(args)
            self.repeats.append({})
            if target is not None:
                self._jump_to(target[0], target[1], lineno, line)
            else:  # not defined yet: read ahead to its definition, as LinuxCNC's control_back_to
                self.to_sub = name
                self._start_skip(name, lineno, line, f"subroutine o{_show(name)} is not defined "
                                 "(not found after its call either; subroutine files are not "
                                 "looked up: a program never opens another file)")
        elif kind == "do":
            self._label(key, "do", line, lineno, pos)
            self.skipping = None
        elif kind == "while":
            old = self.labels.get(key)
            if old is not None and old[0] == "do":  # the end of a do-while loop
                self.skipping = None
                self.doing_continue = False
                cond = ev.value(line.args[0], line.column)
                if cond != 0.0 and not self.doing_break:
                    self._jump_to(old[1], old[2], lineno, line)
                self.doing_break = False
                return
            self._label(key, "while", line, lineno, pos)
            self.skipping = None
            if ev.value(line.args[0], line.column) == 0.0:
                self._start_skip(key, lineno, line, f"'o{_show(key)} while' has no "
                                 f"'o{_show(key)} endwhile'")
        elif kind in ("endwhile", "endrepeat"):
            head = self._matching(key, ("while",) if kind == "endwhile" else ("repeat",),
                                  line, lineno)
            if self.skipping == key:
                self.skipping = None
                self.doing_break = False
                if self.doing_continue:
                    self.doing_continue = False
                    self._jump_to(head[1], head[2], lineno, line)
                return
            self._jump_to(head[1], head[2], lineno, line)
        elif kind == "repeat":
            self._label(key, "repeat", line, lineno, pos)
            self.skipping = None
            counts = self.repeats[-1]
            left = counts.get(key)
            if left is None:
                v = ev.value(line.args[0], line.column)
                left = int(v + 0.5) if v >= 0 else -int(-v + 0.5)  # LinuxCNC's round_to_int
            if left > 0:
                counts[key] = left - 1
            else:
                counts.pop(key, None)
                self._start_skip(key, lineno, line, f"'o{_show(key)} repeat' has no "
                                 f"'o{_show(key)} endrepeat'")
        elif kind == "if":
            self._label(key, "if", line, lineno, pos)
            if ev.value(line.args[0], line.column) != 0.0:
                self.skipping = None
                self.executed_if[key] = True
            else:
                self.executed_if[key] = False
                self._start_skip(key, lineno, line, f"'o{_show(key)} if' has no "
                                 f"'o{_show(key)} endif'")
        elif kind == "elseif":
            self._matching(key, ("if",), line, lineno)
            if self.executed_if.get(key):
                self._start_skip(key, lineno, line, f"'o{_show(key)} elseif' has no "
                                 f"'o{_show(key)} endif'")
            elif ev.value(line.args[0], line.column) != 0.0:
                self.skipping = None
                self.executed_if[key] = True
        elif kind == "else":
            self._matching(key, ("if",), line, lineno)
            if self.executed_if.get(key):
                self._start_skip(key, lineno, line, f"'o{_show(key)} else' has no "
                                 f"'o{_show(key)} endif'")
            elif self.skipping == key:
                self.skipping = None
                self.executed_if[key] = True
        elif kind == "endif":
            self._matching(key, ("if",), line, lineno)
            self.skipping = None
            self.executed_if[key] = True
        elif kind in ("break", "continue"):
            self._matching(key, ("while", "do"), line, lineno)
            if kind == "continue" and self.skipping == key:
                return
            self._start_skip(key, lineno, line, f"'o{_show(key)} {kind}' has no end of its "
                             "loop")
            if kind == "break":
                self.doing_break = True
            else:
                self.doing_continue = True


def _show(key: str) -> str:
    """A label or a subroutine as written: '100' or '<name>' (without its subroutine's
    scope)."""
    label = key.rsplit("#", 1)[-1]
    return label if label.lstrip("-").isdigit() else f"<{label}>"


def _strip_comments(text: str) -> str:
    """The squeezed line without its comments."""
    if "(" not in text and ";" not in text:
        return text
    out, i, n = [], 0, len(text)
    while i < n:
        ch = text[i]
        if ch == ";":
            break
        if ch == "(":
            i = text.find(")", i) + 1
            continue
        out.append(ch)
        i += 1
    return "".join(out)


def _expand(body: str, params: Parameters, col: int) -> str:
    """LinuxCNC's ``convert_param_comment``: #n and #<name> replaced by their values."""
    fmt = "%lf"
    out: list[str] = []
    i, n = 0, len(body)
    while i < n:
        ch = body[i]
        if ch == "%":
            nxt = body[i + 1:i + 2]
            if nxt == "d":
                fmt, i = "%.0f", i + 2
            elif nxt == "f":
                fmt, i = "%.4f", i + 2
            elif nxt == "." and body[i + 2:i + 3].isdigit() and body[i + 3:i + 4] == "f":
                fmt, i = f"%.{body[i + 2]}f", i + 4
            elif nxt == ".":
                out.append(".")
                i += 2
            else:
                out.append("%")
                i += 1
        elif ch == "#":
            i += 1
            value = None
            if i < n and body[i].isdigit():
                j = i
                while j < n and body[j].isdigit():
                    j += 1
                index = int(body[i:j])
                i = j
                if 0 <= index < len(params.num):
                    try:
                        value = params.numbered(index, col) if index else params.num[0]
                    except GCodeError:
                        value = None
            elif i < n and body[i] == "<":
                j = body.find(">", i)
                if j < 0:
                    raise GCodeError(params.file, params.lineno, col, body.strip(),
                                     "named parameter not terminated (a '<' without its '>')")
                name = "".join(c for c in body[i + 1:j] if not c.isspace()).lower()
                i = j + 1
                try:
                    value = params.named(name, col)
                except GCodeError:
                    value = None
            else:
                out.append("#")
                continue
            if value is None:
                out.append("######")
            else:
                shown = ("%f" if fmt == "%lf" else fmt) % (0.0 if abs(value) < 1e-6 else value)
                out.append(shown if len(shown) < 30 else "######")  # LinuxCNC's VAL_LEN 30
        else:
            out.append(ch)
            i += 1
    return "".join(out)
