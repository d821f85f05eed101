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


def _chromium(tmp_path: Path, *args: str, timeout: int = 90) -> subprocess.CompletedProcess[str]:
    assert CHROMIUM is not None
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
           "--disable-background-networking", "--disable-component-update", "--no-first-run",
           "--disable-extensions", "--disable-dev-shm-usage", f"--user-data-dir={tmp_path}/ud",
           "--enable-logging=stderr", "--v=0", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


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


# --- the page at 1280 px on the committed demo runs: what is drawn matches the tables -------

_LAYOUT_PROBE = r"""(function () {
  function box(el) { var r = el.getBoundingClientRect();
    return {l: r.left, r: r.right, t: r.top, b: r.bottom, w: r.width, h: r.height}; }
  function inside(a, b) { return a.w > 0 && a.h > 0 && a.l >= b.l - 0.5 && a.r <= b.r + 0.5 &&
                                 a.t >= b.t - 0.5 && a.b <= b.b + 0.5; }
  function overlap(a, b) { return a.l < b.r - 0.5 && b.l < a.r - 0.5 &&
                                  a.t < b.b - 0.5 && b.t < a.b - 0.5; }
  var out = {viewport: window.innerWidth};
  // legend: every entry rendered, inside the legend box, inside the viewport
  var legend = document.getElementById("plot-legend");
  var lb = box(legend);
  out.legend = Array.prototype.map.call(legend.querySelectorAll(".entry"), function (e) {
    var b = box(e); return {text: e.textContent, ok: inside(b, lb) && b.r <= window.innerWidth};
  });
  out.facets = Array.prototype.map.call(document.querySelectorAll("figure.facet"), function (f) {
    var cap = f.querySelector("figcaption"), svg = f.querySelector("svg");
    return {ok: inside(box(cap), box(f)) && inside(box(svg), box(f)) &&
                box(f).r <= window.innerWidth + 0.5};
  });
  // text inside every chart: no two labels overlap, none is cut off by the chart's edge
  out.charts = Array.prototype.map.call(document.querySelectorAll("svg.chart"), function (svg) {
    var sb = box(svg), texts = Array.prototype.map.call(svg.querySelectorAll("text"), box);
    var bad = 0, outside = 0;
    for (var i = 0; i < texts.length; i++) {
      if (!inside(texts[i], sb)) { outside += 1; }
      for (var j = i + 1; j < texts.length; j++) { if (overlap(texts[i], texts[j])) { bad += 1; } }
    }
    return {label: svg.getAttribute("aria-label"), texts: texts.length, overlaps: bad,
            outside: outside};
  });
  // every bar: what it shows
  out.bars = Array.prototype.map.call(
    document.querySelectorAll("#plot-exec_rate rect.bar"), function (r) {
      return {config: r.getAttribute("data-config"), group: r.getAttribute("data-group"),
              mean: r.getAttribute("data-mean"), std: r.getAttribute("data-std"),
              n: r.getAttribute("data-n"), tip: r.parentNode.querySelector("title").textContent};
    });
  // Table 1's Execution Rate cells, by block (full label) and row
  var t1 = document.querySelector("#table1_env_blocks table");
  var heads = Array.prototype.map.call(t1.tHead.rows[t1.tHead.rows.length - 1].cells,
                                       function (c) { return c.textContent.trim(); });
  var col = heads.indexOf("Execution Rate");
  out.cells = Array.prototype.map.call(t1.tBodies[0].rows, function (row) {
    return {block: row.cells[0].getAttribute("title"), row: row.cells[1].textContent.trim(),
            text: row.cells[col].textContent.trim()};
  });
  // no label spills out of its cell (over the numbers) in any table
  out.spilled = Array.prototype.filter.call(
    document.querySelectorAll("table.sortable th.lab0, table.sortable th.lab1"), function (th) {
      return th.scrollWidth > th.clientWidth + 1; }).map(function (th) { return th.textContent; });
  // sticky label columns: scroll the table box, the labels stay at its left edge
  var tbox = t1.parentNode;  // div.tbox: the table's scroll box
  var first = t1.tBodies[0].rows[0];
  var td0 = box(first.cells[2]);
  out.first_value_visible = td0.r <= window.innerWidth;
  out.scrollable = tbox.scrollWidth > tbox.clientWidth;
  tbox.scrollLeft = 400;
  var tb = box(tbox), l0 = box(first.cells[0]), l1 = box(first.cells[1]), td1 = box(first.cells[2]);
  out.sticky = {box_left: tb.l, lab0_left: l0.l, lab0_right: l0.r, lab1_left: l1.l,
                scrolled: td0.l - td1.l};
  document.body.setAttribute("data-layout", JSON.stringify(out));
})();"""


def _probe(html: str, script: str, tmp_path: Path, *extra: str) -> str:
    digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    html = html.replace("script-src ", f"script-src 'sha256-{digest}' ", 1)
    html = html.replace("</body>", f"<script>{script}</script></body>")
    probe = tmp_path / "probe.html"
    probe.write_text(html, encoding="utf-8")
    # a hang guard, not a speed bound: the demo page is large and the machine may be loaded
    proc = _chromium(tmp_path, "--window-size=1280,2000", *extra, "--dump-dom", probe.as_uri(),
                     timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.fixture(scope="module")
def demo_page(repo_root: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    runs = sorted((repo_root / "reports" / "demo" / "runs").glob("*/scores.json"))
    if not runs:
        pytest.skip("reports/demo/runs not present")
    out = tmp_path_factory.mktemp("demo") / "out"
    write_report([r.parent for r in runs], out, formats=["html"])
    return out, (out / "report.html").read_text(encoding="utf-8")


def _attr(dom: str, name: str) -> dict:
    import html as html_mod

    m = re.search(rf'data-{name}="([^"]*)"', dom)
    assert m, dom[-2000:]
    return json.loads(html_mod.unescape(m.group(1)))


@pytest.mark.slow
def test_demo_page_layout_at_1280(demo_page: tuple[Path, str], tmp_path: Path) -> None:
    _, html = demo_page
    got = _attr(_probe(html, _LAYOUT_PROBE, tmp_path), "layout")
    assert got["viewport"] == 1280
    # every legend entry and every small multiple is drawn inside its box and the window
    assert got["legend"] and all(e["ok"] for e in got["legend"]), got["legend"]
    assert got["facets"] and all(f["ok"] for f in got["facets"])
    # no chart has two overlapping labels or a label cut off at its edge
    assert got["charts"]
    bad = [c for c in got["charts"] if c["overlaps"] or c["outside"]]
    assert not bad, bad
    # bars = Table 1's Execution Rate cells (same configuration, same environment / Average)
    # (a block's mark, e.g. "[untrained]", is printed beside its label in the table and
    # appended to it in the plots: the configuration is the label without it)
    def config(label: str) -> str:
        return re.sub(r"\s*\[[^\]]*\]$", "", label.strip())

    cells = {(config(c["block"]), c["row"].replace("Environment ", "Env ")): c["text"]
             for c in got["cells"]}
    assert got["bars"]
    for bar in got["bars"]:
        text = cells[(config(bar["config"]), bar["group"])]
        assert text.split(" ± ")[0] == bar["mean"], (bar, text)
        assert (text.split(" ± ")[1] if " ± " in text else "") == bar["std"], (bar, text)
        assert f"n = {bar['n']} trial" in bar["tip"]
    # one Average bar per configuration of Table 1 in the overview
    overview = [b for b in got["bars"] if b["group"] == "Average"]
    blocks = {config(c["block"]) for c in got["cells"]}
    assert len(overview) == 2 * len(blocks)  # the overview row and each facet's Average
    assert {config(b["config"]) for b in overview} == blocks
    assert not got["spilled"], got["spilled"]
    # the table reads at 1280 px: first value column on screen, the rest scrolls inside the
    # box, and the label columns stay put while it scrolls
    assert got["first_value_visible"] and got["scrollable"]
    sticky = got["sticky"]
    assert sticky["scrolled"] > 100  # the numbers moved
    assert abs(sticky["lab0_left"] - sticky["box_left"]) <= 2
    assert abs(sticky["lab1_left"] - sticky["lab0_right"]) <= 2


_TRIAL_PROBE = r"""(function () {
  var config = document.getElementById("ep-config"), trial = document.getElementById("ep-trial");
  var out = {};
  var pick = Array.prototype.filter.call(config.options, function (o) {
    return o.title.indexOf("imitation") !== -1; })[0];
  config.value = pick ? pick.value : "";
  config.dispatchEvent(new Event("change"));
  out.config = config.value;
  out.per_config = document.getElementById("ep-count").textContent;
  trial.value = "apm seed-1";
  trial.dispatchEvent(new Event("change"));
  out.per_trial = document.getElementById("ep-count").textContent;
  out.visible_trials = Array.prototype.filter.call(
    document.querySelectorAll("details.episode"), function (e) { return !e.hidden; })
    .map(function (e) { return e.getAttribute("data-trial"); });
  document.body.setAttribute("data-trials", JSON.stringify(out));
})();"""


@pytest.mark.slow
def test_demo_trials_selectable(demo_page: tuple[Path, str], tmp_path: Path) -> None:
    _, html = demo_page
    got = _attr(_probe(html, _TRIAL_PROBE, tmp_path), "trials")
    # the demo's imitation configuration has three trials; each trial's episodes are listed
    # and one trial can be picked out
    n_config, n_trial = int(got["per_config"]), int(got["per_trial"])
    assert n_config == 3 * n_trial > 0, got
    assert set(got["visible_trials"]) == {"apm seed-1"}
