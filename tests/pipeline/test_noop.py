"""The ``noop`` baseline (the empty program) and each record's ``goal_held_initially``.

On TrimmedTestScene1 (real VirtualHome graph): a goal the gold program reaches (not held at the
start), a goal that already holds in the initial state (a state the graph has), and an unknown
goal. The empty program succeeds exactly where the goal held before any step.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.env import Goal, execute
from vheval.errors import AdapterError
from vheval.models import build_predictor, build_summarizer
from vheval.models.registry import PREDICTORS
from vheval.models.types import END_TOKEN, ActionRequest
from vheval.pipeline.cache import OutputCache
from vheval.pipeline.observe import PrerenderedObservations
from vheval.pipeline.rollout import EpisodeInput, Models, rollout_closed, rollout_open
from vheval.program import parse_program

from .pipeline_helpers import GOLD, make_episode, write_manifest


def _held_state(graph: dict[str, Any]) -> tuple[int, str]:
    """A (node id, STATE) that holds in ``graph`` (the first node with a state)."""
    node = next(n for n in graph["nodes"] if n.get("states"))
    return int(node["id"]), str(node["states"][0])


def _inputs(scene1: tuple[Path, dict[str, Any]]) -> list[EpisodeInput]:
    path, graph = scene1
    reached = Goal.from_graphs(graph, execute(GOLD, graph).final_graph())
    held = Goal(node_states=(_held_state(graph),))
    return [EpisodeInput(make_episode(path, i), 0, graph, goal, parse_program(GOLD),
                         ("reference",)) for i, goal in enumerate((reached, held, None))]


def _models(tmp_path: Path, predictor: Any) -> Models:
    return Models(build_summarizer("oracle"), predictor, OutputCache(None, enabled=False),
                  PrerenderedObservations(write_manifest(tmp_path, {})), "auto", 4096)


def test_noop_is_a_registered_baseline_that_returns_nothing() -> None:
    assert "noop" in PREDICTORS.names()
    noop = build_predictor("noop")
    reqs = [ActionRequest("e", "env1", "t", "d", "s", (), mode, None)  # type: ignore[arg-type]
            for mode in ("program", "next_step")]
    assert noop.predict(reqs) == ["", END_TOKEN]
    assert noop.describe()["checkpoint_digest"] == "noop-v1"
    with pytest.raises(AdapterError, match="no argument"):
        build_predictor("noop=anything")


@pytest.mark.parametrize("mode", ["open", "closed"])
def test_the_empty_program_succeeds_where_the_goal_held_initially(
        scene1: tuple[Path, dict[str, Any]], tmp_path: Path, mode: str) -> None:
    inputs = _inputs(scene1)
    models = _models(tmp_path, build_predictor("noop"))
    recs = (rollout_open(models, inputs, semantics="vh-dataset") if mode == "open"
            else rollout_closed(models, inputs, semantics="vh-dataset", max_steps=5))
    assert [r["goal_held_initially"] for r in recs] == [False, True, None]
    assert [r["success"] for r in recs] == [False, True, None]
    for rec in recs:
        assert (rec["error_category"], rec["failure_stage"]) == ("empty_output", "action")
        assert not rec["executable"] and rec["exec_rate"] == 0.0 and rec["steps"] == []


def test_goal_held_initially_does_not_depend_on_the_apm(scene1: tuple[Path, dict[str, Any]],
                                                        tmp_path: Path) -> None:
    inputs = _inputs(scene1)
    gold = build_predictor("gold")
    gold.fit([inp.episode for inp in inputs])
    recs = rollout_open(_models(tmp_path, gold), inputs, semantics="vh-dataset")
    assert [r["goal_held_initially"] for r in recs] == [False, True, None]
    assert [r["success"] for r in recs] == [True, True, None]
