"""The documentation site: it builds with the README's command (offline, warnings as errors),
and headless Chromium draws its home page's figure and a tutorial's figures and replay.

The build executes the notebooks (short settings) through MyST-NB; it needs the ``docs`` extra,
which CI installs (``.ci/run``). Elsewhere the tests skip without Sphinx."""

from __future__ import annotations

import functools
import http.server
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = (REPO / "README.md").read_text(encoding="utf-8")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
#: Every page of the site, in its sections (a page lost from a toctree or a file fails here).
PAGES = ["index", "getting_started", "glossary", "development", "mutation", "gcode",
         "tutorials/index", "tutorials/01_model_error", "tutorials/02_pidff_vs_ffstsmc",
         "tutorials/03_spider4_redundancy", "tutorials/04_studies", "tutorials/05_delta_explorer",
         "tutorials/06_model_error_explorer", "tutorials/07_spider4_explorer",
         "guide/index", "guide/robots", "guide/reading", "guide/closed_loop",
         "guide/trajectories", "guide/retiming", "guide/compliance", "guide/studies",
         "guide/replay", "results/index", "results/paper_tables", "results/robustness",
         "results/model_error", "results/table_x", "results/spider4", "results/fastest_motion",
         "results/plant_accuracy", "api/index", "tutorials/08_own_controller", "robots",
         "controllers", "input_checks", "security", "speed", "contracts-issue26",
         "planted_review", "gcode_cutter_comp", "gcode_corpus", "planted_wave2", "planted_wave3",
         "results/spider4_sensitivity"]


def _need(tool, what):
    if tool is None:
        if os.environ.get("CI"):
            pytest.fail(f"{what} is required in CI (.ci/run installs it)")
        pytest.skip(f"{what} not installed")


def _readme_build_command() -> list[str]:
    """The README's docs command: ``python -m sphinx ... docs OUT`` (after its install step)."""
    line = next(b for b in re.findall(r"```bash\n(.*?)```", README, flags=re.S) if "sphinx" in b)
    cmd = shlex.split(line.strip().split("&&")[-1])
    assert cmd[1:3] == ["-m", "sphinx"] and "-W" in cmd and cmd[-2] == "docs", cmd
    return cmd


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    try:
        import myst_nb  # noqa: F401
        import sphinx  # noqa: F401
    except ImportError:
        _need(None, "the docs extra (pip install '.[docs]')")
    cmd = _readme_build_command()
    out = tmp_path_factory.mktemp("site")
    # The README's command with this interpreter and a scratch output directory.
    res = subprocess.run([sys.executable, *cmd[1:-1], str(out)], cwd=REPO, capture_output=True,
                         text=True, timeout=1500)
    warnings = [ln for ln in res.stderr.splitlines() if "WARNING" in ln or "ERROR" in ln
                if "IPKernelApp" not in ln]  # the kernel's own notice about its TCP transport
    assert res.returncode == 0 and not warnings, "\n".join(warnings) or res.stderr[-3000:]
    return out


def test_every_page_is_built(site):
    missing = [p for p in PAGES if not (site / f"{p}.html").is_file()]
    assert not missing, missing
    api = sorted(p.stem for p in (site / "api" / "generated").glob("pkm_pin*.html"))
    # The reference has a page per module (45 modules today) with their docstrings.
    assert "pkm_pin.studies.model_error" in api and len(api) > 40, api
    page = (site / "api" / "generated" / "pkm_pin.studies.model_error.html").read_text()
    assert "Run the cross-check" in page


def test_the_pages_load_nothing_from_the_network(site):
    """Offline: no script, style or image from another host."""
    for html in site.rglob("*.html"):
        text = html.read_text(encoding="utf-8")
        remote = re.findall(r'<(?:script|link|img)[^>]+(?:src|href)="(https?://[^"]+)"', text)
        assert not remote, (html.relative_to(site), remote[:3])


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def served(site):
    """The site on http://127.0.0.1 (one origin, so the probe page can read a page's DOM)."""
    handler = functools.partial(_Quiet, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield site, f"http://127.0.0.1:{server.server_address[1]}"
    server.shutdown()


PROBE = """<!doctype html><html><body style="margin:0">
<iframe id="f" src="%(page)s" style="border:0;width:100%%;height:100vh"></iframe>
<script>
const f = document.getElementById("f");
f.onload = () => setTimeout(() => {
  const d = f.contentDocument;
  const imgs = [...d.querySelectorAll("article img")];
  const replays = [...d.querySelectorAll("article iframe")];
  let canvases = 0;
  for (const r of replays) canvases += r.contentDocument.querySelectorAll("canvas").length;
  const res = {imgs: imgs.length, drawn: imgs.filter(i => i.complete && i.naturalWidth > 0).length,
               replays: replays.length, canvases: canvases};
  if (%(replay_only)s && replays.length) {  // the screenshot shows the page's replay alone
    const mine = document.createElement("iframe");
    mine.style.cssText = "border:0;width:100%%;height:100vh";
    mine.srcdoc = replays[0].srcdoc;
    f.style.display = "none"; document.body.prepend(mine);
  }
  const pre = document.createElement("pre"); pre.id = "result";
  pre.textContent = JSON.stringify(res); document.body.appendChild(pre);
}, 4000);
</script></body></html>"""


def _chromium(url, tmp_path, *extra):
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--use-angle=swiftshader",
           "--enable-unsafe-swiftshader", "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
           "--window-size=1200,900", "--virtual-time-budget=25000", *extra, url]
    return subprocess.run(cmd, check=True, timeout=180, capture_output=True, text=True).stdout


def _probe(served, page, tmp_path, replay_only=False, name="probe.html"):
    site, base = served
    (site / name).write_text(PROBE % {"page": page, "replay_only": str(replay_only).lower()})
    dom = _chromium(f"{base}/{name}", tmp_path, "--dump-dom")
    m = re.search(r'<pre id="result">(.*?)</pre>', dom)
    assert m, "the probe page did not finish (the page did not load)"
    return json.loads(m.group(1).replace("&quot;", '"'))


def test_browser_draws_the_home_page(served, tmp_path):
    _need(CHROMIUM, "chromium")
    res = _probe(served, "index.html", tmp_path)
    assert res["imgs"] >= 1 and res["drawn"] == res["imgs"], res


def test_browser_draws_a_tutorials_figures_and_replay(served, tmp_path):
    _need(CHROMIUM, "chromium")
    from test_viz import _colour_counts

    page = "tutorials/02_pidff_vs_ffstsmc.html"
    res = _probe(served, page, tmp_path)
    # The notebook's two figures (tracking errors, torques) and its replay (a WebGL canvas).
    assert res["imgs"] == 2 and res["drawn"] == 2, res
    assert res["replays"] == 1 and res["canvases"] >= 1, res
    _probe(served, page, tmp_path, replay_only=True, name="probe_replay.html")
    shot = tmp_path / "replay.png"
    _chromium(f"{served[1]}/probe_replay.html", tmp_path, f"--screenshot={shot}")
    counts = _colour_counts(shot)
    # The robot's colours on screen, as tests/test_viz.py checks on the exported page.
    assert all(c > 150 for c in counts.values()), counts
