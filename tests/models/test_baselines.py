"""Behaviour of the torch-free baselines: oracle, precomputed, gold, retrieval."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.data.episode import Episode, GraphRef
from vheval.errors import AdapterError, DataError
from vheval.models import (
    END_TOKEN,
    ActionPredictor,
    ActionRequest,
    Observation,
    SceneSummarizer,
    build_predictor,
    build_summarizer,
)
from vheval.models.oracle import oracle_summary


def _ep(eid: str, title: str, desc: str, program: str, **meta: Any) -> Episode:
    return Episode(eid, "env1", title, desc, program, GraphRef("/nowhere.json"), meta=meta)


def _req(eid: str, title: str, desc: str = "", summary: str = "", **kw: Any) -> ActionRequest:
    return ActionRequest(eid, "env1", title, desc, summary, **kw)


# --- oracle -----------------------------------------------------------------------------------


def test_oracle_summary_reads_room_near_facing_and_room_states(kitchen_graph: dict) -> None:
    assert oracle_summary(kitchen_graph) == (
        "I am in the kitchen. Near me: 2 chairs, the fridge (closed). "
        "I am facing the fridge (closed). In the kitchen the tv is on."
    )


def test_oracle_summary_follows_state_and_held_objects(graph_factory: Any) -> None:
    text = oracle_summary(graph_factory(fridge_open=True, holding_cup=True))
    assert "I am holding the cup." in text
    assert "the fridge (open)" in text and "closed" not in text


def test_oracle_summary_is_deterministic_and_tolerates_garbage() -> None:
    assert oracle_summary({"nodes": "x", "edges": None}) == "I cannot see myself in this house."
    assert oracle_summary({}) == oracle_summary({})


def test_oracle_on_the_real_trimmed_scene(shared_vh: Path) -> None:
    graph = json.loads((shared_vh / "example_graphs/TrimmedTestScene1_graph.json").read_text())
    sum_ = build_summarizer("oracle")
    assert isinstance(sum_, SceneSummarizer)
    [text] = sum_.summarize([Observation("e", 0, "auto", graph=graph)])
    # the character (id 65) is INSIDE node 1, the bathroom
    assert text.startswith("I am in the bathroom.")
    assert "wall" not in text and "ceiling" not in text


def test_oracle_needs_the_graph() -> None:
    with pytest.raises(AdapterError, match="needs the state graph"):
        build_summarizer("oracle").summarize([Observation("e", 0, "auto")])


def test_oracle_item_limit(kitchen_graph: dict) -> None:
    [text] = build_summarizer("oracle=1").summarize([Observation("e", 0, "auto",
                                                                 graph=kitchen_graph)])
    assert "Near me: 2 chairs, 1 more." in text
    with pytest.raises(AdapterError):
        build_summarizer("oracle=zero")


# --- precomputed ------------------------------------------------------------------------------


def test_precomputed_looks_up_by_episode_step_and_view(tmp_path: Path) -> None:
    path = tmp_path / "s.jsonl"
    path.write_text(
        '{"episode_id": "a", "step": 0, "summary": "kitchen"}\n\n'
        '{"episode_id": "a", "step": 1, "summary": "fridge", "view": "first-person"}\n'
        '{"episode_id": "a", "step": 1, "summary": "any view"}\n'
    )
    model = build_summarizer(f"precomputed={path}")
    obs = [Observation("a", 0, "auto"), Observation("a", 1, "first-person"),
           Observation("a", 1, "auto")]
    assert model.summarize(obs) == ["kitchen", "fridge", "any view"]
    with pytest.raises(AdapterError, match="no summary for episode 'b'"):
        model.summarize([Observation("b", 0, "auto")])
    assert model.describe()["checkpoint_digest"].startswith("sha256:")


@pytest.mark.parametrize(
    ("text", "line", "what"),
    [
        ('{"episode_id": "a", "step": 0, "summary": "x"}\n{oops\n', 2, "not JSON"),
        ('{"episode_id": "a", "step": -1, "summary": "x"}\n', 1, "step"),
        ('{"episode_id": "a", "step": 0}\n', 1, "summary"),
        ('{"episode_id": "a", "step": 0, "summary": "x"}\n' * 2, 2, "duplicate"),
    ],
)
def test_precomputed_rejects_bad_lines_with_line_numbers(
    tmp_path: Path, text: str, line: int, what: str
) -> None:
    path = tmp_path / "s.jsonl"
    path.write_text(text)
    with pytest.raises(DataError, match=what) as info:
        build_summarizer(f"precomputed={path}")
    assert info.value.line == line


def test_precomputed_needs_an_existing_file(tmp_path: Path) -> None:
    with pytest.raises(AdapterError):
        build_summarizer("precomputed")
    with pytest.raises(AdapterError, match="does not exist"):
        build_summarizer(f"precomputed={tmp_path / 'missing.jsonl'}")


# --- gold -------------------------------------------------------------------------------------

PROG = "[WALK] <kitchen> (1.1)\n\n[GRAB] <cup> (1.15)\n"


def test_gold_returns_program_and_steps_then_end() -> None:
    apm = build_predictor("gold")
    assert isinstance(apm, ActionPredictor)
    assert apm.fit_on == "eval"  # the runner fits it on the evaluated episodes
    apm.fit([_ep("a", "Get cup", "", PROG)])
    out = apm.predict([
        _req("a", "Get cup"),
        _req("a", "Get cup", mode="next_step"),
        _req("a", "Get cup", mode="next_step", history=("[WALK] <kitchen> (1.1)",)),
        _req("a", "Get cup", mode="next_step", history=("x", "y")),
    ])
    assert out == ["[WALK] <kitchen> (1.1)\n[GRAB] <cup> (1.15)", "[WALK] <kitchen> (1.1)",
                   "[GRAB] <cup> (1.15)", END_TOKEN]


def test_gold_unknown_episode_is_an_adapter_error() -> None:
    with pytest.raises(AdapterError, match="no program for episode 'zz'"):
        build_predictor("gold").predict([_req("zz", "t")])


# --- retrieval --------------------------------------------------------------------------------

TRAIN = [
    _ep("t1", "Watch TV", "Sit on the sofa and turn on the television.",
        "[WALK] <living_room> (1.5)\n[SWITCHON] <tv> (1.90)\n[SIT] <sofa> (1.91)"),
    _ep("t2", "Drink water", "Take a cup from the kitchen and drink.",
        "[WALK] <kitchen> (1.7)\n[GRAB] <cup> (1.99)\n[DRINK] <cup> (1.99)"),
    _ep("t3", "Open fridge", "Go to the fridge and open it.",
        "[WALK] <kitchen> (1.7)\n[OPEN] <fridge> (1.98)", summary="the fridge is closed"),
]


def test_retrieval_picks_the_nearest_task_and_regrounds_it(kitchen_graph: dict) -> None:
    apm = build_predictor("retrieval")
    apm.fit(TRAIN)
    [prog] = apm.predict([_req("q", "Drink some water", "grab a cup and drink",
                               graph=kitchen_graph)])
    # kitchen is node 1 in this scene; the kitchen's cup is 15 (the bedroom's cup is 20)
    assert prog == "[WALK] <kitchen> (1.1)\n[GRAB] <cup> (1.15)\n[DRINK] <cup> (1.15)"


def test_retrieval_uses_reference_summaries_in_the_index() -> None:
    apm = build_predictor("retrieval")
    apm.fit(TRAIN)
    [prog] = apm.predict([_req("q", "Do it", summary="the fridge is closed")])
    assert prog.endswith("[OPEN] <fridge> (1.98)")  # no graph: ids kept


def test_retrieval_next_step_follows_a_program_matching_the_history(kitchen_graph: dict) -> None:
    apm = build_predictor("retrieval")
    apm.fit(TRAIN)
    hist = ("[WALK] <kitchen> (1.1)", "[GRAB] <cup> (1.15)")
    out = apm.predict([
        _req("q", "Watch", "television kitchen fridge", graph=kitchen_graph, mode="next_step",
             history=hist),
        _req("q", "Drink water", graph=kitchen_graph, mode="next_step", history=hist + ("x",)),
    ])
    assert out == ["[DRINK] <cup> (1.15)", END_TOKEN]


def test_retrieval_unfitted_and_unknown_classes() -> None:
    with pytest.raises(AdapterError, match="no training episodes"):
        build_predictor("retrieval").predict([_req("q", "t")])
    apm = build_predictor("retrieval")
    apm.fit(TRAIN)
    [prog] = apm.predict([_req("q", "Watch TV", graph={"nodes": [], "edges": []})])
    assert "<tv> (1.90)" in prog  # nothing to bind to: left for the interpreter to reject


def test_retrieval_equivalence_table(tmp_path: Path, kitchen_graph: dict) -> None:
    (tmp_path / "class_name_equivalence.json").write_text(json.dumps({"television": ["tv"]}))
    apm = build_predictor(f"retrieval={tmp_path}")
    apm.fit([_ep("t", "Watch", "", "[SWITCHON] <television> (1.3)")])
    assert apm.predict([_req("q", "Watch", graph=kitchen_graph)]) == ["[SWITCHON] <television> (1.14)"]


def test_retrieval_follows_the_room_chain(kitchen_graph: dict) -> None:
    graph = {**kitchen_graph, "nodes": [
        {**n, "class_name": "dining_room"} if n["id"] == 1 else n for n in kitchen_graph["nodes"]
    ]}
    apm = build_predictor("retrieval")
    apm.fit([_ep("t", "Eat", "", "[WALK] <kitchen> (1.7)")])
    assert apm.predict([_req("q", "Eat", graph=graph)]) == ["[WALK] <kitchen> (1.1)"]
