"""Plant the issue-15 audit's twelve realistic one-line bugs, one at a time, in a scratch copy of
the project, and run the behaviour tests named for each (docs/mutation.md): every bug must make
them fail. The README-number tests (tests/test_readme.py) are never run: the point is that a
named behaviour test catches each bug, not the regression numbers.

    python tools/planted_bugs.py [--keep DIR]

Prints one line per bug (caught / MISSED, the seconds it took) and exits 1 if any was missed.
Nothing in the repository is modified.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: (bug, file under src/pkm_pin, the line's text, the planted text, the tests that must fail).
BUGS = [
    ("the feed ignores G20 (inches)", "reference/gcode/interpreter.py",
     "feed = feed_override * fw.value * st.units / 60.0",
     "feed = feed_override * fw.value * 1e-3 / 60.0",
     ["tests/test_behaviour.py::test_g20_feed_is_inches_per_minute"]),
    ("SimplifiedModel's default split 2/3", "models/simplified.py",
     "kinematics: DeltaKinematics, split: float = 0.5,",
     "kinematics: DeltaKinematics, split: float = 2.0 / 3.0,",
     ["tests/test_behaviour.py::test_simplified_model_default_split_is_half"]),
    ("friction sign flipped in the plant's inverse dynamics", "dynamics/plant.py",
     "extra[self._iv] = -self.friction.torque(qd)",
     "extra[self._iv] = self.friction.torque(qd)",
     ["tests/test_behaviour.py::test_inverse_dynamics_friction_is_viscous_plus_smoothed_coulomb"]),
    ("CT-ST-SMC drops its Coriolis term", "control/laws.py",
     "out = M @ (rdd + u) + C @ qd + G",
     "out = M @ (rdd + u) + G",
     ["tests/test_behaviour.py::test_ct_st_smc_law_eq19_at_nonzero_error"]),
    ("super-twisting with |s| for |s|^1/2", "control/laws.py",
     'self.g["K2"] * np.sqrt(np.abs(s)) * sg',
     'self.g["K2"] * np.abs(s) * sg',
     ["tests/test_behaviour.py::test_ff_st_smc_law_eq20_at_nonzero_error"]),
    ("Baumgarte gains set to 0", "dynamics/plant.py",
     "baumgarte: tuple[float, float] = (400.0, 40.0),",
     "baumgarte: tuple[float, float] = (0.0, 0.0),",
     ["tests/test_behaviour.py::test_baumgarte_alone_holds_the_loops_closed_without_projection"]),
    ("Baumgarte sign flipped", "dynamics/plant.py",
     "cm.m_baumgarte_parameters.Kp = float(baumgarte[0])",
     "cm.m_baumgarte_parameters.Kp = -float(baumgarte[0])",
     ["tests/test_behaviour.py::test_baumgarte_alone_holds_the_loops_closed_without_projection"]),
    ("torque saturation removed", "sim/closed_loop.py",
     "tau = np.minimum(np.maximum(tau, -lim), lim)",
     "tau = tau",
     ["tests/test_behaviour.py::test_saturation_clips_the_controller_output"]),
    ("PIDFF Ki halved", "control/laws.py",
     'out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + g["Ki"] * self.integral\n        wound',
     'out = self.ff[k] + g["Kp"] * e + g["Kd"] * ed + 0.5 * g["Ki"] * self.integral\n        wound',
     ["tests/test_behaviour.py::test_pidff_law_at_nonzero_error"]),
    ("RMSE divided by N - 1", "sim/runs.py",
     "rmse_T_mm=float(np.sqrt(np.mean(np.sum(ex**2, axis=1))) * 1e3),",
     "rmse_T_mm=float(np.sqrt(np.sum(ex**2) / (len(ex) - 1)) * 1e3),",
     ["tests/test_behaviour.py::test_metrics_on_a_hand_built_run"]),
    ("rod inertia m l^2/3 instead of m l^2/12", "description/urdfgen.py",
     "i_rod = m_rod * l_rod**2 / 12.0",
     "i_rod = m_rod * l_rod**2 / 3.0",
     ["tests/test_behaviour.py::test_rod_kinetic_energy_is_that_of_a_uniform_thin_rod",
      "tests/test_behaviour.py::test_urdf_rod_inertias_match_generated"]),
    ("the Coulomb term's smoothing changed", "dynamics/plant.py",
     "self.coulomb * np.tanh(qd_act / self.smoothing)",
     "self.coulomb * np.tanh(qd_act / (2.0 * self.smoothing))",
     ["tests/test_behaviour.py::test_inverse_dynamics_friction_is_viscous_plus_smoothed_coulomb",
      "tests/test_plant.py::test_friction_energy_balance"]),
]


def _copy(dst: Path) -> None:
    for name in ("src", "tests", "urdf"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "tools" / "robots", dst / "tools" / "robots")
    shutil.copy2(ROOT / "pyproject.toml", dst / "pyproject.toml")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", type=Path, help="scratch directory to use and keep")
    args = ap.parse_args(argv)
    if args.keep is None:
        scratch = Path(tempfile.mkdtemp(prefix="pkm_pin-planted-"))
    else:  # a fresh copy in the directory asked for
        scratch = args.keep
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
    _copy(scratch)
    env_path = str(scratch / "src")
    missed = 0
    try:
        for bug, rel, old, new, tests in BUGS:
            path = scratch / "src" / "pkm_pin" / rel
            text = path.read_text()
            if text.count(old) != 1:
                print(f"STALE   {bug}: the line is no longer in src/pkm_pin/{rel} once "
                      f"({text.count(old)} times): update tools/planted_bugs.py")
                missed += 1
                continue
            path.write_text(text.replace(old, new))
            t0 = time.perf_counter()
            # The copy's src/ first on sys.path, so the planted bug is what the tests import.
            proc = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests],
                cwd=scratch, capture_output=True, text=True,
                env={**os.environ, "PYTHONPATH": env_path})
            path.write_text(text)
            caught = proc.returncode == 1  # 1: tests failed; 0 passed; other: did not run
            if proc.returncode not in (0, 1):
                print(f"ERROR   {bug}: pytest exit {proc.returncode}\n{proc.stdout[-2000:]}")
                missed += 1
                continue
            missed += not caught
            names = ", ".join(t.split("::")[-1] for t in tests)
            print(f"{'caught' if caught else 'MISSED'}  {bug:<55} {time.perf_counter() - t0:5.1f} s"
                  f"  by {names}")
    finally:
        if args.keep is None:
            shutil.rmtree(scratch, ignore_errors=True)
    print(f"{len(BUGS) - missed} of {len(BUGS)} planted bugs caught by their named tests")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
