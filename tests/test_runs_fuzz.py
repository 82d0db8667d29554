"""Hostile run files: whatever the bytes, ``Run.load`` (and, when it loads, ``metrics()`` and the
HTML export) either succeeds or raises a pkm_pin error whose one-line message names the file;
never a traceback of another type.

The fuzz is deterministic (``derandomize=True``: the examples come from a fixed seed, no example
database) and small: 585 generated examples in all, each a load of a 60-sample run and at most
one export of ~0.1 s (about 8 s on one core).
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import PkmError, RunFileError
from pkm_pin.sim.runs import ARRAYS, Run
from pkm_pin.studies.scenarios import run_case
from pkm_pin.ui.viz import export_html

#: Samples kept of the base run: enough for a replay (>= 2 frames), small for a fast export.
N_SAMPLES = 60
FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def fuzz(n: int) -> settings:
    """The fixed-seed profile with ``n`` examples."""
    return settings(FUZZ, max_examples=n)


@dataclasses.dataclass
class Base:
    run: Run
    data: bytes
    entries: dict[str, bytes]  # zip member name -> .npy bytes
    meta: dict
    dir: Path


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Base:
    full = run_case("delta", "pidff", 5.0, 1.59, 0.0, 1)
    run = dataclasses.replace(full, **{a: getattr(full, a)[:N_SAMPLES] for a in ARRAYS})
    data = run.to_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        entries = {name: zf.read(name) for name in zf.namelist()}
    meta = {**run.meta.to_dict(), "format_version": 2}
    return Base(run, data, entries, meta, tmp_path_factory.mktemp("fuzz"))


def npy(arr, allow_pickle: bool = False) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray(arr), allow_pickle=allow_pickle)
    return buf.getvalue()


def meta_entry(meta) -> bytes:
    return npy(np.array(json.dumps(meta, allow_nan=True)))


def archive(entries: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, payload in entries.items():
            zf.writestr(name, payload)
    return buf.getvalue()


def arrays_of(base: Base) -> dict[str, np.ndarray]:
    return {a: np.array(getattr(base.run, a)) for a in ARRAYS}


def with_arrays(base: Base, arrays: dict, allow_pickle: bool = False) -> bytes:
    entries = {"meta.npy": base.entries["meta.npy"]}
    entries.update({f"{k}.npy": npy(v, allow_pickle) for k, v in arrays.items()})
    return archive(entries)


def check(base: Base, data: bytes, export: bool = True) -> str:
    """Load ``data`` as a run file; on success compute the metrics and export the replay.
    Returns "refused" or "ok"; any exception other than a PkmError fails the test."""
    path = base.dir / "fuzz.npz"
    path.write_bytes(data)
    try:
        run = Run.load(path)
    except RunFileError as exc:
        msg = str(exc)
        assert "\n" not in msg and str(path) in msg, msg
        return "refused"
    run.metrics()
    if export:
        out = base.dir / "fuzz.html"
        try:
            export_html(run, out)
        except PkmError as exc:
            assert "\n" not in str(exc), str(exc)
            return "refused"
        assert out.stat().st_size > 0
    return "ok"


def test_base_file_round_trips(base):
    """The fuzz starts from a valid file: it loads, exports, and saves to the same bytes."""
    assert check(base, base.data) == "ok"
    assert Run.load(base.dir / "fuzz.npz").to_bytes() == base.data


# -- bytes ------------------------------------------------------------------------------------

def _hot_offsets(data: bytes) -> list[int]:
    """Start of every local header, of the .npy headers and of the central directory."""
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        offs = [i.header_offset for i in zf.infolist()]
    return [*offs, data.rfind(b"PK\x01\x02"), data.rfind(b"PK\x05\x06")]


@fuzz(150)
@given(st.data())
def test_byte_flips(base, data):
    raw = bytearray(base.data)
    hot = _hot_offsets(base.data)
    flips = data.draw(st.lists(st.tuples(
        st.one_of(st.integers(0, len(raw) - 1),
                  st.builds(lambda o, d: min(o + d, len(raw) - 1), st.sampled_from(hot),
                            st.integers(0, 90))),
        st.integers(1, 255)), min_size=1, max_size=6))
    for pos, mask in flips:
        raw[pos] ^= mask
    check(base, bytes(raw))


@fuzz(40)
@given(st.data())
def test_truncation(base, data):
    n = data.draw(st.integers(0, len(base.data) - 1))
    assert check(base, base.data[:n]) == "refused"


def test_corrupt_deflate_and_odd_zip_header(base):
    """zlib.error (a broken deflate stream) and NotImplementedError (an unknown compression
    method) become RunFileError."""
    with zipfile.ZipFile(io.BytesIO(base.data)) as zf:
        info = zf.getinfo("t.npy")
    start = info.header_offset + 30 + len(info.filename)  # local header is 30 bytes + name
    raw = bytearray(base.data)
    raw[start:start + 8] = b"\xff" * 8  # 0xff: a reserved deflate block type
    assert check(base, bytes(raw)) == "refused"
    odd = bytearray(base.data)
    central = odd.rfind(b"PK\x01\x02")
    odd[central + 10:central + 12] = (99).to_bytes(2, "little")  # method 99 (AES)
    assert check(base, bytes(odd)) == "refused"
    with pytest.raises(RunFileError, match="corrupt"):
        Run.load(base.dir / "fuzz.npz")


# -- entries ----------------------------------------------------------------------------------

@fuzz(25)
@given(missing=st.sets(st.sampled_from(["meta", *ARRAYS]), max_size=4),
       extra=st.lists(st.sampled_from(["extra.npy", "t2.npy", "notes.txt", "meta2.npy",
                                       "dir/q.npy"]), max_size=2, unique=True))
def test_missing_and_extra_entries(base, missing, extra):
    """Missing arrays are refused, and so are extra entries (the layout is versioned: a round
    trip would drop them silently)."""
    entries = {k: v for k, v in base.entries.items() if k.removesuffix(".npy") not in missing}
    entries.update({name: npy(np.zeros(3)) for name in extra})
    outcome = check(base, archive(entries), export=False)
    assert outcome == ("ok" if not missing and not extra else "refused")


DTYPES = ["O", "U5", "S3", "?", "c16", "f4", "f2", "i8", "i1", "u1", "M8[s]", "m8[s]",
          [("a", "f8"), ("b", "f8")]]


@fuzz(40)
@given(name=st.sampled_from(ARRAYS), dtype=st.sampled_from(DTYPES))
def test_wrong_dtypes(base, name, dtype):
    arrays = arrays_of(base)
    arr = arrays[name]
    if dtype == "O":
        arrays[name] = arr.astype(object)
    elif isinstance(dtype, list):
        arrays[name] = np.zeros(arr.shape, dtype=dtype)
    else:
        with np.errstate(all="ignore"):
            arrays[name] = (arr * 1000).astype("i8").astype(dtype) if dtype[0] in "Mm" \
                else arr.astype(dtype)
    outcome = check(base, with_arrays(base, arrays, allow_pickle=dtype == "O"))
    if np.dtype(dtype).kind not in "fiu":
        assert outcome == "refused"


def _reshape(arr: np.ndarray, how: str) -> np.ndarray:
    return {
        "short": arr[:-7], "empty": arr[:0], "scalar": np.array(1.0), "ravel": arr.ravel(),
        "transpose": arr.T, "add_dim": arr[..., None], "drop_col": arr[..., :-1] if arr.ndim == 2
        else arr[:, None], "add_col": np.concatenate([arr, arr[..., :1]], axis=-1)
        if arr.ndim == 2 else np.stack([arr, arr], axis=1), "one": arr[:1],
    }[how]


@fuzz(40)
@given(names=st.lists(st.sampled_from(ARRAYS), min_size=1, max_size=2, unique=True),
       how=st.sampled_from(["short", "empty", "scalar", "ravel", "transpose", "add_dim",
                            "drop_col", "add_col", "one"]))
def test_wrong_shapes(base, names, how):
    arrays = arrays_of(base)
    for name in names:
        arrays[name] = _reshape(arrays[name], how)
    outcome = check(base, with_arrays(base, arrays))
    # Every change breaks a rank, a length or a width (q_tree's in the replay), except a
    # ravel or transpose of 1-D arrays (identities).
    identity = (how in ("ravel", "transpose") and all(base.entries and
                                                      getattr(base.run, n).ndim == 1
                                                      for n in names)) or \
        all(arrays[n].shape == getattr(base.run, n).shape for n in names)  # e.g. (N, 0) arrays
    assert outcome == ("ok" if identity else "refused")


# Metrics of 1e308 values overflow (inf, nan): numpy warns, the run still loads.
@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                            "ignore:invalid value encountered:RuntimeWarning")
@fuzz(30)
@given(name=st.sampled_from(ARRAYS), value=st.sampled_from([math.nan, math.inf, -math.inf,
                                                            1e308, -1e308, 0.0]),
       where=st.sampled_from(["first", "last", "all"]))
def test_non_finite_and_extreme_values(base, name, value, where):
    arrays = arrays_of(base)
    arr = arrays[name]
    sel = {"first": (0,), "last": (-1,), "all": (slice(None),)}[where]
    arr[sel] = value
    outcome = check(base, with_arrays(base, arrays))
    if name == "t" and (not math.isfinite(value) or where == "all"):
        assert outcome == "refused"  # t must be finite and strictly increasing


# -- meta -------------------------------------------------------------------------------------

EVIL_NAME = 'x"><link name="evil'
HOSTILE = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**30), 10**30), st.just(10**400),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
    st.sampled_from(['x"><link name="evil', "<script>alert(1)</script>", "$\\frac{$", "",
                     "a" * 200, "2"]),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(),
                                                         max_size=2))
META_KEYS = ["robot", "robot_params", "payload_kg", "controller", "gains", "controller_model",
             "scenario", "trajectory", "control_period_s", "sensors", "seeds", "friction",
             "plant", "torque_limit", "redundancy_projection", "reference_peak_torque_nm",
             "replay", "versions", "complete", "error", "schema_version", "format_version"]
#: Values of the right type (mutations the run must survive, up to its range checks).
BENIGN = {
    "payload_kg": st.floats(0.0, 100.0), "torque_limit": st.one_of(
        st.floats(1e-3, 1e3), st.just(math.inf)), "control_period_s": st.floats(1e-5, 1.0),
    "reference_peak_torque_nm": st.one_of(st.just(math.nan), st.floats(0.0, 1e3)),
    "error": st.one_of(st.none(), st.text(max_size=20)), "complete": st.booleans(),
    "redundancy_projection": st.booleans(),
    "gains": st.dictionaries(st.text(max_size=4), st.lists(st.floats(), max_size=3), max_size=2),
    "scenario": st.one_of(st.none(), st.fixed_dictionaries(
        {"id": st.one_of(st.integers(-5, 99), st.sampled_from(["2", "s-1", EVIL_NAME]))})),
    "replay": st.one_of(st.none(), st.fixed_dictionaries(
        {"scene_offset_m": st.lists(st.floats(-1, 1), min_size=3, max_size=3),
         "camera_position_m": st.lists(st.floats(-5, 5), min_size=3, max_size=3)})),
    "robot": st.sampled_from(["delta", "r2.d+2", "x" * 64, "x" * 65, EVIL_NAME]),
    "controller": st.sampled_from(["pid", "ff-st-smc", "a b", "$x$", "<b>"]),
}
PARAM_KEYS = ["name", "n_legs", "base_radius", "leg_azimuths", "gravity", "arm_length",
              "rod_radius", "plate_inertia", "torque_limit", "forearm_length"]


@fuzz(30)
@given(meta=st.one_of(st.lists(st.integers(), max_size=3), st.integers(), st.text(max_size=5),
                      st.none(), st.floats(allow_nan=True), st.booleans()))
def test_meta_not_an_object(base, meta):
    assert check(base, archive({**base.entries, "meta.npy": meta_entry(meta)})) == "refused"


@fuzz(150)
@given(st.data())
def test_meta_mutations(base, data):
    meta = json.loads(json.dumps(base.meta))
    for _ in range(data.draw(st.integers(1, 3))):
        action = data.draw(st.sampled_from(["delete", "set", "param", "format", "replay",
                                            "benign", "benign"]))
        if action == "benign":
            key = data.draw(st.sampled_from(sorted(BENIGN)))
            meta[key] = data.draw(BENIGN[key])
        elif action == "delete":
            meta.pop(data.draw(st.sampled_from(META_KEYS)), None)
        elif action == "set":
            meta[data.draw(st.sampled_from(META_KEYS))] = data.draw(HOSTILE)
        elif action == "param" and isinstance(meta.get("robot_params"), dict):
            meta["robot_params"][data.draw(st.sampled_from(PARAM_KEYS))] = data.draw(HOSTILE)
        elif action == "format":
            meta["format_version"] = data.draw(st.sampled_from(
                [True, False, -5, 0, 1, 3, "2", 2.0, None, 10**30, [2]]))
        elif action == "replay":
            meta["replay"] = {"scene_offset_m": data.draw(HOSTILE),
                              "camera_position_m": [0.6, 0.6, 0.6]}
    check(base, archive({**base.entries, "meta.npy": meta_entry(meta)}))


@pytest.mark.parametrize("text", ["{", "[" * 100_000, "NaN", "", '{"format_version": 2}',
                                  "\x00", "1e999"])
def test_meta_not_json(base, text):
    """Not JSON, too deeply nested (RecursionError), or lacking every field."""
    entries = {**base.entries, "meta.npy": npy(np.array(text))}
    assert check(base, archive(entries)) == "refused"


@pytest.mark.parametrize("version", [True, -5, "2", 2.0, 0, 3])
def test_format_version_must_be_this_positive_integer(base, version):
    meta = {**base.meta, "format_version": version}
    path = base.dir / "version.npz"
    path.write_bytes(archive({**base.entries, "meta.npy": meta_entry(meta)}))
    with pytest.raises(RunFileError, match=r"format.version") as info:
        Run.load(path)
    assert str(path) in str(info.value)


NUMERIC_PARAMS = ["base_radius", "arm_length", "arm_mass", "arm_com", "arm_inertia_axis",
                  "arm_inertia_long", "actuator_inertia", "torque_limit", "forearm_length",
                  "forearm_mass", "rod_spacing", "rod_radius", "plate_mass", "plate_radius",
                  "payload_mass"]


@fuzz(80)
@given(changes=st.dictionaries(
    st.sampled_from(NUMERIC_PARAMS),
    st.one_of(st.floats(-10.0, 10.0), st.sampled_from([0.0, -0.0, 1e-300, 1e300, -1.0, 3]),
              st.floats(allow_nan=True, allow_infinity=True)),
    min_size=1, max_size=3),
    n_legs=st.sampled_from([3, 3, 3, 4, 2, 0, 17, 10**6, True]))
def test_robot_params_values(base, changes, n_legs):
    """The replay rebuilds the URDF from robot_params: odd numbers (zero, negative, huge,
    non-finite lengths and masses; leg counts out of range) load (meta types hold) and either
    replay or are refused with a RunFileError."""
    meta = json.loads(json.dumps(base.meta))
    params = meta["robot_params"]
    params.update(changes)
    if n_legs != 3:
        params["n_legs"] = n_legs
        if isinstance(n_legs, int) and 0 <= n_legs <= 17:
            params["leg_azimuths"] = [2 * math.pi * k / n_legs for k in range(n_legs)]
    outcome = check(base, archive({**base.entries, "meta.npy": meta_entry(meta)}))
    if n_legs not in (3, 4):
        assert outcome == "refused"


@pytest.mark.parametrize("replace", [(b"{'descr'", b"{\"descr'"), (b"'descr'", b"'de\ncr'"),
                                     (b"'fortran_order'", b"'fortran_order'(")])
def test_npy_header_that_breaks_numpys_literal_eval(base, replace):
    """numpy reads a .npy header with ast.literal_eval: an unclosed bracket there raises
    tokenize.TokenError (the third case; found by test_byte_flips in CI), the others numpy's
    ValueError; all must be the one-line RunFileError, not a traceback."""
    t = npy(arrays_of(base)["t"])
    bad = t.replace(*replace)
    assert bad != t
    entries = {f"{name}.npy": npy(arr) for name, arr in arrays_of(base).items()}
    entries["t.npy"] = bad
    with zipfile.ZipFile(io.BytesIO(base.data)) as zf:
        entries["meta.npy"] = zf.read("meta.npy")
    assert check(base, archive(entries)) == "refused"
