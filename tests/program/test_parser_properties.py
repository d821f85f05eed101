"""Property tests: the lenient parser never raises; parse -> format -> parse is the identity."""

from __future__ import annotations

import re

from hypothesis import given, settings
from hypothesis import strategies as st

from vheval.errors import ProgramParseError
from vheval.program import (
    ARITY,
    ObjectRef,
    Program,
    Step,
    format_program,
    parse_program,
    program_to_words,
)
from vheval.program.parser import _scan_args

_SOUP = st.text(alphabet=st.sampled_from(list("[]<>()#. \t\n\r1234567890aWALKgrab_-+")),
                max_size=300)
_NAMES = st.text(alphabet=st.sampled_from(list("abcxyz_ -09")), min_size=1, max_size=12).map(
    lambda s: s.lower().replace(" ", "_")).filter(lambda s: s.strip() != "")
_IDS = st.one_of(st.none(), st.integers(min_value=0, max_value=10**6))


@st.composite
def _programs(draw: st.DrawFn) -> Program:
    steps = []
    for _ in range(draw(st.integers(0, 8))):
        verb = draw(st.sampled_from(sorted(ARITY)))
        args = []
        for _ in range(ARITY[verb]):
            sid = draw(_IDS)
            gid = draw(_IDS)
            args.append(ObjectRef(draw(_NAMES), sid, gid))
        steps.append(Step(verb, tuple(args)))
    return Program(steps=tuple(steps))


def _check(text: str) -> None:
    p = parse_program(text)
    assert isinstance(p, Program)
    assert p.n_steps >= sum(1 for pr in p.problems if pr.fatal and pr.step_index is not None)
    program_to_words(p)
    try:
        parse_program(text, strict=True)
    except ProgramParseError:
        assert not p.ok


@settings(max_examples=2500, deadline=None, database=None)
@given(st.text(max_size=400))
def test_lenient_parser_never_raises_on_arbitrary_text(text: str) -> None:
    _check(text)


@settings(max_examples=2500, deadline=None, database=None)
@given(_SOUP)
def test_lenient_parser_never_raises_on_bracket_soup(text: str) -> None:
    _check(text)


@settings(max_examples=1500, deadline=None, database=None)
@given(_programs())
def test_format_then_parse_is_the_identity(program: Program) -> None:
    again = parse_program(format_program(program))
    assert again.steps == program.steps
    assert parse_program(format_program(again)).steps == again.steps


_REFERENCE_ARG = re.compile(r"<(.+?)>\s*\((.+?)\)")


@settings(max_examples=1500, deadline=None, database=None)
@given(st.text(alphabet=st.sampled_from(list("<>() \t.1a\u00a0")), max_size=40))
def test_linear_argument_scan_equals_the_reference_regex(text: str) -> None:
    ours = [(name, number) for name, number, _ in _scan_args(text, 0)]
    assert ours == [(m.group(1), m.group(2)) for m in _REFERENCE_ARG.finditer(text)]


_LINES = st.lists(st.one_of(
    st.sampled_from(["[WALK] <kitchen> (1)", "[PUTBACK] <cup> (1.12) <table> (3)",
                     "[PUTIN] <cup> (7) <sink> (2.42)", "[walk] <Coffee Table> (12)",
                     "[GRAB] <cup>(5)", "  [FIND] <tv> (1.2)  ", "[SWITCHON] <tv> ()",
                     "[WALK <kitchen> (1)", "[ WALK ] <x> ((1.205))", "[WALK] <a> (1) <b> (2)",
                     "[STANDUP]", "[WALK] <a> (99999999999999999999)", "# [WALK] <a> (1)",
                     "[WALK] <a> (-3)", "[WALK] <a> (1.x)", "Title", "", "[FOO] <a> (1)",
                     "[WALK] <a b> ( 4 )", "[LOOKAT_SHORT] <a> (2)"]),
    _SOUP), max_size=12).map("\n".join)


@settings(max_examples=400, deadline=None)
@given(st.one_of(_LINES, _SOUP))
def test_node_id_parse_equals_parse_then_node_grounding(text: str) -> None:
    """``parse_node_ids`` (the executor's id mode ``node`` path) is the program that
    ``ground_program(parse_program(text), id_mode="node")`` makes, steps, problems and all."""
    from vheval.env.graph import EnvGraph
    from vheval.env.grounding import ground_node_form, ground_program
    from vheval.program.parser import parse_node_ids

    g = EnvGraph.from_dict({"nodes": [
        {"id": 1, "class_name": "character", "category": "Characters"},
        {"id": 12, "class_name": "cup", "category": "Props"},
        {"id": 2, "class_name": "kitchen", "category": "Rooms"}], "edges": []})
    slow = ground_program(parse_program(text), g, id_mode="node")
    fast = ground_node_form(parse_node_ids(text), g)
    assert fast.program == slow.program
    assert [s.line for s in fast.program.steps] == [s.line for s in slow.program.steps]
    assert (fast.warnings, fast.hallucinated, dict(fast.bindings)) == (
        slow.warnings, slow.hallucinated, dict(slow.bindings))
