"""Adversarial input for ``vheval execute`` and ``vheval check`` (issue 10): every bad input is
an exit code of the scheme with one paragraph and no traceback, the input is never changed, an
output is complete or absent, and output line k always answers input line k."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner
from vheval_cli.app import app

runner = CliRunner()


@pytest.fixture()
def graph_file(shared_vh: Path) -> Path:
    return shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"


def _digest(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _req(graph: Path, rid: Any = 1, text: str = "[WALK] <computer> (417)", **kw: Any) -> str:
    return json.dumps({"id": rid, "program_text": text, "graph": str(graph), **kw})


def _execute(inp: Path, out: Path, *extra: str) -> Any:
    return runner.invoke(app, ["execute", "--input", str(inp), "--output", str(out), *extra])


def _one_paragraph(output: str) -> None:
    assert "Traceback" not in output
    assert output.strip(), "an error must say something"
    assert "\n\n" not in output.strip()


def _rows(out: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in out.read_text(encoding="utf-8").split("\n") if x]


# ---------------------------------------------------------------- files


def test_output_equal_to_input_is_refused_and_input_kept(tmp_path: Path, graph_file: Path
                                                         ) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_req(graph_file) + "\n")
    before = _digest(inp)
    result = _execute(inp, inp)
    assert result.exit_code == 2
    _one_paragraph(result.output)
    assert "input" in result.output
    assert _digest(inp) == before
    link = tmp_path / "link.jsonl"
    link.symlink_to(inp)
    assert _execute(inp, link).exit_code == 2
    assert _digest(inp) == before


@pytest.mark.parametrize("where", ["missing_folder", "directory"])
def test_bad_output_path_is_refused_before_work(tmp_path: Path, graph_file: Path,
                                                where: str) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(_req(graph_file) + "\n")
    out = tmp_path / "no" / "such" / "out.jsonl" if where == "missing_folder" else tmp_path
    result = _execute(inp, out)
    assert result.exit_code == 2
    _one_paragraph(result.output)
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize("kind", ["missing", "directory"])
def test_bad_input_path(tmp_path: Path, kind: str) -> None:
    inp = tmp_path / "absent.jsonl" if kind == "missing" else tmp_path
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 2
    _one_paragraph(result.output)
    assert not (tmp_path / "out.jsonl").exists()


def test_a_crash_leaves_no_output_looking_complete(tmp_path: Path, graph_file: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.env.result import ExecutionResult

    out = tmp_path / "out.jsonl"
    out.write_text("previous results\n")
    inp = tmp_path / "in.jsonl"
    inp.write_text("\n".join(_req(graph_file, i) for i in range(5)) + "\n")

    def boom(*a: Any, **k: Any) -> Any:
        raise RuntimeError("simulated bug")

    # a bug in each run's result (not in the core, whose compiled calls no patch reaches);
    # strict mode (tests): the bug propagates
    monkeypatch.setattr(ExecutionResult, "to_json", boom)
    result = _execute(inp, out)
    assert result.exit_code == 3
    assert out.read_text() == "previous results\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.jsonl", "out.jsonl"]


# ---------------------------------------------------------------- line mapping


def test_output_line_k_answers_input_line_k(tmp_path: Path, graph_file: Path) -> None:
    lines = [_req(graph_file, "a"), "", "{not json", "   ", _req(graph_file, "b"),
             '"a string"', _req(graph_file, "c", text="[WALK] <computer> (417)\u2028x")]
    inp = tmp_path / "in.jsonl"
    inp.write_bytes(("\ufeff" + "\r\n".join(lines) + "\r\n").encode("utf-8"))
    before = _digest(inp)
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "out.jsonl")
    assert [r["line"] for r in rows] == list(range(1, len(lines) + 1))
    assert [r["id"] for r in rows] == ["a", None, None, None, "b", None, "c"]
    cats = [r["error_category"] for r in rows]
    assert cats[1] == cats[2] == cats[3] == cats[5] == "input_error"
    assert rows[0]["executable"] is True and rows[4]["executable"] is True
    assert "blank line" in rows[1]["error"]
    assert rows[2]["error"].startswith("input line 3 is not JSON")
    assert "must be a JSON object" in rows[5]["error"]
    assert rows[6]["n_steps"] == 1  # U+2028 inside a JSON string is not a line separator
    assert _digest(inp) == before


def test_non_utf8_and_surrogate_lines_fail_alone(tmp_path: Path, graph_file: Path) -> None:
    inp = tmp_path / "in.jsonl"
    good = _req(graph_file, "ok").encode()
    bad_bytes = b'{"id": "x", "program_text": "\xff\xfe", "graph": "g"}'
    surrogate = _req(graph_file, "s", text="\ud800").encode("utf-8", "surrogatepass")
    escaped = (b'{"id": "e", "program_text": "\\ud800", "graph": "'
               + str(graph_file).encode() + b'"}')
    inp.write_bytes(b"\n".join([good, bad_bytes, surrogate, escaped, good]) + b"\n")
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "out.jsonl")
    assert len(rows) == 5
    assert rows[0]["executable"] is True and rows[4]["executable"] is True
    assert all(r["error_category"] == "input_error" for r in rows[1:4])


# ---------------------------------------------------------------- goals and fields


@pytest.mark.parametrize("goal, names", [
    ({"bogus": 1}, "bogus"),
    ({"goal": 5}, "goal"),
    ({"actions": 5}, "actions"),
    ({"goal": [{"id": "417", "state": "ON"}]}, "id"),
    ({"goal": [{"id": 417, "state": "SHINY"}]}, "state"),
    ({"goal": [{"from_id": 1, "relation_type": "NEAR", "to_id": 2}]}, "relation_type"),
    ({"goal": [{"id": 417, "state": "ON", "extra": 1}]}, "extra"),
    ({"actions": [3]}, "action"),
    ({"vh_goal": {"goal": []}, "nonsense": 1}, "nonsense"),
    ("a string", "goal"),
    ([1, 2], "goal"),
])
def test_a_bad_goal_is_an_input_error_naming_it(tmp_path: Path, graph_file: Path,
                                                goal: Any, names: str) -> None:
    inp = tmp_path / "in.jsonl"
    lines = [_req(graph_file, "before"), _req(graph_file, "bad", goal=goal),
             _req(graph_file, "after")]
    inp.write_text("\n".join(lines) + "\n")
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "out.jsonl")
    assert [r["id"] for r in rows] == ["before", "bad", "after"]
    assert rows[0]["executable"] is True and rows[2]["executable"] is True
    assert rows[1]["error_category"] == "input_error"
    assert rows[1]["success"] is None and rows[1]["gcr"] is None
    assert names in rows[1]["error"]


@pytest.mark.parametrize("req", [
    {"id": 1, "program_text": 5, "graph": "g.json"},
    {"id": 1, "program_text": "[WALK] <a> (1)", "graph": ""},
    {"id": 1, "program_text": "[WALK] <a> (1)", "graph": 7},
    {"id": 1, "program_text": "[WALK] <a> (1)", "graph": "g.json", "grpah": 1},
    {"id": 1, "program_text": "[WALK] <a> (1)", "graph": "."},
])
def test_bad_fields_are_input_errors(tmp_path: Path, req: dict[str, Any]) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps(req) + "\n")
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 0, result.output
    (row,) = _rows(tmp_path / "out.jsonl")
    assert row["error_category"] == "input_error" and row["line"] == 1


def test_hostile_numbers_and_names(tmp_path: Path, graph_file: Path) -> None:
    texts = ["[WALK] <computer> (" + "9" * 400 + ")", "[WALK] <computer> (-1)",
             "[WALK] <\u202ecomputer> (417)", "[WALK] <computer> (417)" * 2000,
             "[WALK] <" + "a" * 100_000 + "> (1)"]
    inp = tmp_path / "in.jsonl"
    inp.write_text("\n".join(_req(graph_file, i, t) for i, t in enumerate(texts)) + "\n"
                   + '{"id": 9, "program_text": NaN, "graph": "g"}\n')
    result = _execute(inp, tmp_path / "out.jsonl")
    assert result.exit_code == 0, result.output
    rows = _rows(tmp_path / "out.jsonl")
    assert len(rows) == 6
    assert [r["error_category"] for r in rows[:2]] == ["hallucinated_object"] * 2
    # node-id mode reads the id as the reference does; the name only warns
    assert rows[2]["executable"] is True and rows[4]["executable"] is True
    assert rows[3]["error_category"] == "wrong_arity"
    assert rows[5]["error_category"] == "input_error"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.binary(max_size=60).filter(lambda b: b"\n" not in b), max_size=8))
def test_any_bytes_give_one_output_line_per_input_line(tmp_path: Path,
                                                       lines: list[bytes]) -> None:
    inp = tmp_path / "h.jsonl"
    out = tmp_path / "h_out.jsonl"
    inp.write_bytes(b"\n".join(lines) + (b"\n" if lines else b""))
    result = _execute(inp, out)
    assert result.exit_code == 0, result.output
    rows = _rows(out)
    assert [r["line"] for r in rows] == list(range(1, len(lines) + 1))


# ---------------------------------------------------------------- check


@pytest.mark.parametrize("kind", ["missing", "directory", "not_utf8"])
def test_check_bad_program_file(tmp_path: Path, graph_file: Path, kind: str) -> None:
    prog = {"missing": tmp_path / "absent.txt", "directory": tmp_path,
            "not_utf8": tmp_path / "bin.txt"}[kind]
    if kind == "not_utf8":
        prog.write_bytes(b"[WALK] <\xff> (1)\n")
    result = runner.invoke(app, ["check", str(prog), "--graph", str(graph_file)])
    assert result.exit_code == 2
    _one_paragraph(result.output)


def test_check_bad_graph_file(tmp_path: Path) -> None:
    prog = tmp_path / "p.txt"
    prog.write_text("[WALK] <kitchen> (1)\n")
    for graph in (tmp_path / "absent.json", tmp_path):
        result = runner.invoke(app, ["check", str(prog), "--graph", str(graph)])
        assert result.exit_code == 2
        _one_paragraph(result.output)


def _table_rows(output: str) -> list[list[str]]:
    rows = []
    for line in output.splitlines():
        cells = [c.strip() for c in line.strip("│").split("│")]
        if len(cells) == 5 and cells[0].isdigit():
            rows.append(cells)
    return rows


@pytest.mark.parametrize("text, verdicts", [
    ("[WALK] <home_office>\n[WALK] <television>\n[FLY] <couch>\n[SIT] <couch>",
     ["FAILED", "not run", "not run", "not run"]),
    (("[WALK] <home_office> (319)\n\n[WALK] <television> (410)\n[FLY] <couch> (352)\n"
     "[SIT] <couch> (352)"), ["not run", "not run", "FAILED", "not run"]),
    ("Title\n[WALK] <home_office> (319)\n[GRAB] <television> (410)\n[WALK] <couch> (352)",
     ["ok", "FAILED", "not run"]),
])
def test_check_shows_every_step_once_in_order(tmp_path: Path, graph_file: Path, text: str,
                                              verdicts: list[str]) -> None:
    prog = tmp_path / "p.txt"
    prog.write_text(text)
    result = runner.invoke(app, ["check", str(prog), "--graph", str(graph_file)],
                           env={"COLUMNS": "200"})
    assert result.exit_code == 1
    rows = _table_rows(result.output)
    assert [int(r[0]) for r in rows] == list(range(len(verdicts)))
    assert [r[3] for r in rows] == verdicts
    lines = [i for i, x in enumerate(text.split("\n"), start=1) if "[" in x]
    assert [int(r[1]) for r in rows] == lines  # each row at its own source line
