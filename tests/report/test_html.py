"""The HTML report is self-contained and never executes model output."""

from __future__ import annotations

import base64
import hashlib
import io
import random
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from vheval.report import write_report

from .conftest import build_run, make_records

PAYLOADS = (
    "<script>alert(1)</script>",
    "</textarea><script>alert(2)</script>",
    '"><img src=x onerror=alert(1)>',
    "<svg onload=alert(3)>",
    "javascript:alert(4)",
    "</script><script>document.body.setAttribute('data-pwned','1')</script>",
    "<img src=x onerror=\"document.body.setAttribute('data-pwned','1')\">",
    "{{ 7*7 }} ((( 7*7 ))) $\\pm$ & | * _",
)


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.scripts: list[str] = []
        self.text: list[str] = []
        self._in_script = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        self._in_script = tag == "script"
        if self._in_script:
            self.scripts.append("")

    def handle_endtag(self, tag: str) -> None:
        if tag == "script":
            self._in_script = False

    def handle_data(self, data: str) -> None:
        if self._in_script:
            self.scripts[-1] += data
        else:
            self.text.append(data)


def hostile_run(make_run, *, observation: str | None = None, png: bool = False) -> Path:
    recs = make_records(("env1", "env2"), (0,), 4, random.Random(0))
    for i, rec in enumerate(recs):
        payload = PAYLOADS[i % len(PAYLOADS)]
        rec["predicted_program"] = payload
        rec["summary"] = payload
        rec["task_title"] = payload
        rec["gold_program"] = payload + "\n[WALK] <kitchen> (1)"
        rec["steps"] = [{"index": 0, "text": payload, "ok": False,
                         "error_category": payload, "error": payload}]
        rec["first_failed_step"] = 0
        rec["executable"] = False
        rec["error_category"] = "parse_error"
        rec["observation"] = observation
    run = make_run("hostile", sum=PAYLOADS[0], apm=PAYLOADS[2], records=recs)
    if png:
        (run / "obs").mkdir()
        Image.new("RGB", (640, 480), (200, 30, 30)).save(run / "obs" / "o.png")
    return run


def _page(make_run, tmp_path: Path, **kw) -> tuple[str, _Collect]:
    run = hostile_run(make_run, **kw)
    write_report([run], tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    parser = _Collect()
    parser.feed(html)
    return html, parser


def test_model_output_is_inert(make_run, tmp_path: Path) -> None:
    html, page = _page(make_run, tmp_path)
    assert len(page.scripts) == 1  # ours only
    for tag, attrs in page.tags:
        assert not any(a.lower().startswith("on") for a in attrs), (tag, attrs)
        assert tag not in ("textarea", "iframe", "object", "embed", "link", "base")
        if tag == "img":
            assert (attrs.get("src") or "").startswith("data:image/")
        for key in ("src", "href", "action"):
            value = attrs.get(key) or ""
            assert not value.lower().startswith(("http", "//", "javascript:")), (tag, attrs)
    assert "alert(" not in page.scripts[0] and "data-pwned" not in page.scripts[0]
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    text = "".join(page.text)
    for payload in PAYLOADS[:3]:
        assert payload in text  # shown literally, as text


def test_csp_allows_only_our_script(make_run, tmp_path: Path) -> None:
    html, page = _page(make_run, tmp_path)
    csp = next(a["content"] for t, a in page.tags
               if t == "meta" and a.get("http-equiv") == "Content-Security-Policy")
    assert csp is not None and "default-src 'none'" in csp and "unsafe-inline" not in (
        csp.split("script-src")[1].split(";")[0])
    digest = base64.b64encode(hashlib.sha256(page.scripts[0].encode()).digest()).decode()
    assert f"'sha256-{digest}'" in csp
    assert not re.search(r"(src|href)=\"https?:", html)


def test_thumbnail_inline_once_per_image(make_run, tmp_path: Path) -> None:
    html, page = _page(make_run, tmp_path, observation="obs/o.png", png=True)
    uris = re.findall(r"\.(th\d+)\{background-image:url\((data:image/png;base64,[^)]+)\)", html)
    assert len(uris) == 1  # 8 records share one observation: inlined once
    raw = base64.b64decode(uris[0][1].split(",", 1)[1])
    assert raw[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(io.BytesIO(raw)) as img:
        assert max(img.size) <= 192
    holders = [a for t, a in page.tags if t == "div" and "thumb" in (a.get("class") or "")]
    assert len(holders) == 8 and all(uris[0][0] in (a.get("class") or "") for a in holders)


@pytest.mark.parametrize("observation", ["../outside.png", "/etc/hostname"])
def test_observation_outside_run_dir_is_not_read(make_run, tmp_path: Path,
                                                 observation: str) -> None:
    Image.new("RGB", (8, 8)).save(tmp_path / "outside.png")
    html, _ = _page(make_run, tmp_path, observation=observation)
    assert "background-image" not in html
    assert "no observation image" in html


def test_failing_step_highlighted_with_category(make_run, tmp_path: Path) -> None:
    html, page = _page(make_run, tmp_path)
    fails = [a for t, a in page.tags if t == "li" and a.get("class") == "fail"]
    assert fails
    assert "&lt;svg onload=alert(3)&gt;</bdi></span>" in html  # the category badge, escaped


def test_plots_and_sortable_tables(make_run, tmp_path: Path) -> None:
    runs = [make_run(f"r{i}", apm=a, seed=i) for i, a in enumerate(("retrieval", "gold"))]
    write_report(runs, tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    # one section per plot: exec and success per environment (an overview bar per
    # configuration, then a small multiple per configuration), errors, exec vs length
    sections = re.findall(r'<section class="plot" id="([^"]+)">(.*?)</section>', html,
                          re.DOTALL)
    assert [s for s, _ in sections] == ["plot-exec_rate", "plot-success", "plot-errors",
                                        "plot-length"]
    for name, body in sections:
        assert body.count('<figure class="facet"') == 2, name  # one per configuration
        assert body.count('<div class="overview">') == (name in ("plot-exec_rate", "plot-success"))
    assert 'class="sortable' in html and "Execution rate over gold program length" in html


def test_image_roots_allow_prerendered_folder(make_run, tmp_path: Path) -> None:
    pre = tmp_path / "prerendered"
    pre.mkdir()
    Image.new("RGB", (32, 24), (0, 90, 200)).save(pre / "o.png")
    run = hostile_run(make_run, observation=str(pre / "o.png"))
    write_report([run], tmp_path / "a", formats=["html"])
    assert "data:image/png" not in (tmp_path / "a" / "report.html").read_text()
    write_report([run], tmp_path / "b", formats=["html"], image_roots=[pre])
    assert "data:image/png;base64," in (tmp_path / "b" / "report.html").read_text()


_HOSTILE = st.text(alphabet=st.sampled_from(list("<>\"'&/=;:(){}[] \n\tscriptimgonerrorx")),
                   max_size=40)


@settings(max_examples=12, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=_HOSTILE)
def test_any_output_text_stays_text(make_run, tmp_path_factory, text: str) -> None:
    root = tmp_path_factory.mktemp("h")
    recs = make_records(("env1",), (0,), 1, random.Random(0))
    recs[0].update(predicted_program=text, summary=text, task_title=text,
                   steps=[{"index": 0, "text": text, "ok": False, "error_category": text,
                           "error": text}], first_failed_step=0)
    run = build_run(root, "r", records=recs)
    write_report([run], root / "out", formats=["html"])
    page = _Collect()
    page.feed((root / "out" / "report.html").read_text())
    assert len(page.scripts) == 1
    assert not any(a.lower().startswith("on") for _, attrs in page.tags for a in attrs)
    assert not any(t in ("img", "iframe", "textarea") for t, _ in page.tags)


def test_plot_values_are_the_table_cells(make_run, tmp_path: Path) -> None:
    """Trials pool into one bar per configuration and environment, equal to Table 1's cell
    (mean, std across trials, n), and the page draws exactly those bars."""
    from vheval.report import build_tables, load_frame
    from vheval.report.plotdata import env_facets

    runs = [make_run(f"il{k}", sum="blip", apm=f"bart=ck/il/seed-{k}", seed=k, quality=0.3 + k / 5)
            for k in range(3)]
    runs.append(make_run("gold", sum="blip", apm="gold", seed=9))
    frame = load_frame(runs)
    table1 = next(t for t in build_tables(frame).tables if t.id == "table1_env_blocks")
    col = [c.key for c in table1.columns].index("exec_rate")
    cells = {(b.full_label, r.label.replace("Environment ", "Env ")): r.cells[col]
             for b in table1.blocks for r in b.rows}
    facets = env_facets(frame, "exec_rate")
    assert [len(f.config.trials) for f in facets] == [3, 1]
    for facet in facets:
        for group, cell in facet.items:
            want = cells[(facet.config.label, group)]
            assert (cell.mean_text, cell.std_text, cell.n_trials) == \
                (want.mean_text, want.std_text, want.n_trials)
    assert facets[0].items[0][1].std_text is not None  # three different trials: a whisker
    write_report(runs, tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    section = html[html.index('id="plot-exec_rate"'):html.index('id="plot-success"')]
    drawn = re.findall(r'<rect [^>]*class="bar" data-mean="([^"]*)" data-std="([^"]*)" '
                       r'data-n="(\d+)" data-config="([^"]*)" data-group="([^"]*)"', section)
    expected = [(c.mean_text, c.std_text or "", str(c.n_trials), f.config.label, g)
                for f in facets for g, c in f.items]
    overview = [(c.mean_text, c.std_text or "", str(c.n_trials), f.config.label, "Average")
                for f in facets for g, c in f.items if g == "Average"]
    assert sorted(drawn) == sorted(overview + expected)


def test_short_labels_stay_distinct_and_keep_the_whole_label_on_hover(make_run,
                                                                      tmp_path: Path) -> None:
    runs = [make_run("a", sum="blip=ck/sum-a", apm="bart=ck/apm-il", seed=1),
            make_run("b", sum="blip=ck/sum-b", apm="bart=ck/apm-il", seed=2)]
    write_report(runs, tmp_path / "out", formats=["html"])
    html = (tmp_path / "out" / "report.html").read_text()
    # the SUM's checkpoint tells the rows apart and stays; nothing else varies
    assert 'title="blip (sum-a)"><span class="l"><bdi>blip (sum-a)</bdi>' in html or \
        'title="blip (sum-a)"><bdi>blip (sum-a)</bdi>' in html
    from vheval.report.shorten import short_labels

    short = short_labels(["blip (sum-a) / bart (apm-il)", "blip (sum-b) / bart (apm-il)",
                          "oracle / bart (apm-il) [reference]"])
    assert list(short.values()) == ["blip (sum-a) / bart", "blip (sum-b) / bart",
                                    "oracle / bart [reference]"]
    assert len(set(short.values())) == 3
