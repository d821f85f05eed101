"""The speed paths of the executor give what the general code gives (docs/design/interpreter.md,
Speed): objects built by ``fast_init`` behave as their dataclasses, a ``StepResult`` whose text
is built on first read equals one built with it."""

from __future__ import annotations

import dataclasses
import pickle
from typing import Any

import pytest

from vheval._frozen import fast_init
from vheval.env import EnvGraph, execute
from vheval.env.result import ExecutionResult, StepResult, step_text
from vheval.program.model import ObjectRef, Step


def test_fast_init_keeps_signature_defaults_and_frozenness() -> None:
    ref = ObjectRef("cup", 1)
    assert (ref.name, ref.script_id, ref.graph_id) == ("cup", 1, None)
    assert ObjectRef(name="cup", script_id=1, graph_id=None) == ref
    assert hash(ObjectRef("cup", 1, None)) == hash(ref)
    step = Step("GRAB", (ref,))
    assert step.line == 0 and Step("GRAB", (ref,), 7) == step  # line is not compared
    assert repr(ref) == "ObjectRef(name='cup', script_id=1, graph_id=None)"
    with pytest.raises(dataclasses.FrozenInstanceError):
        ref.name = "mug"  # type: ignore[misc]
    with pytest.raises(TypeError):
        ObjectRef("cup")  # type: ignore[call-arg]
    assert dataclasses.replace(ref, graph_id=3) == ObjectRef("cup", 1, 3)
    assert pickle.loads(pickle.dumps(step)) == step


def test_fast_init_refuses_what_it_does_not_reproduce() -> None:
    @dataclasses.dataclass(frozen=True, slots=True)
    class WithFactory:
        xs: list[int] = dataclasses.field(default_factory=list)

    @dataclasses.dataclass(frozen=True, slots=True)
    class WithPost:
        x: int

        def __post_init__(self) -> None:
            pass

    @dataclasses.dataclass(slots=True)
    class Mutable:
        x: int

    for cls in (WithFactory, WithPost, Mutable):
        with pytest.raises(TypeError):
            fast_init(cls)


def test_step_result_text_on_demand_equals_given_text() -> None:
    step = Step("PUTBACK", (ObjectRef("cup", 1, 12), ObjectRef("table", None, 3)))
    given = StepResult(2, step_text(step, 2), True, None, None, (("+", 1, "ON", 2),), (12, 3))
    lazy = StepResult(2, None, True, None, None, (("+", 1, "ON", 2),), (12, 3), step)
    assert lazy.text == given.text == "[PUTBACK] <cup> (12) <table> (3) [3]"
    assert lazy == given and hash(lazy) == hash(given) and repr(lazy) == repr(given)
    assert lazy.to_json() == given.to_json()
    assert pickle.loads(pickle.dumps(lazy)) == given
    assert lazy != StepResult(2, "other", True, None, None, (("+", 1, "ON", 2),), (12, 3))
    with pytest.raises(dataclasses.FrozenInstanceError):
        lazy.ok = False
    with pytest.raises(TypeError):
        StepResult(0, None, True)


def test_results_carry_the_reference_step_texts(scene_graphs: dict[int, dict[str, Any]]) -> None:
    g = EnvGraph.from_dict(scene_graphs[1])
    res = execute("[WALK] <computer> (417)\n[SWITCHON] <computer> (417)\n[GRAB] <computer> (417)",
                  g, semantics="vh-current")
    assert [s.text for s in res.steps] == ["[WALK] <computer> (417) [1]",
                                          "[SWITCHON] <computer> (417) [2]",
                                          "[GRAB] <computer> (417) [3]"]
    assert isinstance(res, ExecutionResult) and res.first_failed_step == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.executable = True  # type: ignore[misc]


def test_in_file_order_is_the_pass_over_every_node(scene_graphs: dict[int, dict[str, Any]]
                                                   ) -> None:
    import random

    g = EnvGraph.from_dict(scene_graphs[2])
    rng = random.Random(0)
    ids = list(g.nodes)
    for k in (0, 1, 5, 40, len(ids)):
        chosen = set(rng.sample(ids, k))
        assert g.in_file_order(chosen) == [n for n in g.nodes if n in chosen]
    assert g.copy().in_file_order(set(ids[:3])) == ids[:3]


def test_plain_line_memo_gives_the_fresh_reading() -> None:
    """A line read from the parser's memo is the Step a fresh read gives (line numbers are each
    program's own), in both id readings; the memo stays bounded."""
    from vheval.program import parser

    text = ("[WALK] <kitchen> (11)\n[GRAB] <Cup> (3.7)\n  [PUTBACK] <cup> (3) <table> (9)\n"
            "[WALK] <kitchen> (11)\n[SIT] <chair> (x)\n[FOO] <a> (1)\n[walk] <Living Room> (2)")
    for read in (parser.parse_node_ids, parser.parse_program):
        for memo in parser._PLAIN_MEMO:
            memo.clear()
        fresh = read(text)
        again = read("\n" + text)  # every line one further down, read from the memo
        assert fresh.problems  # the rejected lines take the general path, memo or not
        assert [(p.reason, p.category, p.step_index) for p in again.problems] == [
            (p.reason, p.category, p.step_index) for p in fresh.problems]
        assert [(s.action, s.args) for s in again.steps] == [(s.action, s.args)
                                                            for s in fresh.steps]
        assert [s.line for s in again.steps] == [s.line + 1 for s in fresh.steps]
        assert read(text) == fresh
    memo = parser._PLAIN_MEMO[True]
    for i in range(parser._PLAIN_MEMO_MAX + 10):
        parser.parse_node_ids(f"[WALK] <kitchen> ({i})")
    assert 0 < len(memo) <= parser._PLAIN_MEMO_MAX
    long_line = "[WALK] <" + "k" * parser._PLAIN_MEMO_LINE + "> (1)"
    assert parser.parse_node_ids(long_line).steps[0].args[0].name == "k" * parser._PLAIN_MEMO_LINE
    assert long_line not in memo  # long lines are read, never kept
