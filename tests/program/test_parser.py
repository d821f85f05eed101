"""Parser: spellings, reference-parser parity (from the verdict files), formatting."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.errors import ProgramParseError
from vheval.program import (
    ObjectRef,
    Program,
    Step,
    format_program,
    parse_program,
    parse_reference,
    program_to_words,
)


def _refs(text: str) -> list[tuple[str, tuple[ObjectRef, ...]]]:
    return [(s.action, s.args) for s in parse_program(text).steps]


def test_dataset_file_layout() -> None:
    p = parse_program("Write an email\ngo to the office\n\n\n[RUN] <home_office> (1.319)\n"
                      "[PUTIN] <cup> (1.12) <sink> (2.42)\n")
    assert (p.title, p.description, p.n_steps, p.problems) == (
        "Write an email", "go to the office", 2, ())
    assert p.steps[1] == Step("PUTIN", (ObjectRef("cup", 1, 12), ObjectRef("sink", 2, 42)))


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        ("[WALK] <kitchen> (1)", ("WALK", (ObjectRef("kitchen", 1, None),))),
        ("[Walk] <groceries> (1.23)", ("WALK", (ObjectRef("groceries", 1, 23),))),
        ("   [walk]   <Coffee Table>   ( 5 )  ", ("WALK", (ObjectRef("coffee_table", 5, None),))),
        ("[LOOKAT_MEDIUM] <tv> (2)", ("LOOKAT", (ObjectRef("tv", 2, None),))),
        ("[STANDUP]", ("STANDUP", ())),
        ("[GRAB] <cup> (1) [3] trailing words", ("GRAB", (ObjectRef("cup", 1, None),))),
    ],
)
def test_spellings_the_reference_accepts(line: str, expected: tuple[str, Any]) -> None:
    p = parse_program(line)
    assert p.problems == () and _refs(line) == [expected]


@pytest.mark.parametrize(
    ("line", "category", "step"),
    [
        ("[ WALK ] <kitchen> (1)", "parse_error", ("WALK", (ObjectRef("kitchen", 1, None),))),
        ("[WALK] <kitchen>", "wrong_arity", ("WALK", (ObjectRef("kitchen", None, None),))),
        ("[WALKTO] <kitchen> (1)", "unknown_action", None),
        ("[WALK <kitchen> (1.2)", "parse_error", ("WALK", (ObjectRef("kitchen", 1, 2),))),
        ("[WALK] <kitchen> (1.abc)", "parse_error", ("WALK", (ObjectRef("kitchen", 1, None),))),
    ],
)
def test_lenient_mode_reports_and_recovers(line: str, category: str, step: Any) -> None:
    p = parse_program(line)
    assert [pr.category for pr in p.problems] == [category]
    assert p.problems[0].step_index == 0 and p.problems[0].line == 1
    assert _refs(line) == ([] if step is None else [step])
    with pytest.raises(ProgramParseError) as info:
        parse_program(line, strict=True)
    assert info.value.line == 1


def test_lines_without_bracket_and_comments_are_skipped() -> None:
    p = parse_program("[WALK] <kitchen> (1)\nWALK bedroom\n# [GRAB] <cup> (1)\n\n")
    assert p.n_steps == 1 and [pr.category for pr in p.problems] == ["warning"]
    assert p.ok


def _reference_records(shared_vh: Path) -> list[dict[str, Any]]:
    path = shared_vh / "reference_verdicts_vh_dataset.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_strict_parse_matches_every_reference_parse_verdict(shared_vh: Path) -> None:
    """Which lines the reference skips and rejects, and with which message, on all 1036 texts."""
    n_parse_errors = 0
    for rec in _reference_records(shared_vh):
        prog = parse_reference(rec["program_text"])
        assert prog.n_steps == rec["n_steps"], rec["program_file"]
        err = rec["error"] or ""
        if err.startswith(("ScriptParseException: ", "ValueError: ")):
            n_parse_errors += 1
            first = prog.first_fatal
            assert first is not None, rec["program_file"]
            assert first.step_index == rec["first_failed_step"]
            shown = first.reason if first.reason.startswith("ValueError") else (
                "ScriptParseException: " + first.reason)
            assert shown == err
        else:
            assert prog.ok, (rec["program_file"], prog.problems)
    assert n_parse_errors == 62  # 28+5 arity, 10 "Cannot parse", 4 unknown, 15 ValueError


def test_format_parse_roundtrip_on_every_reference_program(shared_vh: Path) -> None:
    for rec in _reference_records(shared_vh):
        p = parse_program(rec["program_text"])
        again = parse_program(format_program(p))
        assert again.steps == p.steps


def test_header_roundtrip() -> None:
    p = parse_program("Title\nDescription\n\n[WALK] <kitchen> (1.2)\n")
    q = parse_program(format_program(p, header=True))
    assert (q.title, q.description, q.steps) == (p.title, p.description, p.steps)


def test_program_to_words_is_the_same_for_text_and_programs() -> None:
    text = "Title\n[WALK] <dining_room> (1.201)\n[PUTBACK] <coffee_table> (1.5) <sink> (2)\n"
    assert program_to_words(text) == "walk dining room putback coffee table sink"
    assert program_to_words(parse_program(text)) == program_to_words(text)
    assert program_to_words("") == "" and program_to_words("garbage [x]") == ""


def test_megabytes_of_garbage_parse_quickly() -> None:
    chunks = ["<" * 200_000, "[" * 200_000, "(" * 100_000 + ")" * 100_000,
              "[WALK] " + "<a>" * 100_000 + " (", "\n".join(["[x] <y> (z"] * 50_000)]
    for text in chunks:
        assert isinstance(parse_program(text), Program)


@pytest.mark.parametrize(
    "line",
    ["[WALK] <kitchen> (11)", "[walk] <Coffee Table> (1.205)", "[PUTBACK] <cup> (3)  <table> (4)",
     "[SWITCHON]<tv>(0012)", "[LOOKAT_MEDIUM] <tv> (5)", "[SIT] < couch > (7.8)",
     "[WALK] <kitchen> (11) <bathroom> (12)", "[PUTBACK] <cup> (3)", "[FLY] <kitchen> (1)",
     "[WALK] <kitchen> (" + "9" * 19 + ")", "[WALK]\t<kitchen>\t(1)"],
)
def test_plain_line_path_reads_as_the_general_scan(line: str) -> None:
    """The one-match path for plain lines gives what the general scan gives (a trailing word
    the reference ignores sends the same line down the general path)."""
    from vheval.program.parser import _PLAIN_LINE, parse_step_line

    fast, general = parse_step_line(line), parse_step_line(line + " x")
    if isinstance(fast, Step):
        assert fast == general and fast.line == general.line == 1
    else:
        assert not isinstance(general, Step)
        assert (fast.reason, fast.category, fast.column) == \
            (general.reason, general.category, general.column)
    assert _PLAIN_LINE.fullmatch(line + " x") is None
