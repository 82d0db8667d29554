"""Designs of a study over its factors (reading fields, gains, robot facts), and the global
sensitivity of its verdict.

Designs (``[study] design``):

* ``full-factorial``: every combination of the levels (the first factor slowest);
* ``one-at-a-time``: the baseline (the ``[baseline]`` reading, the files' facts and gains), then
  each factor's levels one at a time;
* ``latin-hypercube`` and ``sobol``: ``samples`` points (``sobol``: a power of 2) of
  :mod:`scipy.stats.qmc` (``LatinHypercube``, scrambled ``Sobol``) with the study's ``seed``,
  over each factor's range, ``name = { range = [low, high] }`` (``log = true``: uniform in
  log), or its levels, ``name = [a, b, c]`` (each with equal probability).

:func:`sensitivity` gives the global sensitivity of the verdict (the improvement of the proposed
controller on another in RMSE_T, per scenario) to each factor: SALib's moment-independent
``delta`` and first-order ``S1`` (:func:`SALib.analyze.delta.analyze`, which takes any sample,
so the latin-hypercube and Sobol points serve as they are), with their 95 % confidence
intervals; levels enter as their index.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..exceptions import ParameterError, did_you_mean
from ..sim.reading import Reading
from .factors import check_level, is_override, reading_and_overrides

#: The designs that sample ranges.
SAMPLED = ("latin-hypercube", "sobol")
#: Fewest design points the sensitivity indices are computed from.
MIN_POINTS = 32
#: Sample count bound of a sampled design (a study file is data: it allocates within a budget).
MAX_SAMPLES = 4096


@dataclass(frozen=True)
class Factor:
    """One factor: its levels (a list) or its range (low, high, log)."""

    name: str
    levels: tuple | None = None
    low: float | None = None
    high: float | None = None
    log: bool = False

    def at(self, u: float) -> Any:
        """The level at u in [0, 1)."""
        if self.levels is not None:
            return self.levels[min(int(u * len(self.levels)), len(self.levels) - 1)]
        if self.log:
            return float(math.exp(math.log(self.low) + u * (math.log(self.high)
                                                            - math.log(self.low))))
        return float(self.low + u * (self.high - self.low))

    def bounds(self) -> list[float]:
        """SALib's bounds: the range, or [0, number of levels) for the level index."""
        if self.levels is not None:
            return [0.0, float(len(self.levels))]
        return ([math.log(self.low), math.log(self.high)] if self.log
                else [self.low, self.high])

    def coordinate(self, value: Any) -> float:
        """A level's coordinate for SALib: its index + 1/2, or its value (log)."""
        if self.levels is not None:
            return float(next(i for i, lv in enumerate(self.levels)
                              if lv == value and type(lv) is type(value))) + 0.5
        return math.log(value) if self.log else float(value)


def parse_range(name: str, spec: Any, design: str, source: str) -> Factor:
    """A ``{ range = [low, high], log = false }`` factor (numeric overrides and numeric
    reading fields)."""
    key = f"factors.{name}"
    if design not in SAMPLED:
        raise ParameterError(key, spec, f"a range needs design {list(SAMPLED)}; design "
                             f"'{design}' takes a list of levels", source)
    unknown = sorted(set(spec) - {"range", "log"})
    if unknown:
        raise ParameterError(f"{key}.{unknown[0]}", spec[unknown[0]], "unknown key: allowed "
                             "['range', 'log']", source)
    r, log = spec.get("range"), spec.get("log", False)
    if not (isinstance(r, list) and len(r) == 2) or not isinstance(log, bool):
        raise ParameterError(key, spec, "needs range = [low, high] (and log = true/false)",
                             source)
    lo, hi = (check_level(name, v, source) if is_override(name) else v for v in r)
    if not is_override(name):
        if name != "encoder_noise":
            raise ParameterError(key, spec, "a range applies to numeric factors (gains, robot "
                                 "facts, encoder_noise); give this one a list of levels",
                                 source)
        for v in (lo, hi):
            Reading(encoder_noise=v)
    if not lo < hi or (log and not lo > 0):
        raise ParameterError(key, r, "needs low < high" + (" and low > 0 (log)" if log else ""),
                             source)
    return Factor(name, low=float(lo), high=float(hi), log=log)


def sample(factors: list[Factor], design: str, samples: Any, seed: Any,
           source: str) -> list[dict[str, Any]]:
    """The sampled design's points, factor -> level, in the sampler's order."""
    from scipy.stats import qmc

    if isinstance(samples, bool) or not isinstance(samples, int) or \
            not 1 <= samples <= MAX_SAMPLES:
        raise ParameterError("study.samples", samples, f"design '{design}' needs samples, an "
                             f"integer in [1, {MAX_SAMPLES}]", source)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError("study.seed", seed, "must be an integer >= 0", source)
    d = len(factors)
    if design == "sobol":
        if samples & (samples - 1):
            raise ParameterError("study.samples", samples, "design 'sobol' needs a power of 2 "
                                 "(its balance properties)", source)
        u = qmc.Sobol(d, scramble=True, seed=seed).random_base2(int(math.log2(samples)))
    else:
        u = qmc.LatinHypercube(d, seed=seed).random(samples)
    return [{f.name: f.at(x) for f, x in zip(factors, row, strict=True)} for row in u]


def enumerate_points(design: str, factors: list[Factor]) -> list[dict[str, Any]]:
    """The full factorial's or one-at-a-time design's points (``{}``: the baseline)."""
    if design == "full-factorial":
        names = [f.name for f in factors]
        return [dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(f.levels for f in factors))]
    out: list[dict[str, Any]] = [{}]
    for f in factors:
        out += [{f.name: v} for v in f.levels]
    return out


def points_of(design: str, factors: list[Factor], baseline: Reading, samples: Any = None,
              seed: Any = 0, source: str = "") -> list[tuple[Reading, dict[str, float]]]:
    """The design's points as (reading, overrides); one-at-a-time drops a reading-only point
    equal to the baseline (as :func:`~pkm_pin.studies.study.readings_of` does)."""
    raw = (sample(factors, design, samples, seed, source) if design in SAMPLED
           else enumerate_points(design, factors))
    out = []
    for i, p in enumerate(raw):
        r, ov = reading_and_overrides(p, baseline)
        if design == "one-at-a-time" and i > 0 and not ov and r == baseline:
            continue
        out.append((r, ov))
    return out


# -- global sensitivity of the verdict ---------------------------------------------------------

def _point_of(row: dict, names: list[str]) -> tuple:
    return tuple((n, row.get(n if is_override(n) else f"reading.{n}")) for n in names)


def verdicts(rows: list[dict], names: list[str], proposed: str = "ff-st-smc",
             other: str | None = None) -> dict[str, list[tuple[dict, float]]]:
    """Per scenario: (the point's factor levels, improvement of ``proposed`` on ``other`` in
    RMSE_T [%], > 0: ``proposed`` wins) for each point where both ran to completion."""
    by: dict[tuple, dict[str, dict]] = {}
    for r in rows:
        if r.get("status") == "ok":
            by.setdefault((r["label"], _point_of(r, names)), {})[r["controller"]] = r
    out: dict[str, list[tuple[dict, float]]] = {}
    for (label, point), ctls in by.items():
        others = [c for c in ctls if c != proposed] if other is None else [other]
        if proposed not in ctls or len(others) != 1 or others[0] not in ctls:
            continue
        a, b = ctls[others[0]]["rmse_T_mm"], ctls[proposed]["rmse_T_mm"]
        out.setdefault(label, []).append((dict(point), 100.0 * (a - b) / a))
    return out


def delta_indices(factors: list[Factor], points: list[dict], y, seed: int = 1,
                  resamples: int = 100) -> list[dict]:
    """SALib's moment-independent delta and first-order S1 (with their 95 % confidence
    half-widths) of each factor on the output ``y`` at the design ``points`` (factor -> level),
    most influential first. The estimator :func:`sensitivity` applies to the verdict, for any
    output (``tools/spider4_sensitivity.py`` gives it the verdict itself and its margin)."""
    from SALib.analyze import delta

    problem = {"num_vars": len(factors), "names": [f.name for f in factors],
               "bounds": [f.bounds() for f in factors]}
    x = np.array([[f.coordinate(p[f.name]) for f in factors] for p in points])
    fmt = warnings.formatwarning  # SALib replaces it and sets its filters: both restored
    try:
        # record=True: its bin notices are kept from the output whatever filter it sets.
        with warnings.catch_warnings(record=True):
            res = delta.analyze(problem, x, np.asarray(y, dtype=float), num_resamples=resamples,
                                seed=seed, print_to_console=False)
    finally:
        warnings.formatwarning = fmt
    # Borgonovo's delta as he defined it (SALib >= 1.5: "delta_raw"; before: "delta").
    d = "delta_raw" if "delta_raw" in res else "delta"
    idx = [{"factor": f.name, "delta": float(res[d][i]),
            "delta_conf": float(res[f"{d}_conf"][i]), "S1": float(res["S1"][i]),
            "S1_conf": float(res["S1_conf"][i]), "points": len(points)}
           for i, f in enumerate(factors)]
    return sorted(idx, key=lambda e: -e["delta"])


class NoIndices(list):
    """A scenario's empty list of indices (it compares equal to ``[]``) that says why.

    Attributes:
        points: the points with a verdict.
        improvement: None if there are fewer than :data:`MIN_POINTS` of them; else the verdict,
            the same at every point (the proposed controller's improvement in RMSE_T [%]): no
            factor changes it, so there is nothing to apportion.
    """

    def __init__(self, points: int, improvement: float | None):
        super().__init__()
        self.points, self.improvement = points, improvement


def sensitivity(rows: list[dict], factors: list[Factor], proposed: str = "ff-st-smc",
                other: str | None = None, seed: int = 0, resamples: int = 100
                ) -> dict[str, list[dict]]:
    """Per scenario, each factor's SALib delta and S1 (with 95 % confidence half-widths) on
    the verdict, sorted by delta, most influential first; a scenario with fewer than
    :data:`MIN_POINTS` points or a constant verdict gets no indices (SALib's delta estimator
    returns NaN below ~32 points), a :class:`NoIndices` saying which."""
    names = [f.name for f in factors]
    out = {}
    for label, pts in verdicts(rows, names, proposed, other).items():
        y = np.array([v for _, v in pts])
        if len(pts) < MIN_POINTS or np.ptp(y) == 0:
            out[label] = NoIndices(len(pts), float(y[0]) if len(pts) >= MIN_POINTS else None)
            continue
        idx = delta_indices(factors, [p for p, _ in pts], y, seed=seed + 1, resamples=resamples)
        wins = int(np.sum(y > 0))
        out[label] = [{**e, "wins": wins} for e in idx]
    return out


def sensitivity_text(sens: dict[str, list[dict]], proposed: str = "ff-st-smc") -> str:
    """One line per scenario: which factors the who-wins verdict is most sensitive to."""
    lines = []
    for label, idx in sens.items():
        if isinstance(idx, NoIndices) and idx.improvement is not None:
            d = idx.improvement
            who = "wins" if d > 0 else "loses" if d < 0 else "ties"
            lines.append(f"  scenario {label}: the verdict is the same at all {idx.points} "
                         f"points ({proposed} {who}, {d:+.2f} % in RMSE_T at each): no factor "
                         "changes it over the ranges sampled, so it has no indices")
            continue
        if isinstance(idx, NoIndices):
            lines.append(f"  scenario {label}: {idx.points} points, fewer than the {MIN_POINTS} "
                         f"SALib's delta needs: no indices (take samples >= {MIN_POINTS})")
            continue
        if not idx:
            lines.append(f"  scenario {label}: fewer than {MIN_POINTS} points or a constant "
                         "verdict: no indices")
            continue
        top = ", ".join(f"{d['factor']} (delta {d['delta']:.2f} ± {d['delta_conf']:.2f}, "
                        f"S1 {d['S1']:.2f})" for d in idx[:3])
        lines.append(f"  scenario {label}: {proposed} wins at {idx[0]['wins']} of "
                     f"{idx[0]['points']} points; the verdict is most sensitive to {top}")
    return "\n".join(lines)


# -- the hooks of load_study ---------------------------------------------------------------------

def is_import_path(name: Any) -> bool:
    """Whether a controller name is an import path ``module:Class``."""
    from ..control.imported import is_import_path as _is

    return _is(name)


def check_import(name: str, allow_imports: bool, source: str) -> None:
    """A study file names a controller by import path: refused without the opt-in (the file is
    data; importing runs the module's code), else the class must import."""
    from ..control.imported import load_controller_class

    if not allow_imports:
        raise ParameterError("study.controllers", name, "an import path runs that module's "
                             "code: allowed only with the opt-in (pkm-pin study --allow-import, "
                             "load_study(..., allow_imports=True))", source)
    try:
        load_controller_class(name)
    except ParameterError as exc:
        raise ParameterError("study.controllers", name, exc.allowed, source) from None


def _gain_names(controller: str, study_gains: dict) -> list[str]:
    from dataclasses import fields

    from ..control.registry import CONTROLLERS

    if is_import_path(controller):
        return sorted(study_gains.get(controller, {}))
    return [f.name for f in fields(CONTROLLERS.get(controller).gains_type)]


def _check_keywords(ctl: str, values: dict, source: str) -> None:
    """An import path's gains against its class's keyword arguments, when the file is read (not
    as error rows at run time): unknown names and missing required ones are refused. A class
    taking ``**kwargs`` accepts any name. Its module was imported by ``check_import``."""
    import inspect

    from ..control.imported import load_controller_class

    try:
        sig = inspect.signature(load_controller_class(ctl).__init__)
    except (TypeError, ValueError):  # no introspectable signature: the run will say
        return
    params = [p for p in list(sig.parameters.values())[1:]
              if p.kind not in (p.VAR_POSITIONAL, p.POSITIONAL_ONLY)]
    if any(p.kind == p.VAR_KEYWORD for p in params):
        return
    names = [p.name for p in params]
    for k in values:
        if k not in names:
            raise ParameterError(f'gains."{ctl}".{k}', values[k], f"unknown gain: {ctl} takes "
                                 f"{names}{did_you_mean(k, names)}", source)
    missing = [p.name for p in params if p.default is p.empty and p.name not in values]
    if missing:
        raise ParameterError(f'gains."{ctl}"', values, f"misses {missing}: {ctl} takes "
                             f"{names}", source)


def study_gains(table: Any, controllers: list[str] | None, source: str) -> dict[str, dict]:
    """The study file's ``[gains."<controller>"]`` tables: an import path's keyword arguments,
    or replacements of a registered controller's setup gains."""
    from ..control.imported import check_gains

    if table is None:
        return {}
    if not isinstance(table, dict):
        raise ParameterError("gains", table, "must be tables [gains.\"<controller>\"]", source)
    out = {}
    for ctl, g in table.items():
        if controllers is None or ctl not in controllers:
            raise ParameterError(f'gains."{ctl}"', g, f"names no controller of "
                                 f"study.controllers ({controllers})", source)
        values = check_gains(ctl, g, source)
        if is_import_path(ctl):
            _check_keywords(ctl, values, source)
        else:
            names = _gain_names(ctl, {})
            for k in values:
                if k not in names:
                    raise ParameterError(f'gains."{ctl}".{k}', values[k], f"unknown gain: "
                                         f"{ctl} takes {names}", source)
        out[ctl] = values
    return out


def design_points(st: dict, data: dict, design: str, robot: str, controllers: list[str],
                  gains: dict, source: str):
    """(factors, points) of a study with gain or robot-fact factors or a sampled design, else
    None (the reading-only designs of :func:`~pkm_pin.studies.study.readings_of`)."""
    from .factors import SIDE_FACTOR, check_fact, check_gain_factor, check_gearbox

    fac = data.get("factors", {})
    if not isinstance(fac, dict):
        return None
    if design not in SAMPLED and not any(is_override(k) for k in fac):
        return None
    if design == "list":
        raise ParameterError("factors", fac, "design 'list' takes [[case]] tables, not "
                             "[factors]", source)
    if not fac:
        raise ParameterError("factors", fac, f"design '{design}' needs a [factors] table",
                             source)
    for k in ("samples", "seed"):
        if k in st and design not in SAMPLED:
            raise ParameterError(f"study.{k}", st[k], f"applies to designs {list(SAMPLED)}",
                                 source)
    names = {c: _gain_names(c, gains) for c in controllers}
    factors = []
    for name, spec in fac.items():
        key = f"factors.{name}"
        if is_override(name):
            if name == SIDE_FACTOR:
                check_gearbox(robot, source)
            elif name.startswith("gains."):
                check_gain_factor(name, controllers, names, source)
            else:
                check_fact(robot, name, source)
        elif name not in Reading.__dataclass_fields__:
            raise ParameterError(key, spec, "unknown factor: allowed the reading's fields "
                                 f"{list(Reading.__dataclass_fields__)}, gains.<controller>."
                                 "<gain>, gains.<controller>.*, gains.*, setup.<key>, robot.<key>",
                                 source)
        if isinstance(spec, dict):
            factors.append(parse_range(name, spec, design, source))
            continue
        if not isinstance(spec, list) or not spec:
            raise ParameterError(key, spec, "must be a non-empty list of levels"
                                 + (" or { range = [low, high] }" if design in SAMPLED else ""),
                                 source)
        levels = []
        for v in spec:
            if is_override(name):
                v = check_level(name, v, source)
            else:
                try:
                    Reading(**{name: v})
                except ParameterError as exc:
                    raise ParameterError(key, v, exc.allowed, source) from None
            if any(v == o and type(v) is type(o) for o in levels):
                raise ParameterError(key, v, "is listed twice", source)
            levels.append(v)
        factors.append(Factor(name, levels=tuple(levels)))
    baseline = Reading.from_dict(data.get("baseline", {}), source, "baseline")
    return factors, points_of(design, factors, baseline, st.get("samples"), st.get("seed", 0),
                              source)


def columns(rows: list[dict]) -> list[str]:
    """The override columns of a results table."""
    from .factors import columns as _columns

    return _columns(rows)
