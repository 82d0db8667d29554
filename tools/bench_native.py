#!/usr/bin/env python3
"""How much of a plant's floor is Python: one ``constraintDynamics`` call from Python against the
same call compiled in C++ (run on demand; figures go in docs/speed.md, never in a test).

Issue 23's bounds ask for a Delta plant step of 40 us and a SPIDER4 period of 160 us, where RK4
makes 4 (Delta) or 5 (SPIDER4) ``constraintDynamics`` calls a step. Whether a compiled plant step
would reach them depends on how much of a call is the Python binding (argument conversion, the
call itself) and how much Pinocchio's algorithm. This tool measures both on the same state:

1. exports each robot's plant (the Pinocchio model, ``pin.Model.saveToBinary``; the closures;
   the proximal settings the plant's RK stages use; a state q, v and torque) to a scratch
   directory, with the acceleration Python computes there;
2. compiles ``tools/native/constraint_dynamics_bench.cpp`` against the Pinocchio headers of the
   installed ``pin`` wheel (``-O3 -march=native``; needs g++ and the ``cmeel-eigen`` headers of
   the ``bench`` extra; ~1.5 min of one core, ~3.5 min on a loaded machine; cached by the
   source's hash with ``--cache``);
3. times the Python call and the native call in alternating rounds (CPU time of each process,
   best of the rounds), and checks that the native acceleration is Python's to round-off.

    python tools/bench_native.py [--robots delta spider4] [--calls 20000] [--rounds 3]
                                 [--cache DIR]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import pkm_pin

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "constraint_dynamics_bench.cpp"
#: Pinocchio's CMake target sets these for every program built on its headers (its variant of
#: 25 joint types is past Boost.MPL's default list size).
DEFINES = ["-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12"]
FLAGS = ["-O3", "-march=native", "-DNDEBUG", "-std=c++17"]


def _cmeel_prefix() -> Path:
    here = Path(pin.__file__).resolve()
    for parent in here.parents:
        if (parent / "cmeel.prefix").is_dir():
            return parent / "cmeel.prefix"
    raise SystemExit(f"no cmeel.prefix above {here}: install the pin wheel from PyPI")


def compile_bench(cache: Path) -> Path:
    """The compiled benchmark (cached by the hash of its source, flags and compiler)."""
    prefix = _cmeel_prefix()
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        raise SystemExit(f"no Eigen headers under {prefix / 'include'}: pip install cmeel-eigen "
                         "(the bench extra: pip install '.[bench]')")
    cxx = shutil.which("g++") or shutil.which("c++")
    if cxx is None:
        raise SystemExit("no C++ compiler (g++ or c++) on PATH")
    key = hashlib.sha256(SOURCE.read_bytes() + " ".join(FLAGS + DEFINES + [cxx, pin.__version__])
                         .encode()).hexdigest()[:16]
    exe = cache / f"constraint_dynamics_bench-{key}"
    if exe.is_file():
        return exe
    cache.mkdir(parents=True, exist_ok=True)
    cmd = [cxx, *FLAGS, *DEFINES, f"-I{prefix / 'include'}", f"-I{prefix / 'include' / 'eigen3'}",
           str(SOURCE), "-o", str(exe) + ".tmp", f"-L{prefix / 'lib'}", "-lboost_serialization",
           "-lboost_filesystem", f"-Wl,-rpath,{prefix / 'lib'}"]
    print(f"compiling {SOURCE.name} (-O3 -march=native; a minute or more)...", flush=True)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        errors = [ln for ln in proc.stderr.splitlines() if "error" in ln][:5]
        raise SystemExit("compilation failed:\n" + "\n".join(errors or proc.stderr[-2000:]))
    os.replace(str(exe) + ".tmp", exe)
    print(f"compiled in {time.perf_counter() - t0:.0f} s wall", flush=True)
    return exe


def export(name: str, out: Path) -> tuple[Path, callable]:
    """Write the robot's plant at a state of motion; return the prefix and the Python call."""
    robot = pkm_pin.load_robot(name)
    plant = robot.plant
    # A state of motion: the plate at the workspace box's centre, then 20 ms of the plant under
    # its gravity-holding torque plus a small push (0.05 N m on each motor, seeded).
    centre = 0.5 * (np.asarray(robot.setup.workspace_low) + np.asarray(robot.setup.workspace_high))
    q_act = robot.ik(centre)
    zero = np.zeros(len(q_act))
    plant.reset_actuated(q_act, zero)
    tau_act = plant.inverse_dynamics(q_act, zero, zero) \
        + np.random.default_rng(0).normal(0.0, 0.05, len(q_act))
    for _ in range(20):
        plant.step(tau_act, robot.setup.control_period)
    q, v = plant.q.copy(), plant.v.copy()
    tau = plant.joint_torque(v, tau_act)
    prox = getattr(plant, "_prox_stage", None) or plant.prox
    model, data, cms, cds = plant.model, plant.data, plant.cmodels, plant.cdatas
    prefix = out / name
    model.saveToBinary(str(prefix) + ".model.bin")
    lines = [f"{len(cms)} {prox.absolute_accuracy!r} {prox.mu!r} {prox.max_iter}"]
    for cm in cms:
        M1, M2 = cm.joint1_placement, cm.joint2_placement
        vals = [6 if cm.type == pin.ContactType.CONTACT_6D else 3, cm.joint1_id, cm.joint2_id,
                *M1.rotation.flatten(), *M1.translation, *M2.rotation.flatten(), *M2.translation,
                cm.m_baumgarte_parameters.Kp, cm.m_baumgarte_parameters.Kd]
        if cm.reference_frame != pin.ReferenceFrame.LOCAL:
            raise SystemExit(f"{name}: closure in {cm.reference_frame}; the C++ side builds LOCAL")
        lines.append(" ".join(repr(float(x)) for x in vals))
    for vec in (q, v, tau):
        lines.append(" ".join(repr(float(x)) for x in vec))
    Path(str(prefix) + ".cons.txt").write_text("\n".join(lines) + "\n")
    acc = pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox).copy()
    np.savetxt(str(prefix) + ".acc.txt", acc, fmt="%.17g")

    def call():
        return pin.constraintDynamics(model, data, q, v, tau, cms, cds, prox)

    rows = sum(6 if cm.type == pin.ContactType.CONTACT_6D else 3 for cm in cms)
    print(f"{name}: nv {model.nv}, {rows} closure rows, proximal mu {prox.mu:g}, "
          f"{prox.max_iter} iterations at most")
    return prefix, call


def python_us(call, n: int) -> float:
    call()
    t0 = time.process_time()
    for _ in range(n):
        call()
    return (time.process_time() - t0) / n * 1e6


def native(exe: Path, prefix: Path, n: int) -> dict:
    proc = subprocess.run([str(exe), str(prefix), str(n)], capture_output=True, text=True,
                          check=True)
    return {k: float(v) for k, v in (ln.split() for ln in proc.stdout.splitlines())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--robots", nargs="+", default=["delta", "spider4"])
    ap.add_argument("--calls", type=int, default=20000, help="calls per timing batch")
    ap.add_argument("--rounds", type=int, default=3, help="alternating Python/native rounds")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "pkm_pin-native",
                    help="where the compiled benchmark is kept")
    args = ap.parse_args(argv)
    exe = compile_bench(args.cache)
    with tempfile.TemporaryDirectory(prefix="pkm_pin-native-") as tmp:
        for name in args.robots:
            prefix, call = export(name, Path(tmp))
            py, nat = [], []
            for _ in range(args.rounds):
                py.append(python_us(call, args.calls))
                res = native(exe, prefix, args.calls)
                nat.append(res["us_per_call"])
            p, c = min(py), min(nat)
            rel = res["max_abs_diff"] / res["max_abs_acc"]
            print(f"  constraintDynamics from Python {p:6.2f} us, compiled (-O3 -march=native) "
                  f"{c:6.2f} us: the binding is {p - c:5.2f} us ({(p - c) / p:5.1%}) of a call; "
                  f"accelerations agree to {rel:.1e} relative")
    return 0


if __name__ == "__main__":
    sys.exit(main())
