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

Progress is reported through a callback (the UI draws the bar): ``on_done(done, total, row)``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path

from ..exceptions import SchedulerUnreachableError
from ..io import atomic_write_bytes, atomic_write_text
from .study import METRIC_COLUMNS, CaseSpec, _row, case_key, robot_files_hash, run_case_spec

OnDone = Callable[[int, int, dict], None]
#: Seconds to wait for an existing scheduler before giving up.
CONNECT_TIMEOUT_S = 10.0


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

    def get(self, key: str) -> dict | None:
        p = self.cases / f"{key}.json"
        if not p.is_file():
            return None
        try:
            row = json.loads(p.read_text())
        except (OSError, ValueError):  # a damaged entry is recomputed
            return None
        return _from_json(row) if isinstance(row, dict) and row.get("key") == key else None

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


def _connect(scheduler: str | None, workers: int):
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerUnreachableError(scheduler, str(exc).splitlines()[0] if str(exc)
                                       else type(exc).__name__) from None
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=50)
    return Client(cluster), cluster


def run_cases(cases: Sequence[CaseSpec], cache: CaseCache | None = None, workers: int = 1,
              scheduler: str | None = None, keep_runs: bool = False,
              on_done: OnDone | None = None,
              fn: Callable[..., dict] = run_case_spec) -> list[dict]:
    """Every case's row, in the order of ``cases``: from the cache, or computed.

    Args:
        workers: local worker processes (0: in this process, no Dask).
        scheduler: address of an existing Dask scheduler (then ``workers`` is ignored).
        keep_runs: also write each computed run file to the cache's ``runs/``.
        on_done: ``on_done(done, total, row)`` after each finished case (cached ones first).
        fn: the case function ``fn(spec, key, keep_run) -> row`` (tests replace it).

    Raises:
        SchedulerUnreachableError: ``scheduler`` does not answer within 10 s.
        KeyboardInterrupt: passed on after the finished cases are cached.
    """
    keys = case_keys(cases)
    rows: list[dict | None] = [None] * len(cases)
    todo: dict[str, list[int]] = {}  # key -> the indices of the (identical) cases
    for i, key in enumerate(keys):
        hit = cache.get(key) if cache is not None else None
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

    def finish(key: str, row: dict) -> None:
        nonlocal done
        if cache is not None:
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
    try:
        futures = {client.submit(fn, cases[idx[0]], key, keep_runs, key=f"case-{key}",
                                 pure=False): key for key, idx in todo.items()}
        for fut in as_completed(futures):
            key = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # the worker died twice (KilledWorker) or was lost
                row = _row(cases[todo[key][0]], key)
                row["status"] = "lost"
                row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
            finish(key, row)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return rows
