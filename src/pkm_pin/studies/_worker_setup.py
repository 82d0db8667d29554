"""What a worker of the local cluster of :mod:`pkm_pin.studies.executor` does when it starts (a
Dask preload): leave SIGINT to the parent, which closes the cluster on a Ctrl-C (the workers
would print their tracebacks), and close the worker's HTTP server (no port that is not needed).
"""

from __future__ import annotations

import signal


def dask_setup(worker) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    http = getattr(worker, "http_server", None)
    if http is not None:
        http.stop()
