"""Reply parsing: untrusted text -> program lines or a parse_error, never an exception."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vheval.models.llm.replies import extract_json, parse_reply, unparsable_text, vh_json_schema
from vheval.program import parse_program


def test_fenced_program_with_prose_around() -> None:
    text = ("Sure! Here is the plan:\n```text\n1. [WALK] <kitchen> (1)\n- [GRAB] <cup> (1)\n"
            "[PUTIN] <cup> (1) <sink> (1)\n```\nHope it helps [really].")
    assert parse_reply("vh-lines", text, "program").program == (
        "[WALK] <kitchen> (1)\n[GRAB] <cup> (1)\n[PUTIN] <cup> (1) <sink> (1)")


def test_unfenced_lines_and_the_first_block_with_a_step() -> None:
    text = "```\nno steps here\n```\n```\n[OPEN] <fridge> (2)\n```"
    assert parse_reply("vh-lines", text, "program").program == "[OPEN] <fridge> (2)"
    assert parse_reply("vh-lines", "[walk] <Kitchen> (1)", "program").program == \
        "[WALK] <kitchen> (1)"


def test_next_step_takes_the_first_step_or_end() -> None:
    assert parse_reply("vh-lines", "[GRAB] <cup> (1)\n[OPEN] <fridge> (1)",
                       "next_step").program == "[GRAB] <cup> (1)"
    assert parse_reply("vh-lines", "```\n[END]\n```", "next_step").program == "[END]"
    assert parse_reply("vh-lines", "[END] - the task is done", "next_step").program == "[END]"


@pytest.mark.parametrize("text", ["I cannot help with that.", "[1] see [2]", "{}", "```\n```"])
def test_no_step_is_a_problem_not_a_program(text: str) -> None:
    parsed = parse_reply("vh-lines", text, "program")
    assert parsed.program is None and parsed.problem


def test_unparsable_text_reads_as_no_step_and_keeps_the_reply() -> None:
    reply = "[WALK] <kitchen> (1) would be\nmy [GRAB] guess"
    text = unparsable_text(reply, "the reply holds no program step")
    assert parse_program(text).n_steps == 0
    assert "[WALK] <kitchen> (1) would be" in text


def test_vh_json_fenced_and_bare() -> None:
    text = 'Plan:\n```json\n{"steps": ["[WALK] <kitchen> (1)", "[GRAB] <cup> (1)"]}\n```'
    assert parse_reply("vh-json", text, "program").program == "[WALK] <kitchen> (1)\n[GRAB] <cup> (1)"
    assert parse_reply("vh-json", 'ok {"steps": []} done', "next_step").program == "[END]"
    assert parse_reply("vh-json", '{"steps": "[WALK]"}', "program").program is None
    assert parse_reply("vh-json", '{"steps": [NaN]}', "program").program is None


def test_extract_json_skips_non_objects_and_bad_starts() -> None:
    assert extract_json('{bad {"a": 1} [2]') == {"a": 1}
    assert extract_json("[1, 2]") is None
    assert extract_json("{" * 10000) is None


def test_schema_accepts_canonical_lines() -> None:
    import re

    pattern = vh_json_schema()["properties"]["steps"]["items"]["pattern"]
    assert re.match(pattern, "[PUTIN] <cup> (1) <sink> (2)")
    assert not re.match(pattern, "walk to the kitchen")


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=400), st.sampled_from(["vh-lines", "vh-json"]),
       st.sampled_from(["program", "next_step"]))
def test_any_text_parses_without_raising(text: str, fmt: str, mode: str) -> None:
    parsed = parse_reply(fmt, text, mode)
    assert (parsed.program is None) != (parsed.problem is None)
    if parsed.program is not None and parsed.program != "[END]":
        assert parse_program(parsed.program).n_steps >= 1


def test_eai_json_repeated_keys_become_node_id_lines() -> None:
    pytest.importorskip("vheval.eai.parse")
    text = ('```json\n{"WALK": ["dining_room", 201], "WALK": ["fridge", 305], '
            '"PUTIN": ["milk", 7, "fridge", 305]}\n```')
    assert parse_reply("eai-json", text, "program").program == (
        "[WALK] <dining_room> (201)\n[WALK] <fridge> (305)\n[PUTIN] <milk> (7) <fridge> (305)")
    assert parse_reply("eai-json", text, "next_step").program == "[WALK] <dining_room> (201)"
    for bad in ('{"WALK": ["fridge"]}', "no json", '{"WALK": [305, "fridge"]}'):
        parsed = parse_reply("eai-json", bad, "program")
        assert parsed.program is None and "EAI" in (parsed.problem or "")
