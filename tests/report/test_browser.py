"""Open the HTML report in headless Chromium: script ran, no console errors, payloads inert.

Needs Debian's ``chromium`` package (``apt-get install -y chromium``); skipped without it.
"""

from __future__ import annotations

import base64
import hashlib
import json
import os
import random
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image

from vheval.report import write_report

from .conftest import make_records
from .test_html import hostile_run

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(CHROMIUM is None,
                       reason="chromium not installed (apt-get install -y chromium)"),
]

# console messages and script failures as Chromium logs them with --enable-logging=stderr
# ("[...:INFO:CONSOLE:1] "Uncaught TypeError: ...", source: file://...")
_BAD = re.compile(r":CONSOLE[:(]|Uncaught|Refused to")


def _chromium(tmp_path: Path, *args: str) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-extensions", "--disable-dev-shm-usage", f"--user-data-dir={tmp_path}/ud",
           "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=90, check=False)


@pytest.fixture
def page(make_run, tmp_path: Path) -> Path:
    hostile = hostile_run(make_run, observation="obs/o.png", png=True)
    # the same episodes as the hostile run: a report refuses to pool different episode sets
    other = make_run("plain", apm="gold", seed=3,
                     records=make_records(("env1", "env2"), (0,), 4, random.Random(3)))
    write_report([hostile, other], tmp_path / "out", formats=["html"])
    return tmp_path / "out" / "report.html"


def test_page_runs_without_console_errors(page: Path, tmp_path: Path) -> None:
    proc = _chromium(tmp_path, "--virtual-time-budget=3000", "--dump-dom", page.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert 'data-ready="1"' in dom  # our script ran to the end
    body = dom[dom.index("<body"):]
    assert not re.search(r"<body[^>]*data-pwned", body)  # no injected script ran
    assert '<img src="x"' not in body
    assert not re.findall(r"<(?:img|svg)[^>]*\son\w+=", body)
    bad = [ln for ln in proc.stderr.splitlines() if _BAD.search(ln)]
    assert not bad, bad


def test_screenshot(page: Path, tmp_path: Path) -> None:
    shot = tmp_path / "shot.png"
    proc = _chromium(tmp_path, "--window-size=1280,2000", "--hide-scrollbars",
                     f"--screenshot={shot}", page.as_uri())
    assert proc.returncode == 0, proc.stderr[-2000:]
    with Image.open(shot) as img:
        assert img.size == (1280, 2000)
        colours = img.convert("RGB").resize((64, 100)).getcolors(maxcolors=64 * 100)
    assert colours is not None and len(colours) > 20  # a rendered page, not a blank one
    keep = os.environ.get("VHEVAL_SCREENSHOT")
    if keep:  # to look at it: VHEVAL_SCREENSHOT=/tmp/report.png pytest -m browser
        shutil.copyfile(shot, keep)


def test_console_error_detector_works(tmp_path: Path) -> None:
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>null.x;</script></body></html>")
    proc = _chromium(tmp_path, "--dump-dom", bad.as_uri())
    assert [ln for ln in proc.stderr.splitlines() if _BAD.search(ln)]


_PROBE = """(function () {
  var th = document.querySelector("#table2_apm_sum thead tr:last-child th:nth-child(11)");
  function column() {
    return Array.prototype.map.call(document.querySelectorAll("#table2_apm_sum tbody tr"),
      function (r) { return r.cells[10].getAttribute("data-sort"); }).join(",");
  }
  th.click(); var first = column();
  th.click(); var second = column();
  document.body.setAttribute("data-first", first);
  document.body.setAttribute("data-second", second);
  var box = document.getElementById("ep-filter");
  box.value = "env1";
  box.dispatchEvent(new Event("input"));
  var status = document.getElementById("ep-status");
  status.value = "failed";
  status.dispatchEvent(new Event("change"));
  document.body.setAttribute("data-shown", document.getElementById("ep-count").textContent);
})();"""


def test_clicking_a_header_sorts(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"r{q}", apm=f"apm{q}", quality=q / 10, seed=q) for q in (3, 9, 6)]
    write_report(runs, tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    # test-only copy: our probe script is allowed by adding its hash to the page's CSP
    digest = base64.b64encode(hashlib.sha256(_PROBE.encode()).digest()).decode()
    html = html.replace("script-src ", f"script-src 'sha256-{digest}' ", 1)
    html = html.replace("</body>", f"<script>{_PROBE}</script></body>")
    probe = tmp_path / "probe.html"
    probe.write_text(html)
    proc = _chromium(tmp_path, "--virtual-time-budget=3000", "--dump-dom", probe.as_uri())
    first = re.search(r'data-first="([^"]*)"', proc.stdout)
    second = re.search(r'data-second="([^"]*)"', proc.stdout)
    assert first and second, proc.stderr[-2000:]
    down = [float(x) for x in first.group(1).split(",")]
    up = [float(x) for x in second.group(1).split(",")]
    assert len(down) == 3 and down == sorted(down, reverse=True)  # numbers: best first
    assert up == sorted(up)
    # filter box + status select: env1 episodes that failed, counted from the records
    failed_env1 = 0
    for run in runs:
        for line in (run / "records.jsonl").read_text().splitlines():
            rec = json.loads(line)
            failed_env1 += rec["env_id"] == "env1" and not rec["executable"]
    shown = re.search(r'data-shown="(\d+)"', proc.stdout)
    assert shown and int(shown.group(1)) == failed_env1 > 0


_CONTROL_PROBE = """(function () {
  var after = Array.prototype.map.call(
    document.querySelectorAll('span.ctl[title="U+202E RLO"]'),
    function (r) { return r.nextSibling ? r.nextSibling.textContent.slice(0, 4) : ""; });
  // the payload's RLO (the page shows it in several places, run labels first)
  document.body.setAttribute("data-after-rlo", after.indexOf("evil") >= 0 ? "evil" : after.join("|"));
  var raw = /[\\u0000-\\u0008\\u000b-\\u001f\\u007f-\\u009f\\u202a-\\u202e\\u2066-\\u2069]/;
  document.body.setAttribute("data-raw", raw.test(document.body.textContent) ? "1" : "0");
  var long = document.querySelector("details.long");
  long.open = true;
  document.body.setAttribute("data-long", String(long.lastElementChild.textContent.length));
  document.body.setAttribute("data-isolated",
    getComputedStyle(document.querySelector(".texts bdi")).unicodeBidi);
})();"""


def test_controls_visible_and_long_fields_expand_in_the_browser(make_run, tmp_path: Path) -> None:
    from .test_html_controls import LONG, _run

    write_report([_run(make_run)], tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    digest = base64.b64encode(hashlib.sha256(_CONTROL_PROBE.encode()).digest()).decode()
    html = html.replace("script-src ", f"script-src 'sha256-{digest}' ", 1)
    html = html.replace("</body>", f"<script>{_CONTROL_PROBE}</script></body>")
    probe = tmp_path / "probe.html"
    probe.write_text(html)
    proc = _chromium(tmp_path, "--virtual-time-budget=3000", "--dump-dom", probe.as_uri())
    assert 'data-after-rlo="evil"' in proc.stdout, proc.stderr[-2000:]
    assert 'data-raw="0"' in proc.stdout
    assert f'data-long="{len(LONG)}"' in proc.stdout
    assert 'data-isolated="isolate"' in proc.stdout
