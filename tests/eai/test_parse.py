"""EAI's reply format: repeated keys as ordered steps, EAI's own salvage rules (compat) and the
strict reading beside them, and outputs files with errors named by file and line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.eai.parse import PlanStep, parse_eai, parse_strict, read_outputs, step_line
from vheval.errors import DataError

PLAN = '{"WALK": ["dining_room", 201], "WALK": ["fridge", 305], "OPEN": ["fridge", 305]}'


def test_repeated_keys_are_ordered_steps() -> None:
    for parse in (parse_eai, parse_strict):
        got = parse(PLAN)
        assert got.ok and got.parse_count == 0
        assert got.steps == (PlanStep("WALK", ("dining_room", 201)),
                             PlanStep("WALK", ("fridge", 305)), PlanStep("OPEN", ("fridge", 305)))


@pytest.mark.parametrize("text", [
    "```json\n" + PLAN + "\n```",
    "Sure, here is the plan:\n" + PLAN + "\nHope it helps!",
    PLAN.replace('"', "'"),
    PLAN.replace(", ", ",\n   "),
])
def test_fenced_prose_and_quote_variants_read_the_same(text: str) -> None:
    assert parse_eai(text).steps == parse_eai(PLAN).steps
    assert parse_strict(text).steps == parse_eai(PLAN).steps


def test_eai_salvages_truncated_json_strict_does_not() -> None:
    text = '{"WALK": ["dining_room", 201], "OPEN": ["fridge", 3'
    assert parse_eai(text).steps == (PlanStep("WALK", ("dining_room", 201)),)
    assert parse_strict(text).error == "json"


def test_a_list_that_is_not_json_is_counted_twice_by_eai() -> None:
    got = parse_eai('{"WALK": ["dining_room" 201]}')
    assert (got.error, got.parse_count) == ("json", 2)
    assert parse_strict('{"WALK": ["dining_room" 201]}').parse_count == 1


def test_zero_argument_steps_vanish_in_eai_and_stay_in_strict() -> None:
    text = '{"STANDUP": [], "WALK": ["sofa", 368]}'
    assert [s.verb for s in parse_eai(text).steps or ()] == ["WALK"]
    assert [s.verb for s in parse_strict(text).steps or ()] == ["STANDUP", "WALK"]


def test_empty_and_odd_lists_are_parsing_errors() -> None:
    assert parse_eai("").error == "empty"
    assert parse_eai("I cannot help with that.").error == "empty"
    assert parse_eai('{"WALK": ["sofa"]}').error == "name_id_format"
    assert parse_strict('{"WALK": "sofa"}').error == "name_id_format"


def test_unicode_keys_and_string_ids_are_kept_as_written() -> None:
    got = parse_eai('{"ВЗЯТЬ": ["чашка", "12"], "WALK": ["sofa", "368"]}')
    assert got.steps == (PlanStep("ВЗЯТЬ", ("чашка", "12")), PlanStep("WALK", ("sofa", "368")))


def test_deep_nesting_never_crashes() -> None:
    text = '{"WALK": ' + "[" * 100_000 + "1"
    assert parse_eai(text).error in ("json", "empty")
    assert parse_strict(text).error == "json"


def test_step_line() -> None:
    assert step_line("PUTIN", [("cup", 1), ("sink", 2)]) == "[PUTIN] <cup> (1) <sink> (2)"


def test_read_outputs_keeps_lines(tmp_path: Path) -> None:
    p = tmp_path / "m_outputs.json"
    p.write_text(json.dumps([{"identifier": "27_2", "llm_output": PLAN},
                             {"identifier": "417_1", "llm_output": ""}], indent=2))
    recs = read_outputs(p)
    assert [(r.identifier, r.line) for r in recs] == [("27_2", 2), ("417_1", 6)]


@pytest.mark.parametrize(("body", "line", "what"), [
    ('[\n{"identifier": "1_1", "llm_output": "x"},\n{"identifier": 3, "llm_output": "x"}]', 3,
     "identifier"),
    ('[\n{"identifier": "1_1", "llm_output": null}]', 2, "llm_output"),
    ('[\n{"identifier": "1_1", "identifier": "1_2", "llm_output": "x"}]', 2, "repeated key"),
    ('{"identifier": "1_1"}', 1, "list"),
    ('[\n{"identifier": "1_1", "llm_output": "x"\n', 3, "invalid JSON"),
])
def test_bad_outputs_files_name_file_and_line(tmp_path: Path, body: str, line: int,
                                              what: str) -> None:
    p = tmp_path / "m_outputs.json"
    p.write_text(body)
    with pytest.raises(DataError) as err:
        read_outputs(p)
    assert err.value.line == line and what in str(err.value) and str(p) in str(err.value)
