"""Contract tests for the second wave's features (issue 26, item 3): each states what a user
sees, with the expected value worked out by hand from the G-code standard / LinuxCNC's
documentation, the documented formula or the documented check, never read back from the code.
Written for the reviewer bugs the suite missed (docs/planted_wave2.md); each was seen failing on
its planted bug (``tools/planted_bugs.py --review --wave 2 --plus tests/test_contracts_wave2.py``)
and passing on the clean code."""

from __future__ import annotations

import numpy as np
import pytest

from pkm_pin.exceptions import GCodeError
from pkm_pin.reference.gcode import parse_program

INCH = 0.0254  # m, exact by definition


def _ends_mm(text: str, **kw) -> list[list[float]]:
    """End points [mm] of the blocks of a program."""
    return [(b.segment.end() * 1e3).tolist() for b in parse_program(text, "w.ngc", **kw)]


# -- G-code ----------------------------------------------------------------------------------

def test_g73_default_peck_clearance_is_0_05_inch_under_g20():
    # LinuxCNC (rs274ngc_pre.cc): the default peck retract is 0.050 in under G20 (1 mm under
    # G21). G73 from Z1 in, R0.1, Q0.1, Z-0.3: feed to 0.0 in, rapid up by 0.05 in = 1.27 mm.
    blocks = parse_program("G20 G90 G17\nG0 X0 Y0 Z1\nG99 G73 X0 Y0 Z-0.3 R0.1 Q0.1 F10\n",
                           "w.ngc")
    zs = [(b.rapid, round(float(b.segment.end()[2]) / INCH, 9)) for b in blocks]
    # rapid to R, feed to 0.0, rapid to 0.05, feed to -0.1, up to -0.05, feed -0.2, up -0.15,
    # feed to the bottom -0.3, rapid back to R (G99).
    assert zs == [(True, 0.1), (False, 0.0), (True, 0.05), (False, -0.1), (True, -0.05),
                      (False, -0.2), (True, -0.15), (False, -0.3), (True, 0.1)], zs


def test_g64_q_is_read_in_inches_under_g20():
    # Q is a length in the program's units: Q0.0002 in = 0.00508 mm. The middle point is
    # 0.00016 in (0.004064 mm) off the chord: within Q, so one line to (2 in, 0).
    text = "G20 G90 G17\nG0 X0 Y0 Z0\nG64 P0.001 Q0.0002\nG1 X1 Y0.00016 F10\nG1 X2 Y0\n"
    np.testing.assert_allclose(_ends_mm(text), [[2 * 25.4, 0.0, 0.0]], atol=1e-9)


def test_naive_cam_measures_the_distance_to_the_segment_not_the_line():
    # LinuxCNC's linkable(): a merged point's distance is to the SEGMENT start -> new point.
    # (0,0) -> (2,0) -> (1,0): (2,0) lies on the line through (0,0),(1,0) but 1 mm past the
    # segment's end: far beyond Q = 0.005 mm, so the excursion to X2 is kept (two lines).
    text = "G21 G90 G17\nG0 X0 Y0 Z0\nG64 P0.01 Q0.005\nG1 X2 Y0 F600\nG1 X1 Y0\n"
    np.testing.assert_allclose(_ends_mm(text), [[2.0, 0.0, 0.0], [1.0, 0.0, 0.0]], atol=1e-12)


def test_fresh_g28_goes_to_machine_zero_whatever_the_work_offset():
    # A fresh configuration's stored G28 position is machine zero (the robot base frame's
    # origin), not the program's zero: with the program zero at (100, 20, -400) mm, G28 ends
    # at (0, 0, 0) of the base frame.
    ends = _ends_mm("G21 G90\nG0 X0 Y0 Z0\nG28\n", origin=np.array([0.1, 0.02, -0.4]),
                    machine="fresh")
    np.testing.assert_allclose(ends[-1], [0.0, 0.0, 0.0], atol=1e-9)


def test_fresh_work_system_not_given_is_zero_not_g54():
    # G54 is the origin (10 mm in X); G55 is not given: a fresh configuration's G55 is 0, so
    # G55 X5 ends at X = 5 mm of the base frame (not 15, which would be G54's offset).
    ends = _ends_mm("G21 G90\nG0 X0 Y0 Z0\nG55 G1 X5 F600\n",
                    origin=np.array([0.01, 0.0, 0.0]), machine="fresh")
    np.testing.assert_allclose(ends, [[5.0, 0.0, 0.0]], atol=1e-9)


def test_minimum_feed_is_compared_in_metres_per_second():
    # The smallest feed is 1e-10 m/s (dialect.MIN_FEED). F in mm/min is F * 1e-3 / 60 m/s:
    # F0.000003 = 5e-11 m/s is below it (refused, at the F word); F0.00001 = 1.67e-10 m/s is
    # above (accepted).
    with pytest.raises(GCodeError) as err:
        parse_program("G21 G90\nG0 X0 Y0 Z0\nG1 X1 F0.000003\n", "w.ngc")
    assert (err.value.line, err.value.column) == (3, 7), str(err.value)
    assert "smallest feed" in str(err.value)
    parse_program("G21 G90\nG0 X0 Y0 Z0\nG1 X1 F0.00001\n", "w.ngc")
