"""A G-code interpreter for reference paths, and the feed planning along them.

The supported subset is in ``docs/gcode.md``: in short, G0-G3 (IJK or R, helices, end-radius
tolerance as LinuxCNC's: a mismatched arc is a spiral ending at the programmed point), G4,
G17-G21, G28/G30 (stored positions as arguments), G40/G49 (off), G43 H (``tool_lengths``
or the tool table's Z), G41/G42/G41.1/G42.1 cutter radius compensation (``tool_table``,
LinuxCNC's rules: see :mod:`.compensation`), G53, G54-G59.3 (``work_offsets``),
G61/G61.1/G64 [P] [Q], G73/G81/G82/G83 canned cycles with G98/G99 and G80, G90/G91,
G92/G92.1, G94, F, S, T, N, M0-M9, M30, M62-M68, M100-M199,
comments, ``%`` lines; the words of a line execute in RS274NGC's order (units before the feed,
...), and a line repeats no word and no modal group, as LinuxCNC's reader. Spindle, tool,
coolant, I/O, user commands, pause and dwell are events of the plan (``plan.events``, with
line and time). ``machine="fresh"`` takes a fresh LinuxCNC configuration's data for what is
not given (warnings in ``plan.warnings``). The NGC language runs as LinuxCNC's interpreter runs
it: numbered and named parameters, expressions, O-word subroutines and control flow, (DEBUG,)
and (PRINT,) events; cutter radius compensation (G40-G42.1) takes its radii from a LinuxCNC tool
table. The other canned cycles, polar coordinates and rotary axes are refused by name.
Anything else is an error that names the file, the line, the column and the offending text.

One concern per module:

- :mod:`.lexer`: a line's words and their columns (comments, blanks, line ends);
- :mod:`.dialect`: the codes accepted, those refused by name, units and tolerances;
- :mod:`.settings`: the machine's data (work offsets, G28/G30, tool lengths), checked;
- :mod:`.program`: the interpreted blocks in compact arrays, events, located errors;
- :mod:`.interpreter`: the modal state and one block's execution in RS274NGC's order;
- :mod:`.ngc_grammar`: the NGC line's Lark grammar (parameters, expressions, O-words);
- :mod:`.expressions`: LinuxCNC's operators and functions on the grammar's trees;
- :mod:`.parameters`: numbered and named parameters, the state's standard entries;
- :mod:`.control`: the NGC lines run, the O-words' control flow, its caps;
- :mod:`.arcs`: G2/G3 geometry and LinuxCNC's end-radius tolerance;
- :mod:`.cycles`: canned cycles G73, G81-G83 expanded into moves;
- :mod:`.compensation`: cutter radius compensation G40-G42.1, LinuxCNC's algorithm;
- :mod:`.tooltable`: LinuxCNC's tool-table format, read and checked;
- :mod:`.naivecam`: G64 Q, LinuxCNC's merging of nearly collinear G1 points;
- :mod:`.limits`, :mod:`.feed`: the machine's Cartesian limits and the feed planning;
- :mod:`.blending`: G64 corners rounded by clothoid pairs;
- :mod:`.plan`: the plan of a program, its pieces built on access;
- :mod:`.workspace`: every sample reachable by the robot, vectorised;
- :mod:`.loading`: files and texts parsed, checked and planned; the shipped programs.

Hostile input: lines end at \\n, \\r\\n or \\r only (form feeds and the other Unicode line
breaks of ``str.splitlines`` are blanks, so line numbers stay right); a number, coordinate, arc
or time law that is not finite is a located error; a file that is not UTF-8 is read as latin-1
and a byte >= 0x80 outside a comment names its line and column. Size: blocks are kept in arrays,
the workspace check is vectorised over all samples (one ``ik`` call only to word the error),
and the plan's pieces are built on access, so parse + check + plan are linear (1e6 lines: see
``tools/bench_gcode.py``).
"""

from __future__ import annotations

# The public names; the private ones re-exported (``X as X``) are those the tests examine.
from ..trajectory import peak_cartesian
from .blending import _BlendedChunk as _BlendedChunk
from .dialect import ARC_TOLERANCE, ARC_TOLERANCE_INCH, ARC_TOLERANCE_MM, BLEND_TOLERANCE, INCH
from .feed import _LAW_FIELDS as _LAW_FIELDS
from .feed import _double_s_many as _double_s_many
from .feed import plan_chunk, plan_program
from .interpreter import parse_program
from .lexer import Word, lex_line
from .limits import MachineLimits
from .loading import (
    PROGRAMS_DIR,
    load_gcode,
    plan_text,
    program_path,
    scan_unsupported,
    shipped_programs,
)
from .program import Block
from .tooltable import Tool, ToolTable, parse_tool_table, read_tool_table
from .workspace import _reach_failures as _reach_failures
from .workspace import check_workspace

__all__ = [
    "ARC_TOLERANCE",
    "ARC_TOLERANCE_INCH",
    "ARC_TOLERANCE_MM",
    "BLEND_TOLERANCE",
    "INCH",
    "PROGRAMS_DIR",
    "Block",
    "MachineLimits",
    "Tool",
    "ToolTable",
    "Word",
    "check_workspace",
    "lex_line",
    "load_gcode",
    "parse_program",
    "parse_tool_table",
    "peak_cartesian",
    "plan_chunk",
    "plan_program",
    "plan_text",
    "program_path",
    "read_tool_table",
    "scan_unsupported",
    "shipped_programs",
]
