"""The interpreter: the modal state and the execution of one block in RS274NGC's order, into a
:class:`~pkm_pin.reference.gcode.program._Program`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...exceptions import GCodeError, ParameterError
from .arcs import _arc
from .compensation import COMP_ON, Compensation
from .control import NGC_HINT, NgcRunner
from .cycles import CYCLES, run_cycle
from .dialect import (
    _AXES,
    _G_GROUP,
    _G_GROUP_NAME,
    _M_EVENTS,
    _M_GROUP,
    _M_GROUP_NAME,
    _ROTARY,
    _SUPPORTED_G10,
    _SUPPORTED_G_TEXT,
    _SUPPORTED_M,
    _SUPPORTED_M_TEXT,
    _UNSUPPORTED_G,
    _UNSUPPORTED_M,
    _WORK_SYSTEMS,
    ARC_TOLERANCE,
    BLEND_TOLERANCE,
    INCH,
    MAX_M_CODES,
    MIN_FEED,
    _gcode_name,
    _repeated,
    _unsupported,
)
from .lexer import _LINE_END, _PLAIN_LINE, _WORD, INT_MAX, Word, _lex, _word, word_integer
from .naivecam import linkable
from .program import Block, _Program
from .settings import _finite_vector, _Settings, _settings


@dataclass
class _State:
    pos: list[float] | None
    units: float = 1e-3  # G21 mm
    absolute: bool = True
    plane: int = 17
    motion: int | None = None
    feed: float | None = None  # [m/s], the feed override applied
    programmed_feed: float | None = None  # [m/s], the F word as written (#<_feed>)
    system: int = 540  # G54 (codes x 10: G59.1 is 591)
    work: list[float] | None = None  # offset of the active work system [m]
    g92: list[float] | None = None  # G92 offset [m]
    tlo: float = 0.0  # G43 tool length offset along Z [m]
    tool: int | None = None  # T selected
    blend: float = math.nan  # G61: nan; G64: the path tolerance [m]
    off: list[float] | None = None  # work + G92 + tool length: program zero in the base frame
    naive: float = 0.0  # G64 Q: the naive-CAM merging tolerance [m] (0: off)
    chain: list | None = None  # the G64 Q chain: its start, then the points merged since
    chain_key: tuple | None = None  # (blocks, events, feed, tolerance) when it was extended
    retract_r_plane: bool = True  # G99 (a fresh configuration's); G98: False
    cycle_il: float | None = None  # the drilling axis' position before the cycles [m]
    cycle_r: float = 0.0  # the sticky words of the canned cycles: R, Z [m], P [s], Q [m]
    cycle_z: float = 0.0
    cycle_p: float = 0.0
    cycle_q: float = 0.0
    comp: Compensation | None = None  # G41/G42 (made at the first)
    loaded: int | None = None  # the tool in the spindle (T.. M6)

    def update_offset(self) -> None:
        self.chain = None  # LinuxCNC flushes the chain when an offset changes
        w, g = self.work, self.g92
        self.off = [w[0] + g[0], w[1] + g[1], w[2] + g[2] + self.tlo]


def _parse(text: str, file: str, start, origin, feed_override, work_offsets=None,
           g28_position=None, g30_position=None, tool_lengths=None,
           blend_tolerance=BLEND_TOLERANCE, arc_tolerance=ARC_TOLERANCE,
           latin1: bool = False, machine: str | None = None, tool_table=None) -> _Program:
    cfg = _settings(origin, work_offsets, g28_position, g30_position, tool_lengths,
                    blend_tolerance, arc_tolerance, latin1, machine, tool_table)
    start = _finite_vector("start", start)
    start = None if start is None else start.tolist()
    try:
        override_ok = bool(np.isfinite(feed_override) and feed_override > 0)
    except TypeError:
        override_ok = False
    if not override_ok:
        raise ParameterError("feed_override", feed_override, "must be a finite number > 0")
    st = _State(pos=start, work=cfg.work[540], g92=[0.0, 0.0, 0.0])
    st.update_offset()
    prog = _Program(file, text)
    prog.arc_tol = cfg.arc_tol
    if text.startswith("\ufeff"):  # a UTF-8 byte-order mark: a blank
        text = " " + text[1:]
    ngc = None  # the NGC language's state (control.py), made at the first line that needs it
    box = [0, 0]  # the position of the line read and of the next one
    pos, lineno, ended = 0, 0, False
    while not ended:  # one pass per stretch of lines between two jumps of the control flow
        for raw in _lines_at(text, pos, box):
            lineno += 1
            if ngc is not None and ngc.skipping is not None:
                ngc.skip_line(raw, lineno, box[0], box[1])
                if ngc.jump is not None:
                    break
                continue
            if not raw:
                continue
            head = raw.lstrip(" \t")
            if head.startswith("%"):  # tape delimiter, with or without text after it
                continue
            if _PLAIN_LINE.fullmatch(raw):
                words = [_word(m, file, lineno) for m in _WORD.finditer(raw)]
            elif NGC_HINT.search(raw):
                if ngc is None:
                    ngc = NgcRunner(st, cfg, prog, file)
                words = ngc.line(raw, lineno, box[0], box[1])
                if ngc.jump is not None:
                    break
            else:
                words = _lex(raw, file, lineno, cfg.latin1)
            if not words:
                continue
            if _block(st, words, raw, file, lineno, prog, cfg, feed_override):
                prog.event("end", lineno, stop=False)
                ended = True
                break
        else:  # the end of the text
            if ngc is not None:
                ngc.finish()
            break
        if not ended:
            pos, lineno = ngc.jump
            lineno -= 1
    return prog.freeze()


def _lines_at(text: str, pos: int, box: list[int]):
    """The lines of ``text`` from position ``pos`` (:func:`.lexer._iter_lines`); ``box`` holds
    the position of the line yielded and of the next one (where the control flow jumps)."""
    for m in _LINE_END.finditer(text, pos):
        box[0] = pos
        pos = box[1] = m.end()
        yield text[box[0]:m.start()]
    box[0] = pos
    box[1] = len(text) + 1
    yield text[pos:]


def _block(st: _State, words: list[Word], raw: str, file: str, lineno: int, prog: _Program,
           cfg: _Settings, feed_override: float) -> bool:
    """One line, executed in RS274NGC's order whatever the order of its words; True at the
    end of the program (M2/M30)."""
    axes: dict[int, Word] = {}
    params: dict[str, Word] = {}
    gmodes: dict[int, tuple[int, Word]] = {}  # modal group -> (code x 10, word)
    mmodes: dict[int, Word] | None = None  # modal group -> word (made when an M comes)
    ms: list[tuple[int, Word]] = []
    fw = sw = tw = pw = hw = nw = None
    extra: dict[str, Word] | None = None  # Q, E, L, D (made when one comes)
    for w in words:
        L = w.letter
        if L == "N":
            if nw is not None:
                raise _repeated(file, lineno, w, nw)
            nw = w
            continue
        if L in _AXES:
            k = _AXES.index(L)
            if k in axes:
                raise _repeated(file, lineno, w, axes[k])
            axes[k] = w
        elif L == "G":
            code10 = round(w.value * 10)
            if abs(w.value * 10 - code10) > 1e-6:
                raise GCodeError(file, lineno, w.column, w.text, "unsupported G-code")
            feature = _UNSUPPORTED_G.get(code10)
            if feature is not None:
                raise _unsupported(file, lineno, w, feature)
            if code10 not in _SUPPORTED_G10:
                raise GCodeError(file, lineno, w.column, w.text, "unsupported G-code; "
                                 f"supported: {_SUPPORTED_G_TEXT}")
            group = _G_GROUP[code10]
            prev = gmodes.get(group)
            if prev is not None:
                if code10 == 800:  # G80 beside another motion code: ignored (LinuxCNC's read_g)
                    continue
                if prev[0] != 800:
                    raise GCodeError(file, lineno, w.column, w.text, "two G-codes of one modal "
                                     f"group on one line ({_G_GROUP_NAME[group]}: "
                                     f"{prev[1].text.strip()} at column {prev[1].column})")
            gmodes[group] = (code10, w)
        elif L == "M":
            code = int(w.value) if w.value == int(w.value) else -1
            if code in _UNSUPPORTED_M:
                raise _unsupported(file, lineno, w, _UNSUPPORTED_M[code])
            if code not in _SUPPORTED_M:
                raise GCodeError(file, lineno, w.column, w.text,
                                 f"unsupported M-code; supported: {_SUPPORTED_M_TEXT}")
            group = _M_GROUP[code]
            if mmodes is None:
                mmodes = {}
            prev = mmodes.get(group)
            if prev is not None:
                raise GCodeError(file, lineno, w.column, w.text, "two M-codes of one modal "
                                 f"group on one line ({_M_GROUP_NAME[group]}: "
                                 f"{prev.text.strip()} at column {prev.column})")
            if len(ms) == MAX_M_CODES:
                raise GCodeError(file, lineno, w.column, w.text, "too many M-codes on one "
                                 f"line (at most {MAX_M_CODES}, as LinuxCNC)")
            mmodes[group] = w
            ms.append((code, w))
        elif L in "IJKR":
            if L in params:
                raise _repeated(file, lineno, w, params[L])
            params[L] = w
        elif L == "F":
            if fw is not None:
                raise _repeated(file, lineno, w, fw)
            fw = w
        elif L == "S":
            if sw is not None:
                raise _repeated(file, lineno, w, sw)
            sw = w
        elif L == "T":
            if tw is not None:
                raise _repeated(file, lineno, w, tw)
            tw = w
        elif L == "P":
            if pw is not None:
                raise _repeated(file, lineno, w, pw)
            pw = w
        elif L == "H":
            if hw is not None:
                raise _repeated(file, lineno, w, hw)
            hw = w
        elif L in "QELD":
            if extra is None:
                extra = {}
            if L in extra:
                raise _repeated(file, lineno, w, extra[L])
            extra[L] = w
        elif L == "O":
            raise GCodeError(file, lineno, w.column, raw.strip(),
                             "unsupported: O-word subroutines (NGC macro language)")
        elif L in _ROTARY:
            raise _unsupported(file, lineno, w, f"rotary axis {L} (axes: X, Y, Z only)")
        else:
            raise GCodeError(file, lineno, w.column, w.text, f"unknown word '{L}'")
    codes = {c for c, _ in gmodes.values()}
    gword = {c: w for c, w in gmodes.values()}
    mg = gmodes.get(1)  # this line's motion code
    cg = gmodes.get(7)  # G40-G42.1
    if st.comp is not None:  # what LinuxCNC refuses with compensation on, before G40 runs
        st.comp.check(st, codes, gword, mmodes.get(5) if mmodes else None, file, lineno, True)
    # 1. units before the feed (the F number is in the units of its line)
    for c in (200, 210):
        if c in codes:
            st.units = INCH if c == 200 else 1e-3
    if fw is not None:
        if not fw.value > 0:
            raise GCodeError(file, lineno, fw.column, fw.text,
                             "feed must be > 0 (units per minute, G94)")
        if fw.value * st.units / 60.0 < MIN_FEED:
            raise GCodeError(file, lineno, fw.column, fw.text, f"feed out of range: below the "
                             f"smallest feed {MIN_FEED:g} m/s ({MIN_FEED * 60 / st.units:.3g} "
                             "units per minute here)")
        feed = feed_override * fw.value * st.units / 60.0
        if not (math.isfinite(feed) and feed > 0):
            raise GCodeError(file, lineno, fw.column, fw.text,
                             f"feed out of range: {feed!r} m/s (with the override)")
        st.feed = feed
        st.programmed_feed = fw.value * st.units / 60.0
    if sw is not None:
        if not sw.value >= 0:
            raise GCodeError(file, lineno, sw.column, sw.text, "spindle speed must be >= 0")
        prog.event("spindle_speed", lineno, stop=True, rpm=sw.value)
    if tw is not None:
        tool = word_integer(tw)
        if tool is None or tool < 0:
            raise GCodeError(file, lineno, tw.column, tw.text, "tool number must be an "
                             "integer >= 0")
        if tool > INT_MAX:
            raise GCodeError(file, lineno, tw.column, tw.text, f"tool number out of range (0 "
                             f"to {INT_MAX}: LinuxCNC reads T into a C int)")
        st.tool = tool
        prog.event("tool_select", lineno, stop=False, tool=st.tool)
    mset = {c for c, _ in ms}
    qw = ew = lw = dw = io = user = None
    io_p = io_q = False
    if extra or mmodes or pw is not None:  # not the common line: the words P, Q, E, L, D
        extra, mmodes = extra or {}, mmodes or {}
        qw, ew, lw, dw = extra.get("Q"), extra.get("E"), extra.get("L"), extra.get("D")
        io = mmodes.get(5)  # M62-M68 (LinuxCNC runs them before M6)
        user = mmodes.get(10)  # M100-M199
        line_motion = st.motion if mg is None else None if mg[0] == 800 else mg[0] // 10
        cyc = line_motion if line_motion in CYCLES else None  # a cycle's: P, Q, L, D
        io_p = (io is not None and int(io.value) <= 66) or user is not None or cyc == 82
        io_q = (io is not None and int(io.value) >= 66) or user is not None or cyc in (73, 83)
        if ew is not None and (io is None or int(io.value) < 66):
            raise GCodeError(file, lineno, ew.column, ew.text, "'E' is only allowed with "
                             "M66-M68")
        comp_on = cg is not None and cg[0] in COMP_ON
        if lw is not None and (io is None or int(io.value) != 66) and cyc is None and \
                not (comp_on and cg[0] % 10):
            raise GCodeError(file, lineno, lw.column, lw.text, "'L' is only allowed with M66, "
                             "a canned cycle or G41.1/G42.1")
        if dw is not None and cyc not in (73, 83) and not comp_on:
            raise GCodeError(file, lineno, dw.column, dw.text, "'D' is only allowed with G73 "
                             "or G83 (the peck clearance) or G41/G42/G41.1/G42.1")
    if io is not None:
        _io_event(int(io.value), io, pw, ew, lw, qw, file, lineno, prog)
    if 6 in mset:
        prog.event("tool_change", lineno, tool=st.tool)
        st.loaded = st.tool
    for c in (3, 4, 5, 7, 8, 9):  # spindle, then coolant
        if c in mset:
            prog.event(_M_EVENTS[c], lineno)
    if user is not None:  # the program pauses until the user command exits: a stop
        prog.event("user_command", lineno, code=int(user.value),
                   p=None if pw is None else pw.value, q=None if qw is None else qw.value)
    # 2. dwell
    if 40 in codes:
        if pw is None or not (pw.value >= 0):
            w = pw or gword[40]
            raise GCodeError(file, lineno, w.column, w.text, "G4 needs P: the dwell [s] >= 0")
        prog.event("dwell", lineno, seconds=pw.value)
        prog.dwell[prog.n] = prog.dwell.get(prog.n, 0.0) + pw.value
    # 3. plane, cutter compensation, tool length
    for c in (170, 180, 190):
        if c in codes:
            st.plane = c // 10
    if cg is not None:  # G40, G41, G42, G41.1, G42.1 (:mod:`.compensation`)
        if cg[0] == 400:
            if st.comp is not None:
                st.comp.turn_off(st, cg[1], file, lineno, prog)
        else:
            if st.comp is None:
                st.comp = Compensation()
            st.comp.turn_on(st, cg[0], cg[1], dw, lw, cfg, prog, file, lineno)
    if st.comp is not None:
        st.comp.check(st, codes, gword, None, file, lineno, False)
    if 430 in codes:
        w = gword[430]
        if cfg.tools is None and not cfg.fresh:
            raise GCodeError(file, lineno, w.column, w.text, "unsupported: tool length offset "
                             "G43 (no tool table: pass tool_lengths)")
        tools = cfg.tools or {}
        # No H: the tool in the spindle, loaded by the last T.. M6 (M6 runs before G43 in a
        # block), not the one T selected: LinuxCNC's convert_tool_length_offset reads the tool
        # table's index 0, the spindle (interp_convert.cc).
        h = st.loaded
        if hw is not None:
            h = word_integer(hw)
            if h is None:
                raise GCodeError(file, lineno, hw.column, hw.text, "H must be an integer")
            if not 0 <= h <= INT_MAX:
                raise GCodeError(file, lineno, hw.column, hw.text, f"H number out of range (0 "
                                 f"to {INT_MAX})")
        empty = hw is None and not h  # the spindle is empty (no T.. M6 yet, or T0 M6)
        if empty:
            prog.warn("G43 no tool", lineno, "G43 with no H and no tool loaded (no T.. M6): "
                      "tool length 0, the empty spindle's (LinuxCNC's)")
        elif h not in tools and not cfg.fresh:
            ww = hw or w
            raise GCodeError(file, lineno, ww.column, ww.text, f"no tool length for H{h} "
                             f"(tool_lengths has {sorted(tools)})" if hw is not None else
                             f"no tool length for T{h}, the tool loaded (G43 with no H uses the "
                             f"tool in the spindle, not the one T selects; tool_lengths has "
                             f"{sorted(tools)})")
        elif h not in tools:
            prog.warn(f"H{h}", lineno, f"G43 H{h}: tool length 0 (a fresh tool table)")
        st.tlo = 0.0 if empty else tools.get(h, 0.0)
        st.update_offset()
    elif hw is not None:
        raise GCodeError(file, lineno, hw.column, hw.text, "'H' is only allowed with G43")
    if 490 in codes:
        st.tlo = 0.0
        st.update_offset()
    # 4. work coordinate system
    for c in _WORK_SYSTEMS:
        if c in codes:
            if c not in cfg.work:
                w = gword[c]
                if not cfg.fresh:
                    raise GCodeError(file, lineno, w.column, w.text, "work offset "
                                     f"{_gcode_name(c)} is not given (pass work_offsets)")
                prog.warn(_gcode_name(c), lineno, f"{_gcode_name(c)}: work offset 0 (a fresh "
                          "configuration's)")
            st.system, st.work = c, cfg.work.get(c, [0.0, 0.0, 0.0])
            st.update_offset()
    # 5. path control, distance mode
    if 610 in codes or 611 in codes:
        st.blend = math.nan
        st.naive, st.chain = 0.0, None
    if 640 in codes:
        if pw is not None:
            if not pw.value > 0:
                raise GCodeError(file, lineno, pw.column, pw.text, "G64 P must be > 0")
            st.blend = pw.value * st.units
        else:
            st.blend = cfg.blend
        if qw is not None:  # LinuxCNC's convert_control_mode: Q, else P, else 0
            if not qw.value >= 0:
                raise GCodeError(file, lineno, qw.column, qw.text, "G64 Q must be >= 0 (Q0: "
                                 "no merging)")
            st.naive = qw.value * st.units
        else:
            st.naive = st.blend if pw is not None else 0.0
        st.chain = None
    elif pw is not None and 40 not in codes and not io_p:
        raise GCodeError(file, lineno, pw.column, pw.text, "'P' is only allowed with G4 or G64 "
                         "(or G82, M62-M66, M100-M199)")
    if qw is not None and 640 not in codes and not io_q:
        raise GCodeError(file, lineno, qw.column, qw.text, "'Q' is only allowed with G64, "
                         "G73, G83, M66-M68 or M100-M199")
    for c in (900, 910):
        if c in codes:
            st.absolute = c == 900
    if 980 in codes or 990 in codes:  # canned-cycle return: initial level (G98) or R (G99)
        st.retract_r_plane = 990 in codes
    # 6. non-modal: G53, G28/G30, G92/G92.1
    if 921 in codes:
        st.g92 = [0.0, 0.0, 0.0]
        st.update_offset()
    if 920 in codes:
        w = gword[920]
        if not axes:
            raise GCodeError(file, lineno, w.column, w.text, "G92 needs axis words")
        if st.pos is None:
            raise GCodeError(file, lineno, w.column, w.text, "G92 before the first move: the "
                             "position is unknown (give a start position)")
        g = list(st.g92)
        for k, aw in axes.items():
            g[k] = st.pos[k] - st.work[k] - (st.tlo if k == 2 else 0.0) - aw.value * st.units
        st.g92 = g
        st.update_offset()
        axes = {}
    for c, pos in ((280, cfg.g28), (300, cfg.g30)):
        if c in codes:
            w = gword[c]
            if pos is None and cfg.fresh:
                pos = [0.0, 0.0, 0.0]
                prog.warn(_gcode_name(c), lineno, f"{_gcode_name(c)}: to machine zero (the "
                          "robot base frame's origin: a fresh configuration's stored position)")
            if pos is None:
                raise GCodeError(file, lineno, w.column, w.text, f"unsupported: "
                                 f"{_gcode_name(c)} return with no stored position (pass "
                                 f"g{c // 10}_position)")
            if axes:  # through the intermediate point, in program coordinates
                _motion(st, axes, {}, file, lineno, prog, motion=0)
            _move_to(st, list(pos), file, lineno, prog, w, motion=0)
            axes = {}
    # 7. motion
    prev_motion = st.motion
    if mg is not None:  # G0-G3, G73, G80-G83
        st.motion = None if mg[0] == 800 else mg[0] // 10
    if st.motion in CYCLES:
        if 530 not in codes and (axes or params or mg is not None):
            _cycle(st, axes, params, {"P": pw, "Q": qw, "L": lw, "D": dw}, prev_motion, file,
                   lineno, prog,
                   mg[1] if mg is not None else next(iter({**axes, **params}.values())))
            axes = params = {}
    elif st.cycle_il is not None:  # the cycles' initial level is forgotten (G98's)
        st.cycle_il = None
    if axes or params:
        if 530 in codes:
            w = gword[530]
            if st.motion not in (0, 1) or not st.absolute or params:
                raise GCodeError(file, lineno, w.column, w.text, "G53 needs G0 or G1 in G90 "
                                 "(absolute), with no arc words")
            target = list(st.pos if st.pos is not None else st.off)
            for k, aw in axes.items():
                target[k] = aw.value * st.units
            _move_to(st, target, file, lineno, prog, next(iter(axes.values())))
        else:
            _motion(st, axes, params, file, lineno, prog)
    # 8. stops and the end
    if st.comp is not None and mset & {0, 1, 2, 30}:  # LinuxCNC's convert_stop flushes
        st.comp.stop(st, bool(mset & {2, 30}), next(w for c, w in ms if c in (0, 1, 2, 30)),
                     file, lineno, prog)
    for c in (0, 1):
        if c in mset:
            prog.event(_M_EVENTS[c], lineno)
    return 2 in mset or 30 in mset


def _cycle(st: _State, axes, params, words, prev_motion, file, lineno, prog: _Program,
           first: Word) -> None:
    """A canned-cycle block (:mod:`.cycles`): its moves are exact-path (no blending)."""
    if not axes:
        raise GCodeError(file, lineno, first.column, first.text, f"G{st.motion} needs an axis "
                         "word (X, Y or Z): a canned cycle with none is an error")
    col = next(iter(axes.values())).column
    if st.comp is not None:
        st.comp.refuse_cycle(first, file, lineno)

    def dwell(sec: float) -> None:
        prog.event("dwell", lineno, seconds=sec)
        prog.dwell[prog.n] = prog.dwell.get(prog.n, 0.0) + sec

    blend, naive = st.blend, st.naive
    st.blend, st.naive, st.chain = math.nan, 0.0, None
    try:
        run_cycle(st, st.motion, prev_motion, axes, params,
                  {k: w for k, w in words.items() if w is not None}, file, lineno, first,
                  lambda p: _add_line(st, p, file, lineno, prog, first, col, 0),
                  lambda p: _add_line(st, p, file, lineno, prog, first, col, 1), dwell)
    finally:
        st.blend, st.naive = blend, naive


def _channel(w, name: str, file, lineno) -> int:
    n = word_integer(w)
    if n is None or not 0 <= n <= INT_MAX:
        raise GCodeError(file, lineno, w.column, w.text, f"{name} must be an integer from 0 to "
                         f"{INT_MAX}")
    return n


def _io_event(code: int, mw: Word, pw, ew, lw, qw, file, lineno, prog: _Program) -> None:
    """M62-M68 as events, with LinuxCNC's checks (``convert_m``): M62/M63/M67 are synchronised
    with motion (at the start of the next move, no stop); M64/M65/M68 are immediate and M66
    waits, both stopping the tool (they break blending)."""
    if code <= 65:
        if pw is None:
            raise GCodeError(file, lineno, mw.column, mw.text, f"M{code} needs P: the digital "
                             "output number")
        prog.event("digital_output", lineno, stop=code >= 64,
                   output=_channel(pw, "P (digital output)", file, lineno),
                   on=code in (62, 64), synchronized=code <= 63)
    elif code == 66:
        if pw is not None and ew is not None:
            raise GCodeError(file, lineno, ew.column, ew.text, "M66 takes P (digital input) or "
                             "E (analog input), not both")
        if pw is None and ew is None:
            raise GCodeError(file, lineno, mw.column, mw.text, "M66 needs P (digital input) or "
                             "E (analog input)")
        mode = 0
        if lw is not None:
            mode = word_integer(lw)
            if mode is None or not 0 <= mode <= 4:
                raise GCodeError(file, lineno, lw.column, lw.text, "M66 L must be 0 (immediate), "
                                 "1 (rise), 2 (fall), 3 (high) or 4 (low)")
        if ew is not None and mode != 0:
            raise GCodeError(file, lineno, lw.column, lw.text, "M66 with an analog input (E) "
                             "only waits in mode L0 (immediate)")
        timeout = 0.0 if qw is None or mode == 0 else qw.value
        if mode != 0 and not timeout > 0:
            w = qw or lw
            raise GCodeError(file, lineno, w.column, w.text, "M66 L1-L4 needs a timeout Q > 0 [s]")
        digital = pw is not None
        prog.event("wait_input", lineno, stop=True,
                   input=_channel(pw if digital else ew, "P (digital input)" if digital else
                                  "E (analog input)", file, lineno),
                   analog=not digital, mode=mode, timeout_s=timeout)
    else:  # 67, 68
        if ew is None:
            raise GCodeError(file, lineno, mw.column, mw.text, f"M{code} needs E: the analog "
                             "output number")
        if qw is None:
            raise GCodeError(file, lineno, mw.column, mw.text, f"M{code} needs Q: the value")
        prog.event("analog_output", lineno, stop=code == 68,
                   output=_channel(ew, "E (analog output)", file, lineno), value=qw.value,
                   synchronized=code == 67)


def parse_program(text: str, file: str = "<gcode>", start: np.ndarray | None = None,
                  origin: np.ndarray | None = None, feed_override: float = 1.0,
                  **settings) -> list[Block]:
    """Interpret a program into motion blocks (SI, robot base frame).

    Args:
        text: the program; lines end with \\n, \\r\\n or \\r (other Unicode line breaks, such
            as form feeds, are blanks).
        file: its name, for messages.
        start: tool position before the program [m]; None: the first move's target (the
            trajectory then starts there; the axes it does not program are the work zero's).
        origin: position of the program's zero in the robot base frame [m] (the G54 offset).
        feed_override: factor on every programmed feed (a CNC's feed override; 1 = 100 %).
        settings: ``work_offsets``, ``g28_position``, ``g30_position``, ``tool_lengths``,
            ``blend_tolerance``, ``arc_tolerance``, ``machine``, ``tool_table`` (see
            :func:`load_gcode`).

    Raises:
        GCodeError: unknown or unsupported word, number out of range, arc with no centre, arc
            endpoints that disagree with the radius, zero or negative feed, motion with no
            feed, ...
        ParameterError: ``start``/``origin`` not 3 finite numbers, bad ``feed_override``.
    """
    prog = _parse(text, file, start, origin, feed_override, **settings)
    return [prog.block(k) for k in range(prog.n)]


def _move_to(st: _State, target: list[float], file, lineno, prog: _Program, w: Word,
             motion: int | None = None) -> None:
    """A straight move (G0, or G1 when ``motion`` is 1) to ``target`` in the base frame."""
    motion = st.motion if motion is None else motion
    if st.pos is None:
        st.pos = target
        return
    if motion == 1 and st.feed is None:
        raise GCodeError(file, lineno, w.column, w.text,
                         "motion with no feed: program F (units per minute) first")
    _add_line(st, target, file, lineno, prog, w, w.column, motion)


def _add_line(st: _State, target: list[float], file, lineno, prog: _Program, w: Word,
              column: int, motion: int) -> None:
    """Append the straight move from the current position to ``target`` (nothing if it has no
    length; a located error if its length overflows) and move there."""
    a, b = st.pos, target
    st.pos = target
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    length = math.sqrt(dx * dx + dy * dy + dz * dz)
    if length < 1e-12:
        return
    if not math.isfinite(length):
        raise GCodeError(file, lineno, w.column, w.text,
                         "move length out of range (not a finite number)")
    if st.naive and motion == 1:  # G64 Q > 0: extend the chain, or start one
        key = (prog.n, len(prog.events), st.feed, st.blend)
        if st.chain is not None and st.chain_key == key and linkable(st.chain, b, st.naive):
            prog.set_end(prog.n - 1, b, lineno, column)
            st.chain.append(b)
            return
        prog.add(a, b, st.feed, lineno, column, False, tol=st.blend)
        st.chain, st.chain_key = [a, b], (prog.n, len(prog.events), st.feed, st.blend)
        return
    prog.add(a, b, st.feed, lineno, column, motion == 0,
             tol=st.blend if motion == 1 else math.nan)


def _motion(st: _State, axes, params, file, lineno, prog: _Program,
            motion: int | None = None) -> None:
    first = (list(axes.values()) + list(params.values()))[0]
    motion = st.motion if motion is None else motion
    if motion is None:
        raise GCodeError(file, lineno, first.column, first.text, "coordinates with no motion "
                         "mode (G0/G1/G2/G3) programmed")
    # Python floats on the line path (numpy scalars cost ~10x more per block).
    origin = st.off
    pos = st.pos if st.comp is None else st.comp.base(st.pos)  # compensated: the programmed
    target = list(pos if pos is not None else origin)
    for k, w in axes.items():
        val = w.value * st.units
        target[k] = origin[k] + val if st.absolute else target[k] + val
        if not math.isfinite(target[k]):
            raise GCodeError(file, lineno, w.column, w.text,
                             "coordinate out of range (not a finite number)")
    col = next(iter(axes.values())).column if axes else first.column
    if st.pos is None:  # first move defines where the trajectory starts
        st.pos = target
        return
    if motion in (1, 2, 3) and st.feed is None:
        raise GCodeError(file, lineno, first.column, first.text,
                         "motion with no feed: program F (units per minute) first")
    if motion in (0, 1) and params:
        w = next(iter(params.values()))
        raise GCodeError(file, lineno, w.column, w.text, f"'{w.letter}' is not allowed "
                         f"with G{motion}")
    if st.comp is not None and st.comp.motion(st, motion, target, params, first, col, file,
                                              lineno, prog):
        return
    a, b = st.pos, target
    if motion in (0, 1):
        _add_line(st, target, file, lineno, prog, first, col, motion)
        return
    with np.errstate(all="ignore"):  # overflows are reported as out-of-range errors
        seg = _arc(st, np.array(a), np.array(b), params, first, file, lineno, prog.arc_tol)
    st.pos = target
    prog.add(a, b, st.feed, lineno, col, False, seg)
