"""Issue 22 item 13: documented caps on input sizes refuse with exit 2, naming the cap and how
to raise it (``vheval.limits``), and a metric that fails is never an ``n/a`` with exit 0."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.adversarial.conftest import invoke
from vheval.errors import JavaError


def _pair(tmp_path: Path, hyp: str, ref: str = "walk to the kitchen") -> tuple[Path, Path]:
    refs, hyps = tmp_path / "refs.json", tmp_path / "hyps.json"
    refs.write_text(json.dumps({"a": [ref], "b": ["open the fridge"]}))
    hyps.write_text(json.dumps({"a": hyp, "b": "open the fridge"}))
    return refs, hyps


@pytest.mark.parametrize("side", ["hyp", "ref"])
def test_score_refuses_a_text_over_the_default_cap(tmp_path: Path, side: str) -> None:
    """A 1.3 MB hypothesis and reference once reached 23 GB in ROUGE-L's LCS table."""
    huge = "walk " * 300_000  # 1.5 M characters
    refs, hyps = _pair(tmp_path, huge if side == "hyp" else "walk",
                       huge if side == "ref" else "walk")
    res = invoke(["score", "--refs", refs, "--hyps", hyps], code=2, inputs=[refs, hyps],
                 message="over the cap of 20000 characters per hypothesis or reference")
    assert "VHEVAL_MAX_TEXT_CHARS" in res.stderr and "'a'" in res.stderr


@pytest.mark.java
def test_the_text_cap_is_the_documented_variable(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    refs, hyps = _pair(tmp_path, "walk to the kitchen now")
    monkeypatch.setenv("VHEVAL_MAX_TEXT_CHARS", "10")
    invoke(["score", "--refs", refs, "--hyps", hyps, "--metrics", "Bleu"], code=2,
           message="cap of 10")
    monkeypatch.setenv("VHEVAL_MAX_TEXT_CHARS", "100")
    invoke(["score", "--refs", refs, "--hyps", hyps, "--metrics", "Bleu"], code=0)


@pytest.mark.parametrize("value", ["0", "-5", "ten", "１０", "1e3"])
def test_a_bad_cap_value_is_a_config_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           value: str) -> None:
    refs, hyps = _pair(tmp_path, "walk")
    monkeypatch.setenv("VHEVAL_MAX_TEXT_CHARS", value)
    invoke(["score", "--refs", refs, "--hyps", hyps], code=2, message="VHEVAL_MAX_TEXT_CHARS")


def test_a_failed_meteor_is_not_na_with_exit_0(tmp_path: Path,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """METEOR's JVM ran out of memory and came back n/a with exit 0."""
    from vheval.metrics import java, text

    class Dying:
        def score(self, items: Any, **kw: Any) -> Any:
            raise JavaError("METEOR process died: java.lang.OutOfMemoryError: Java heap space")

    monkeypatch.setattr(java, "meteor_session", lambda: Dying())
    monkeypatch.setattr(text, "_tokenize_cells", lambda prepared: [
        text._Cell(ids, {k: list(refs[k]) for k in ids}, {k: [one[k]] for k in ids})
        for ids, refs, one in prepared])
    refs, hyps = _pair(tmp_path, "walk to the kitchen")
    res = invoke(["score", "--refs", refs, "--hyps", hyps, "--metrics", "METEOR"], code=3)
    assert "METEOR failed" in res.stderr and "OutOfMemoryError" in res.stderr
    assert "n/a" not in res.stdout


@pytest.fixture()
def graph_file(shared_vh: Path) -> Path:
    return shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"


def _execute_rows(tmp_path: Path, lines: list[str]) -> tuple[list[dict[str, Any]], str]:
    inp = tmp_path / "in.jsonl"
    inp.write_text("".join(x + "\n" for x in lines), encoding="utf-8")
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out], code=0, inputs=[inp])
    return [json.loads(x) for x in out.read_text().splitlines()], res.stdout


def test_execute_refuses_a_line_over_the_byte_cap(tmp_path: Path, graph_file: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """One 55 MB line (2.5 M steps) once used 3.7 GB; the cap is read before parsing."""
    monkeypatch.setenv("VHEVAL_MAX_LINE_BYTES", "2000")
    ok = json.dumps({"id": 1, "program_text": "[WALK] <computer> (417)", "graph": str(graph_file)})
    big = json.dumps({"id": 2, "program_text": "[WALK] <computer> (417)\n" * 200,
                      "graph": str(graph_file)})
    rows, stdout = _execute_rows(tmp_path, [ok, big, ok])
    assert [r["error_category"] for r in rows] == [None, "input_error", None]
    assert "over the cap of 2000 bytes per input line" in rows[1]["error"]
    assert "VHEVAL_MAX_LINE_BYTES" in rows[1]["error"]
    assert "3 lines: 2 executable, 1 input errors" in stdout


def test_execute_refuses_a_program_over_the_step_cap(tmp_path: Path, graph_file: Path) -> None:
    long = json.dumps({"id": "long", "program_text": "[WALK] <computer> (417)\n" * 10_001,
                       "graph": str(graph_file)})
    rows, _ = _execute_rows(tmp_path, [long])
    assert rows[0]["error_category"] == "input_error" and rows[0]["id"] == "long"
    assert "cap of 10000 lines (steps) per program" in rows[0]["error"]
    assert "VHEVAL_MAX_PROGRAM_STEPS" in rows[0]["error"]


def test_check_refuses_a_program_over_the_step_cap(tmp_path: Path, graph_file: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_MAX_PROGRAM_STEPS", "5")
    prog = tmp_path / "p.txt"
    prog.write_text("[WALK] <computer> (417)\n" * 6)
    invoke(["check", prog, "--graph", graph_file], code=2, inputs=[prog],
           message="cap of 5 lines (steps) per program")
    prog.write_text("[WALK] <computer> (417)\n" * 4)
    invoke(["check", prog, "--graph", graph_file], code=0)
