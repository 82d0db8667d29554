"""Replay export: one offline HTML file, no server, no network; drawn in a real browser; the
same run gives the same bytes; hostile run files give one-line RunFileErrors."""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import os
import re
import shutil
import socket
import subprocess
import sys
import uuid
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pkm_pin.sim.runs import ARRAYS, NAME_PATTERN, Run, RunFileError
from pkm_pin.studies.scenarios import run_case
from pkm_pin.ui import viz
from pkm_pin.ui.cli import main
from pkm_pin.ui.viz import export_html

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("viz") / "run.npz"
    run_case("delta", "ff-st-smc", 5.0, 1.59, 0.0, 1).save(path)
    return path


@pytest.fixture(scope="module")
def html_file(run_file, tmp_path_factory):
    return export_html(run_file, tmp_path_factory.mktemp("html") / "replay.html")


EXTERNAL = re.compile(r"""(src|href)\s*=\s*["']?\s*(https?:)?//|fetch\(\s*["']https?:|"""
                      r"""url\(\s*["']?https?:|import\s*\(?\s*["']https?:""", re.I)


def test_html_is_self_contained(html_file):
    text = html_file.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in text
    assert not EXTERNAL.search(text), EXTERNAL.search(text)
    # Every fetch is of an inline data: URI.
    fetches = re.findall(r'fetch\("([a-z]+):', text)
    assert fetches and set(fetches) == {"data"}
    # meshcat's library can open a WebSocket in Viewer.connect(); our page never calls it.
    page_script = text.split("var viewer = new MeshCat.Viewer", 1)[1]
    assert "connect(" not in page_script and "WebSocket" not in page_script


def test_export_opens_no_socket_and_starts_no_process(run_file, tmp_path, monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("the export must not open a socket or start a process")

    monkeypatch.setattr(socket.socket, "bind", refuse)
    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(subprocess, "Popen", refuse)
    export_html(run_file, tmp_path / "r.html")


def test_bad_run_file_leaves_no_html(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"garbage")
    out = tmp_path / "r.html"
    with pytest.raises(RunFileError):
        export_html(bad, out)
    assert not out.exists() and not list(tmp_path.glob(".r.html*"))
    assert main(["replay", str(bad), "--html", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.npz" in err[0] and not out.exists()
    assert main(["replay", str(tmp_path / "none.npz"), "--html", str(out)]) == 2


def test_unwritable_output_is_one_line(run_file, tmp_path, capsys):
    rc = main(["replay", str(run_file), "--html", str(tmp_path / "no" / "dir" / "r.html")])
    assert rc == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def _colour_counts(png: Path) -> dict[str, int]:
    import matplotlib.image as mpimg

    img = (mpimg.imread(png)[..., :3] * 255).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        "rods (orange)": int(np.sum((r > 170) & (g > 70) & (g < 190) & (b < 90) & (r - b > 100))),
        "arms (blue)": int(np.sum((b > 120) & (b - r > 70) & (b - g > 30))),
        "plate (green)": int(np.sum((g > 110) & (g - r > 50) & (g - b > 40))),
    }


def test_replay_draws_the_robot_in_a_real_browser(html_file, tmp_path):
    """Headless Chromium, network off (a dead proxy and no DNS), renders the file: the robot's
    colours must be on screen, not a blank scene."""
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is required in CI (.ci/run installs Debian's package)")
        pytest.skip("chromium not installed (apt-get install chromium)")
    shot = tmp_path / "shot.png"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
           "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND",
           "--window-size=1000,700", "--virtual-time-budget=8000", f"--screenshot={shot}",
           html_file.as_uri()]
    subprocess.run(cmd, check=True, timeout=120, capture_output=True)
    counts = _colour_counts(shot)
    # Thin rods and arms cover a few thousand pixels at this size; a blank scene has none.
    assert all(c > 150 for c in counts.values()), counts


# -- hostile run files, deterministic ids, no socket ------------------------------------------



@pytest.fixture(scope="module")
def small_run(run_file):
    """The run cut to 60 samples (2 s of replay at the 30 frames/s display rate: fast)."""
    run = Run.load(run_file)
    return dataclasses.replace(run, **{a: getattr(run, a)[:60] for a in ARRAYS})


def _commands(page: str) -> list[dict]:
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(b64))
            for b64 in re.findall(r'fetch\("data:application/octet-binary;base64,([^"]*)"\)',
                                  page)]


def _uuids(obj) -> list[str]:
    """Every uuid-shaped string in a decoded command (object, geometry and material ids)."""
    if isinstance(obj, dict):
        return [u for v in obj.values() for u in _uuids(v)]
    if isinstance(obj, list | tuple):
        return [u for v in obj for u in _uuids(v)]
    if isinstance(obj, str) and re.fullmatch(r"[0-9a-f]{8}(-[0-9a-f]{4}){3}-[0-9a-f]{12}", obj):
        return [obj]
    return []


def test_exports_are_byte_identical_with_no_uuid1(small_run, run_file, tmp_path):
    a = export_html(small_run, tmp_path / "a.html").read_bytes()
    b = export_html(small_run, tmp_path / "b.html").read_bytes()
    assert a == b
    # From the file (a fresh load) too.
    small_run.save(tmp_path / "small.npz")
    assert export_html(tmp_path / "small.npz", tmp_path / "c.html").read_bytes() == a
    ids = [u for c in _commands(a.decode("utf-8")) for u in _uuids(c)]
    assert ids, "the scene has objects with ids"
    # Version 5 (name-based: "pkm/<counter>"), never version 1 (clock + MAC address).
    assert {uuid.UUID(u).version for u in ids} == {5}
    expected = {str(uuid.uuid5(viz.REPLAY_NAMESPACE, f"pkm/{k}")) for k in range(len(ids))}
    assert set(ids) <= expected
    # meshcat's uuid module is restored after the build.
    import meshcat.geometry as mg

    assert mg.uuid is uuid


def test_export_calls_no_socket_and_no_uuid1_in_process(small_run, tmp_path, monkeypatch):
    import _socket

    def refuse(*a, **k):
        raise AssertionError("the export must not open a socket nor make a time-based uuid")

    viz._import_meshcat()  # a fresh import is covered by the strace test below
    monkeypatch.setattr(socket, "socket", refuse)
    monkeypatch.setattr(_socket, "socket", refuse)
    monkeypatch.setattr(uuid, "uuid1", refuse)
    monkeypatch.setattr(uuid, "getnode", refuse)
    for name in ("_generate_time_safe", "_uuid_generate_time", "_unix_getnode"):
        if hasattr(uuid, name):
            monkeypatch.setattr(uuid, name, refuse)
    assert export_html(small_run, tmp_path / "r.html").stat().st_size > 0


STRACE = shutil.which("strace")


@pytest.mark.skipif(STRACE is None, reason="strace not installed")
def test_export_under_strace_makes_no_network_call(small_run, tmp_path):
    """A fresh interpreter (meshcat imported for the first time: its import makes a default
    material, i.e. a uuid) exports a run: strace sees no socket(), connect(), bind()..."""
    small_run.save(tmp_path / "run.npz")
    log = tmp_path / "strace.log"
    code = ("import sys; from pkm_pin.ui.viz import export_html; "
            "export_html(sys.argv[1], sys.argv[2])")
    proc = subprocess.run([STRACE, "-f", "-qq", "-e", "trace=network", "-o", str(log),
                           sys.executable, "-c", code, str(tmp_path / "run.npz"),
                           str(tmp_path / "r.html")], capture_output=True, text=True,
                          timeout=300)
    if proc.returncode != 0 and "ptrace" in proc.stderr:
        pytest.skip(f"strace cannot trace here: {proc.stderr.strip()[:200]}")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "r.html").stat().st_size > 0
    calls = [line for line in log.read_text().splitlines()
             if re.search(r"\b(socket|connect|bind|sendto|socketpair)\(", line)]
    assert calls == []


def _hostile(small_run, tmp_path, name="hostile.npz", meta=None, **arrays) -> Path:
    """small_run with meta fields and arrays replaced, saved (bypassing every check)."""
    run = dataclasses.replace(small_run, **arrays)
    if meta:
        run = dataclasses.replace(run, meta=dataclasses.replace(run.meta, **meta))
    path = tmp_path / name
    path.write_bytes(run.to_bytes())
    return path


EVIL = 'x"><link name="evil'


@pytest.mark.parametrize("key", ["robot", "controller"])
def test_names_are_validated_on_load(small_run, tmp_path, capsys, key):
    path = _hostile(small_run, tmp_path, meta={key: EVIL})
    with pytest.raises(RunFileError) as info:
        Run.load(path)
    msg = str(info.value)
    assert f"'{key}'" in msg and NAME_PATTERN in msg and str(path) in msg
    out = tmp_path / "r.html"
    assert main(["replay", str(path), "--html", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "hostile.npz" in err[0] and not out.exists()


def test_robot_params_name_cannot_reach_the_urdf(small_run, tmp_path):
    params = {**small_run.meta.robot_params, "name": EVIL}
    path = _hostile(small_run, tmp_path, meta={"robot_params": params})
    with pytest.raises(RunFileError, match=r"robot_params\.name.*" + re.escape(NAME_PATTERN)):
        Run.load(path)
    # An in-memory run is checked by the export too, before any URDF is made.
    run = dataclasses.replace(small_run, meta=dataclasses.replace(small_run.meta,
                                                                  robot_params=params))
    with pytest.raises(RunFileError, match=r"robot_params\.name"):
        export_html(run, tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()


def test_in_memory_hostile_names_are_refused_by_the_export(small_run, tmp_path):
    run = dataclasses.replace(small_run, meta=dataclasses.replace(
        small_run.meta, controller="</title><script>alert(1)</script>"))
    with pytest.raises(RunFileError, match="'controller'"):
        export_html(run, tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()


def test_replay_needs_robot_params(small_run, tmp_path):
    params = {k: v for k, v in small_run.meta.robot_params.items() if k != "arm_length"}
    path = _hostile(small_run, tmp_path, meta={"robot_params": params})
    with pytest.raises(RunFileError, match=r"robot_params' lacks \['arm_length'\]") as info:
        export_html(path, tmp_path / "r.html")
    assert str(path) in str(info.value)


@pytest.mark.parametrize("case", ["narrow", "wide", "nan", "short"])
def test_q_tree_must_fit_the_model(small_run, tmp_path, case):
    q = small_run.q_tree
    q_tree = {"narrow": q[:, :-1], "wide": np.hstack([q, q[:, :1]]),
              "nan": np.where(np.arange(len(q))[:, None] == 5, np.nan, q), "short": q[:-1]}[case]
    path = _hostile(small_run, tmp_path, q_tree=q_tree)
    with pytest.raises(RunFileError, match="q_tree") as info:
        export_html(path, tmp_path / "r.html")
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg
    if case in ("narrow", "wide"):
        assert f"(N, {q.shape[1]})" in msg  # the model's nq, from robot_params
    assert not (tmp_path / "r.html").exists()


@pytest.mark.parametrize("t", ["zeros", "nan", "decreasing"])
def test_t_must_be_finite_and_increasing(small_run, tmp_path, t):
    bad = {"zeros": np.zeros_like(small_run.t), "nan": np.full_like(small_run.t, np.nan),
           "decreasing": small_run.t[::-1].copy()}[t]
    path = _hostile(small_run, tmp_path, t=bad)
    with pytest.raises(RunFileError, match="'t'"):
        Run.load(path)


@pytest.mark.parametrize("change", ["torque_limit_str", "torque_limit_zero", "tau_str",
                                    "X_meas_2", "tau_object"])
def test_what_plot_reads_is_checked(small_run, tmp_path, change):
    n = len(small_run.t)
    if change == "torque_limit_str":
        path, key = _hostile(small_run, tmp_path, meta={"torque_limit": "10"}), "torque_limit"
    elif change == "torque_limit_zero":
        path, key = _hostile(small_run, tmp_path, meta={"torque_limit": 0.0}), "torque_limit"
    elif change == "tau_str":
        path, key = _hostile(small_run, tmp_path, tau=small_run.tau.astype(str)), "tau"
    elif change == "X_meas_2":
        path, key = _hostile(small_run, tmp_path, X_meas=small_run.X_meas[:, :2]), "X_meas"
    else:  # an object array needs pickle: numpy refuses it without allow_pickle
        entries = json.dumps({**small_run.meta.to_dict(), "format_version": 2})
        buf = io.BytesIO()
        with zipfile.ZipFile(buf, "w") as zf:
            for name in ("meta", *ARRAYS):
                b = io.BytesIO()
                arr = (np.array(entries) if name == "meta" else
                       np.empty(n, dtype=object) if name == "tau" else getattr(small_run, name))
                np.lib.format.write_array(b, arr, allow_pickle=True)
                zf.writestr(name + ".npy", b.getvalue())
        path, key = tmp_path / "hostile.npz", "corrupt"
        path.write_bytes(buf.getvalue())
    with pytest.raises(RunFileError, match=key) as info:
        Run.load(path).plot()
    assert str(path) in str(info.value) and "\n" not in str(info.value)
    # A run made in memory is checked by the plot as well.
    if change == "X_meas_2":
        with pytest.raises(RunFileError, match="X_meas"):
            dataclasses.replace(small_run, X_meas=small_run.X_meas[:, :2]).plot()
