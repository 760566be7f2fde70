"""The ``.html`` view (``tcover plot -o view.html``) in a real headless browser.

Debian's ``chromium`` (``apt-get install -y chromium``; any Chromium or Chrome found on the
``PATH``, or the one ``TCOVER_BROWSER`` names) opens the page twice, with a fresh profile each
time and no network:

1. ``--dump-dom`` on a copy of the page with two small scripts added (one before plotly.js that
   records every uncaught error, rejected promise and ``console.error``; one after the plot
   that writes a report into the page): no error, plotly loaded, every trace in the plot, a
   WebGL canvas drawn.
2. ``--screenshot`` of the page itself, its console logged (``--enable-logging=stderr
   --v=0``): no ``Uncaught`` error or ``Error`` in the console, and a picture that is not
   blank -- the red exposed terrain, the grey hidden terrain and the first UAV's blue path are
   all in it.

Skipped, saying so, where no browser is installed.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from conftest import ROOT
from tcover.cli import main

pytest.importorskip("plotly")

DEMO = ROOT / "instances" / "demo.json"
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")


def _browser() -> str | None:
    named = os.environ.get("TCOVER_BROWSER")
    if named:
        return shutil.which(named) or (named if os.path.isfile(named) else None)
    return next((found for name in BROWSERS if (found := shutil.which(name))), None)


BROWSER = _browser()
pytestmark = pytest.mark.skipif(
    BROWSER is None, reason="no headless Chromium found (Debian: apt-get install -y chromium; "
    "or set TCOVER_BROWSER to the browser's path)")

#: What this machine's Chromium needs to run headless in a container, without network.
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader", "--hide-scrollbars", "--window-size=1280,900",
         "--virtual-time-budget=20000")

BEFORE = """<script>
window.__tcoverErrors = [];
window.addEventListener("error", function (e) { __tcoverErrors.push("error: " + e.message); });
window.addEventListener("unhandledrejection",
  function (e) { __tcoverErrors.push("rejection: " + e.reason); });
(function () { var original = console.error; console.error = function () {
  __tcoverErrors.push("console.error: " + Array.prototype.join.call(arguments, " "));
  return original.apply(console, arguments); }; })();
</script>"""

AFTER = """<script>
setTimeout(function () {
  var gd = document.querySelector(".plotly-graph-div");
  var canvases = Array.prototype.slice.call(document.querySelectorAll("canvas"));
  var report = {errors: __tcoverErrors, plotly: typeof Plotly,
    traces: gd && gd.data ? gd.data.length : 0,
    rendered: !!(gd && gd._fullLayout && gd._fullLayout.scene),
    webgl: canvases.filter(function (c) { return c.width > 100 && c.height > 100; }).length};
  var pre = document.createElement("pre"); pre.id = "tcover-report";
  pre.textContent = JSON.stringify(report); document.body.appendChild(pre);
}, 4000);
</script>"""


def _run(tmp_path, name: str, *args: str) -> subprocess.CompletedProcess:
    profile = tmp_path / f"profile-{name}"  # fresh: no state from another run
    return subprocess.run([BROWSER, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=240, check=False)


def _view(tmp_path, kind: str):
    """(page, number of plotly traces: terrain, outposts, launch sites, a line per flight or
    sortie and the viewpoints of each flying UAV) of the demo plan or a fleet plan."""
    from tcover.formats.instance import read_instance
    from tcover.formats.solution import read_solution

    out = tmp_path / "view.html"
    if kind == "demo":
        solution = tmp_path / "demo.solution.json"
        assert main(["solve", str(DEMO), "--solver", "pdv", "-o", str(solution), "--quiet"]) == 0
        instance = DEMO
    else:
        from test_simplify import fleet_case

        instance, _, _, solution, _ = fleet_case(tmp_path)
    assert main(["plot", str(instance), str(solution), "-o", str(out)]) == 0
    inst, plan = read_instance(instance), read_solution(solution)
    traces = 1 + bool(inst.outposts) + bool(inst.fleet and inst.fleet.launch)
    for uav in plan.uavs:
        if len(uav.viewpoints):
            traces += (1 if uav.sorties is None else len(uav.sorties)) + 1
    return out, traces


@pytest.mark.parametrize("kind", ["demo", "fleet"])
def test_the_html_view_renders_in_a_headless_browser(tmp_path, kind):
    page, traces = _view(tmp_path, kind)
    text = page.read_text()
    harness = tmp_path / "harness.html"
    head = text.index("<head>") + len("<head>")
    body = text.rindex("</body>")
    harness.write_text(text[:head] + BEFORE + text[head:body] + AFTER + text[body:])

    dom = _run(tmp_path, "dom", "--dump-dom", harness.as_uri())
    assert dom.returncode == 0, dom.stderr[-2000:]
    found = re.search(r'<pre id="tcover-report">(.*?)</pre>', dom.stdout, re.S)
    assert found, "the page never finished: " + dom.stdout[-500:]
    report = json.loads(found.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    assert report["errors"] == []
    assert report["plotly"] == "object" and report["rendered"]
    assert report["traces"] == traces > 2
    assert report["webgl"] >= 1

    shot = tmp_path / "shot.png"
    run = _run(tmp_path, "shot", "--enable-logging=stderr", "--v=0", f"--screenshot={shot}",
               page.as_uri())
    assert run.returncode == 0, run.stderr[-2000:]
    console = [line for line in run.stderr.splitlines() if ":CONSOLE" in line]
    bad = [line for line in console if "Uncaught" in line or re.search(r"\bError\b|Error:", line)]
    assert bad == [], bad
    from matplotlib.image import imread

    pixels = imread(io.BytesIO(shot.read_bytes()), format="png")[..., :3]
    assert pixels.shape[0] >= 800 and pixels.shape[1] >= 1200
    assert pixels.std() > 0.05  # not a blank canvas
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    painted = ~((r > 0.97) & (g > 0.97) & (b > 0.97))
    assert painted.mean() > 0.08
    exposed = (r > 0.55) & (g < 0.35) & (b < 0.35)  # the surface's red, shaded
    hidden = (np.abs(r - g) < 0.06) & (np.abs(g - b) < 0.08) & (r > 0.3) & (r < 0.85)
    uav1 = (b > 0.6) & (r < 0.35) & (g < 0.5)  # UAV 1's blue path
    assert exposed.sum() > 2000 and hidden.sum() > 2000 and uav1.sum() > 30, (
        exposed.sum(), hidden.sum(), uav1.sum())
