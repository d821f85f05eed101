"""Control characters, bidi controls, lone surrogates and very long fields in every report format.

Model output may hold NUL, ESC, VT, FF, C1 controls, right-to-left overrides or a lone surrogate;
each is shown as a visible mark, never written raw, and every untrusted text is isolated.
"""

from __future__ import annotations

import random
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vheval.report import write_report
from vheval.report.render import md_escape, tex_escape
from vheval.report.visible import CONTROLS, html_text, visible

from .conftest import make_records

HOSTILE = "nul\x00 esc\x1b[31m vt\x0b ff\x0c del\x7f nel\x85 csi\x9b \u202eevil\u202c " \
          "\u2066iso\u2069 lone\ud800 end"
LONG = "a long summary with words " * 640  # ~16k characters
# raw bytes that must never reach a report: C0 (but tab/newline), DEL, C1, bidi, surrogates
_RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def _run(make_run) -> Path:
    recs = make_records(("env1",), (0,), 3, random.Random(0))
    recs[0]["summary"] = HOSTILE
    recs[0]["predicted_program"] = "[WALK] <kitchen> (1)\x1b\n" + HOSTILE
    recs[0]["steps"] = [{"index": 0, "text": HOSTILE, "ok": False, "error_category": "x\x00",
                         "error": HOSTILE}]
    recs[0]["first_failed_step"] = 0
    recs[0]["task_title"] = HOSTILE
    recs[1]["summary"] = LONG
    recs[1]["reference_summary"] = LONG + "\u202e"
    return make_run("hostile\x1b\u202e", sum="oracle\x00\u202e", apm="retrieval\x0c",
                    records=recs)


@pytest.fixture
def outputs(make_run, tmp_path: Path) -> dict[str, str]:
    run = _run(make_run)
    write_report([run], tmp_path / "out", formats=["html", "md", "latex", "csv"])
    out = {}
    for path in (tmp_path / "out").iterdir():
        if path.suffix in (".html", ".md", ".tex"):
            out[path.name] = path.read_bytes().decode("utf-8")  # strict: no lone surrogates
    return out


def test_no_raw_control_reaches_any_report(outputs: dict[str, str]) -> None:
    assert {"report.html", "report.md"} <= set(outputs)
    assert any(name.endswith(".tex") for name in outputs)
    for name, text in outputs.items():
        found = sorted({f"U+{ord(c):04X}" for c in _RAW.findall(text)})
        assert not found, (name, found)


def test_html_shows_controls_visibly_and_isolates_text(outputs: dict[str, str]) -> None:
    html = outputs["report.html"]
    for mark in ("␀", "␛", "␋", "␌", "␡", "⟨U+0085⟩", "⟨U+009B⟩", "⟨RLO⟩", "⟨PDF⟩", "⟨LRI⟩",
                 "⟨PDI⟩", "⟨U+D800⟩"):
        assert f">{mark}</span>" in html, mark
    assert '<span class="ctl" title="U+202E RLO">⟨RLO⟩</span>evil' in html  # reads "evil"
    assert '<span class="ctl" title="U+001B ESCAPE">␛</span>' in html
    body = html[html.index("<section id=\"episodes\">"):]
    assert body.count("<bdi>nul<span") >= 3  # title, summary, step: each isolated
    assert "unicode-bidi:isolate" in html


def test_long_fields_collapse_and_stay_complete(outputs: dict[str, str]) -> None:
    html = outputs["report.html"]
    assert html.count('<details class="long">') >= 2  # summary and reference
    assert f"<bdi>{LONG}</bdi>" in html  # the whole text, expandable
    assert "(16,640 characters, show all)" in html


def test_markdown_and_latex_neutralise_controls(outputs: dict[str, str]) -> None:
    md = outputs["report.md"]
    assert "oracle␀⟨RLO⟩" in md
    tex = next(v for k, v in outputs.items() if k.endswith(".tex"))
    assert "oracle[U+0000][RLO]" in tex


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet=st.one_of(
    st.characters(exclude_categories=()),  # every code point, surrogates included
    st.sampled_from("\x00\x1b\x0b\x0c\x7f\x85\x9b\u202a\u202e\u2066\u2069\u200f\u2028\n\t")),
    max_size=60))
def test_every_text_renders_without_raw_controls(text: str) -> None:
    for rendered in (str(html_text(text, collapse_over=20)), md_escape(text), tex_escape(text),
                     visible(text)):
        assert not _RAW.search(rendered)
        rendered.encode("utf-8")  # strict: lone surrogates were replaced
    if not CONTROLS.search(text):
        assert visible(text) == text  # ordinary text is left alone
    assert len(CONTROLS.findall(text)) == visible(text).count("⟨") - text.count("⟨") + sum(
        1 for c in CONTROLS.findall(text) if ord(c) < 0x20 or ord(c) == 0x7F)
