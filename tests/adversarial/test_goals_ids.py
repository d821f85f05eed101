"""Issue 22 items 7 and 8: an empty goal never counts as success; execute ids are strings or
integers, and the summary line counts what the output file holds."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from tests.adversarial.conftest import invoke
from vheval.env.goals import Goal
from vheval.errors import DataError


@pytest.fixture()
def graph_file(shared_vh: Path) -> Path:
    return shared_vh / "example_graphs" / "TrimmedTestScene1_graph.json"


def _rows(out: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in out.read_text(encoding="utf-8").split("\n") if x]


EMPTY_GOALS = [
    {},
    {"goal": [], "actions": []},
    {"goal": []},
    {"actions": []},
    {"vh_goal": {}},
    {"vh_goal": {"goal": [], "actions": []}, "tl_goal": ""},
]


@pytest.mark.parametrize("goal", EMPTY_GOALS, ids=[json.dumps(g) for g in EMPTY_GOALS])
@pytest.mark.parametrize("program", ["[WALK] <computer> (417)", "[FLY] <moon> (1)", ""])
def test_execute_empty_goal_is_an_input_error_never_success(
        tmp_path: Path, graph_file: Path, goal: dict[str, Any], program: str) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": program, "graph": str(graph_file),
                               "goal": goal}) + "\n", encoding="utf-8")
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out], code=0, inputs=[inp])
    (row,) = _rows(out)
    assert row["success"] is None and row["gcr"] is None
    assert row["error_category"] == "input_error"
    assert "no conditions" in row["error"]
    assert "0 executable, 1 input errors" in res.stdout


def test_empty_goal_list_is_an_input_error(tmp_path: Path, graph_file: Path) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": "[WALK] <computer> (417)",
                               "graph": str(graph_file), "goal": []}) + "\n")
    out = tmp_path / "out.jsonl"
    invoke(["execute", "--input", inp, "--output", out], code=0)
    (row,) = _rows(out)
    assert row["success"] is None and row["error_category"] == "input_error"


def test_goal_constructors_refuse_no_conditions(graph_file: Path) -> None:
    graph = json.loads(graph_file.read_text())
    with pytest.raises(DataError, match="no conditions"):
        Goal.from_eai({"goal": [], "actions": []})
    with pytest.raises(DataError, match="no goal condition"):
        Goal.from_graphs(graph, graph)  # nothing changes: nothing to reach
    with pytest.raises(DataError):
        Goal().evaluate(None, [])  # type: ignore[arg-type]


def test_a_real_goal_still_scores(tmp_path: Path, graph_file: Path) -> None:
    inp = tmp_path / "in.jsonl"
    inp.write_text(json.dumps({"id": 1, "program_text": "[WALK] <computer> (417)",
                               "graph": str(graph_file),
                               "goal": {"goal": [{"id": 417, "state": "ON"}]}}) + "\n")
    out = tmp_path / "out.jsonl"
    invoke(["execute", "--input", inp, "--output", out], code=0)
    (row,) = _rows(out)
    assert row["success"] is False and row["gcr"] == 0.0


def test_eai_goal_file_drops_entries_without_conditions(tmp_path: Path) -> None:
    from vheval.data.goals import load_goal_specs

    path = tmp_path / "goals.json"
    path.write_text(json.dumps({"scene_1": {"T": {
        "1_1": {"vh_goal": {"actions": [], "goal": []}, "tl_goal": ""},
        "2_1": {"vh_goal": {"actions": ["WATCH"], "goal": []}, "tl_goal": ""}}}}))
    assert set(load_goal_specs(path)) == {(1, "2_1")}


BAD_IDS = [{"executable": True}, ["a"], 1.5, True, False, {"error_category": "input_error"}]


@pytest.mark.parametrize("rid", BAD_IDS, ids=[json.dumps(r) for r in BAD_IDS])
def test_execute_id_must_be_string_or_integer(tmp_path: Path, graph_file: Path,
                                              rid: Any) -> None:
    good = {"program_text": "[WALK] <computer> (417)", "graph": str(graph_file)}
    lines = [{"id": rid, **good}, {"id": "ok", **good}, {"id": 7, **good}, good]
    inp = tmp_path / "in.jsonl"
    inp.write_text("".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out], code=0, inputs=[inp])
    rows = _rows(out)
    assert rows[0]["error_category"] == "input_error" and "'id'" in rows[0]["error"]
    assert rows[0]["id"] is None
    assert [r["id"] for r in rows[1:]] == ["ok", 7, None]
    n_exec = sum(r["executable"] is True for r in rows)
    n_err = sum(r["error_category"] == "input_error" for r in rows)
    assert (n_exec, n_err) == (3, 1)
    assert f"4 lines: {n_exec} executable, {n_err} input errors" in res.stdout


def test_summary_counts_records_not_bytes(tmp_path: Path, graph_file: Path) -> None:
    """Text that looks like a verdict inside a program or id is not counted as one."""
    lines = [{"id": '"executable":true', "program_text": "[FLY] <x> (1)",
              "graph": str(graph_file)},
             {"id": "x", "program_text": '[WALK] <"error_category":"input_error"> (1)',
              "graph": str(graph_file)}]
    inp = tmp_path / "in.jsonl"
    inp.write_text("".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
    out = tmp_path / "out.jsonl"
    res = invoke(["execute", "--input", inp, "--output", out], code=0)
    rows = _rows(out)
    n_exec = sum(r["executable"] is True for r in rows)
    n_err = sum(r["error_category"] == "input_error" for r in rows)
    assert f"2 lines: {n_exec} executable, {n_err} input errors" in res.stdout
