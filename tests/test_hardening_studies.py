"""Hostile input, round two (issue 22): study files, the case cache and the scheduler address.

A study file is data: it cannot choose a path outside ``--out``, nor expand past
:data:`~pkm_pin.studies.study.MAX_CASES`. A cache entry or a worker's row is checked against the
table's schema before it is trusted. A ``--scheduler`` that is not Dask, or that never answers,
is one line within the 10 s deadline. Every test server listens on 127.0.0.1 only, serves a
bounded time and stops by itself.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import copy_robot

import pkm_pin
from pkm_pin.description.resources import ROBOT_PATH_ENV
from pkm_pin.exceptions import ParameterError, SchedulerUnreachableError
from pkm_pin.sim.reading import Reading
from pkm_pin.studies import executor
from pkm_pin.studies import study as study_mod
from pkm_pin.studies.executor import CaseCache, case_keys, run_cases
from pkm_pin.studies.study import (
    METRIC_COLUMNS,
    CaseSpec,
    _row,
    load_study,
    read_table,
    write_table,
)
from pkm_pin.ui.cli import main

REPO = Path(__file__).resolve().parent.parent

ONE = """
[study]
name = "one"
robot = "delta"
scenarios = [3]
controllers = ["pidff"]
design = "list"
cycles = 1

[[case]]
torque_limit = "unlimited"
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    return err[0]


# -- 1: the name is not a path ------------------------------------------------------------------

@pytest.mark.parametrize("name", [
    "../victim/pwn",  # the input: a sibling directory of --out
    "{abs}/victim/pwn",  # an absolute path
    "a\\u0000b",  # NUL (a TOML escape)
    "a\\nb",  # newline
    "..", ".", ".hidden", "a/b", "a\\\\b", "", " lead", "x" * 101, "caf\\u00e9",
])
def test_a_study_name_is_never_a_path(tmp_path, capsys, name):
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "pwn.parquet").write_text("the user's file")
    text = ONE.replace('name = "one"', f'name = "{name.replace("{abs}", str(tmp_path))}"')
    p = _write(tmp_path, text)
    out = tmp_path / "out"
    # Without --dry-run: before the fix the cases ran, then the table went to victim/.
    assert main(["study", str(p), "--out", str(out), "--workers", "0"]) == 2
    err = _one_line(capsys)
    assert str(p) in err and "study.name" in err and "letters, digits" in err, err
    assert not out.exists()  # refused at load, before any case ran
    assert (victim / "pwn.parquet").read_text() == "the user's file"
    assert sorted(q.name for q in victim.iterdir()) == ["pwn.parquet"]


def test_the_default_name_is_the_file_stem_and_checked_alike(tmp_path):
    text = ONE.replace('name = "one"\n', "")
    assert load_study(_write(tmp_path, text, "fine-name.toml")).name == "fine-name"
    with pytest.raises(ParameterError, match=r"study\.name \(the file's stem\)"):
        load_study(_write(tmp_path, text, "two words.toml"))


# -- 6, 7: counted before expansion; the duplicate check is linear ------------------------------

def _huge_factorial() -> tuple[str, int]:
    """Under 10 kB of levels whose full factorial is ~1.15e9 cases (the issue's input), and that
    count worked out by hand: the product of the level counts times 3 scenarios x 2
    controllers."""
    seeds, noise = list(range(500)), [i / 8 for i in range(500)]
    cats = {"torque_limit": '["paper", "unlimited"]', "payload_known": "[false, true]",
            "velocity": '["lowpass-difference", "difference", "alpha-beta", "exact"]',
            "feedforward": '["sample", "hold-mean", "hold-mid"]', "delay": "[0, 1]",
            "anti_windup": '["off", "clamp"]', "split": '["1/2", "2/3"]',
            "cycle": '["widened", "1s"]'}
    text = ('[study]\nname = "huge"\nrobot = "delta"\nscenarios = [1, 2, 3]\n'
            'controllers = ["pidff", "ff-st-smc"]\ndesign = "full-factorial"\n\n[factors]\n'
            + "".join(f"{k} = {v}\n" for k, v in cats.items())
            + f"noise_seed = {seeds}\nencoder_noise = {noise}\n")
    count = 2 * 2 * 4 * 3 * 2 * 2 * 2 * 2 * 500 * 500 * 3 * 2
    return text, count


def test_a_huge_full_factorial_is_refused_before_it_is_expanded(tmp_path, capsys, monkeypatch):
    text, count = _huge_factorial()
    assert len(text.encode()) < 10_000 and count == 1_152_000_000
    p = _write(tmp_path, text)

    def expanded(*args):
        raise AssertionError("the readings were expanded before they were counted")

    monkeypatch.setattr(study_mod, "readings_of", expanded)
    assert main(["study", str(p), "--out", str(tmp_path / "o"), "--dry-run"]) == 2
    err = _one_line(capsys)
    assert f"expands to {count} cases" in err and f"{study_mod.MAX_CASES}" in err, err


def test_the_case_cap_is_inclusive(tmp_path, monkeypatch):
    """3 readings x (scenario 3 + one sweep point) x 2 controllers = 12 cases: allowed at a cap
    of 12, refused at 11 (counted, not expanded: the count comes from the levels)."""
    text = ONE.replace('scenarios = [3]', 'scenarios = [3, "sweep"]\nsweep_accels_g = [30.0]\n'
                       'sweep_payloads_kg = [0.0]').replace('controllers = ["pidff"]',
                                                           'controllers = ["pidff", "ff-st-smc"]')
    text = text.split("[[case]]")[0].replace('"list"', '"one-at-a-time"') + (
        '[factors]\ntorque_limit = ["paper", "unlimited"]\nvelocity = ["exact"]\n')
    p = _write(tmp_path, text)
    monkeypatch.setattr(study_mod, "MAX_CASES", 12)
    assert len(load_study(p).cases) == 12
    monkeypatch.setattr(study_mod, "MAX_CASES", 11)
    with pytest.raises(ParameterError, match=r"3 readings x 4 runs each.*expands to 12 cases"):
        load_study(p)


class _CountingSeed(int):
    """An integer level that counts the equality tests made on it."""

    calls = 0

    def __eq__(self, other):
        _CountingSeed.calls += 1
        return int.__eq__(self, other)

    __hash__ = int.__hash__


def test_the_duplicate_level_check_is_linear():
    """n distinct levels: a pairwise check makes n (n - 1) / 2 = 4.5e6 equality tests for
    n = 3000, a hashed one about none (distinct small integers do not collide)."""
    n = 3000
    _CountingSeed.calls = 0
    levels = study_mod._levels("noise_seed", [_CountingSeed(i) for i in range(n)], "f.toml")
    assert len(levels) == n and _CountingSeed.calls <= n
    with pytest.raises(ParameterError, match=r"factors\.noise_seed.*= 7: is listed twice"):
        study_mod._levels("noise_seed", [*range(n), 7], "f.toml")


def test_a_hundred_thousand_levels_are_checked_and_the_duplicate_named(tmp_path):
    """The issue's input: 100k levels (6 minutes to load before). The last one repeats the
    first: the whole list is checked, and the study would then be refused by its count."""
    levels = ", ".join(map(str, range(100_000)))
    text = ONE.split("[[case]]")[0].replace('"list"', '"one-at-a-time"') + (
        f"[factors]\nnoise_seed = [{levels}, 0]\n")
    with pytest.raises(ParameterError, match=r"factors\.noise_seed.*= 0: is listed twice"):
        load_study(_write(tmp_path, text))


@pytest.mark.parametrize(("text", "message"), [
    ("[study]\nname = " + "[" * 50_000 + "]" * 50_000 + "\n", r"nests .* too deeply"),
    ("# " + "x" * (4 * 1024 * 1024) + "\n", r"a study file is at most 4194304 bytes"),
    (ONE.replace('[[case]]', '[[case]]\nnoise_seed = 9223372036854775808'),
     r"case\[0\]\.noise_seed.*\[0, 2\*\*63\)"),
])
def test_files_beyond_the_budgets_are_one_line(tmp_path, text, message):
    with pytest.raises(ParameterError, match=message) as err:
        load_study(_write(tmp_path, text))
    assert "\n" not in str(err.value)


# -- 10: damaged cache rows -----------------------------------------------------------------------

def _fake_ok(spec, key, keep_run):
    _fake_ok.calls += 1
    row = _row(spec, key)
    row.update({m: 1.0 for m in METRIC_COLUMNS}, n_cycles=1, wall_s=0.0, status="ok")
    return row


_fake_ok.calls = 0
_SPECS = [CaseSpec("delta", 3, "3", "pidff", Reading().to_dict(), cycles=1),
          CaseSpec("delta", 3, "3", "ff-st-smc", Reading(delay=1).to_dict(), cycles=1)]


def _deep(row):
    return "[" * 100_000 + "]" * 100_000


@pytest.mark.parametrize("damage", [
    lambda row: {"key": row["key"]},  # only a key: KeyError 'status' before the fix
    lambda row: {**row, "rmse_T_mm": "abc"},  # ArrowInvalid before
    lambda row: {**row, "n_cycles": "1"},
    lambda row: {**row, "scenario": "3"},
    lambda row: {**row, "status": "done"},  # an unknown status was accepted
    lambda row: {**row, "status": 1},
    lambda row: {**row, "E_tau": 10**400},  # a float64 overflow in pyarrow
    lambda row: {**row, "n_cycles": 2**64},
    lambda row: {**row, "error": "two\nlines"},
    lambda row: {**row, "controller": "ff-st-smc"},  # another case's row under this key
    lambda row: {**row, "reading.delay": True},
    lambda row: {**row, "extra": 1},
    lambda row: [row],
    _deep,  # RecursionError before
], ids=["key-only", "str-metric", "str-n_cycles", "str-scenario", "unknown-status", "int-status",
        "huge-int", "huge-n_cycles", "two-line-error", "other-controller", "bool-delay",
        "extra-field", "list", "deep-json"])
def test_a_damaged_cache_row_whose_key_matches_is_recomputed(tmp_path, damage):
    cache = CaseCache(tmp_path)
    _fake_ok.calls = 0
    first = run_cases(_SPECS, cache=cache, workers=0, fn=_fake_ok)
    assert _fake_ok.calls == 2
    key = case_keys(_SPECS)[0]
    entry = tmp_path / "cases" / f"{key}.json"
    bad = damage(json.loads(entry.read_text()))
    entry.write_text(bad if isinstance(bad, str) else json.dumps(bad))
    _fake_ok.calls = 0
    rows = run_cases(_SPECS, cache=cache, workers=0, fn=_fake_ok)
    assert _fake_ok.calls == 1  # the damaged entry only
    assert rows == first
    write_table(rows, tmp_path / "t.parquet")  # the table takes every row
    assert len(read_table(tmp_path / "t.parquet")) == 2


def test_a_row_the_case_function_returns_is_checked_too(tmp_path):
    def broken(spec, key, keep_run):
        return {**_fake_ok(spec, key, keep_run), "status": "done"}

    rows = run_cases(_SPECS[:1], cache=CaseCache(tmp_path), workers=0, fn=broken)
    assert rows[0]["status"] == "error" and "MalformedRow" in rows[0]["error"]
    assert "'status' = 'done'" in rows[0]["error"]
    assert not list((tmp_path / "cases").glob("*.json"))  # not cached


# -- 2: a worker whose files differ ---------------------------------------------------------------

def _kp100(tmp_path) -> Path:
    """A copy of delta whose setup has Kp = 100 (the issue's poisoned worker)."""
    d = tmp_path / "robots"
    d.mkdir()
    copy_robot("delta", "delta", d)
    setup = d / "delta.setup.toml"
    text = setup.read_text()
    assert "Kp = 720.0" in text
    setup.write_text(text.replace("Kp = 720.0", "Kp = 100.0", 1))
    return d


def test_a_worker_with_other_robot_files_returns_an_uncached_error(tmp_path, monkeypatch):
    from pkm_pin._version import __version__
    from pkm_pin.studies.study import robot_files_hash, source_hash

    spec = _SPECS[0]
    (key,) = case_keys([spec])
    client_side = {"robot files": robot_files_hash("delta"), "package source": source_hash(),
                   "package version": __version__}
    _fake_ok.calls = 0
    assert executor._checked_case(_fake_ok, spec, key, False, client_side)["status"] == "ok"
    monkeypatch.setenv(ROBOT_PATH_ENV, str(_kp100(tmp_path)))  # the worker's search path
    row = executor._checked_case(_fake_ok, spec, key, False, client_side)
    assert _fake_ok.calls == 1  # not computed with the other files
    assert row["status"] == "error" and row.pop("_uncached") is True
    assert "WorkerMismatch: the worker's robot files differ" in row["error"]
    other = {**client_side, "package source": "0" * 64, "package version": "0.0"}
    monkeypatch.delenv(ROBOT_PATH_ENV)
    row = executor._checked_case(_fake_ok, spec, key, False, other)
    assert "package source, package version differ" in row["error"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _dask_cluster(worker_env: dict):
    """`dask scheduler` and one `dask worker` on 127.0.0.1, terminated on exit."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                               "127.0.0.1", "--port", str(port), "--no-dashboard"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
             "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "60"],
            env={**env, **worker_env}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(addr, timeout="60s") as c:
            c.wait_for_workers(1, timeout=120)
        yield addr
    finally:
        for pr in procs:
            pr.terminate()
        for pr in procs:
            try:
                pr.wait(20)
            except subprocess.TimeoutExpired:
                pr.kill()


@pytest.mark.slow
def test_a_remote_worker_with_other_robot_files_does_not_poison_the_cache(tmp_path, capsys):
    """The issue's input: a worker with Kp = 100 computed 7.06 mm under the client's key, and
    later local runs served it. Now its rows are errors, and nothing is cached."""
    p = _write(tmp_path, ONE)
    out = tmp_path / "out"
    with _dask_cluster({ROBOT_PATH_ENV: str(_kp100(tmp_path))}) as addr:
        assert main(["study", str(p), "--out", str(out), "--scheduler", addr]) == 1
    (row,) = read_table(out / "one.parquet")
    assert row["status"] == "error" and "the worker's robot files differ" in row["error"]
    assert not list((out / "cases").glob("*.json"))
    assert "WorkerMismatch" in capsys.readouterr().err
    assert main(["-q", "study", str(p), "--out", str(out), "--workers", "0"]) == 0
    (row,) = read_table(out / "one.parquet")
    assert row["status"] == "ok"


# -- 8, 9: a scheduler that is not Dask, or never answers ---------------------------------------

class _Server:
    """A one-connection TCP server on 127.0.0.1 running ``serve(conn)`` in a thread; it stops by
    itself after ``life_s`` (the accept and every read have timeouts)."""

    def __init__(self, serve, life_s: float = 30.0):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(life_s)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.end = time.monotonic() + life_s
        self.peer_closed_first = None
        self.thread = threading.Thread(target=self._run, args=(serve,), daemon=True)
        self.thread.start()

    def _run(self, serve):
        try:
            conn, _ = self.sock.accept()
        except OSError:
            return
        with conn:
            conn.settimeout(max(self.end - time.monotonic(), 0.01))
            try:
                serve(self, conn)
            except OSError:
                pass

    def close(self):
        self.sock.close()
        self.thread.join(40)


def _silent(server, conn):
    """Accept and never answer; note whether the client gave up before this server did."""
    try:
        while conn.recv(4096):
            pass
        server.peer_closed_first = True
    except TimeoutError:
        server.peer_closed_first = False


def _http(server, conn):
    conn.settimeout(1.0)
    with contextlib.suppress(TimeoutError):
        conn.recv(4096)
    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")


def _bogus_frames(server, conn):
    # A small, plausible length, then frames whose prelude announces 2**60 of them.
    body = struct.pack("Q", 2**60) + b"\0" * 16
    conn.sendall(struct.pack("Q", len(body)) + body)
    conn.settimeout(2.0)
    with contextlib.suppress(TimeoutError):
        conn.recv(4096)


@pytest.mark.parametrize(("serve", "reason"), [
    (_http, r"not a Dask scheduler: its first bytes b'HTTP/1\.1' announce a \d+-byte message"),
    (_bogus_frames, r"not a Dask scheduler: its handshake does not decode"),
], ids=["http", "bogus-frame-header"])
def test_a_scheduler_that_is_not_dask_is_one_line(tmp_path, capsys, serve, reason):
    server = _Server(serve)
    try:
        rc = main(["study", str(_write(tmp_path, ONE)), "--out", str(tmp_path / "o"),
                   "--scheduler", server.address])
    finally:
        server.close()
    err = _one_line(capsys)
    assert rc == 2 and server.address in err and "unreachable within 10 s" in err, err
    assert __import__("re").search(reason, err), err


def test_a_scheduler_that_accepts_and_never_answers_is_refused_within_the_deadline(
        tmp_path, capsys, monkeypatch):
    """The server holds the connection for 20 s. Before the fix the client waited for its
    handshake past that (300 s); now it gives up first, at its deadline (10 s in use, 2 s here
    to keep the test short; tools/bench_refusals.py measures the 10 s)."""
    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 2.0)
    server = _Server(_silent, life_s=20.0)
    try:
        rc = main(["study", str(_write(tmp_path, ONE)), "--out", str(tmp_path / "o"),
                   "--scheduler", server.address])
    finally:
        server.close()
    err = _one_line(capsys)
    assert rc == 2 and "unreachable within 2 s" in err and "no Dask handshake" in err, err
    assert server.peer_closed_first is True


@pytest.mark.parametrize("address", [
    "tls://127.0.0.1:8786", "ucx://127.0.0.1:8786", "http://127.0.0.1:8786", "127.0.0.1:8786",
    "tcp://127.0.0.1", "tcp://127.0.0.1:0", "tcp://127.0.0.1:99999", "tcp://[::1", "",
    "tcp://a b:1", "tcp://127.0.0.1:8786/x", "inproc://x",
])
def test_scheduler_addresses_other_than_tcp_host_port_are_one_line(tmp_path, capsys, address):
    rc = main(["study", str(_write(tmp_path, ONE)), "--out", str(tmp_path / "o"), "--scheduler",
               address])
    err = _one_line(capsys)
    assert rc == 2 and "parameter 'scheduler'" in err and "tcp://HOST:PORT" in err, err


def test_connect_scheduler_refuses_a_tls_address_without_a_traceback():
    with pytest.raises(ParameterError, match=r"tls:// and ucx:// are not supported"):
        executor.connect_scheduler("tls://127.0.0.1:8786")
    with pytest.raises(SchedulerUnreachableError, match=r"tcp://127\.0\.0\.1:\d+ unreachable"):
        executor.connect_scheduler(f"tcp://127.0.0.1:{_free_port()}", timeout_s=2.0)


# -- 11, 14: the local cluster --------------------------------------------------------------------

_LAUNCH = """
import signal, sys
signal.signal(signal.SIGINT, signal.default_int_handler)  # whatever the test runner's was
from pkm_pin.ui.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_ctrl_c_on_a_local_cluster_study_is_one_line(tmp_path):
    """SIGINT to the whole process group, as a terminal's Ctrl-C: before the fix each worker
    printed its traceback (30-70 lines); now only the parent's line."""
    p = _write(tmp_path, ONE.split("[[case]]")[0].replace('"list"', '"one-at-a-time"')
               + '[factors]\nvelocity = ["exact", "difference", "alpha-beta"]\n'
               'torque_limit = ["paper", "unlimited"]\n')
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(pkm_pin.__file__).parent.parent)}
    proc = subprocess.Popen([sys.executable, "-c", _LAUNCH, "study", str(p), "--out", str(out),
                             "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=tmp_path, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and proc.poll() is None and not (
                (out / "cases").is_dir() and any((out / "cases").glob("*.json"))):
            time.sleep(0.1)
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    lines = err.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1 and "interrupted" in lines[0], err


def test_ctrl_c_in_a_command_s_imports_is_one_line(capsys, monkeypatch):
    import pkm_pin.studies.study

    def interrupted(path, **_):  # load_study(path, allow_imports=...)
        raise KeyboardInterrupt  # as if Ctrl-C came while the command imported its modules

    monkeypatch.setattr(pkm_pin.studies.study, "load_study", interrupted)
    assert main(["study", "x.toml", "--out", "o"]) == 130
    assert _one_line(capsys) == "pkm-pin study: interrupted"


def test_the_command_line_reaches_main_before_the_heavy_imports():
    """Before ``main`` runs nothing can turn a Ctrl-C into one line: importing the CLI module
    (and so the package) must not import Pinocchio, SciPy or Dask (seconds, before the fix)."""
    code = ("import sys, pkm_pin.ui.cli; print(sorted({m.split('.')[0] for m in sys.modules} & "
            "{'pinocchio', 'scipy', 'dask', 'distributed', 'pyarrow', 'matplotlib'}))")
    env = {**os.environ, "PYTHONPATH": str(Path(pkm_pin.__file__).parent.parent)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", (out.stdout, out.stderr)


def _listening(pid: int) -> list[tuple[str, int]]:
    import psutil

    return sorted((c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("tcp")
                  if c.status == psutil.CONN_LISTEN)


def _ports_case(spec, key, keep_run):
    """On the worker: record the listening sockets of this worker and of its parent (the
    client's process, where the scheduler and the nannies run)."""
    Path(os.environ["PKM_PIN_TEST_PORTS"]).write_text(json.dumps(
        {"worker": _listening(os.getpid()), "parent": _listening(os.getppid())}))
    return _fake_ok(spec, key, keep_run)


def _answers_http(port: int) -> bool:
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        s.sendall(b"GET / HTTP/1.0\r\n\r\n")
        s.settimeout(2.0)
        try:
            return s.recv(16).startswith(b"HTTP/")
        except (TimeoutError, OSError):
            return False


@pytest.mark.slow
def test_the_local_cluster_opens_no_dashboard_and_no_http_port(tmp_path, monkeypatch):
    """Before: the scheduler's dashboard on 127.0.0.1:8787 and an HTTP server per worker. Now
    the worker listens once (its comm), the parent for the scheduler and the nanny, all on
    127.0.0.1, and none of them answers HTTP."""
    ports = tmp_path / "ports.json"
    monkeypatch.setenv("PKM_PIN_TEST_PORTS", str(ports))
    before = set(_listening(os.getpid()))
    found = {}

    def probe_then_finish(done, total, row):
        # Runs in this process while the cluster is still up: probe every new port.
        seen = json.loads(ports.read_text())
        mine = {tuple(a) for a in seen["parent"]} - before | {tuple(a) for a in seen["worker"]}
        found.update(seen, http=[port for _, port in sorted(mine) if _answers_http(port)])

    rows = run_cases(_SPECS[:1], workers=1, fn=_ports_case, on_done=probe_then_finish)
    assert rows[0]["status"] == "ok"
    new_parent = [a for a in map(tuple, found["parent"]) if a not in before]
    assert len(found["worker"]) == 1 and len(new_parent) == 2, found  # comm; scheduler + nanny
    assert all(ip == "127.0.0.1" for ip, _ in [*found["worker"], *new_parent]), found
    assert found["http"] == [], found


def test_a_worker_that_cannot_import_the_users_controller_names_the_module():
    """The worker check recomputes the key with the controller's source hash (as the client
    does); a worker without the user's module returns a one-line, uncached row naming it."""
    import dataclasses

    spec = dataclasses.replace(_SPECS[0], controller="pkm_pin_no_such_module:Ctl")
    _fake_ok.calls = 0
    row = executor._checked_case(_fake_ok, spec, "0" * 24, False, {})
    assert _fake_ok.calls == 0 and row.pop("_uncached") is True
    assert row["status"] == "error" and "pkm_pin_no_such_module" in row["error"]
    assert "\n" not in row["error"]
