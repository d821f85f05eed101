"""Refs/hyps file formats and the ``vheval score`` / ``setup spice`` / ``bench metrics`` commands."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.errors import DataError
from vheval.metrics import TextScores
from vheval.metrics.files import load_hyps, load_refs

runner = CliRunner()


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def test_refs_json_jsonl_and_coco_list_agree(tmp_path: Path) -> None:
    expected = {"1": ["walk to kitchen", "go to the kitchen"], "b": ["grab cup"]}
    a = _write(tmp_path / "a.json", json.dumps(expected))
    b = _write(tmp_path / "b.jsonl", "\n".join(json.dumps({"id": k if k == "b" else 1, "refs": v})
                                             for k, v in expected.items()) + "\n")
    c = _write(tmp_path / "c.json", json.dumps(
        [{"image_id": 1, "caption": "walk to kitchen"}, {"image_id": "b", "caption": "grab cup"},
         {"image_id": 1, "caption": "go to the kitchen"}]))
    assert load_refs(a) == load_refs(b) == expected
    assert load_refs(c) == {"1": ["walk to kitchen", "go to the kitchen"], "b": ["grab cup"]}


def test_hyps_formats(tmp_path: Path) -> None:
    assert load_hyps(_write(tmp_path / "h.json", '{"1": ["walk"], "2": "run"}')) == {
        "1": "walk", "2": "run"}
    assert load_hyps(_write(tmp_path / "h.jsonl", '{"id": 7, "hyp": "walk"}\n')) == {"7": "walk"}


@pytest.mark.parametrize(("text", "line", "what"), [
    ('{"id": 1, "refs": ["a"]}\n{"id": 2, "refs": ["b"]\n', 2, "invalid JSON line"),
    ('{"id": 1, "refs": ["a"]}\n{"id": 1, "refs": ["b"]}\n', 2, "duplicate id"),
    ('{"id": 1, "refs": ["a"]}\n{"refs": ["b"]}\n', 2, '"id"'),
    ('{"id": 1, "refs": ["a"]}\n{"id": 2, "refs": [3]}\n', 2, "list of strings"),
    ('{"a": ["x"],\n "b": }', 2, "invalid JSON"),
])
def test_bad_refs_name_file_and_line(tmp_path: Path, text: str, line: int, what: str) -> None:
    path = _write(tmp_path / "refs.jsonl", text)
    with pytest.raises(DataError) as err:
        load_refs(path)
    assert err.value.path == str(path) and err.value.line == line
    assert what in str(err.value) and f"{path}:{line}" in str(err.value)


def test_missing_and_empty_files(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="file not found"):
        load_refs(tmp_path / "nope.json")
    with pytest.raises(DataError, match="empty"):
        load_hyps(_write(tmp_path / "e.json", "  \n"))
    with pytest.raises(DataError, match="exactly one"):
        load_hyps(_write(tmp_path / "two.json", '{"a": ["x", "y"]}'))


def _fake_scores(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    seen: list[Any] = []

    def fake(cells: Any, *, metrics: Any = None, strict: bool = False) -> dict[str, TextScores]:
        seen.append((cells, metrics))
        corpus: dict[str, float | None] = {"Bleu_4": 0.25, "SPICE": None}
        return {"all": TextScores(corpus, {"Bleu_4": (0.25,)}, ("1",),
                                  {"SPICE": "CoreNLP missing. run vheval setup spice"})}

    monkeypatch.setattr("vheval.metrics.score_grid_detailed", fake)
    return seen


def test_score_json(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    seen = _fake_scores(monkeypatch)
    refs = _write(tmp_path / "r.json", '{"1": ["walk kitchen"]}')
    hyps = _write(tmp_path / "h.jsonl", '{"id": "1", "hyp": "walk"}\n')
    result = runner.invoke(app, ["score", "--refs", str(refs), "--hyps", str(hyps),
                                 "--metrics", "Bleu_4,SPICE", "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["Bleu_4"] == 0.25 and out["SPICE"] is None and out["n"] == 1
    assert "setup spice" in out["unavailable"]["SPICE"]
    assert seen == [({"all": ({"1": ["walk kitchen"]}, {"1": "walk"})}, "Bleu_4,SPICE")]


def test_score_table_shows_x100_and_footnote(monkeypatch: pytest.MonkeyPatch,
                                             tmp_path: Path) -> None:
    _fake_scores(monkeypatch)
    refs = _write(tmp_path / "r.json", '{"1": ["walk kitchen"]}')
    hyps = _write(tmp_path / "h.json", '{"1": ["walk"]}')
    result = runner.invoke(app, ["score", "--refs", str(refs), "--hyps", str(hyps)])
    assert result.exit_code == 0, result.output
    assert "25.00" in result.stdout and "n/a [1]" in result.stdout
    assert "[1] SPICE unavailable" in result.stdout


def test_score_bad_file_exits_2_naming_the_line(tmp_path: Path) -> None:
    refs = _write(tmp_path / "r.jsonl", '{"id": 1, "refs": ["a"]}\nnot json\n')
    hyps = _write(tmp_path / "h.json", '{"1": ["walk"]}')
    result = runner.invoke(app, ["score", "--refs", str(refs), "--hyps", str(hyps)])
    assert result.exit_code == 2
    assert "r.jsonl:2" in result.output.replace("\n", "")


def test_setup_spice_offline_fails_clearly(monkeypatch: pytest.MonkeyPatch,
                                           tmp_path: Path) -> None:
    from vheval.metrics import spice as S

    def offline(url: str, timeout: float) -> Any:
        raise S.urllib.error.URLError("no network")

    monkeypatch.setattr(S.urllib.request, "urlopen", offline)
    result = runner.invoke(app, ["setup", "spice", "--dest", str(tmp_path)])
    assert result.exit_code == 3
    assert "could not download" in result.output and "VHEVAL_CORENLP_DIR" in result.output


def test_bench_metrics_cli(monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.bench import metrics as B

    res = B.MetricsBenchResult(10, 2, 40.0, 1.0, 40.0, 0.0, True, B.BENCH_METRICS, 6, 2)
    calls: list[Any] = []
    monkeypatch.setattr(B, "run_metrics_bench", lambda data, **kw: calls.append(kw) or res)
    result = runner.invoke(app, ["bench", "metrics", "--pairs", "10", "--cells", "2", "--json"])
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["speedup"] == 40.0
    assert calls == [{"n_pairs": 10, "n_cells": 2, "progress": False, "verbose": False}]


@pytest.mark.java
def test_score_end_to_end(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CORENLP_DIR", str(tmp_path))  # no CoreNLP here: SPICE n/a
    refs = _write(tmp_path / "r.json", json.dumps(
        {"1": ["walk to the kitchen", "go to kitchen"], "2": ["grab the cup"]}))
    hyps = _write(tmp_path / "h.jsonl", '{"id": 1, "hyp": "walk to kitchen"}\n'
                                        '{"id": 2, "hyp": "grab the cup"}\n')
    result = runner.invoke(app, ["score", "--refs", str(refs), "--hyps", str(hyps), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert list(out)[:8] == ["Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "METEOR", "ROUGE_L",
                             "CIDEr", "SPICE"]
    assert out["SPICE"] is None and out["n"] == 2
    assert 0.5 < out["Bleu_1"] <= 1.0 and 0.0 < out["METEOR"] < 1.0


SEPARATORS = {"LS": "\u2028", "PS": "\u2029", "NEL": "\x85"}


@pytest.mark.parametrize("sep", list(SEPARATORS.values()), ids=list(SEPARATORS))
def test_jsonl_with_raw_unicode_separators_is_read_intact(tmp_path: Path, sep: str) -> None:
    refs = {"a": [f"walk to the{sep}kitchen", "go"], "b": ["grab cup"]}
    hyps = {"a": f"walk{sep}kitchen", "b": "grab the cup"}
    r = tmp_path / "r.jsonl"
    h = tmp_path / "h.jsonl"
    r.write_bytes("".join(json.dumps({"id": k, "refs": v}, ensure_ascii=False) + "\n"
                          for k, v in refs.items()).encode("utf-8"))
    h.write_bytes("".join(json.dumps({"id": k, "hyp": v}, ensure_ascii=False) + "\n"
                          for k, v in hyps.items()).encode("utf-8"))
    assert sep.encode("utf-8") in r.read_bytes()  # raw, not escaped
    assert load_refs(r) == refs and load_hyps(h) == hyps


@pytest.mark.java
@pytest.mark.parametrize("sep", list(SEPARATORS.values()), ids=list(SEPARATORS))
def test_score_with_raw_separators_equals_pycocoevalcap(tmp_path: Path, sep: str) -> None:
    """The CLI scores such files as pycocoevalcap scores the same text with the separator as a
    space (what it does for "\\n"; any other separator would shift its tokenizer's lines)."""
    from pycocoevalcap.bleu.bleu import Bleu
    from pycocoevalcap.cider.cider import Cider
    from pycocoevalcap.rouge.rouge import Rouge
    from pycocoevalcap.tokenizer.ptbtokenizer import PTBTokenizer

    refs = {"a": [f"walk to the{sep}kitchen and open it", "go to the kitchen"],
            "b": ["grab the cup", f"take{sep}cup"], "c": ["sit on the sofa", "sit down"]}
    hyps = {"a": f"walk to{sep}kitchen", "b": "grab cup", "c": "sit on sofa"}
    r = tmp_path / "r.jsonl"
    h = tmp_path / "h.jsonl"
    r.write_text("".join(json.dumps({"id": k, "refs": v}, ensure_ascii=False) + "\n"
                         for k, v in refs.items()), encoding="utf-8")
    h.write_text("".join(json.dumps({"id": k, "hyp": v}, ensure_ascii=False) + "\n"
                         for k, v in hyps.items()), encoding="utf-8")
    result = runner.invoke(app, ["score", "--refs", str(r), "--hyps", str(h), "--json",
                                 "--metrics", "Bleu,ROUGE_L,CIDEr"])
    assert result.exit_code == 0, result.output
    got = json.loads(result.stdout)
    tok = PTBTokenizer()
    gts = tok.tokenize({k: [{"caption": x.replace(sep, " ")} for x in v] for k, v in refs.items()})
    res = tok.tokenize({k: [{"caption": v.replace(sep, " ")}] for k, v in hyps.items()})
    bleu, _ = Bleu(4).compute_score(gts, res, verbose=0)
    assert [got[f"Bleu_{n}"] for n in range(1, 5)] == pytest.approx(bleu, abs=1e-12)
    assert got["ROUGE_L"] == pytest.approx(Rouge().compute_score(gts, res)[0], abs=1e-12)
    assert got["CIDEr"] == pytest.approx(Cider().compute_score(gts, res)[0], abs=1e-12)


@pytest.mark.parametrize(("name", "text", "line"), [
    ("refs.json", '{"a": ["ok"],\n "b": ["bad \\ud800 text"]}', 2),
    ("refs.jsonl", '{"id": "a", "refs": ["ok"]}\n{"id": "b", "refs": ["\\udc00"]}\n', 2),
    ("refs2.json", ('{"a": ["pair \\ud83d\\ude00 ok"],\n"b": ["\\\\ud800 is text"],\n'
                    '"c": ["x\\ud83d"]}'), 3),
])
def test_lone_surrogate_is_one_error_with_file_and_line(tmp_path: Path, name: str, text: str,
                                                        line: int) -> None:
    refs = _write(tmp_path / name, text)
    hyps = _write(tmp_path / "h.json", '{"a": "ok", "b": "x", "c": "y"}')
    result = runner.invoke(app, ["score", "--refs", str(refs), "--hyps", str(hyps)])
    assert result.exit_code == 2
    assert f"{refs.name}:{line}: " in result.stderr and "lone surrogate" in result.stderr
    assert "Traceback" not in result.stderr


def test_lone_surrogate_in_library_call_is_a_metric_input_error() -> None:
    from vheval.errors import MetricInputError
    from vheval.metrics import score_text

    with pytest.raises(MetricInputError, match=r"id 'a'.*lone surrogate U\+D800"):
        score_text({"a": ["ok"]}, {"a": "bad \ud800"})
