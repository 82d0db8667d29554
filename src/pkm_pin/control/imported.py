"""Controllers named by import path, ``module:Class`` (the user's own code on the user's path).

A controller name with a colon is an import path: ``my_ctl:PDGravity`` imports the module
``my_ctl`` (from ``sys.path``: the current directory for ``python -m``, ``PYTHONPATH``, installed
packages) and builds ``PDGravity(**gains)``; the object must follow the controller protocol of
:mod:`pkm_pin.control.base` (``reset(ctx)``, ``torque(k, q, qd)``).

Only a dotted module name is accepted, never a file path: a study file (data) may *name* an
importable module, it cannot point at a file to execute; and a study file that names one runs
only with the user's explicit opt-in (``pkm-pin study --allow-import``, see
``docs/controllers.md``).

A run's cache key includes the SHA-256 of the module's source file
(:func:`controller_source_hash`): editing the controller recomputes its cases.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ParameterError

#: ``package.module:Class``: dotted identifiers, a colon, an identifier.
IMPORT_PATH = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*$")
_ALLOWED = ("an import path 'module:Class' (dotted module name importable from sys.path/"
            "PYTHONPATH, e.g. 'my_ctl:PDGravity'; no file path)")


def is_import_path(name: Any) -> bool:
    """Whether a controller name is an import path (it has a colon)."""
    return isinstance(name, str) and ":" in name


def _check(spec: str) -> tuple[str, str]:
    if isinstance(spec, str) and ":" in spec and (spec.split(":")[0].endswith(".py")
                                                  or "/" in spec or "\\" in spec):
        # the file's name, whichever separator its folders use (a Windows path has a drive's
        # colon too: the class is after the last colon)
        mod = re.split(r"[\\/]", spec.rsplit(":", 1)[0])[-1].removesuffix(".py")
        raise ParameterError("controller", spec, f"must be {_ALLOWED}: put the file's folder "
                             f"on PYTHONPATH and give {mod}:{spec.rsplit(':', 1)[-1]}")
    if not isinstance(spec, str) or not IMPORT_PATH.fullmatch(spec):
        raise ParameterError("controller", spec, f"must be {_ALLOWED}")
    module, cls = spec.split(":")
    return module, cls


#: module name -> the hash of its file when this process imported it.
_IMPORTED: dict[str, str | None] = {}


def _file_hash(path: str | None) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else None
    except OSError:
        return None


def _drop_bytecode(path: str) -> None:
    import importlib.util

    try:
        Path(importlib.util.cache_from_source(path)).unlink(missing_ok=True)
    except (ValueError, NotImplementedError, OSError):
        pass


def load_controller_class(spec: str) -> type:
    """The class named by ``module:Class``.

    Raises:
        ParameterError: a malformed path, a module that cannot be imported (one line naming the
            module and why), no such class in it, or a class without ``reset`` and ``torque``.
    """
    module_name, cls_name = _check(spec)
    try:
        module = importlib.import_module(module_name)
        # An edited file is another controller: this process imports it again (as a fresh
        # worker would), so that the code run is the code hashed into the cache key.
        digest = _file_hash(getattr(module, "__file__", None))
        if _IMPORTED.setdefault(module_name, digest) != digest:
            _drop_bytecode(module.__file__)  # an edit within the same second and size
            module = importlib.reload(module)
            _IMPORTED[module_name] = digest
    except Exception as exc:  # the user's module: any failure is reported, in one line
        why = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise ParameterError("controller", spec, f"cannot import module '{module_name}' "
                             f"({why}); it must be importable from sys.path/PYTHONPATH") from None
    cls = getattr(module, cls_name, None)
    if not inspect.isclass(cls):
        names = sorted(n for n, v in vars(module).items()
                       if inspect.isclass(v) and callable(getattr(v, "torque", None)))
        raise ParameterError("controller", spec, f"module '{module_name}' has no class "
                             f"'{cls_name}' (classes with a torque method: {names})")
    missing = [m for m in ("reset", "torque") if not callable(getattr(cls, m, None))]
    if missing:
        raise ParameterError("controller", spec, f"{cls_name} lacks {missing}: a controller "
                             "has reset(ctx) and torque(k, q, qd) (docs/controllers.md)")
    return cls


def controller_source_hash(spec: str) -> str:
    """SHA-256 of the source file of the module that defines the class (an edited controller
    is another controller)."""
    cls = load_controller_class(spec)
    try:
        path = inspect.getsourcefile(cls) or inspect.getfile(cls)
    except TypeError:  # defined without a file (e.g. interactively)
        return "no-source-file"
    return _file_hash(path) or "no-source-file"


def check_gains(spec: str, gains: Any, source: str | None = None,
                key: str | None = None) -> dict[str, float | list[float]]:
    """The gains of an imported controller as keyword arguments: identifiers -> a finite
    number or a non-empty list of finite numbers."""
    key = key or f'gains."{spec}"'
    if gains is None:
        return {}
    if not isinstance(gains, dict):
        raise ParameterError(key, gains, "must be a table of gain = number or [numbers]", source)
    out: dict[str, float | list[float]] = {}
    for name, v in gains.items():
        if not (isinstance(name, str) and name.isidentifier()):
            raise ParameterError(f"{key}.{name}", v, "a gain's name must be a Python identifier "
                                 "(it is a keyword argument of the class)", source)
        vals = v if isinstance(v, list) else [v]
        if not vals or not all(isinstance(x, int | float) and not isinstance(x, bool)
                               and math.isfinite(x) for x in vals):
            raise ParameterError(f"{key}.{name}", v, "must be a finite number or a non-empty "
                                 "list of finite numbers", source)
        out[name] = [float(x) for x in v] if isinstance(v, list) else float(v)
    return out


def build_imported(spec: str, gains: dict | None = None, anti_windup: str = "off") -> Any:
    """``Class(**gains)`` of an import path (lists as numpy arrays), checked to follow the
    protocol; ``anti_windup`` other than ``"off"`` is passed only to a class that takes it.

    Raises:
        ParameterError: as :func:`load_controller_class`; gains the class does not take (lists
            its parameters).
    """
    cls = load_controller_class(spec)
    kwargs: dict[str, Any] = {k: (np.asarray(v, dtype=float) if isinstance(v, list) else v)
                              for k, v in check_gains(spec, gains).items()}
    try:
        params = inspect.signature(cls).parameters
    except (TypeError, ValueError):
        params = {}
    if anti_windup != "off":
        if "anti_windup" not in params and not any(
                p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            raise ParameterError("reading.anti_windup", anti_windup,
                                 f"controller {spec} takes no anti_windup argument: allowed "
                                 "'off' for it")
        kwargs["anti_windup"] = anti_windup
    try:
        obj = cls(**kwargs)
    except TypeError as exc:
        raise ParameterError(f'gains."{spec}"', sorted(kwargs), f"{spec} takes "
                             f"{list(params)}: {' '.join(str(exc).split())}") from None
    return obj
