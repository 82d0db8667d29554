"""Studies as data and their execution (cache, Dask); the readings are in test_reading.py."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pkm_pin.exceptions import SchedulerUnreachableError, UnknownNameError
from pkm_pin.sim.reading import Reading
from pkm_pin.studies.executor import CaseCache, run_cases
from pkm_pin.studies.robustness import summarize
from pkm_pin.studies.study import CaseSpec, load_study, read_table, run_case_spec, write_table
from pkm_pin.ui.cli import main

REPO = Path(__file__).resolve().parent.parent
STUDY_DIR = REPO / "src" / "pkm_pin" / "studies" / "files"

SMALL = """
[study]
name = "small"
robot = "delta"
scenarios = [3, "sweep"]
design = "one-at-a-time"
cycles = 1
sweep_accels_g = [30.0]
sweep_payloads_kg = [0.0]

[factors]
torque_limit = ["paper", "unlimited"]
velocity = ["exact"]
"""


def _study(tmp_path, text=SMALL, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _no_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


# -- study files ----------------------------------------------------------------------------

@pytest.mark.parametrize("edit, key, value", [
    (("velocity = [\"exact\"]", "speed = [1]"), "factors.speed", "[1]"),
    (("velocity = [\"exact\"]", "velocity = [\"kalman\"]"), "factors.velocity", "kalman"),
    (("scenarios = [3, \"sweep\"]", "scenarios = [9]"), "study.scenarios", "9"),
    (("design = \"one-at-a-time\"", "design = \"latin\""), "study.design", "latin"),
    (("cycles = 1", "cycles = 0"), "study.cycles", "0"),
    (("[factors]", "[factor]"), "factor", ""),
    (("velocity = [\"exact\"]", "velocity = []"), "factors.velocity", "[]"),
])
def test_bad_study_file_is_one_line_naming_file_key_and_value(tmp_path, capsys, edit, key, value):
    p = _study(tmp_path, SMALL.replace(*edit))
    assert main(["study", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(p) in err and key in err and value in err, err
    assert "allowed" in err or "must" in err or "needs" in err, err
    assert not (tmp_path / "o").exists()  # nothing ran


def test_unknown_controller_lists_the_known_ones(tmp_path):
    p = _study(tmp_path, SMALL.replace('design =', 'controllers = ["pidf"]\ndesign ='))
    with pytest.raises(UnknownNameError, match=r"'pidf'.*pidff"):
        load_study(p)


def test_designs_expand_to_their_counts(tmp_path):
    oat = load_study(_study(tmp_path))
    # Baseline + 1 (torque) + 1 (velocity): 3 readings x (scenario 3 + one sweep point) x 2.
    assert len(oat.readings) == 3 and len(oat.cases) == 12
    ff = load_study(_study(tmp_path, SMALL.replace("one-at-a-time", "full-factorial")
                           .replace('velocity = ["exact"]', 'velocity = ["exact", "difference"]'
                                    '\ndelay = [0, 1]')))
    assert len(ff.readings) == 2 * 2 * 2 and len({r for r in ff.readings}) == 8
    lst = load_study(_study(tmp_path, SMALL.split("[factors]")[0].replace("one-at-a-time", "list")
                            + '[[case]]\ndelay = 1\n[[case]]\nvelocity = "exact"\n'))
    assert [r.label() for r in lst.readings] == ["delay=1", "velocity=exact"]
    shipped = [load_study(p) for p in sorted(STUDY_DIR.glob("*.toml"))]
    assert {s.name for s in shipped} >= {"delta-oat", "delta-factorial"}


# -- execution ------------------------------------------------------------------------------

_CALLS = []


def _counting(spec, key, keep_run):
    _CALLS.append(key)
    return run_case_spec(spec, key, keep_run)


def test_cache_reruns_only_what_is_missing(tmp_path):
    st = load_study(_study(tmp_path))
    cache = CaseCache(tmp_path / "out")
    _CALLS.clear()
    first = run_cases(st.cases[:4], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 4
    _CALLS.clear()
    both = run_cases(st.cases[:6], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 2  # the first four come from the cache
    assert _no_wall(both[:4]) == _no_wall(first)
    damaged = next((tmp_path / "out" / "cases").glob("*.json"))
    damaged.write_text("{not json")
    _CALLS.clear()
    run_cases(st.cases[:6], cache=cache, workers=0, fn=_counting)
    assert len(_CALLS) == 1  # a damaged entry is recomputed


def test_case_key_follows_spec_and_robot_files(tmp_path, monkeypatch):
    from pkm_pin.studies.executor import case_keys

    st = load_study(_study(tmp_path))
    keys = case_keys(st.cases)
    assert len(set(keys)) == len(keys)
    robots = tmp_path / "robots"
    robots.mkdir()
    for f in (REPO / "urdf").glob("delta.*"):
        (robots / f.name).write_bytes(f.read_bytes())
    monkeypatch.setenv("PKM_PIN_ROBOT_PATH", str(robots))
    assert case_keys(st.cases) == keys  # the same bytes: the same keys
    setup = robots / "delta.setup.toml"
    setup.write_text(setup.read_text().replace("Kp = 720.0", "Kp = 721.0"))
    assert not set(case_keys(st.cases)) & set(keys)  # one gain changed: every key changes


def test_a_failing_case_is_recorded_and_the_study_goes_on():
    # 50 m/s at 2.5 G: no move of the cycle is long enough (the planner raises).
    bad = CaseSpec("delta", 4, "4 (2.5 G, 0 g)", "pidff", Reading().to_dict(), accel_g=2.5,
                   speed_m_s=50.0, payload_kg=0.0, cycles=1)
    good = CaseSpec("delta", 3, "3", "pidff", Reading().to_dict(), cycles=1)
    rows = run_cases([bad, good], workers=0)
    assert rows[0]["status"] == "error" and "\n" not in rows[0]["error"]
    assert rows[0]["error"].startswith("TrajectoryError: a move of")
    assert rows[1]["status"] == "ok" and rows[1]["rmse_T_mm"] > 0


def test_table_is_parquet_and_csv_with_one_row_per_run_and_same_bytes(tmp_path):
    st = load_study(_study(tmp_path))
    rows = run_cases(st.cases[:4], workers=0)
    for r in rows:
        r["wall_s"] = 1.0  # the only column that is not a function of the spec
    a = write_table(rows, tmp_path / "a.parquet", csv=True)
    b = write_table(rows, tmp_path / "b.parquet", csv=True)
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    back = read_table(a[0])
    assert len(back) == 4 and back[0]["reading.torque_limit"] == "paper"
    assert back[0]["rmse_T_mm"] == rows[0]["rmse_T_mm"]
    assert a[1].read_text().count("\n") == 5  # header + 4 rows


@pytest.mark.slow
def test_results_do_not_depend_on_the_number_of_workers(tmp_path):
    st = load_study(_study(tmp_path))
    one = run_cases(st.cases, workers=0)
    two = run_cases(st.cases, workers=2)
    assert _no_wall(one) == _no_wall(two)


def _crash_once(spec, key, keep_run):
    marker = Path(os.environ["PKM_PIN_TEST_MARKER"]) / key
    if not marker.exists():
        marker.write_text("crashed")
        os._exit(1)  # the worker process dies mid-case
    return run_case_spec(spec, key, keep_run)


def _crash_always(spec, key, keep_run):
    os._exit(1)


@pytest.mark.slow
def test_a_lost_worker_is_retried_once_then_recorded(tmp_path, monkeypatch):
    monkeypatch.setenv("PKM_PIN_TEST_MARKER", str(tmp_path))
    case = CaseSpec("delta", 3, "3", "pidff", Reading().to_dict(), cycles=1)
    rows = run_cases([case], workers=1, fn=_crash_once)
    assert rows[0]["status"] == "ok"  # the second attempt, on a fresh worker
    rows = run_cases([case], workers=1, fn=_crash_always)
    assert rows[0]["status"] == "lost" and "KilledWorker" in rows[0]["error"]


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_is_one_line_within_10_s(tmp_path, capsys):
    addr = f"tcp://127.0.0.1:{_free_port()}"
    t0 = time.perf_counter()
    assert main(["study", str(_study(tmp_path)), "--out", str(tmp_path / "o"), "--scheduler",
                 addr]) == 2
    # 10 s of connection timeout, plus the client's shutdown.
    assert time.perf_counter() - t0 < 14.0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and addr in err and "unreachable" in err


@pytest.mark.slow
def test_study_through_a_real_dask_scheduler_and_two_workers(tmp_path):
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1, the CLI sent to them:
    the same table as in-process."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                 "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
        p = _study(tmp_path)
        assert main(["-q", "study", str(p), "--out", str(tmp_path / "remote"), "--scheduler",
                     addr]) == 0
        assert main(["-q", "study", str(p), "--out", str(tmp_path / "local"), "--workers",
                     "0"]) == 0
        remote = read_table(tmp_path / "remote" / "small.parquet")
        local = read_table(tmp_path / "local" / "small.parquet")
        assert len(remote) == 12 and _no_wall(remote) == _no_wall(local)
    finally:
        for pr in procs:
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(20)
            except subprocess.TimeoutExpired:
                pr.kill()


#: The CLI with a case function that computes two cases, then waits for the test's SIGINT (no
#: race with the study's end, however loaded the machine).
_WAIT_AT_THIRD = """
import signal, sys, time
from pathlib import Path
signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever the test runner's was
from pkm_pin.studies import executor
from pkm_pin.studies.study import run_case_spec
from pkm_pin.ui.cli import main
marker, started = Path(sys.argv[1]), []

def fn(spec, key, keep_run):
    started.append(key)
    if len(started) == 3:
        marker.write_text("waiting")
        while True:  # until the SIGINT
            time.sleep(0.01)
    return run_case_spec(spec, key, keep_run)

real = executor.run_cases
executor.run_cases = lambda *a, **k: real(*a, **{**k, "fn": fn})
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.slow
def test_interrupting_keeps_every_finished_case(tmp_path):
    p = _study(tmp_path)
    out, marker = tmp_path / "out", tmp_path / "waiting"
    env = {**os.environ, "PYTHONPATH": str(Path(__import__("pkm_pin").__file__).parent.parent)}
    proc = subprocess.Popen([sys.executable, "-c", _WAIT_AT_THIRD, str(marker), "study", str(p),
                             "--out", str(out), "--workers", "0"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path, env=env)
    try:
        deadline = time.monotonic() + 300
        while not marker.exists() and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert marker.exists(), proc.communicate()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    # Exactly the two cases finished before the third began are kept.
    assert len(list((out / "cases").glob("*.json"))) == 2
    assert "interrupted" in err and "2 of 12" in err, err
    _CALLS.clear()
    rows = run_cases(load_study(p).cases, cache=CaseCache(out), workers=0, fn=_counting)
    assert len(_CALLS) == 10 and all(r["status"] == "ok" for r in rows)


# -- robustness -----------------------------------------------------------------------------

def _row(label, ctl, rmse, **reading):
    r = {"label": label, "controller": ctl, "rmse_T_mm": rmse, "status": "ok"}
    r.update({f"reading.{k}": v for k, v in Reading(**reading).to_dict().items()})
    return r


def test_summary_counts_wins_and_finds_the_factor_that_flips():
    rows = [_row("1", "pidff", 1.0), _row("1", "ff-st-smc", 0.8),  # default: +20 %
            _row("1", "pidff", 1.0, delay=1), _row("1", "ff-st-smc", 1.5, delay=1),  # -50 %
            _row("1", "pidff", 1.0, velocity="exact"),
            _row("1", "ff-st-smc", 0.7, velocity="exact"),  # +30 %
            _row("1", "pidff", 1.0, delay=1, velocity="exact"),
            _row("1", "ff-st-smc", 0.9, delay=1, velocity="exact")]  # +10 %, not OAT
    (s,) = summarize(rows)
    assert (s.n_readings, s.wins) == (4, 3)
    assert s.default == pytest.approx(20.0) and s.median == pytest.approx(15.0)
    assert (s.low, s.high) == (pytest.approx(-50.0), pytest.approx(30.0))
    assert (s.key_factor, s.key_level) == ("delay", "1") and s.key_shift == pytest.approx(70.0)
    assert s.flips == [("delay", "1")]


def test_robustness_figure_is_deterministic(tmp_path):
    from pkm_pin.ui.plots import plot_robustness

    rows = [_row("1", "pidff", 1.0), _row("1", "ff-st-smc", 0.8),
            _row("1", "pidff", 1.0, delay=1), _row("1", "ff-st-smc", 1.5, delay=1)]
    s = summarize(rows)
    plot_robustness(s, tmp_path / "a.png")
    plot_robustness(s, tmp_path / "b.png")
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()


def test_scheduler_unreachable_error_names_the_address():
    e = SchedulerUnreachableError("tcp://10.0.0.1:8786", "timed out")
    assert "tcp://10.0.0.1:8786" in str(e) and "10 s" in str(e)
