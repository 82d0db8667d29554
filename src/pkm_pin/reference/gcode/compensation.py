"""Cutter radius compensation G40/G41/G42/G41.1/G42.1, as LinuxCNC's interpreter does it.

A port of ``convert_cutter_compensation_on/off``, ``convert_straight_comp1/comp2``,
``convert_arc_comp1/comp2`` (``src/emc/rs274ngc/interp_convert.cc``) and of the one-move queue
of ``interp_queue.cc`` (``move_endpoint_and_flush``), in the plane of the program (G17 XY, or G18
XZ as LinuxCNC; G19 refused as LinuxCNC does):

- G41 (left of the path, seen from the positive end of the plane's normal axis) or G42 (right)
  take the tool radius from the tool table's D (diameter / 2) of the tool the D word names, else
  of the tool loaded by the last ``T.. M6`` (none: radius 0); G41.1/G42.1 D take the diameter
  itself, in program units. A negative radius swaps the side (LinuxCNC's).
- The entry move (the first move after G41/G42) must be longer than the radius; a line ends at
  the programmed end offset by the radius perpendicular to the entry's direction; an arc ends
  at the programmed end offset along the radius, with a centre that makes it a circle.
- After it, each move ends at its programmed end offset by the radius, and the previous move's
  end is decided by the new one (a queue of one move, with the Z-only moves after it): a convex
  corner (a turn away from the tool by more than 0.05 rad) gets an arc of the tool radius round
  the programmed corner (a straight traverse for G0); a concave corner trims the previous move
  back to where the two offset paths meet. Trimming a move past its start is gouging, refused
  with the line that asks for it, as are an arc on the tool's side smaller than the radius and
  corners the tool cannot reach.
- G40 ends the compensation where the last move's offset end is; the next move starts there and
  must be straight. M0, M1, M2, M30 flush the queue too (M2/M30 turn compensation off).
- With compensation on, LinuxCNC refuses G20/G21, G54-G59.3, G61/G64, G92, G28/G30, G53 (with a
  radius), a plane change, canned cycles and M62-M68: so does this module.

Positions are in the robot base frame [m]: the work offsets are translations, so the offset path
is the same in program coordinates. LinuxCNC's angle and length tolerances are kept
(``TOLERANCE_CONCAVE_CORNER`` 0.05 rad; the arc-trim tolerance 0.0254 mm or 0.001 in).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...exceptions import GCodeError, ParameterError
from ..paths import Arc, Segment, Spiral
from .arcs import _arc
from .dialect import _PLANES, _WORK_SYSTEMS, INCH
from .lexer import Word

#: LinuxCNC's ``TOLERANCE_CONCAVE_CORNER`` [rad]: the corners tested as straight.
TOLERANCE_CONCAVE_CORNER = 0.05
#: LinuxCNC's ``TOLERANCE_EQUAL``.
TOLERANCE_EQUAL = 1e-6
_PI2 = math.pi / 2
LEFT, RIGHT = 1, -1
#: The codes (x 10) that turn compensation on.
COMP_ON = (410, 411, 420, 421)


@dataclass
class _Pending:
    """A compensated move whose end the next move may still move (LinuxCNC's queue)."""

    k: int | None  # block index in the program; None: a line of no length (not added yet)
    arc: bool
    rapid: bool
    d: tuple[float, float] = (0.0, 0.0)  # a line's stored direction (LinuxCNC's dx, dy)
    center: tuple[float, float] = (0.0, 0.0)  # an arc's centre (plane coordinates)
    turn: int = 0  # an arc's direction: +1 counter-clockwise, -1 clockwise
    sweep: float = 0.0  # its sweep when queued (LinuxCNC's original_turns; 0: not checked)
    at: list[float] | None = None  # a line of no length: where it is (start = end) [m]


def _find_turn(x1, y1, cx, cy, turn, x2, y2) -> float:
    """LinuxCNC's ``find_turn``: the sweep [rad] from (x1, y1) to (x2, y2) about the centre, > 0
    counter-clockwise; an end on the start is a full turn."""
    if turn == 0:
        return 0.0
    a = math.atan2(y1 - cy, x1 - cx)
    b = math.atan2(y2 - cy, x2 - cx)
    if turn > 0:
        if b <= a:
            b += 2 * math.pi
        return b - a
    if a <= b:
        a += 2 * math.pi
    return b - a


def _inside(side: int, turn: int) -> bool:
    """LinuxCNC's ``TOOL_INSIDE_ARC``."""
    return side * turn > 0


class Compensation:
    """The cutter-compensation state of one program run (``_State.comp``)."""

    def __init__(self):
        self.side = 0  # LEFT, RIGHT, 0: off
        self.radius = 0.0  # [m], >= 0
        self.first = True  # LinuxCNC's cutter_comp_firstmove
        self.programmed: list[float] | None = None  # the programmed (uncompensated) point [m]
        self.exit_base: list[float] | None = None  # after G40: the next move's base point
        self.arc_not_allowed = False
        self.pending: list[_Pending] = []
        self.endpoint: tuple[float, float] | None = None  # LinuxCNC's endpoint (valid or None)
        self.idx = _PLANES[17][0]
        #: LinuxCNC's arc-trim tolerance: 0.0254 (mm) or 0.001 (inch), compared with a sweep
        #: [rad] in ``move_endpoint_and_flush``; and its 0.01-unit radius check [m].
        self.sweep_tol = 0.0254
        self.radius_tol = 1e-5

    # -- modes ------------------------------------------------------------------------------
    @property
    def active(self) -> bool:
        return self.side != 0 and self.radius > 0.0

    def turn_on(self, st, code10: int, w: Word, dw: Word | None, lw: Word | None, cfg, prog,
                file: str, lineno: int) -> None:
        """G41/G42/G41.1/G42.1 (``convert_cutter_compensation_on``)."""
        name = f"G{code10 // 10}" + (".1" if code10 % 10 else "")
        if st.plane == 19:
            raise GCodeError(file, lineno, w.column, w.text, "cutter radius compensation allowed "
                             "only in XY, XZ planes (G17, G18; LinuxCNC's), not G19")
        if self.side != 0:
            raise GCodeError(file, lineno, w.column, w.text, "cannot turn cutter radius comp on "
                             "when on (G40 first)")
        side = LEFT if code10 in (410, 411) else RIGHT
        if code10 % 10:  # G41.1/G42.1 D<diameter> [L<orientation>]
            if dw is None:
                raise GCodeError(file, lineno, w.column, w.text, f"{name} with no D word (the "
                                 "tool diameter)")
            if not math.isfinite(dw.value * st.units):
                raise GCodeError(file, lineno, dw.column, dw.text, "diameter out of range")
            if lw is not None:
                if st.plane != 18:
                    raise GCodeError(file, lineno, lw.column, lw.text, f"{name} with L word, "
                                     "but plane is not G18 (L: a lathe tool's orientation)")
                raise GCodeError(file, lineno, lw.column, lw.text, "unsupported: lathe tool "
                                 "orientation L (tool nose compensation)")
            radius = dw.value * st.units / 2.0
        else:
            radius = self._table_radius(st, name, w, dw, cfg, prog, file, lineno)
        if radius < 0.0:  # LinuxCNC: a negative radius swaps the side
            radius, side = -radius, -side
        self.side, self.radius, self.first = side, radius, True
        self.programmed, self.exit_base, self.arc_not_allowed = None, None, False
        self.idx = _PLANES[st.plane][0]
        self.sweep_tol = 0.001 if st.units == INCH else 0.0254
        self.radius_tol = 0.01 * st.units

    def _table_radius(self, st, name, w, dw, cfg, prog, file, lineno) -> float:
        tool = st.loaded  # D0 or no D: the tool in the spindle (LinuxCNC's non-random changer)
        where = w
        if dw is not None:
            d = round(dw.value)
            if abs(d - dw.value) >= 1e-4:
                raise GCodeError(file, lineno, dw.column, dw.text, f"{name} requires D word to "
                                 "be a whole number (a tool number; G41.1/G42.1 take a diameter)")
            if d < 0:
                raise GCodeError(file, lineno, dw.column, dw.text, "negative D word tool radius "
                                 "index used")
            where = dw
            if d != 0:
                tool = d
        if tool is None or (tool == 0 and dw is None):
            prog.warn(f"{name} no tool", lineno, f"{name} with no tool loaded (no T.. M6) and no "
                      "D: tool radius 0, the path is not offset (LinuxCNC's)")
            return 0.0
        table = cfg.table
        if table is None:
            if cfg.fresh:
                prog.warn(f"{name} T{tool}", lineno, f"{name} T{tool}: tool radius 0 (a fresh "
                          "tool table)")
                return 0.0
            raise GCodeError(file, lineno, where.column, where.text, f"{name} needs the radius "
                             f"of tool T{tool}: pass a tool table (--tool-table FILE), or give "
                             "the diameter with G41.1/G42.1 D")
        entry = table.tools.get(tool)
        if entry is None:
            raise GCodeError(file, lineno, where.column, where.text, f"requested tool T{tool} "
                             f"not found in the tool table {table.file} (tools: "
                             f"{sorted(table.tools)[:20]})")
        if entry.orientation not in (0, 9):
            if st.plane != 18:
                raise GCodeError(file, lineno, where.column, where.text, f"{name} with lathe "
                                 f"tool (T{tool} orientation Q{entry.orientation}), but plane is "
                                 "not G18")
            raise GCodeError(file, lineno, where.column, where.text, "unsupported: lathe tool "
                             f"orientation Q{entry.orientation} (tool nose compensation)")
        return entry.diameter / 2.0

    def turn_off(self, st, w: Word, file: str, lineno: int, prog) -> None:
        """G40 (``convert_cutter_compensation_off``): the queue ends where it is; the next move
        starts from the offset end, with the programmed point as its base, and is straight."""
        if self.active and not self.first:
            self._flush_here((st, w, w.column, file, lineno, prog))
            self.endpoint = None
            self.exit_base = list(self.programmed)
            self.arc_not_allowed = True
        self.side, self.first = 0, True

    def stop(self, st, end: bool, w: Word, file: str, lineno: int, prog) -> None:
        """M0/M1 (and M2/M30: ``end``, which also turn compensation off): the queue is flushed
        where it is (``convert_stop``)."""
        if st.pos is not None:
            self._flush_here((st, w, w.column, file, lineno, prog))
        self.endpoint = None
        if end:
            self.side, self.first, self.exit_base, self.arc_not_allowed = 0, True, None, False

    def _flush_here(self, ctx) -> None:
        cx, cy = self._uv(ctx[0].pos)
        self._move_endpoint_and_flush(ctx, cx, cy)

    def check(self, st, codes: set, gword: dict, io: Word | None, file: str, lineno: int,
              before: bool) -> None:
        """The codes LinuxCNC refuses while compensation is on: ``before`` the line's G40/G41
        step (M62-M68, units, plane: LinuxCNC runs them first), else after it (work systems,
        path control, G92, G28/G30, G53)."""
        if self.side == 0:
            return

        def refuse(w, what):
            raise GCodeError(file, lineno, w.column, w.text, f"cannot {what} with cutter radius "
                             "compensation on (G40 first)")

        if before:
            if io is not None:
                refuse(io, f"use M{int(io.value)} (motion I/O)")
            for c in (200, 210):
                if c in codes:
                    refuse(gword[c], "change units")
            for c in (170, 180, 190):
                if c in codes and c // 10 != st.plane:
                    refuse(gword[c], "change planes")
            return
        after = [(920, "change axis offsets"), (921, "change axis offsets"), (280, "use G28"),
                 (300, "use G30"), (610, "change control mode"), (611, "change control mode"),
                 (640, "change control mode")]
        after += [(c, "change coordinate systems") for c in _WORK_SYSTEMS]
        for c, what in after:
            if c in codes:
                refuse(gword[c], what)
        if 530 in codes and self.active:
            refuse(gword[530], "use G53")

    def refuse_cycle(self, w: Word, file: str, lineno: int) -> None:
        if self.side != 0:
            raise GCodeError(file, lineno, w.column, w.text, "cannot use canned cycles with "
                             "cutter compensation on (G40 first)")

    def base(self, pos):
        """The point the unprogrammed and incremental axes of a move start from (LinuxCNC's
        ``find_ends``: the programmed point in the plane once the entry is made)."""
        ref = self.programmed if (self.side and not self.first) else self.exit_base
        if ref is None or pos is None:
            return pos
        i1, i2, _ = self.idx
        out = list(pos)
        out[i1], out[i2] = ref[i1], ref[i2]
        return out

    # -- moves ------------------------------------------------------------------------------
    def motion(self, st, motion: int, target: list[float], params: dict, w: Word, col: int,
               file: str, lineno: int, prog) -> bool:
        """A G0-G3 move: True when compensated here (added to ``prog``), False when the caller
        adds it as programmed (compensation off or radius 0)."""
        if not self.active:
            if self.arc_not_allowed and motion in (2, 3):
                raise GCodeError(file, lineno, w.column, w.text, "the move just after exiting "
                                 "cutter compensation mode must be straight, not an arc")
            if motion in (0, 1):
                self.exit_base, self.arc_not_allowed = None, False
            return False
        ctx = (st, w, col, file, lineno, prog)
        if motion in (0, 1):
            (self._straight1 if self.first else self._straight2)(ctx, motion, target)
        else:
            (self._arc1 if self.first else self._arc2)(ctx, target, params)
        self.programmed = list(target)
        return True

    def _err(self, ctx, message: str) -> GCodeError:
        _, w, _, file, lineno, _ = ctx
        return GCodeError(file, lineno, w.column, w.text, f"{message}; tool radius "
                          f"{self.radius * 1e3:.4g} mm")

    def _uv(self, p) -> tuple[float, float]:
        i1, i2, _ = self.idx
        return p[i1], p[i2]

    def _point(self, u: float, v: float, normal: float) -> list[float]:
        i1, i2, i3 = self.idx
        p = [0.0, 0.0, 0.0]
        p[i1], p[i2], p[i3] = u, v, normal
        return p

    def _add_line(self, ctx, a, b, rapid: bool) -> int | None:
        st, _, col, _, lineno, prog = ctx
        if math.dist(a, b) < 1e-12:
            return None
        prog.add(a, b, st.feed, lineno, col, rapid, tol=math.nan if rapid else st.blend)
        return prog.n - 1

    def _add_arc(self, ctx, a, b, center, turn: int, ref: float | None = None) -> int | None:
        st, _, col, _, lineno, prog = ctx
        if math.dist(a, b) < 1e-12 and ref is None:
            return None
        seg = self._arc_segment(ctx, a, b, center, turn, ref)
        prog.add(a, b, st.feed, lineno, col, False, seg, tol=st.blend)
        return prog.n - 1

    def _arc_segment(self, ctx, a, b, center, turn: int, ref: float | None) -> Segment:
        """The arc (a spiral if the radii differ past round-off) from a to b [m] about the
        plane centre, turning ``turn``; ``ref``: the sweep to be nearest to (a full turn or
        not), else LinuxCNC's ``find_turn``."""
        i1, i2, i3 = self.idx
        n = np.zeros(3)
        n[i3] = 1.0
        a3, b3 = np.array(a, dtype=float), np.array(b, dtype=float)
        c3 = a3.copy()
        c3[i1], c3[i2] = center
        ra = a3 - c3
        rb = b3 - c3
        rb -= (rb @ n) * n
        r0, r1 = float(np.linalg.norm(ra)), float(np.linalg.norm(rb))
        if not (r0 > 1e-12 and r1 > 1e-12):
            raise self._err(ctx, "cutter compensation made an arc of no radius")
        e1 = ra / r0
        e2 = np.cross(n, e1)
        th = math.atan2(float(rb @ e2), float(rb @ e1))
        if ref is None:
            ang = _find_turn(a3[i1], a3[i2], center[0], center[1], turn, b3[i1], b3[i2])
        else:  # the branch of the right sign nearest to the reference sweep
            cands = [th + k * 2 * math.pi for k in (-1, 0, 1)]
            cands = [x for x in cands if x * turn > 0] or [turn * 2 * math.pi]
            ang = min(cands, key=lambda x: abs(x - ref))
        rise = float((b3 - a3) @ n)
        try:
            if abs(r1 - r0) <= 1e-12 + 8 * np.finfo(float).eps * r0:
                return Arc(c3, r0, e1, e2, float(ang), rise)
            return Spiral(c3, r0, r1, e1, e2, float(ang), rise)
        except ParameterError as exc:
            raise self._err(ctx, f"cutter compensation made a degenerate arc: {exc}") from exc

    def _move_endpoint_and_flush(self, ctx, x: float, y: float) -> None:
        """LinuxCNC's ``move_endpoint_and_flush``: the queued moves now end at (x, y) in the
        plane; a line that would reverse, or an arc that would sweep further, gouges."""
        st, prog = ctx[0], ctx[5]
        if not self.pending:
            return
        i1, i2, _ = self.idx
        drop = []
        late = []  # lines of no length that the trim gives a length: added after
        for j, p in enumerate(self.pending):
            if p.k is None:
                a, b = list(p.at), list(p.at)
                src = ctx[4]
            else:
                a, b = prog.ab_of(p.k)
                src = int(prog.line_of(p.k))
            if j > 0:  # a Z-only move after the first: it starts where the first now ends
                a[i1], a[i2] = x, y
            new_b = list(b)
            new_b[i1], new_b[i2] = x, y
            if p.arc:
                cx, cy = p.center
                r1 = math.hypot(b[i1] - cx, b[i2] - cy)
                r2 = math.hypot(x - cx, y - cy)
                l2 = _find_turn(a[i1], a[i2], cx, cy, p.turn, x, y)
                if abs(r1 - r2) > self.radius_tol:
                    raise self._err(ctx, "cutter compensation generated an invalid arc (radii "
                                    f"{r1 * 1e3:.4f} and {r2 * 1e3:.4f} mm)")
                if p.sweep != 0.0 and self.endpoint is not None and \
                        abs(l2) > abs(p.sweep) + self.sweep_tol:
                    raise self._err(ctx, "arc move in concave corner cannot be reached by the "
                                    f"tool without gouging (the arc of line {src})")
                seg = self._arc_segment(ctx, a, new_b, p.center, p.turn, l2)
                prog.replace_block(p.k, a, new_b, seg)
            else:
                if self.endpoint is not None:
                    x2, y2 = x - self.endpoint[0], y - self.endpoint[1]
                    if p.d[0] * x2 + p.d[1] * y2 < 0:
                        kind = "straight traverse" if p.rapid else "straight feed"
                        raise self._err(ctx, f"{kind} in concave corner cannot be reached by the "
                                        f"tool without gouging (the move of line {src})")
                if p.k is None:
                    if math.dist(a, new_b) >= 1e-12:
                        late.append((a, new_b, p.rapid))
                elif math.dist(a, new_b) < 1e-12:
                    drop.append(p.k)
                else:
                    prog.replace_block(p.k, a, new_b, None)
        for k in reversed(drop):
            prog.drop_block(k)
        for a, b, rapid in late:
            self._add_line(ctx, a, b, rapid)
        self.pending = []
        self.endpoint = (x, y)
        pos = list(st.pos)
        pos[i1], pos[i2] = x, y
        st.pos = pos

    def _straight1(self, ctx, move: int, target) -> None:
        """``convert_straight_comp1``: the entry line."""
        st = ctx[0]
        cx, cy = self._uv(st.pos)
        px, py = self._uv(target)
        distance = math.hypot(px - cx, py - cy)
        if distance <= self.radius:
            raise self._err(ctx, f"length of cutter compensation entry move "
                            f"({distance * 1e3:.4g} mm in the plane) is not greater than the "
                            "tool radius")
        alpha = math.atan2(py - cy, px - cx) + self.side * _PI2
        end = self._point(px + self.radius * math.cos(alpha), py + self.radius * math.sin(alpha),
                          target[self.idx[2]])
        self.endpoint = (cx, cy)
        k = self._add_line(ctx, st.pos, end, move == 0)
        self.pending = [_Pending(k, False, move == 0, (math.cos(alpha), math.sin(alpha)),
                                 at=list(end))]
        self.first = False
        st.pos = end

    def _straight2(self, ctx, move: int, target) -> None:
        """``convert_straight_comp2``: a line after the entry."""
        st = ctx[0]
        r, side = self.radius, self.side
        i3 = self.idx[2]
        cx, cy = self._uv(st.pos)
        cz = st.pos[i3]
        opx, opy = self._uv(self.programmed)
        px, py = self._uv(target)
        pz = target[i3]
        if px == opx and py == opy:  # no motion in the plane: queued after the others
            end = self._point(cx, cy, pz)
            k = self._add_line(ctx, st.pos, end, move == 0)
            self.pending.append(_Pending(k, False, move == 0, (0.0, 0.0), at=list(end)))
            st.pos = end
            return
        small = TOLERANCE_CONCAVE_CORNER
        theta = math.atan2(cy - opy, cx - opx)
        alpha = math.atan2(py - opy, px - opx)
        if side == LEFT:
            if theta < alpha:
                theta += 2 * math.pi
            beta = theta - alpha - _PI2
            gamma = _PI2
        else:
            if alpha < theta:
                alpha += 2 * math.pi
            beta = alpha - theta - _PI2
            gamma = -_PI2
        ex, ey = px + r * math.cos(alpha + gamma), py + r * math.sin(alpha + gamma)
        mx, my = opx + r * math.cos(alpha + gamma), opy + r * math.sin(alpha + gamma)
        front = self.pending[0] if self.pending else None
        if beta < -small or beta > math.pi + small:
            concave = True
        else:  # LinuxCNC's "h" shape: over the round part, then up next to the straight one
            concave = beta > math.pi - small and front is not None and front.arc and \
                ((side == RIGHT and front.turn > 0) or (side == LEFT and front.turn < 0))
        if not concave and beta > small:  # convex: round the corner
            self._move_endpoint_and_flush(ctx, cx, cy)
            mid = self._point(mx, my, cz)
            if move == 1:
                self._add_arc(ctx, st.pos, mid, (opx, opy), -1 if side == LEFT else 1)
            else:  # no arc traverse: a straight one (LinuxCNC's)
                self._add_line(ctx, st.pos, mid, True)
            self.endpoint = (mx, my)
            st.pos = mid
        elif concave:
            if front is None or not front.arc:  # line -> line: trim back along the last one
                halfcorner = (beta + math.pi) / 2.0
                if halfcorner == 0.0:
                    raise self._err(ctx, "zero degree inside corner is invalid for cutter "
                                    "compensation")
                retreat = r / math.tan(halfcorner)
                mx = cx + retreat * math.cos(theta + gamma)
                my = cy + retreat * math.sin(theta + gamma)
            else:  # arc -> line: the point of the offset arc where the offset line meets it
                mx, my = self._arc_line_meet(ctx, front, opx, opy, px, py)
            self._move_endpoint_and_flush(ctx, mx, my)
        else:  # straight on (collinear, or a tangent arc -> line)
            self.pending, self.endpoint = [], (cx, cy)
        end = self._point(ex, ey, pz)
        k = self._add_line(ctx, st.pos, end, move == 0)
        self.pending = [_Pending(k, False, move == 0, (px - opx, py - opy), at=list(end))]
        st.pos = end

    def _arc_line_meet(self, ctx, prev: _Pending, opx, opy, px, py) -> tuple[float, float]:
        prog = ctx[5]
        r, side = self.radius, self.side
        _, b = prog.ab_of(prev.k)
        c1, c2 = prev.center
        e1, e2 = self._uv(b)
        oldrad = math.hypot(c2 - e2, c1 - e1)
        base_dir = math.atan2(py - opy, px - opx)
        theta = base_dir + _PI2 if prev.turn > 0 else base_dir - _PI2
        phi = math.atan2(c2 - opy, c1 - opx)
        inside = _inside(side, prev.turn)
        oldrad_uncomp = oldrad + r if inside else oldrad - r
        d = oldrad_uncomp * math.cos(theta - phi)
        lval = (d - r if inside else d + r) / oldrad
        if not -1.0 <= lval <= 1.0:
            raise self._err(ctx, "arc to straight motion makes a corner the compensated tool "
                            "can't fit in without gouging")
        sgn = (-1.0 if prev.turn > 0 else 1.0) * (1.0 if inside else -1.0)
        ang = sgn * math.acos(lval) + theta + math.pi
        return c1 + oldrad * math.cos(ang), c2 + oldrad * math.sin(ang)

    def _programmed_arc(self, ctx, start, target, params):
        """The programmed arc's centre (plane) and direction, by the arcs module's rules."""
        st, w, _, file, lineno, prog = ctx
        with np.errstate(all="ignore"):
            seg = _arc(st, np.array(start, dtype=float), np.array(target, dtype=float), params,
                       w, file, lineno, prog.arc_tol)
        return self._uv(seg.center), (1 if st.motion == 3 else -1)

    def _arc1(self, ctx, target, params) -> None:
        """``convert_arc_comp1``: the entry arc."""
        st = ctx[0]
        r, side = self.radius, self.side
        cx, cy = self._uv(st.pos)
        ex, ey = self._uv(target)
        if math.hypot(ex - cx, ey - cy) <= r:
            raise self._err(ctx, "radius of cutter compensation entry arc is not greater than "
                            "the tool radius")
        (ccx, ccy), turn = self._programmed_arc(ctx, st.pos, target, params)
        if _inside(side, turn) and math.hypot(ccx - cx, ccy - cy) <= r:
            raise self._err(ctx, "tool radius not less than arc radius with comp")
        if _inside(side, turn):
            gamma = math.atan2(ccy - ey, ccx - ex)
        else:
            gamma = math.atan2(ey - ccy, ex - ccx)
        ex += r * math.cos(gamma)
        ey += r * math.sin(gamma)
        b_len = math.hypot(cy - ey, cx - ex) / 2.0
        ab_ang = math.atan2(ccy - ey, ccx - ex)
        a_ang = math.atan2(cy - ey, cx - ex) - ab_ang
        if abs(math.cos(a_ang)) < TOLERANCE_EQUAL:
            raise self._err(ctx, "tool radius not less than arc radius with comp")
        c_len = b_len / math.cos(a_ang)
        ncx, ncy = ex + c_len * math.cos(ab_ang), ey + c_len * math.sin(ab_ang)
        end = self._point(ex, ey, target[self.idx[2]])
        sweep = _find_turn(cx, cy, ncx, ncy, turn, ex, ey)
        k = self._add_arc(ctx, st.pos, end, (ncx, ncy), turn)
        self.pending = [] if k is None else [_Pending(k, True, False, center=(ncx, ncy),
                                                      turn=turn, sweep=sweep)]
        self.first = False
        st.pos = end

    def _arc2(self, ctx, target, params) -> None:
        """``convert_arc_comp2``: an arc after the entry."""
        st = ctx[0]
        r, side = self.radius, self.side
        i3 = self.idx[2]
        small = TOLERANCE_CONCAVE_CORNER
        opx, opy = self._uv(self.programmed)
        cx, cy = self._uv(st.pos)
        cz = st.pos[i3]
        start = self._point(opx, opy, cz)
        (ccx, ccy), turn = self._programmed_arc(ctx, start, target, params)
        ex, ey = self._uv(target)
        arc_radius = math.hypot(ccx - ex, ccy - ey)
        theta = math.atan2(cy - opy, cx - opx)
        theta = theta - _PI2 if side == LEFT else theta + _PI2
        delta = math.atan2(ccy - opy, ccx - opx)
        alpha = delta - _PI2 if turn > 0 else delta + _PI2
        beta = theta - alpha if side == LEFT else alpha - theta
        if beta > 1.5 * math.pi:
            beta -= 2 * math.pi
        elif beta < -_PI2:
            beta += 2 * math.pi
        inside = _inside(side, turn)
        if inside:
            gamma = math.atan2(ccy - ey, ccx - ex)
            if arc_radius <= r:
                raise self._err(ctx, f"tool radius not less than arc radius with comp (arc "
                                f"radius {arc_radius * 1e3:.4g} mm, the tool inside it)")
        else:
            gamma = math.atan2(ey - ccy, ex - ccx)
            delta += math.pi
        nx, ny = ex + r * math.cos(gamma), ey + r * math.sin(gamma)
        sweep = _find_turn(opx, opy, ccx, ccy, turn, ex, ey)
        front = self.pending[0] if self.pending else None
        if beta < -small or beta > math.pi + small or \
                (abs(beta - math.pi) < small and not inside):  # concave
            if front is None or not front.arc:  # line -> arc
                cyy = arc_radius * math.sin(beta - _PI2)
                if inside:
                    dist = arc_radius - r
                    lval = (cyy + r) / dist
                else:
                    dist = arc_radius + r
                    lval = (cyy - r) / dist
                if not -1.0 <= lval <= 1.0:
                    raise self._err(ctx, "arc move in concave corner cannot be reached by the "
                                    "tool without gouging")
                if inside:
                    ang = theta + math.asin(lval) if turn > 0 else theta - math.asin(lval)
                else:
                    ang = theta + math.pi - math.asin(lval) if turn > 0 else \
                        theta + math.pi + math.asin(lval)
                mx, my = ccx + dist * math.cos(ang), ccy + dist * math.sin(ang)
            else:  # arc -> arc: where the two offset circles meet
                prog = ctx[5]
                _, pb = prog.ab_of(front.k)
                p1, p2 = front.center
                b1, b2 = self._uv(pb)
                oldrad = math.hypot(p2 - b2, p1 - b1)
                newrad = arc_radius - r if inside else arc_radius + r
                arc_cc = math.hypot(p2 - ccy, p1 - ccx)
                if oldrad == 0 or arc_cc == 0:
                    raise self._err(ctx, "arc to arc motion is invalid because the arcs have the "
                                    "same center")
                a = (oldrad ** 2 + arc_cc ** 2 - newrad ** 2) / (2 * oldrad * arc_cc)
                if not -1.0 <= a <= 1.0:
                    raise self._err(ctx, "arc to arc motion makes a corner the compensated tool "
                                    "can't fit in without gouging")
                pullback = math.acos(a)
                cc_dir = math.atan2(ccy - p2, ccx - p1)
                if _inside(side, front.turn):
                    d = cc_dir + pullback if turn > 0 else cc_dir - pullback
                else:
                    d = cc_dir - pullback if turn > 0 else cc_dir + pullback
                mx, my = p1 + oldrad * math.cos(d), p2 + oldrad * math.sin(d)
            self._move_endpoint_and_flush(ctx, mx, my)
        elif beta > small:  # convex: an arc round the corner, then the arc
            mx, my = opx + r * math.cos(delta), opy + r * math.sin(delta)
            self.pending, self.endpoint = [], None
            mid = self._point(mx, my, cz)
            self._add_arc(ctx, st.pos, mid, (opx, opy), -1 if side == LEFT else 1)
            self.endpoint = (mx, my)
            st.pos = mid
        else:  # convex, tangent: the arc only
            self.pending, self.endpoint = [], (cx, cy)
        end = self._point(nx, ny, target[i3])
        k = self._add_arc(ctx, st.pos, end, (ccx, ccy), turn, ref=sweep)
        self.pending = [] if k is None else [_Pending(k, True, False, center=(ccx, ccy),
                                                      turn=turn, sweep=sweep)]
        st.pos = end
