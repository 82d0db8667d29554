"""Progress bars (tqdm) for the ``progress=`` option of the long calls (:mod:`pkm_pin.progress`):
a widget bar in Jupyter when ipywidgets is installed, a text bar on stderr otherwise."""

from __future__ import annotations

import sys

from ..progress import ProgressCallback, in_jupyter_kernel


def _bar_class():
    if in_jupyter_kernel():
        try:
            import ipywidgets  # noqa: F401  (tqdm.notebook needs it)
            from tqdm.notebook import tqdm

            return tqdm, {}
        except ImportError:
            pass
    from tqdm import tqdm

    return tqdm, {"file": sys.stderr, "mininterval": 0.5}


def tqdm_callback(desc: str, unit: str) -> ProgressCallback:
    """``progress(done, total, *details)``: opens a bar on its first call, moves it to ``done``,
    shows a text detail (a case's label) beside it, and closes it at ``done == total`` (the
    finished bar stays, with its time)."""
    tqdm, kw = _bar_class()
    state: dict = {}

    def progress(done: int, total: int, *details) -> None:
        bar = state.get("bar")
        if bar is None:
            bar = state["bar"] = tqdm(total=total, desc=desc, unit=unit, **kw)
        bar.update(done - bar.n)
        if details and isinstance(details[0], str):
            bar.set_postfix_str(details[0], refresh=False)
        if done >= total:
            bar.close()

    return progress
