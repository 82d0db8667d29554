"""Reviewer-written one-line bugs in issue 25's feature (any closed-loop robot), planted one at a
time in a scratch copy of the project, against the closed-loop tests (issue 26 item 3).

The reviewer read only src/, docs/, urdf/ and tools/, never tests/: the bugs are the kind a person
writes in this code (a sign, a transposed matrix, a wrong slice or axis, a swapped argument, a
dropped term, max for sum, a path check that can be bypassed), each seen to change what a user
gets (a `pkm-pin check` figure, a torque, a Jacobian, a loaded tree, a replay) before it was kept.

    python tools/planted_bugs_issue25.py [--only SUBSTRING]

For each bug: copy src/ tests/ urdf/ tools/ pyproject.toml to a scratch directory, plant the bug
(its old text must occur exactly once in the file), run

    python -m pytest -x -q -p no:cacheprovider tests/test_closed_loop_robots.py
        tests/test_plant.py tests/test_spider4.py

with PYTHONPATH=<scratch>/src (600 s timeout), and print caught / MISSED with the first failing
test. Ends with the tally; exits 1 if any bug was missed. Nothing in the repository is modified.

Measured on 2026-12-16 (commit 5059320's tests, before any test was added for these bugs):
21 of 31 caught (about 17 min on a shared 2-core machine). Missed: the '6D' case of Extended
URDF types, the UJOINT axis order, the 6d type of our TOML, both residual norms' row slices,
the angular closure bias (zero on planar robots), ExactModel.G's sign, sigma_min, the swing's
closure drift aggregation, and `check --json -` stdout.
Dropped as equivalent when verified: crba's upper triangle (Pinocchio 4.1 fills the whole
matrix) and the MJCF closure placement copy-paste (the symmetric five-bar's two anchors agree
to 2e-13 m).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ["tests/test_closed_loop_robots.py", "tests/test_plant.py", "tests/test_spider4.py"]
TIMEOUT_S = 600

#: (feature, what the bug does, file under src/pkm_pin, the exact old text, the planted text).
BUGS = [
    # -- formats: Extended URDF YAML and MJCF loaders ----------------------------------------
    ("formats", "Extended URDF loop type compared case-sensitively: the collection's '6D'/'3D' "
     "refused", "description/formats.py",
     "if not isinstance(kind, str) or kind.lower() not in _EXT_TYPES:",
     "if not isinstance(kind, str) or kind not in _EXT_TYPES:"),
    ("formats", "UJOINT_AB substitution builds the two revolutes in the order B, A",
     "description/formats.py",
     "a, b = _UJOINT.fullmatch(kind).groups()",
     "b, a = _UJOINT.fullmatch(kind).groups()"),
    ("formats", "MJCF: the worldbody's bodies wrapped only when more than two (off by one): a "
     "two-armed robot loses its second arm", "description/formats.py",
     "if len(bodies) > 1:",
     "if len(bodies) > 2:"),
    # -- sidefile: the 6d closure type in our TOML --------------------------------------------
    ("sidefile", "the closure's type dropped when read: a 6d closure becomes a point (default)",
     "description/sidefile.py",
     'closures.append(ClosureSpec(entry["name"], entry["frame1"], entry["frame2"],\n'
     '                                    entry["type"]))',
     'closures.append(ClosureSpec(entry["name"], entry["frame1"], entry["frame2"]))'),
    # -- mechanism: 6d closure rows ------------------------------------------------------------
    ("mechanism", "6d orientation residual log3(R1ᵀ R2) (frame-1 error, opposite sign) instead "
     "of the world log3(R1 R2ᵀ) the Jacobian differentiates", "dynamics/mechanism.py",
     "out.append(pin.log3(of[a].rotation @ of[b].rotation.T))",
     "out.append(pin.log3(of[a].rotation.T @ of[b].rotation))"),
    # The three below were rewritten after the merge with the speed branch, whose
    # residual_norm replaced the stacked one (same bugs, on the code as it now stands).
    ("mechanism", "the angle error of a 6d closure takes its position rows too (m and rad "
     "mixed)", "dynamics/mechanism.py",
     "out.append(np.linalg.norm(r[i + 3:i + rows]) if rows == 6 else 0.0)",
     "out.append(np.linalg.norm(r[i:i + rows]) if rows == 6 else 0.0)"),
    ("mechanism", "residual_norm sums the closures' errors instead of their max",
     "dynamics/mechanism.py",
     "worst = max(worst, float(d @ d))",
     "worst = worst + float(d @ d)"),
    ("mechanism", "angle_residual_norm returns the position errors (rows 0-2 for 3-5)",
     "dynamics/mechanism.py",
     "out.append(np.linalg.norm(r[i + 3:i + rows]) if rows == 6 else 0.0)",
     "out.append(np.linalg.norm(r[i:i + 3]) if rows == 6 else 0.0)"),
    ("mechanism", "closure_bias of a 6d closure drops frame 2's angular acceleration",
     "dynamics/mechanism.py",
     "out.append(aa.angular - ab.angular)",
     "out.append(aa.angular)"),
    ("mechanism", "rigid_constraint_models: '6D' for '6d', every 6d closure simulated as a point",
     "dynamics/mechanism.py",
     'kind = pin.ContactType.CONTACT_6D if c.type == "6d" else pin.ContactType.CONTACT_3D',
     'kind = pin.ContactType.CONTACT_6D if c.type == "6D" else pin.ContactType.CONTACT_3D'),
    ("mechanism", "rigid_constraint_models: frame 2's placement on joint 1 (swapped argument)",
     "dynamics/mechanism.py",
     "F1.parentJoint, F1.placement, F2.parentJoint,",
     "F1.parentJoint, F2.placement, F2.parentJoint,"),
    # -- generic: assembly, T, FK/Jacobian/IK, the exact model ---------------------------------
    ("generic", "assembly holds the actuated joints by their q index, not their v index (wrong "
     "where a ball joint comes first)", "models/generic.py",
     "free[mech.idx_v_act] = False",
     "free[mech.idx_q_act] = False"),
    ("generic", "velocity map T = W (Wᵀ S)⁺: the matrix transposed", "models/generic.py",
     "return W @ np.linalg.pinv(self.mech.S.T @ W, rcond=1e-10)",
     "return W @ np.linalg.pinv(W.T @ self.mech.S, rcond=1e-10)"),
    ("generic", "frame Jacobian rows taken from the end (Pinocchio's twist is [v; ω], not "
     "[ω; v]): FK Jacobian gives angular rows", "models/generic.py",
     "Jf = pin.getFrameJacobian(self.model, self.data, fid, LWA)[:rows]",
     "Jf = pin.getFrameJacobian(self.model, self.data, fid, LWA)[-rows:]"),
    ("generic", "WORLD for LOCAL_WORLD_ALIGNED in the generic model (frame Jacobian, Ṫ)",
     "models/generic.py",
     "LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED",
     "LWA = pin.ReferenceFrame.WORLD"),
    ("generic", "IK error sign flipped (fk - X)", "models/generic.py",
     "e = X - self.fk(qa)",
     "e = self.fk(qa) - X"),
    ("generic", "Ṫ drops the projector (I - T Sᵀ)", "models/generic.py",
     "return -P @ np.linalg.lstsq(Jc, Jd @ T, rcond=1e-12)[0]",
     "return -np.linalg.lstsq(Jc, Jd @ T, rcond=1e-12)[0]"),
    ("generic", "J̇_c = J̇_1 + J̇_2 (sign of frame 2's time variation)", "models/generic.py",
     "- pin.getFrameJacobianTimeVariation(m, d, b, LWA))[:n]",
     "+ pin.getFrameJacobianTimeVariation(m, d, b, LWA))[:n]"),
    ("generic", "C_a drops Tᵀ M Ṫ", "models/generic.py",
     "return T.T @ Mt @ T, T.T @ (Mt @ Td + Ct @ T), T.T @ g",
     "return T.T @ Mt @ T, T.T @ (Ct @ T), T.T @ g"),
    ("generic", "G_a sign flipped in ExactModel.G", "models/generic.py",
     "return T.T @ pin.computeGeneralizedGravity(self.model, self.data, qt)",
     "return -T.T @ pin.computeGeneralizedGravity(self.model, self.data, qt)"),
    # -- structure: pkm-pin check's figures ----------------------------------------------------
    ("structure", "'parameterised' compares the rank with the actuator count, not the mobility",
     "models/structure.py",
     "parameterised = ra == mobility",
     "parameterised = ra == mech.n_act"),
    ("structure", "mobility counted as nv - rows (Grübler's count) instead of nv - rank(J_c)",
     "models/structure.py",
     "mobility = mech.model.nv - rank",
     "mobility = mech.model.nv - mech.n_rows"),
    ("structure", "actuation redundancy m - n_act (sign)", "models/structure.py",
     "actuation_redundancy=mech.n_act - mobility if parameterised else 0,",
     "actuation_redundancy=mobility - mech.n_act if parameterised else 0,"),
    ("structure", "the largest singular value reported as the smallest", "models/structure.py",
     "actuation_sigma_min=float(sa[min(mobility, sa.size) - 1]) if mobility and sa.size",
     "actuation_sigma_min=float(sa[0]) if mobility and sa.size"),
    ("structure", "redundant rows: Gram-Schmidt stores the raw row, not its orthogonal residual",
     "models/structure.py",
     "basis = np.vstack([basis, resid / np.linalg.norm(resid)])",
     "basis = np.vstack([basis, row / np.linalg.norm(row)])"),
    ("structure", "swing energy summed over the wrong axis (over time, not K + V)",
     "models/structure.py",
     "total = energy.sum(axis=1)",
     "total = energy.sum(axis=0)"),
    ("structure", "swing closure drift: the last step's, not the largest", "models/structure.py",
     "rep.swing_closure_drift_m = float(drift.max())",
     "rep.swing_closure_drift_m = float(drift[-1])"),
    # -- replay: mesh path confinement ---------------------------------------------------------
    ("replay", "mesh path not resolved before the folder test: '../x.stl' and links out of the "
     "folder are opened", "ui/viz_closed_loop.py",
     "full = (folder / path).resolve()",
     "full = folder / path"),
    ("replay", "the scheme test on the raw name, not on the path left once package:/// is "
     "stripped: every mesh of the robot's own package is left out", "ui/viz_closed_loop.py",
     'if "://" in rel or path.is_absolute():',
     'if "://" in name or path.is_absolute():'),
    # -- the check command ---------------------------------------------------------------------
    ("check cli", "--json - also prints the text report: stdout is no longer JSON",
     "ui/cli.py",
     'if not args.json or (args.json != "-" and not args.quiet):',
     "if not args.json or not args.quiet:"),
    ("check cli", "--swing-step default 2.5e-3 s (a ms/s slip of the documented 0.25 ms)",
     "ui/cli.py",
     'p.add_argument("--swing-step", type=float, default=2.5e-4, metavar="H",',
     'p.add_argument("--swing-step", type=float, default=2.5e-3, metavar="H",'),
]


def copy_project(dst: Path) -> None:
    """src/ tests/ urdf/ tools/ and pyproject.toml of the repository into ``dst``."""
    for name in ("src", "tests", "urdf", "tools"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy2(ROOT / "pyproject.toml", dst / "pyproject.toml")


def plant(scratch: Path, rel: str, old: str, new: str) -> str:
    """Plant one bug in the scratch copy; returns the file's original text.

    Raises:
        ValueError: the old text does not occur exactly once (the bug list is stale).
    """
    path = scratch / "src" / "pkm_pin" / rel
    text = path.read_text(encoding="utf-8")
    if text.count(old) != 1:
        raise ValueError(f"src/pkm_pin/{rel}: the old text occurs {text.count(old)} times, "
                         "not once: update tools/planted_bugs_issue25.py")
    path.write_text(text.replace(old, new), encoding="utf-8")
    return text


def first_failure(out: str) -> str:
    """The first failing test's name in pytest -q output ('' if none named)."""
    m = re.search(r"^(?:FAILED|ERROR) (\S+)", out, re.MULTILINE)
    return m.group(1) if m else ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", help="run only the bugs whose description contains this")
    args = ap.parse_args(argv)
    bugs = [b for b in BUGS if args.only is None or args.only in b[1]]
    caught = 0
    with tempfile.TemporaryDirectory(prefix="pkm_pin-planted25-") as tmp:
        for k, (feature, desc, rel, old, new) in enumerate(bugs, 1):
            scratch = Path(tmp) / f"bug{k:02d}"
            copy_project(scratch)
            t0 = time.perf_counter()
            try:
                plant(scratch, rel, old, new)
            except ValueError as exc:
                print(f"STALE   [{feature}] {desc}: {exc}", flush=True)
                shutil.rmtree(scratch, ignore_errors=True)
                continue
            try:
                proc = subprocess.run(
                    [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
                     *TESTS], cwd=scratch, capture_output=True, text=True, timeout=TIMEOUT_S,
                    env={**os.environ, "PYTHONPATH": str(scratch / "src")})
                rc, out = proc.returncode, proc.stdout
            except subprocess.TimeoutExpired:
                rc, out = -1, ""
            dt = time.perf_counter() - t0
            if rc == 1:
                caught += 1
                print(f"caught  [{feature}] {desc} ({dt:.0f} s) by {first_failure(out)}",
                      flush=True)
            elif rc == 0:
                print(f"MISSED  [{feature}] {desc} ({dt:.0f} s)", flush=True)
            else:
                print(f"ERROR   [{feature}] {desc}: pytest exit {rc} ({dt:.0f} s)\n"
                      f"{out[-1500:]}", flush=True)
            shutil.rmtree(scratch, ignore_errors=True)
    print(f"{caught} of {len(bugs)} planted bugs caught")
    return 0 if caught == len(bugs) else 1


if __name__ == "__main__":
    sys.exit(main())
