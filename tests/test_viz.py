"""Replay export: one offline HTML file, no server, no network; drawn in a real browser."""

from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pkm_pin.sim.runs import RunFileError
from pkm_pin.studies.scenarios import run_case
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
