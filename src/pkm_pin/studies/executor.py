"""Running a study's cases: cached, on Dask (``dask.distributed``), or in this process.

* The cache is a directory of one JSON row per case key (``<out>/cases/<key>.json``, written
  atomically as each case finishes): a rerun, or a run after an interruption, computes only the
  missing cases.
* ``workers=N`` starts a ``LocalCluster`` of N single-threaded worker processes (the default: one
  per core); ``scheduler="tcp://HOST:PORT"`` sends the cases to an existing cluster instead;
  ``workers=0`` runs them here, one after the other (no Dask).
* A failing case is a row with status "error" (the case function never raises); a case whose
  worker dies is rescheduled once by Dask (``distributed.scheduler.allowed-failures`` = 1 on the
  local cluster; an existing cluster keeps its own setting), then recorded with status "lost".
* Results do not depend on the number of workers or on the order of completion: each case is a
  pure function of its spec and the rows are returned in the study's order.

* Nothing read back is trusted: a cache entry, and a row a worker returns, is checked against
  the table's schema and the case's spec (:func:`~pkm_pin.studies.study.row_problem`) and
  recomputed (or recorded as an uncached error) when it fails. A worker computes a case only if
  its robot files, package source and version hash to what the case's key says.
* A scheduler address is ``tcp://HOST:PORT``; its handshake is read first, bounded in size and
  within one 10 s deadline, so that a server that is not Dask, or never answers, is one line.
* The local cluster listens on 127.0.0.1 only and keeps no dashboard or HTTP port; its workers
  ignore SIGINT (the parent closes them). Its ports take no authentication: any local user can
  submit work to a running cluster (see docs/security.md).

Progress is reported through a callback (the UI draws the bar): ``on_done(done, total, row)``.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import struct
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from .._version import __version__
from ..exceptions import ParameterError, SchedulerUnreachableError
from ..io import atomic_write_bytes, atomic_write_text
from ..progress import ProgressOption, resolve_progress
from .study import (
    METRIC_COLUMNS,
    STORED_STATUS,
    CaseSpec,
    _row,
    case_key,
    robot_files_hash,
    row_problem,
    run_case_spec,
    source_hash,
)

OnDone = Callable[[int, int, dict], None]
#: Seconds to wait for an existing scheduler (connect and handshake, one deadline) before giving
#: up.
CONNECT_TIMEOUT_S = 10.0
#: The largest first message read from a scheduler before the Dask client is started [bytes]. A
#: Dask handshake is about 100 bytes; an HTTP server's "HTTP/1.1" read as a length is 3.5e18.
MAX_HANDSHAKE_BYTES = 64 * 1024
#: The largest cache entry read [bytes]: a row is about 1.5 kB.
MAX_ROW_BYTES = 64 * 1024
#: The scheduler addresses accepted: tcp:// with a host name, an IPv4 or a bracketed IPv6 address
#: and a port.
SCHEDULER_PATTERN = re.compile(r"tcp://(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+):([0-9]{1,5})",
                               re.ASCII)


def _json_safe(row: dict) -> dict:
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}


def _from_json(row: dict) -> dict:
    """NaN was stored as null: restore it in the float columns."""
    floats = {*METRIC_COLUMNS, "wall_s"} - {"n_cycles"}
    return {k: (math.nan if v is None and k in floats else v) for k, v in row.items()}


class CaseCache:
    """One JSON row per case key under ``<root>/cases``; run files under ``<root>/runs``."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.cases = self.root / "cases"
        self.runs = self.root / "runs"

    def get(self, key: str, spec: CaseSpec | None = None) -> dict | None:
        """The stored row of ``key``, or None when there is none or it is damaged (then the case
        is recomputed): larger than :data:`MAX_ROW_BYTES`, not JSON, nested too deep, or not a
        row of ``spec`` (:func:`~pkm_pin.studies.study.row_problem`: every field, of its type,
        the case's own fields equal to the spec's). Without ``spec``, only the key and the
        status are checked."""
        p = self.cases / f"{key}.json"
        try:
            if not p.is_file() or p.stat().st_size > MAX_ROW_BYTES:
                return None
            row = json.loads(p.read_bytes())
            if spec is not None:
                ok = row_problem(row, spec, key) is None
            else:
                ok = (isinstance(row, dict) and row.get("key") == key
                      and row.get("status") in STORED_STATUS)
        except (OSError, ValueError, RecursionError):  # a damaged entry is recomputed
            return None
        return _from_json(row) if ok else None

    def put(self, row: dict) -> None:
        self.cases.mkdir(parents=True, exist_ok=True)
        data = row.pop("run_bytes", None)
        if data is not None:
            self.runs.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(self.runs / f"{row['key']}.npz", data)
        # Lost cases are not cached: the next run tries them again.
        if row["status"] != "lost":
            atomic_write_text(self.cases / f"{row['key']}.json",
                              json.dumps(_json_safe(row), sort_keys=True) + "\n")


def _controller_hash(name: str) -> str | None:
    """The source hash of a controller named by import path (None: a registered one); one
    that cannot be imported here gets its error's hash (its worker reports the error)."""
    from ..control.imported import controller_source_hash, is_import_path
    from ..exceptions import ParameterError

    if not is_import_path(name):
        return None
    try:
        return controller_source_hash(name)
    except ParameterError as exc:
        return "unimportable:" + str(exc)


def case_keys(cases: Sequence[CaseSpec]) -> list[str]:
    hashes = {r: robot_files_hash(r) for r in sorted({c.robot for c in cases})}
    ctl = {c: _controller_hash(c) for c in sorted({c.controller for c in cases})}
    return [case_key(c, hashes[c.robot], ctl[c.controller]) for c in cases]


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
               else (os.cpu_count() or 1))


def scheduler_address(address: str) -> tuple[str, int]:
    """The host and port of a ``tcp://HOST:PORT`` scheduler address.

    Raises:
        ParameterError: any other form (``tls://`` needs certificates that pkm-pin does not
            take, ``ucx://`` a package it does not depend on), or a port outside 1..65535.
    """
    m = SCHEDULER_PATTERN.fullmatch(address) if isinstance(address, str) else None
    if m is None or not 1 <= int(m.group(2)) <= 65535:
        raise ParameterError("scheduler", address, "must be tcp://HOST:PORT with a port in "
                             "1..65535 (tls:// and ucx:// are not supported: pkm-pin passes no "
                             "certificates and does not install ucx-py)")
    return m.group(1).strip("[]"), int(m.group(2))


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        sock.settimeout(max(deadline - time.monotonic(), 1e-3))
        chunk = sock.recv(min(n - len(buf), 65536))
        if not chunk:
            raise ConnectionError(f"closed the connection after {len(buf)} of {n} bytes")
        buf += chunk
    return bytes(buf)


def _probe(host: str, port: int, deadline: float) -> None:
    """Exchange Dask handshakes with the scheduler (each side sends an 8-byte length, then that
    many bytes of frames whose first is a msgpack map), reading its side bounded in size and by
    ``deadline`` and without unpickling anything; raises with the reason when what answers is
    not a Dask scheduler."""
    import sys

    import msgpack

    msg = msgpack.dumps({"compression": None, "python": tuple(sys.version_info[:3]),
                         "pickle-protocol": 5})
    hello = struct.pack("QQ", 1, len(msg)) + msg  # the frames' prelude: their count, lengths
    with socket.create_connection((host, port),
                                  timeout=max(deadline - time.monotonic(), 1e-3)) as sock:
        sock.sendall(struct.pack("Q", len(hello)) + hello)
        head = _recv_exactly(sock, 8, deadline)
        (n,) = struct.unpack("Q", head)
        if n > MAX_HANDSHAKE_BYTES:
            raise ValueError(f"not a Dask scheduler: its first bytes {head!r} announce a "
                             f"{n}-byte message (a Dask handshake is under "
                             f"{MAX_HANDSHAKE_BYTES} bytes)")
        body = _recv_exactly(sock, n, deadline)
    try:
        (count,) = struct.unpack_from("Q", body)
        if not 1 <= count <= (len(body) - 8) // 8:
            raise ValueError(f"{count} frames")
        first = struct.unpack_from("Q", body, 8)[0]
        start = 8 + 8 * count
        if start + first > len(body):
            raise ValueError("a frame longer than the message")
        hello = msgpack.loads(body[start:start + first], raw=False, use_list=False,
                              strict_map_key=False)
    except Exception as exc:
        raise ValueError(f"not a Dask scheduler: its handshake does not decode "
                         f"({type(exc).__name__})") from None
    if not isinstance(hello, dict) or "compression" not in hello:
        raise ValueError("not a Dask scheduler: its first message is not a Dask handshake")


def _within(deadline: float, what: Callable[[], object]):
    """``what()`` in a daemon thread, abandoned at ``deadline`` (a name lookup or a server that
    never answers cannot hold the study past it). Raises what ``what`` raised, or TimeoutError."""
    out: dict = {}

    def target():
        try:
            out["value"] = what()
        except BaseException as exc:  # handed to the caller's thread
            out["error"] = exc

    t = threading.Thread(target=target, daemon=True, name="pkm-pin scheduler probe")
    t.start()
    t.join(max(deadline - time.monotonic(), 0.0))
    if t.is_alive():
        raise TimeoutError("no Dask handshake (connection and first message)")
    if "error" in out:
        raise out["error"]
    return out.get("value")


def connect_scheduler(address: str, timeout_s: float | None = None):
    """A Dask client of the scheduler at ``address``, within one deadline of ``timeout_s``
    (default :data:`CONNECT_TIMEOUT_S`) around the name lookup, the connection and the
    handshake; the handshake is read here first, bounded in size, so that a server that is not
    Dask is named in one line.

    Raises:
        ParameterError: not a ``tcp://HOST:PORT`` address.
        SchedulerUnreachableError: no Dask scheduler answers there within ``timeout_s``.
    """
    host, port = scheduler_address(address)
    timeout_s = CONNECT_TIMEOUT_S if timeout_s is None else timeout_s
    deadline = time.monotonic() + timeout_s

    def fail(exc: BaseException):
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return SchedulerUnreachableError(address, reason, timeout_s)

    try:
        _within(deadline, lambda: _probe(host, port, deadline))
    except Exception as exc:
        raise fail(exc) from None
    from distributed import Client

    try:  # a Dask server answered: the client's own timeout bounds the rest
        return Client(address, timeout=max(deadline - time.monotonic(), 1.0))
    except Exception as exc:
        raise fail(exc) from None


def _ignoring_sigint(start: Callable[[], object]):
    """``start()`` with SIGINT ignored (the main thread only): the worker processes it spawns
    inherit the ignored disposition, so that a Ctrl-C reaches the parent alone, which closes
    them. A Ctrl-C during the start itself is not seen."""
    if threading.current_thread() is not threading.main_thread():
        return start()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        return start()
    finally:
        signal.signal(signal.SIGINT, old)


def _connect(scheduler: str | None, workers: int):
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        return connect_scheduler(scheduler), None
    # The scheduler's HTTP server cannot be left out (distributed always starts one): no routes,
    # a free port on 127.0.0.1, and closed once the cluster is up. The workers close theirs
    # (pkm_pin.studies._worker_setup, also run by a worker the nanny restarts).
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.worker.daemon": False,
                          "distributed.scheduler.http.routes": [],
                          "distributed.worker.http.routes": [],
                          "distributed.worker.preload": ["pkm_pin.studies._worker_setup"]}):
        cluster = _ignoring_sigint(lambda: LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
            silence_logs=50))
    http = getattr(cluster.scheduler, "http_server", None)
    if http is not None:
        http.stop()
    return Client(cluster), cluster


def _checked_case(fn: Callable[..., dict], spec: CaseSpec, key: str, keep_run: bool,
                  client_side: dict) -> dict:
    """On the worker: run the case only if the robot files, the package source and the version
    it would compute with hash to what the key says; else an error row that is not cached."""
    ctl_hash = _controller_hash(spec.controller)  # a module:Class's source, as the client's
    if ctl_hash is not None and ctl_hash.startswith("unimportable:"):
        row = _row(spec, key)  # the worker cannot import the user's module: say which
        row["error"] = " ".join(ctl_hash[len("unimportable:"):].split())
        row["_uncached"] = True
        return row
    here = {"robot files": robot_files_hash(spec.robot), "package source": source_hash(),
            "package version": __version__, "controller source": ctl_hash}
    differ = [k for k, v in here.items() if client_side.get(k) != v]
    if differ or case_key(spec, here["robot files"], ctl_hash) != key:
        row = _row(spec, key)
        what = ", ".join(differ) or "case key"
        row["error"] = (f"WorkerMismatch: the worker's {what} differ from the client's (worker "
                        f"{socket.gethostname()}, pid {os.getpid()}): not computed, not cached")
        row["_uncached"] = True
        return row
    return fn(spec, key, keep_run)


def _with_progress(on_done: OnDone | None, bar: OnDone | None) -> OnDone | None:
    """``on_done`` and the progress callback, both called after each case."""
    if bar is None or on_done is None:
        return bar or on_done

    def both(done: int, total: int, row: dict) -> None:
        on_done(done, total, row)
        bar(done, total, row)

    return both


def run_cases(cases: Sequence[CaseSpec], cache: CaseCache | None = None, workers: int = 1,
              scheduler: str | None = None, keep_runs: bool = False,
              on_done: OnDone | None = None,
              fn: Callable[..., dict] = run_case_spec,
              progress: ProgressOption = "auto") -> list[dict]:
    """Every case's row, in the order of ``cases``: from the cache, or computed.

    Args:
        workers: local worker processes (0: in this process, no Dask).
        scheduler: address of an existing Dask scheduler (then ``workers`` is ignored).
        keep_runs: also write each computed run file to the cache's ``runs/``.
        on_done: ``on_done(done, total, row)`` after each finished case (cached ones first).
        fn: the case function ``fn(spec, key, keep_run) -> row`` (tests replace it).
        progress: ``"auto"`` (a bar of cases in a terminal or a notebook), ``True``,
            ``False``/``None`` or a callable ``progress(done, total, row)``, called beside
            ``on_done`` (:mod:`pkm_pin.progress`).

    Raises:
        ParameterError: ``scheduler`` is not a ``tcp://HOST:PORT`` address.
        SchedulerUnreachableError: no Dask scheduler answers at ``scheduler`` within 10 s.
        KeyboardInterrupt: passed on after the finished cases are cached.
    """
    on_done = _with_progress(on_done, resolve_progress(progress, "cases", "case"))
    keys = case_keys(cases)
    rows: list[dict | None] = [None] * len(cases)
    todo: dict[str, list[int]] = {}  # key -> the indices of the (identical) cases
    for i, key in enumerate(keys):
        hit = cache.get(key, cases[i]) if cache is not None else None
        if hit is not None:
            rows[i] = hit
        else:
            todo.setdefault(key, []).append(i)
    total = len(cases)
    done = 0
    if on_done is not None:
        for r in rows:
            if r is not None:
                done += 1
                on_done(done, total, r)
    else:
        done = sum(r is not None for r in rows)

    def finish(key: str, row: dict, computed: bool = True) -> None:
        nonlocal done
        uncached = bool(row.pop("_uncached", False)) if isinstance(row, dict) else False
        if computed:  # what a worker returns is checked like a cache entry
            problem = row_problem({k: v for k, v in row.items() if k != "run_bytes"}
                                  if isinstance(row, dict) else row, cases[todo[key][0]], key)
            if problem is not None:
                row = _row(cases[todo[key][0]], key)
                row["error"] = f"MalformedRow: the case function returned a bad row: {problem}"
                uncached = True
        if cache is not None and not uncached:
            cache.put(row)
        else:
            row.pop("run_bytes", None)
        for i in todo[key]:
            rows[i] = dict(row)
            done += 1
            if on_done is not None:
                on_done(done, total, rows[i])

    if not todo:
        return rows
    if workers == 0 and scheduler is None:
        for key, idx in todo.items():
            finish(key, fn(cases[idx[0]], key, keep_runs))
        return rows

    from distributed import as_completed

    client, cluster = _connect(scheduler, workers)
    hashes = {r: robot_files_hash(r) for r in sorted({cases[i[0]].robot for i in todo.values()})}
    ctl_hashes = {c: _controller_hash(c) for c in {cases[i[0]].controller for i in todo.values()}}
    try:
        futures = {client.submit(_checked_case, fn, cases[idx[0]], key, keep_runs,
                                 {"robot files": hashes[cases[idx[0]].robot],
                                  "package source": source_hash(),
                                  "package version": __version__,
                                  "controller source": ctl_hashes[cases[idx[0]].controller]},
                                 key=f"case-{key}", pure=False): key
                   for key, idx in todo.items()}
        for fut in as_completed(futures):
            key = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the worker died twice (KilledWorker) or was lost
                row = _row(cases[todo[key][0]], key)
                row["status"] = "lost"
                row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
                finish(key, row, computed=False)
                continue
            finish(key, row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows
