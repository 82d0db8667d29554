#!/usr/bin/env python3
"""How fast the study layer refuses what it must refuse (issue 22; the figures go in
docs/security.md):

1. a ~6 kB full factorial of 1,152,000,000 cases: ``load_study`` in this process (median of 5),
   and ``pkm-pin study FILE --dry-run`` end to end (interpreter start-up included);
2. a scheduler that accepts the connection and never answers (a thread on 127.0.0.1):
   ``connect_scheduler`` in this process, and ``pkm-pin study FILE --scheduler
   tcp://127.0.0.1:PORT`` end to end;
3. an HTTP server as the scheduler, the same two ways.

Usage: PYTHONPATH=src python tools/bench_refusals.py
"""

from __future__ import annotations

import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ONE = """[study]
name = "one"
robot = "delta"
scenarios = [3]
controllers = ["pidff"]
design = "list"
cycles = 1

[[case]]
torque_limit = "unlimited"
"""


def huge_factorial() -> str:
    cats = ['torque_limit = ["paper", "unlimited"]', "payload_known = [false, true]",
            'velocity = ["lowpass-difference", "difference", "alpha-beta", "exact"]',
            'feedforward = ["sample", "hold-mean", "hold-mid"]', "delay = [0, 1]",
            'anti_windup = ["off", "clamp"]', 'split = ["1/2", "2/3"]',
            'cycle = ["widened", "1s"]']
    return ('[study]\nname = "huge"\nrobot = "delta"\nscenarios = [1, 2, 3]\n'
            'controllers = ["pidff", "ff-st-smc"]\ndesign = "full-factorial"\n\n[factors]\n'
            + "\n".join(cats) + f"\nnoise_seed = {list(range(500))}\n"
            f"encoder_noise = {[i / 8 for i in range(500)]}\n")


def cli(*argv: str) -> tuple[float, str]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "pkm_pin.ui.cli", *argv], capture_output=True,
                       text=True, timeout=600)
    return time.perf_counter() - t0, p.stderr.strip()


def serve(reply: bytes | None, life_s: float = 60.0) -> tuple[str, threading.Thread]:
    sock = socket.create_server(("127.0.0.1", 0))
    sock.settimeout(life_s)

    def run():
        with sock:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            with conn:
                conn.settimeout(life_s)
                try:
                    if reply is not None:
                        conn.recv(4096)
                        conn.sendall(reply)
                    while conn.recv(4096):
                        pass
                except OSError:
                    pass

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return f"tcp://127.0.0.1:{sock.getsockname()[1]}", t


def main() -> None:
    from pkm_pin.exceptions import ParameterError
    from pkm_pin.studies.study import load_study

    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        huge = d / "huge.toml"
        huge.write_text(huge_factorial())
        times = []
        for _ in range(5):
            t0 = time.perf_counter()
            try:
                load_study(huge)
            except ParameterError as exc:
                msg = str(exc)
            times.append(time.perf_counter() - t0)
        print(f"1. huge factorial ({huge.stat().st_size} bytes): load_study refuses in "
              f"{statistics.median(times) * 1e3:.0f} ms (median of 5): {msg}")
        wall, err = cli("study", str(huge), "--out", str(d / "o"), "--dry-run")
        print(f"   pkm-pin study --dry-run: {wall:.2f} s end to end: {err}")
        one = d / "one.toml"
        one.write_text(ONE)
        from pkm_pin.exceptions import SchedulerUnreachableError
        from pkm_pin.studies.executor import connect_scheduler

        for label, reply in (("silent scheduler", None),
                             ("HTTP server", b"HTTP/1.1 400 Bad Request\r\n\r\n")):
            addr, t = serve(reply)
            t0 = time.perf_counter()
            try:
                connect_scheduler(addr)
            except SchedulerUnreachableError:
                inside = time.perf_counter() - t0
            t.join(70)
            addr, t = serve(reply)
            wall, err = cli("study", str(one), "--out", str(d / "o2"), "--scheduler", addr)
            print(f"{2 if reply is None else 3}. {label}: connect_scheduler refuses in "
                  f"{inside:.2f} s; pkm-pin study --scheduler in {wall:.2f} s end to end "
                  f"(start-up, load and keys included): {err}")
            t.join(70)


if __name__ == "__main__":
    main()
