"""Fuzz of the study layer's inputs (issue 22): study files, cache rows and scheduler addresses.

Whatever the input: ``load_study`` loads (a plain name, at most ``MAX_CASES`` cases) or raises a
one-line pkm_pin error naming the file; a cache entry is served only if it is a valid row of its
case, and then the table takes it; a scheduler address is refused in one line, and a server
that answers with arbitrary bytes is refused in one line within the deadline.

Fixed seeds (``derandomize``, no example database) and small budgets: about 15 s in all on a
loaded core. Every server listens on 127.0.0.1 and stops by itself.
"""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pkm_pin.exceptions import ParameterError, PkmError, SchedulerUnreachableError
from pkm_pin.sim.reading import LEVELS, Reading
from pkm_pin.studies import executor
from pkm_pin.studies import study as study_mod
from pkm_pin.studies.executor import CaseCache
from pkm_pin.studies.study import (
    METRIC_COLUMNS,
    CaseSpec,
    _row,
    case_key,
    count_readings,
    load_study,
    readings_of,
    robot_files_hash,
    row_problem,
    write_table,
)

FUZZ = settings(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow, HealthCheck.data_too_large])


def fuzz(n: int) -> settings:
    return settings(FUZZ, max_examples=n)


# -- study files -----------------------------------------------------------------------------

BASE = """[study]
name = "fuzz"
robot = "delta"
scenarios = [3, "sweep"]
controllers = ["pidff"]
design = "one-at-a-time"
cycles = 1
sweep_accels_g = [30.0]
sweep_payloads_kg = [0.0]

[baseline]
velocity = "exact"

[factors]
torque_limit = ["paper", "unlimited"]
delay = [0, 1]
"""

HOSTILE = ['"../x/y"', '"/tmp/abs"', '"a\\u0000b"', '"a\\nb"', '".."', '""', '"x"', "0", "-1",
           "1e300", "nan", "inf", "true", "9223372036854775807", "[]", "[1, 2]", '["a", "a"]',
           "[0, 0]", "[0.0, -0.0]", "{}", "{ a = 1 }", '"full-factorial"', '"list"', '"sweep"',
           "[" * 200 + "]" * 200, "[" + ", ".join(map(str, range(3000))) + "]",
           '["lowpass-difference", "difference", "alpha-beta", "exact"]', "[true, false]",
           '"1/2"', "1.5", "[3, 3]", '"\\ud7ff"', '"\u0661\u0662"']
KEYS = ["name", "robot", "scenarios", "controllers", "design", "cycles", "sweep_accels_g",
        "sweep_payloads_kg", "description", "velocity", "torque_limit", "delay", "noise_seed",
        "encoder_noise", "cycle", "split", "payload_known", "bogus"]
SECTIONS = ["[study]", "[baseline]", "[factors]", "[[case]]", "[other]"]


@st.composite
def study_texts(draw) -> str:
    lines = BASE.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["set", "add", "drop", "section", "junk"]))
        idx = [i for i, line in enumerate(lines) if "=" in line]
        if kind == "set" and idx:
            i = draw(st.sampled_from(idx))
            lines[i] = f"{lines[i].split('=', 1)[0]}= {draw(st.sampled_from(HOSTILE))}"
        elif kind == "add":
            lines.insert(draw(st.integers(0, len(lines))),
                         f"{draw(st.sampled_from(KEYS))} = {draw(st.sampled_from(HOSTILE))}")
        elif kind == "drop" and idx:
            del lines[draw(st.sampled_from(idx))]
        elif kind == "section":
            lines.insert(draw(st.integers(0, len(lines))), draw(st.sampled_from(SECTIONS)))
        else:
            lines.append(draw(st.text(max_size=40)))
    return "\n".join(lines) + "\n"


@fuzz(80)
@given(text=study_texts())
def test_fuzz_study_files(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8", errors="surrogatepass")
    try:
        s = load_study(p)
    except PkmError as exc:
        assert "\n" not in str(exc) and str(p) in str(exc), str(exc)
        return
    # The name is a plain, visible file name (checked here without the loader's pattern).
    assert s.name.isascii() and s.name.isprintable() and not s.name.startswith(".")
    assert "/" not in s.name and "\\" not in s.name and " " not in s.name
    assert (tmp_path / f"{s.name}.parquet").parent == tmp_path
    assert 1 <= len(s.cases) <= study_mod.MAX_CASES


@fuzz(60)
@given(raw=st.binary(max_size=300))
def test_fuzz_random_bytes_as_study_files(tmp_path, raw):
    p = tmp_path / "s.toml"
    p.write_bytes(raw)
    with pytest.raises(PkmError) as err:
        load_study(p)
    assert "\n" not in str(err.value)


_FIELD_LEVELS = {**{k: list(v) for k, v in LEVELS.items() if k != "split"},
                 "split": ["1/2", "2/3"], "encoder_noise": [0.0, 0.5, 1.0, 2.0],
                 "noise_seed": [0, 1, 2, 3]}


@fuzz(100)
@given(data=st.data())
def test_fuzz_the_count_equals_the_expansion(data):
    """count_readings (no expansion) against len(readings_of) (the expansion), for random
    factors, baselines and both designs."""
    names = data.draw(st.lists(st.sampled_from(sorted(_FIELD_LEVELS)), min_size=1, max_size=4,
                               unique=True))
    factors = {n: data.draw(st.lists(st.sampled_from(_FIELD_LEVELS[n]), min_size=1,
                                     unique=True)) for n in names}
    base = {n: data.draw(st.sampled_from(_FIELD_LEVELS[n])) for n in
            data.draw(st.lists(st.sampled_from(sorted(_FIELD_LEVELS)), max_size=3, unique=True))}
    baseline = Reading(**base)
    for design in ("full-factorial", "one-at-a-time"):
        assert count_readings(design, factors, baseline, []) == len(
            readings_of(design, factors, baseline, []))


# -- cache rows ------------------------------------------------------------------------------

SPEC = CaseSpec("delta", 3, "3", "pidff", Reading(delay=1).to_dict(), cycles=1)


@pytest.fixture(scope="module")
def valid_row():
    key = case_key(SPEC, robot_files_hash("delta"))
    row = _row(SPEC, key)
    row.update({m: 0.5 for m in METRIC_COLUMNS}, n_cycles=1, wall_s=0.1, status="ok")
    assert row_problem(row, SPEC, key) is None
    return key, executor._json_safe(row)


JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=3)
                    | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=12)


@fuzz(150)
@given(data=st.data())
def test_fuzz_cache_rows(tmp_path, valid_row, data):
    key, good = valid_row
    row = dict(good)
    kind = data.draw(st.sampled_from(["value", "drop", "add", "whole", "bytes", "deep"]))
    if kind == "value":
        for k in data.draw(st.lists(st.sampled_from(sorted(row)), min_size=1, max_size=3)):
            row[k] = data.draw(JSON)
    elif kind == "drop":
        del row[data.draw(st.sampled_from(sorted(row)))]
    elif kind == "add":
        row[data.draw(st.text(max_size=10))] = data.draw(JSON)
    cache = CaseCache(tmp_path)
    cache.cases.mkdir(parents=True, exist_ok=True)
    entry = cache.cases / f"{key}.json"
    if kind == "whole":
        entry.write_text(json.dumps(data.draw(JSON)))
    elif kind == "bytes":
        entry.write_bytes(data.draw(st.binary(max_size=200)))
    elif kind == "deep":
        n = data.draw(st.integers(10, 200_000))
        entry.write_text("{\"key\": " + "[" * n + "]" * n + "}")
    else:
        entry.write_text(json.dumps(row))
    got = cache.get(key, SPEC)
    if got is not None:  # served: a valid row of the case, which the table takes
        assert got["key"] == key and got["status"] in ("ok", "incomplete", "error")
        write_table([got], tmp_path / "t.parquet")


# -- scheduler addresses ---------------------------------------------------------------------

ADDRESS_PARTS = ["tcp://", "tls://", "ucx://", "inproc://", "http://", "", "127.0.0.1", "[::1]",
                 "[::1", "localhost", "a b", ":", ":0", ":8786", ":65536", ":99999999999", "/",
                 "\u0661", "\n", "\0", "//", "@"]


@fuzz(300)
@given(address=st.lists(st.sampled_from(ADDRESS_PARTS), max_size=5).map("".join)
       | st.text(max_size=30))
def test_fuzz_scheduler_addresses(address):
    """Parsed only (nothing is connected to): a (host, port) of tcp://HOST:PORT, or one line."""
    try:
        host, port = executor.scheduler_address(address)
    except ParameterError as exc:
        assert "\n" not in str(exc) and "tcp://HOST:PORT" in str(exc)
        return
    assert address.startswith("tcp://") and 1 <= port <= 65535 and host.isascii()
    assert not any(c.isspace() for c in host) and "/" not in host


class _Replier:
    """A 127.0.0.1 server that answers each connection with the next queued bytes, then closes
    it; it stops when closed, or by itself after 120 s."""

    def __init__(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.sock.settimeout(0.1)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.replies: list[bytes] = []
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self):
        end = time.monotonic() + 120.0
        while not self.stop.is_set() and time.monotonic() < end:
            try:
                conn, _ = self.sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with conn:
                try:
                    conn.sendall(self.replies.pop(0) if self.replies else b"")
                except OSError:
                    pass

    def close(self):
        self.stop.set()
        self.thread.join(30)
        self.sock.close()


@pytest.fixture(scope="module")
def replier():
    r = _Replier()
    yield r
    r.close()


@fuzz(40)
@given(reply=st.binary(max_size=64) | st.builds(
    lambda n, tail: n.to_bytes(8, "little") + tail, st.integers(0, 2**64 - 1),
    st.binary(max_size=64)))
def test_fuzz_what_a_scheduler_answers(replier, reply):
    """Arbitrary first bytes (and ones that start with a length): one line, fast, and never a
    Dask client (no valid handshake among them)."""
    replier.replies.append(reply)
    with pytest.raises(SchedulerUnreachableError) as err:
        executor.connect_scheduler(replier.address, timeout_s=3.0)
    assert "\n" not in str(err.value) and replier.address in str(err.value)
