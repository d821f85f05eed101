"""Issue 22 item 9: a key repeated in one JSON object is refused (file and line) by every reader
of JSON data: score's refs/hyps (JSON and JSONL), execute's request lines and equivalence file,
run directories (scores, manifest, records), data files (goals), training cards."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.adversarial.conftest import copy_run, invoke
from vheval.errors import DataError
from vheval.jsonstrict import check_unique_keys, loads

REFS = '{"a": ["walk to the kitchen"], "b": ["open the fridge"]}'


def test_score_duplicate_id_in_json_hyps(tmp_path: Path) -> None:
    """`{"a": [...], "a": [...]}` once changed Bleu_1 from 1.0 to 0.667 silently."""
    refs = tmp_path / "refs.json"
    refs.write_text(REFS)
    hyps = tmp_path / "hyps.json"
    hyps.write_text('{"a": ["walk to the kitchen"],\n "b": ["open the fridge"],\n'
                    ' "a": ["sit on the sofa"]}')
    res = invoke(["score", "--refs", refs, "--hyps", hyps], code=2, inputs=[refs, hyps],
                 message="appears twice")
    assert f"{hyps}:3" in res.stderr.replace("\n", "")


def test_score_duplicate_id_in_json_refs(tmp_path: Path) -> None:
    refs = tmp_path / "refs.json"
    refs.write_text('{"a": ["walk"], "a": ["run"]}')
    hyps = tmp_path / "hyps.json"
    hyps.write_text('{"a": "walk"}')
    invoke(["score", "--refs", refs, "--hyps", hyps], code=2, message="'a' appears twice")


def test_score_duplicate_key_in_a_jsonl_line(tmp_path: Path) -> None:
    refs = tmp_path / "refs.jsonl"
    refs.write_text('{"id": "a", "refs": ["walk"]}\n{"id": "b", "refs": ["x"], "refs": ["y"]}\n')
    hyps = tmp_path / "hyps.json"
    hyps.write_text('{"a": "walk", "b": "y"}')
    res = invoke(["score", "--refs", refs, "--hyps", hyps], code=2, message="'refs'")
    assert f"{refs}:2" in res.stderr.replace("\n", "")


def test_execute_duplicate_key_in_a_request_is_an_input_error(tmp_path: Path,
                                                               shared_vh: Path) -> None:
    graph = shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"
    inp = tmp_path / "in.jsonl"
    inp.write_text(f'{{"id": 1, "program_text": "[WALK] <computer> (417)", "graph": "{graph}"}}\n'
                   f'{{"id": 2, "program_text": "[FLY] <x> (1)", "program_text": '
                   f'"[WALK] <computer> (417)", "graph": "{graph}"}}\n')
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out], code=0)
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert rows[0]["executable"] is True
    assert rows[1]["error_category"] == "input_error" and "'program_text'" in rows[1]["error"]
    assert "1 executable, 1 input errors" in res.stdout


def test_execute_duplicate_key_in_the_equivalence_file(tmp_path: Path, shared_vh: Path) -> None:
    graph = shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": "[WALK] <computer> (417)",
                               "graph": str(graph)}) + "\n")
    eq = tmp_path / "eq.json"
    eq.write_text('{"tv": ["television"],\n "tv": ["computer"]}')
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out, "--equivalence", eq], code=2,
                 outputs=[out], message="appears twice")
    assert f"{eq}:2" in res.stderr.replace("\n", "")


@pytest.mark.parametrize("name", ["scores.json", "manifest.json"])
def test_run_directory_json_with_a_repeated_key(tmp_path: Path, name: str) -> None:
    run = copy_run("oracle-retrieval-open", tmp_path)
    path = run / name
    text = path.read_text()
    path.write_text(text.replace('"schema_version": 1,', '"schema_version": 1, '
                                 '"schema_version": 1,', 1))
    assert path.read_text() != text
    invoke(["report", run, "--out", tmp_path / "rep"], code=2, message="appears twice")


def test_records_line_with_a_repeated_key(tmp_path: Path) -> None:
    run = copy_run("oracle-retrieval-open", tmp_path)
    path = run / "records.jsonl"
    lines = path.read_text().splitlines()
    lines[4] = lines[4].replace('"exec_rate":', '"exec_rate":0.0,"exec_rate":', 1)
    path.write_text("\n".join(lines) + "\n")
    res = invoke(["report", run, "--out", tmp_path / "rep"], code=2, message="'exec_rate'")
    assert "records.jsonl:5" in res.stderr.replace("\n", "")


def test_eai_goal_file_with_a_repeated_key(tmp_path: Path) -> None:
    from vheval.data.goals import load_goal_specs

    path = tmp_path / "goals.json"
    path.write_text('{"scene_1": {"T": {"1_1": {"vh_goal": {"goal": [], "actions": ["WATCH"]},'
                    ' "vh_goal": {"goal": [], "actions": ["SLEEP"]}}}}}')
    with pytest.raises(DataError, match="'vh_goal' appears twice"):
        load_goal_specs(path)


def test_helper_edges() -> None:
    # colons inside strings do not hide a duplicate, nor make one
    assert loads('{"a": "x:y", "b": {"c": "1:2:3"}}', path="f") == {
        "a": "x:y", "b": {"c": "1:2:3"}}
    with pytest.raises(DataError, match="'k'"):
        loads('{"u": "a:b", "k": 1, "k": 2}', path="f")
    # the same key in different objects is fine; nested duplicates are found
    assert loads('[{"k": 1}, {"k": 2}]', path="f") == [{"k": 1}, {"k": 2}]
    with pytest.raises(DataError) as info:
        loads('{"a": [\n{"k": 1},\n{"k": 1,\n"k": 2}]}', path="f")
    assert info.value.line == 4
    # escaped key spellings are the same key
    with pytest.raises(DataError):
        loads('{"a": 1, "\\u0061": 2}', path="f")
    # a JSON string holding repeated keys is data, not a duplicate (EAI llm_output)
    text = json.dumps({"llm_output": '{"a": 1, "a": 2}'})
    check_unique_keys(text, json.loads(text), path="f")
