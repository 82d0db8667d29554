"""Behaviour tests of pkm_pin.sim written against the survivors of a mutation run
(tools/mutation.sh sim, docs/mutation.md): readings, run files and their messages."""

from __future__ import annotations

import dataclasses
import io
import zipfile

import numpy as np
import pytest

from pkm_pin.exceptions import ParameterError, RunFileError
from pkm_pin.sim.reading import Reading
from pkm_pin.sim.runs import (
    ARRAYS,
    META_SCHEMA_VERSION,
    RunMeta,
    _one_line,
    _regenerate_hint,
    short_repr,
)
from pkm_pin.studies.scenarios import run_case


@pytest.fixture(scope="module")
def tiny_run():
    """A 40-sample closed-loop run (scenario-like, 5 G PIDFF): real meta, real arrays."""
    full = run_case("delta", "pidff", 5.0, 1.59, 0.0, 1)
    return dataclasses.replace(full, **{a: getattr(full, a)[:40] for a in ARRAYS})


# -- readings --------------------------------------------------------------------------------

def test_reading_from_dict_builds_the_reading_and_fills_the_defaults():
    r = Reading.from_dict({"velocity": "exact", "delay": 1})
    assert r == Reading(velocity="exact", delay=1)
    assert Reading.from_dict({}) == Reading()


@pytest.mark.parametrize("data, key, value", [
    ({"velocity": "kalman"}, "case[2].velocity", "kalman"),
    ({"delay": 2}, "case[2].delay", 2),
    ({"speed": 1}, "case[2].speed", 1),
    (["velocity"], "case[2]", ["velocity"])])
def test_reading_from_dict_errors_name_the_key_value_and_source(data, key, value):
    with pytest.raises(ParameterError) as err:
        Reading.from_dict(data, "study.toml", "case[2]")
    e = err.value
    assert (e.key, e.value, e.source) == (key, value, "study.toml")
    assert "allowed" in e.allowed or "must be a table" in e.allowed
    # The default key is "reading" and no source.
    with pytest.raises(ParameterError) as err:
        Reading.from_dict(data)
    assert err.value.key == key.replace("case[2]", "reading") and err.value.source is None


def test_reading_from_dict_lists_the_fields_and_the_levels():
    with pytest.raises(ParameterError) as err:
        Reading.from_dict({"speed": 1})
    assert err.value.allowed == f"unknown field: allowed {[f.name for f in dataclasses.fields(Reading)]}"
    with pytest.raises(ParameterError) as err:
        Reading.from_dict({"velocity": "kalman"})
    assert err.value.allowed == ("allowed: ['lowpass-difference', 'difference', 'alpha-beta', "
                                 "'exact']")


def test_reading_changes_and_label_name_what_differs_from_the_default():
    assert Reading().changes() == {} and Reading().label() == "default"
    r = Reading(velocity="exact", delay=1, encoder_noise=2)
    assert r.changes() == {"velocity": "exact", "delay": 1, "encoder_noise": 2.0}
    assert r.label() == "velocity=exact, delay=1, encoder_noise=2.0"  # the fields' order
    # A level equal to the default is no change (0 counts and 0.0 counts: one reading).
    assert Reading(encoder_noise=0, split=None).changes() == {}
    assert Reading(split="1/2").label() == "split=1/2"


def test_reading_split_value():
    assert Reading().split_value(0.37) == 0.37  # None: the setup's
    assert Reading(split="1/2").split_value(0.37) == 0.5
    assert Reading(split="2/3").split_value(0.37) == 2.0 / 3.0


# -- run files -------------------------------------------------------------------------------

def test_short_repr_is_one_line_and_cut_with_an_ellipsis():
    assert short_repr("a\nb\rc") == repr("a\nb\rc")  # repr escapes them already
    assert short_repr(np.array([[1, 2], [3, 4]])) == "array([[1, 2],        [3, 4]])"
    text = "x" * 100
    assert short_repr(text, limit=50) == repr(text)[:47] + "..."
    assert len(short_repr(text, limit=50)) == 50
    assert short_repr("x" * 78) == repr("x" * 78)  # 80 characters: at the limit, kept whole
    assert short_repr("x" * 79) == repr("x" * 79)[:77] + "..."


def test_one_line_collapses_whitespace_and_cuts_at_200():
    assert _one_line(ValueError("bad\n   value\tthere ")) == "bad value there"
    long = ValueError("word " * 100)
    assert _one_line(long) == ("word " * 100)[:200]


def test_regenerate_hint_is_the_command_that_writes_such_a_run():
    meta = {"robot": "delta", "controller": "pidff", "scenario": {"id": 3}}
    assert _regenerate_hint(meta) == ("pkm-pin simulate delta --controller pidff --scenario 3 "
                                      "--out RUN.npz")
    assert _regenerate_hint({}) == "pkm-pin simulate ROBOT --out RUN.npz"
    # What the old file does not say (or says in another type) is left out.
    assert _regenerate_hint({"robot": "spider4", "controller": 3, "scenario": [3]}) == \
        "pkm-pin simulate spider4 --out RUN.npz"
    assert _regenerate_hint({"robot": "delta", "scenario": {"name": "x"}}) == \
        "pkm-pin simulate delta --out RUN.npz"


def test_run_file_is_a_deterministic_zip_of_npy_arrays(tiny_run):
    """Same run, same bytes, whatever the clock: fixed dates, deflated, mode 0644, plain .npy
    (no pickles), one member per array and the meta."""
    data = tiny_run.to_bytes()
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        infos = zf.infolist()
        assert [i.filename for i in infos] == ["meta.npy"] + [a + ".npy" for a in ARRAYS]
        for i in infos:
            assert i.date_time == (1980, 1, 1, 0, 0, 0)
            assert i.compress_type == zipfile.ZIP_DEFLATED
            assert i.external_attr >> 16 == 0o644
        for a in ARRAYS:
            arr = np.lib.format.read_array(io.BytesIO(zf.read(a + ".npy")), allow_pickle=False)
            np.testing.assert_array_equal(arr, getattr(tiny_run, a))
    # Deflated: the 40-sample run is much smaller than its raw arrays.
    raw = sum(getattr(tiny_run, a).nbytes for a in ARRAYS)
    assert len(data) < raw


def test_meta_errors_name_the_file_and_what_is_wrong(tiny_run):
    good = tiny_run.meta.to_dict()
    assert RunMeta.from_dict(good, "f.npz") == tiny_run.meta
    cases = [
        ([1, 2], "f.npz: meta is list, not a JSON object"),
        ({**good, "schema_version": True}, "f.npz: meta schema_version True is not a positive "
                                           "integer"),
        ({**good, "schema_version": 0}, "f.npz: meta schema_version 0 is not a positive integer"),
        ({**good, "schema_version": "1"}, "f.npz: meta schema_version '1' is not a positive "
                                          "integer"),
        ({k: v for k, v in good.items() if k != "schema_version"},
         "f.npz: meta schema_version None is not a positive integer"),
        ({**good, "schema_version": META_SCHEMA_VERSION + 1},
         f"f.npz: meta schema version {META_SCHEMA_VERSION + 1} is newer than the one this "
         f"pkm_pin reads ({META_SCHEMA_VERSION})"),
        ({k: v for k, v in good.items() if k != "robot"}, "f.npz: meta lacks ['robot']"),
        ({**good, "robot": "a b"}, "f.npz: meta 'robot' = 'a b': must be a string matching"),
        ({**good, "controller": 7}, "f.npz: meta 'controller' = 7: must be a string matching"),
    ]
    for data, message in cases:
        with pytest.raises(RunFileError) as err:
            RunMeta.from_dict(data, "f.npz")
        assert str(err.value).startswith(message), (str(err.value), message)
    # A field added in a later format ("reading") may be absent: an older file loads.
    old = {k: v for k, v in good.items() if k != "reading"}
    assert RunMeta.from_dict(old, "f.npz").reading is None


def test_run_errors_name_the_file_the_array_and_the_shape(tiny_run):
    where = "r.npz"
    with pytest.raises(RunFileError, match=r"^r\.npz: meta is dict, not a RunMeta$"):
        dataclasses.replace(tiny_run, meta={}).validate(where)
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q.astype(complex)).validate(where)
    assert str(err.value) == ("r.npz: array 'q' has dtype complex128: must be real numbers "
                              "(float or int)")
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=list(tiny_run.q)).validate(where)
    assert str(err.value) == "r.npz: array 'q' has dtype list: must be real numbers (float or int)"
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q[:, 0]).validate(where)
    assert str(err.value) == "r.npz: array 'q' has shape (40,): must be (N, n)"
    # The run's own name when no file is given.
    with pytest.raises(RunFileError) as err:
        dataclasses.replace(tiny_run, q=tiny_run.q[:, 0]).validate()
    assert str(err.value).startswith(f"{tiny_run.where}: array 'q'")
    tiny_run.validate(where)  # and the run itself is valid


def test_run_plot_writes_tracking_and_torques(tiny_run, tmp_path):
    """Run.plot is ui.plots.plot_run: two PNGs named after the path, this run and the others."""
    tiny_run.plot(tmp_path / "run", others=[tiny_run])
    for name in ("run_tracking.png", "run_torques.png"):
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG", name
