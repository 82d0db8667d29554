"""Canned drilling cycles G73, G81, G82, G83 (with G98/G99 and the R plane), expanded into rapid
and feed moves as LinuxCNC's interpreter expands them (``interp_cycles.cc``:
``convert_cycle``, ``convert_cycle_xy`` and its CYCLE_MACRO, ``convert_cycle_g81``/``g82``/
``g83``/``g73``), in the selected plane (G17: drilling along Z, G18 along Y, G19 along X).

Per block: R (the retract plane) is sticky within one cycle; Z (the bottom) is sticky while the
same cycle stays active; P (G82 dwell) and Q (G73/G83 peck) are sticky too; L repeats (not
sticky, L0 refused). In G91, X and Y are increments (repeated L times), R an increment from the
Z before the cycles started and Z an increment from R. Preliminary motion: when the tool is below
R it rises to R first. Each repeat: a rapid in the plane to the hole, down to R, then the cycle;
the last retract is to the initial Z under G98 (when above R) or to R under G99 (the default of a
fresh configuration). G83 retracts to R after each peck and comes back rapidly to the peck
clearance above the last depth; G73 only rises by the clearance. The clearance is the D word, or
a fresh configuration's 1 mm (0.05 in in G20 programs). Cycle moves are exact-path (no blending).
"""

from __future__ import annotations

from ...exceptions import GCodeError
from .dialect import _PLANES, INCH
from .lexer import INT_MAX, word_integer

CYCLES = (73, 81, 82, 83)
#: Most moves one cycle block may expand into (L repeats x pecks): a data file's budget.
MAX_CYCLE_MOVES = 1_000_000


def run_cycle(st, motion: int, prev_motion, axes: dict, params: dict, words: dict, file: str,
              lineno: int, first_word, traverse, feed, dwell) -> None:
    """Expand one cycle block. ``axes`` {index: Word}, ``params`` the I/J/K/R words, ``words``
    the P, Q, L, D words present, ``prev_motion`` the motion mode before this block (the
    sticky words need the same cycle); ``traverse(target)`` / ``feed(target)`` move to a point in
    the base frame [m], ``dwell(seconds)``. Positions are computed in program coordinates along
    the plane's axes (a, b in the plane, c the drilling axis), as LinuxCNC does."""
    (ia, ib, ic), _ = _PLANES[st.plane]
    letters = "XYZ"
    for letter in "IJK":
        if letter in params:
            w = params[letter]
            raise GCodeError(file, lineno, w.column, w.text, f"'{letter}' is not allowed with "
                             f"G{motion}")
    if st.pos is None:
        raise GCodeError(file, lineno, first_word.column, first_word.text, f"G{motion} before "
                         "the first move: the position is unknown (give a start position)")
    if st.feed is None:
        raise GCodeError(file, lineno, first_word.column, first_word.text,
                         "motion with no feed: program F (units per minute) first")
    same = prev_motion == motion  # the same cycle was active before this block
    u = st.units
    off = st.off
    cur = [st.pos[k] - off[k] for k in range(3)]  # program coordinates [m]
    rw = params.get("R")
    if rw is not None:
        r_raw = rw.value * u
    elif same:
        r_raw = st.cycle_r
    else:
        raise GCodeError(file, lineno, first_word.column, first_word.text, f"G{motion} needs R:"
                         " the retract plane (sticky only while the same cycle is active)")
    zw = axes.get(ic)
    if zw is None and not same:
        raise GCodeError(file, lineno, first_word.column, first_word.text, f"G{motion} needs "
                         f"{letters[ic]}: the bottom of the hole (sticky only while the same "
                         "cycle is active)")
    z_raw = zw.value * u if zw is not None else st.cycle_z
    repeats = 1
    lw = words.get("L")
    if lw is not None:
        repeats = word_integer(lw)
        if repeats is None or not 1 <= repeats <= INT_MAX:
            raise GCodeError(file, lineno, lw.column, lw.text, "L must be an integer >= 1 (the "
                             "repeats; L0 is not allowed)")
    dwell_s = None
    if motion == 82:
        pw = words.get("P")
        if pw is None and not same:
            raise GCodeError(file, lineno, first_word.column, first_word.text, "G82 needs P: "
                             "the dwell [s] at the bottom")
        dwell_s = pw.value if pw is not None else st.cycle_p
        if not dwell_s >= 0:
            raise GCodeError(file, lineno, pw.column, pw.text, "G82 P must be >= 0 [s]")
        st.cycle_p = dwell_s
    delta = clearance = None
    if motion in (73, 83):
        qw = words.get("Q")
        if qw is None and not same:
            raise GCodeError(file, lineno, first_word.column, first_word.text, f"G{motion} "
                             "needs Q: the peck depth")
        delta = qw.value * u if qw is not None else st.cycle_q
        if not delta > 0:
            raise GCodeError(file, lineno, qw.column, qw.text, f"G{motion} Q must be > 0 (the "
                             "peck depth)")
        st.cycle_q = delta
        dw = words.get("D")
        clearance = dw.value * u if dw is not None else (0.05 * INCH if u == INCH else 1e-3)
        if dw is not None and not clearance >= 0:
            raise GCodeError(file, lineno, dw.column, dw.text, "D (peck clearance) must be >= 0")
    if st.cycle_il is None:  # the Z before this series of cycles (G98's return level)
        st.cycle_il = cur[ic]
    old_c = st.cycle_il
    a, b, c_now = cur[ia], cur[ib], cur[ic]
    a_inc = b_inc = 0.0
    if st.absolute:
        r, bottom = r_raw, z_raw
        if ia in axes:
            a = axes[ia].value * u
        if ib in axes:
            b = axes[ib].value * u
    else:
        if ia in axes:
            a_inc = axes[ia].value * u
        if ib in axes:
            b_inc = axes[ib].value * u
        r = r_raw + old_c
        bottom = r + z_raw
    if r < bottom:
        w = rw or zw or first_word
        raise GCodeError(file, lineno, w.column, w.text, f"the R plane ({r / u:g}) is below the"
                         f" bottom {letters[ic]} ({bottom / u:g}) of G{motion}")
    # Counted before expanding (3 moves a peck, 4 a hole): refused within the budget's time.
    moves = repeats * (4.0 + (3.0 * ((r - bottom) / delta + 1.0) if delta is not None else 0.0))
    if not moves <= MAX_CYCLE_MOVES:
        w = lw or words.get("Q") or first_word
        size = f"about {moves:.3g}" if moves < float("inf") else "more than 1e308"
        raise GCodeError(file, lineno, w.column, w.text, f"G{motion} would expand into {size} "
                         f"moves, over the budget of {MAX_CYCLE_MOVES:g} per block")

    def at(pa, pb, pc):  # program coordinates of the plane's axes -> base frame
        p = [0.0, 0.0, 0.0]
        p[ia], p[ib], p[ic] = pa, pb, pc
        return [p[0] + off[0], p[1] + off[1], p[2] + off[2]]

    if old_c < r:  # preliminary motion: up to R first
        traverse(at(cur[ia], cur[ib], r))
        old_c = c_now = r
    clear = r if st.retract_r_plane else old_c
    for rep in range(repeats):
        a, b = a + a_inc, b + b_inc
        if rep == 0 and c_now > r:
            traverse(at(a, b, c_now))
            traverse(at(a, b, r))
        else:
            traverse(at(a, b, clear))
            if clear > r:
                traverse(at(a, b, r))
        if motion in (81, 82):
            feed(at(a, b, bottom))
            if dwell_s is not None:
                dwell(dwell_s)
        else:
            depth = r - delta
            while depth > bottom:
                feed(at(a, b, depth))
                if motion == 83:
                    traverse(at(a, b, r))
                traverse(at(a, b, depth + clearance))
                depth -= delta
            feed(at(a, b, bottom))
        traverse(at(a, b, clear))
    st.cycle_r, st.cycle_z = r_raw, z_raw
