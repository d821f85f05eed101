"""Valid but unusual text (BOM, every line separator) is accepted; hostile text stays inert;
random input never produces a traceback or a runtime-error exit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from .conftest import copy_run, invoke

SEPARATORS = {"LS": "\u2028", "PS": "\u2029", "NEL": "\x85"}
RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")
HOSTILE = "<script>alert(1)</script> \x1b[2J\x00 \u202eevil \x0b\x0c \ud800 {{ 7*7 }} $\\pm$ | *"


@pytest.mark.java
@pytest.mark.parametrize("sep", list(SEPARATORS.values()), ids=list(SEPARATORS))
def test_score_accepts_jsonl_with_raw_separators_and_a_bom(tmp_path: Path, sep: str) -> None:
    refs = tmp_path / "refs.jsonl"
    hyps = tmp_path / "hyps.jsonl"
    refs.write_bytes(b"\xef\xbb\xbf" + (json.dumps({"id": "a", "refs": [f"walk{sep}kitchen"]},
                                                  ensure_ascii=False) + "\n").encode())
    hyps.write_bytes((json.dumps({"id": "a", "hyp": f"walk{sep}kitchen"}, ensure_ascii=False)
                      + "\n").encode())
    plain_r = tmp_path / "plain_refs.json"
    plain_h = tmp_path / "plain_hyps.json"
    plain_r.write_text('{"a": ["walk kitchen"]}', encoding="utf-8")
    plain_h.write_text('{"a": "walk kitchen"}', encoding="utf-8")
    got = invoke(["score", "--refs", refs, "--hyps", hyps, "--json", "--metrics", "Bleu,ROUGE_L"],
                 code=0, inputs=[refs, hyps])
    plain = invoke(["score", "--refs", plain_r, "--hyps", plain_h, "--json", "--metrics",
                    "Bleu,ROUGE_L"], code=0)
    assert json.loads(got.stdout) == json.loads(plain.stdout)  # the separator is a space


@pytest.mark.parametrize("sep", list(SEPARATORS.values()), ids=list(SEPARATORS))
def test_report_accepts_records_with_raw_separators(tmp_path: Path, sep: str) -> None:
    run = copy_run("oracle-retrieval", tmp_path)
    lines = (run / "records.jsonl").read_text(encoding="utf-8").split("\n")
    rec = json.loads(lines[0])
    rec["summary"] = f"first{sep}second"
    lines[0] = json.dumps(rec, ensure_ascii=False)
    (run / "records.jsonl").write_text("\n".join(lines), encoding="utf-8")
    out = tmp_path / "out"
    invoke(["report", run, "--out", out, "--format", "html,md"], code=0, inputs=[run])
    assert (out / "report.html").is_file()


def _hostile_run(tmp_path: Path) -> Path:
    run = copy_run("oracle-retrieval", tmp_path)
    scores = json.loads((run / "scores.json").read_text(encoding="utf-8"))
    scores["config"]["sum"] = HOSTILE
    scores["config"]["name"] = HOSTILE
    (run / "scores.json").write_text(json.dumps(scores), encoding="utf-8")
    lines = (run / "records.jsonl").read_text(encoding="utf-8").split("\n")
    out = []
    for line in lines:
        if line.strip():
            rec = json.loads(line)
            for key in ("summary", "predicted_program", "task_title", "reference_summary"):
                rec[key] = HOSTILE
            line = json.dumps(rec)
        out.append(line)
    (run / "records.jsonl").write_text("\n".join(out), encoding="utf-8")
    return run


def test_hostile_names_and_model_output_in_every_report_format(tmp_path: Path) -> None:
    run = _hostile_run(tmp_path)
    out = tmp_path / "out"
    invoke(["report", run, "--out", out], code=0, inputs=[run])
    for path in out.rglob("*"):
        if path.suffix in (".html", ".md", ".tex"):
            text = path.read_bytes().decode("utf-8")  # strict
            assert not RAW.search(text), path
            assert "<script>alert(1)" not in text, path
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "⟨RLO⟩</span>evil" in html and "⟨U+D800⟩" in html


def test_compare_with_hostile_names(tmp_path: Path) -> None:
    run = _hostile_run(tmp_path)
    md = tmp_path / "summary.md"
    res = invoke(["compare", run, run, "--metric", "exec_rate", "--markdown", md], code=0,
                 inputs=[run])
    assert not RAW.search(res.stdout)
    assert not RAW.search(md.read_text(encoding="utf-8"))


_JSONISH = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                  max_size=3),
    max_leaves=8)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(path=st.lists(st.sampled_from(["config", "rows", 0, "value", "metric", "env", "seed", "n",
                                      "split", "target", "schema_version"]), min_size=1,
                     max_size=3),
       value=_JSONISH)
def test_report_on_a_mutated_scores_file_never_crashes(tmp_path_factory: pytest.TempPathFactory,
                                                       path: list, value: object) -> None:
    """Any value at any place of scores.json: exit 0 or 2, one paragraph, inputs unchanged."""
    tmp = tmp_path_factory.mktemp("mut")
    run = copy_run("oracle-retrieval", tmp)
    (run / "records.jsonl").unlink()  # scores only: keeps each example fast
    doc = json.loads((run / "scores.json").read_text(encoding="utf-8"))
    node: object = doc
    for key in path[:-1]:
        if isinstance(node, dict) and isinstance(key, str) and key in node:
            node = node[key]
        elif isinstance(node, list) and node and isinstance(key, int):
            node = node[0]
    last = path[-1]
    if isinstance(node, dict) and isinstance(last, str):
        node[last] = value
    elif isinstance(node, list) and node:
        node[0] = value
    (run / "scores.json").write_text(json.dumps(doc), encoding="utf-8")
    out = tmp / "out"
    before = (run / "scores.json").read_bytes()
    res = _invoke_any(["report", run, "--out", out, "--format", "md,csv"])
    assert res in (0, 2)
    assert (run / "scores.json").read_bytes() == before


def _invoke_any(args: list) -> int:
    """Like ``invoke`` but accepting 0 or 2 (which one depends on the random value)."""
    from typer.testing import CliRunner
    from vheval_cli.app import app

    result = CliRunner().invoke(app, [str(a) for a in args])
    leaked = result.exception if not isinstance(result.exception, SystemExit) else None
    assert leaked is None, repr(leaked)
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr, \
        result.stderr
    if result.exit_code == 2:
        assert result.stderr.strip().startswith("error:"), result.stderr
    return result.exit_code


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(refs=st.binary(max_size=60) | _JSONISH.map(lambda v: json.dumps(v).encode()),
       hyps=st.binary(max_size=60) | _JSONISH.map(lambda v: json.dumps(v).encode()))
def test_score_on_random_files_never_crashes(tmp_path_factory: pytest.TempPathFactory,
                                            refs: bytes, hyps: bytes) -> None:
    tmp = tmp_path_factory.mktemp("score")
    r, h = tmp / "refs.json", tmp / "hyps.json"
    r.write_bytes(refs)
    h.write_bytes(hyps)
    assert _invoke_any(["score", "--refs", r, "--hyps", h, "--metrics", "ROUGE_L"]) in (0, 2)
    assert r.read_bytes() == refs and h.read_bytes() == hyps
