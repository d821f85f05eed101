"""Property tests: the executor never raises, in any of the seven TrimmedTestScene graphs."""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vheval.env import EnvGraph, execute
from vheval.program import ARITY, ObjectRef, Program, Step

_VERBS = sorted(ARITY) + ["FLY", "PUT"]
_PER_SCENE = 720  # x 7 scenes = 5040 programs


def _program_strategy(g: EnvGraph) -> st.SearchStrategy[Program]:
    ids = sorted(g.nodes)
    classes = sorted(g.by_class)

    @st.composite
    def ref(draw: st.DrawFn) -> ObjectRef:
        kind = draw(st.integers(0, 3))
        if kind == 0:  # a real node under its own class name
            nid = draw(st.sampled_from(ids))
            return ObjectRef(g.nodes[nid].class_name, 1, nid)
        if kind == 1:  # a real node under another name
            return ObjectRef(draw(st.sampled_from(classes)), 1, draw(st.sampled_from(ids)))
        if kind == 2:  # script id only (grounded by class), sometimes hallucinated
            name = draw(st.one_of(st.sampled_from(classes), st.sampled_from(["unicorn", "tv"])))
            return ObjectRef(name, draw(st.integers(1, 3)), None)
        return ObjectRef("ghost", 1, draw(st.integers(-5, 5000)))

    @st.composite
    def program(draw: st.DrawFn) -> Program:
        steps = []
        for _ in range(draw(st.integers(0, 14))):
            verb = draw(st.sampled_from(_VERBS))
            n = ARITY.get(verb, 1)
            if draw(st.integers(0, 20)) == 0:
                n = draw(st.integers(0, 3))
            steps.append(Step(verb, tuple(draw(ref()) for _ in range(n))))
        return Program(steps=tuple(steps))

    return program()


@pytest.mark.parametrize("scene", range(1, 8))
def test_executor_never_raises(scene: int, scene_graphs: dict[int, dict[str, Any]]) -> None:
    g = EnvGraph.from_dict(scene_graphs[scene])
    n_edges = len(g.edge_set())

    @settings(max_examples=_PER_SCENE, deadline=None, database=None)
    @given(_program_strategy(g), st.sampled_from(["vh-dataset", "vh-current"]))
    def run(program: Program, semantics: str) -> None:
        res = execute(program, g, semantics=semantics)
        assert res.error_category != "internal_error", res.error
        assert res.executable == (res.first_failed_step is None)
        assert 0 <= res.n_executed <= res.n_steps == len(program.steps)
        assert 0.0 <= res.exec_rate <= 1.0
        if not res.executable:
            assert res.error_category and res.error
        assert g._journal is None

    run()
    assert len(g.edge_set()) == n_edges


_TEXT_PER_SCENE = 150  # parsed text, x 7 scenes


@pytest.mark.parametrize("scene", range(1, 8))
def test_executor_never_raises_on_parsed_text(scene: int,
                                              scene_graphs: dict[int, dict[str, Any]]) -> None:
    g = EnvGraph.from_dict(scene_graphs[scene])
    names = sorted(g.by_class)[:40] + ["unicorn"]
    ids = [str(i) for i in sorted(g.nodes)[:60]] + ["1.abc", "-3", "99999", ""]
    line = st.builds(
        lambda v, n, i, j, junk: f"{v} <{n}> ({i}.{j}){junk}",
        st.sampled_from([f"[{v}]" for v in sorted(ARITY)] + ["[walk]", "[ WALK ]", "WALK", "[X"]),
        st.sampled_from(names), st.sampled_from(["1", "2", ""]), st.sampled_from(ids),
        st.sampled_from(["", " <floor> (1.2)", " extra words", " [3]"]),
    )
    text = st.lists(st.one_of(line, st.text(max_size=30)), max_size=12).map("\n".join)

    @settings(max_examples=_TEXT_PER_SCENE, deadline=None, database=None)
    @given(text, st.sampled_from(["vh-dataset", "vh-current"]))
    def run(program_text: str, semantics: str) -> None:
        res = execute(program_text, g, semantics=semantics)
        assert res.error_category != "internal_error", res.error
        assert res.executable == (res.first_failed_step is None)

    run()
