"""A G-code error on the command line names the command's options, not the Python arguments.

The interpreter's messages end with a hint written for ``load_gcode`` (``pass work_offsets``,
``pass tool_lengths``, ``machine='fresh'``); a shell user has ``--work-offset``,
``--tool-table`` / ``--tool-length`` and ``--machine fresh`` instead, and not every command has
each (``simulate`` has no ``--tool-length`` and no ``--g28``). Each case runs the CLI's
``main`` on a program whose configuration is missing and reads its one error line.
"""

from __future__ import annotations

import pytest

from pkm_pin.ui.cli import main

CASES = [
    # (program, command, must appear, must not appear)
    ("G55 G1 X1 F600\nM2\n", ["gcode"], "(give --work-offset G55=X,Y,Z [mm])", "work_offsets"),
    ("G55 G1 X1 F600\nM2\n", ["simulate", "delta", "--out", "{out}", "--gcode"],
     "(give --work-offset G55=X,Y,Z [mm])", "work_offsets"),
    ("G1 X1 F600\nG43\nM2\n", ["gcode"],
     "(no tool table: give --tool-table FILE or --tool-length H=MM)", "tool_lengths"),
    # simulate has --tool-table only: only what it has is named
    ("G1 X1 F600\nG43\nM2\n", ["simulate", "delta", "--out", "{out}", "--gcode"],
     "(no tool table: give --tool-table FILE)", "--tool-length"),
    ("G1 X1 F600\nG28\nM2\n", ["gcode"], "(give --g28 X Y Z [mm])", "g28_position"),
    # simulate has no --g28: what it can do (--machine fresh), and where the setting is
    ("G1 X1 F600\nG28\nM2\n", ["simulate", "delta", "--out", "{out}", "--gcode"],
     "(no option of this command gives it: --machine fresh, or load_gcode's g28_position in "
     "Python)", "pass g28_position"),
    # a parameter read (#5241: G55's X) names both the option and --machine fresh
    ("#1=#5241\nG1 X1 F600\nM2\n", ["gcode"],
     "(give --work-offset G55=X,Y,Z [mm], or --machine fresh)", "machine='fresh'"),
]


@pytest.mark.parametrize(("program", "command", "want", "not_want"), CASES)
def test_gcode_errors_name_the_commands_options(tmp_path, capsys, program, command, want,
                                                not_want):
    prog = tmp_path / "p.ngc"
    prog.write_text(program)
    argv = [a.replace("{out}", str(tmp_path / "run.json")) for a in command] + [str(prog)]
    if command[0] == "gcode":
        argv = ["gcode", str(prog)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # one line, no traceback
    assert want in err[0] and not_want not in err[0], err[0]
    assert not (tmp_path / "run.json").exists()  # refused before any run file is written


def test_a_hint_of_another_kind_is_left_as_it_is(tmp_path, capsys):
    """Only the interpreter's argument hints are translated: an unreachable target's message
    (no hint) is the library's text."""
    prog = tmp_path / "p.ngc"
    prog.write_text("G1 X1000 F600\nG1 X0\nM2\n")  # 1 m off the Delta's axis: out of reach
    assert main(["simulate", "delta", "--out", str(tmp_path / "run.json"), "--gcode",
                 str(prog)]) == 2
    err = capsys.readouterr().err
    assert "outside the workspace" in err and "give --" not in err
