"""The ``progress=`` option of the long calls (:func:`~pkm_pin.studies.model_error.model_error`,
:func:`~pkm_pin.studies.scenarios.run_scenario`, :func:`~pkm_pin.studies.executor.run_cases`,
:func:`~pkm_pin.studies.reproduce.reproduce`).

A value of ``progress=`` is one of

* ``"auto"`` (the default): a progress bar when the call runs in a terminal (stderr is one) or
  in a Jupyter kernel, nothing otherwise (a pipe, a log file, a test, a Dask worker);
* ``True``: a bar in any case; ``False`` or ``None``: nothing;
* a callable, called as the function's documentation says (``progress(done, total, ...)``).

The bar is drawn by the user interface (:mod:`pkm_pin.ui.progress`, tqdm), imported only when
a bar is drawn: the numerical core never loads tqdm.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from .exceptions import ParameterError

#: ``progress(done, total, *details)``: called after each step of a long call.
ProgressCallback = Callable[..., None]
#: What ``progress=`` accepts.
ProgressOption = ProgressCallback | bool | str | None


def in_jupyter_kernel() -> bool:
    """Whether this code runs in a Jupyter kernel's shell (not merely with ipykernel imported,
    as a test suite that executes notebooks has it): IPython's running shell is the kernel's.
    Imports nothing."""
    ipython = sys.modules.get("IPython")
    try:
        shell = ipython.get_ipython() if ipython is not None else None
    except Exception:  # an IPython too old or half imported: not a kernel we can draw in
        return False
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def interactive() -> bool:
    """Whether a person is watching: stderr is a terminal, or the code runs in a Jupyter
    kernel."""
    if in_jupyter_kernel():
        return True
    try:
        return bool(sys.stderr.isatty())
    except (AttributeError, ValueError):  # stderr replaced or closed
        return False


def progress_bar(desc: str, unit: str) -> ProgressCallback:
    """A bar of the user interface (tqdm) as a ``progress(done, total, *details)`` callback."""
    from .ui.progress import tqdm_callback

    return tqdm_callback(desc, unit)


def resolve_progress(progress: ProgressOption, desc: str, unit: str = "step"
                     ) -> ProgressCallback | None:
    """The callback of a ``progress=`` value (``None``: report nothing).

    Raises:
        ParameterError: ``progress`` is not one of the values above.
    """
    if progress is None or progress is False:
        return None
    if progress is True or (isinstance(progress, str) and progress == "auto"):
        return progress_bar(desc, unit) if progress is True or interactive() else None
    if callable(progress):
        return progress
    raise ParameterError("progress", progress,
                         "allowed: 'auto', True, False, None or a callable(done, total, ...)")
