"""Execution-based scores of predicted programs: what validation and the acceptance numbers use.

Every program runs in the interpreter from its episode's initial state (``vh-dataset``
semantics, as the pipeline's default); success and GCR are averaged over the episodes that have
a goal; an empty (or unparseable) program counts as not executable. ``distinct_ratio`` = distinct predicted programs / distinct gold programs: the collapse
measure (1 program for every input gives 1/n).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

from vheval.errors import VhevalError

from .data import ApmExample

if TYPE_CHECKING:
    from vheval.data.episode import Episode
    from vheval.env import EnvGraph, Goal
    from vheval.program.model import Program

__all__ = ["EpisodeContext", "episode_contexts", "score_programs"]


@dataclass(frozen=True, slots=True)
class EpisodeContext:
    """What executing and scoring one episode's programs needs (built once per episode)."""

    graph: EnvGraph
    """The initial state (never modified by ``execute``)."""
    goal: Goal | None
    """The goal (EAI spec, else derived from the final graph), or None."""
    gold: Program
    """The gold program (for gold-relative error categories)."""


def episode_contexts(
    episodes: Sequence[Episode],
    graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
) -> dict[str, EpisodeContext]:
    """Contexts by episode id; an unusable goal leaves ``goal=None`` (success not scored)."""
    from vheval.env import EnvGraph, Goal
    from vheval.program.parser import parse_program

    if graph_of is None:
        from vheval.data import load_graph

        def graph_of(e: Episode) -> Mapping[str, Any]:
            return load_graph(e.graph)

    out: dict[str, EpisodeContext] = {}
    for ep in episodes:
        graph = graph_of(ep)
        goal = None
        try:
            if ep.goal:
                goal = Goal.from_eai(ep.goal)
            elif ep.final_graph is not None:
                goal = Goal.from_graphs(graph, graph_of(replace(ep, graph=ep.final_graph)))
        except VhevalError:
            goal = None
        out[ep.id] = EpisodeContext(EnvGraph.from_dict(dict(graph)), goal,
                                    parse_program(ep.program_text))
    return out


def score_programs(examples: Sequence[ApmExample], programs: Sequence[str],
                   contexts: Mapping[str, EpisodeContext], *,
                   semantics: str = "vh-dataset") -> dict[str, float]:
    """Mean executability, exec rate, success and GCR, plus the distinct-output ratio."""
    from vheval.env import execute

    n = len(examples)
    if n == 0:
        return {"n": 0.0}
    executable = exec_rate = 0.0
    successes: list[float] = []
    gcrs: list[float] = []
    for ex, text in zip(examples, programs, strict=True):
        ctx = contexts[ex.episode_id]
        res = execute(text, ctx.graph, semantics=semantics, goal=ctx.goal, gold=ctx.gold,
                      id_mode="class")
        # an empty program does nothing: not executable (as the pipeline records it)
        executable += 1.0 if res.executable and res.n_steps > 0 else 0.0
        exec_rate += res.exec_rate
        if ctx.goal is not None:
            successes.append(1.0 if res.success else 0.0)
            gcrs.append(float(res.gcr or 0.0))
    gold = {ex.target for ex in examples}
    distinct = {" ".join(p.split()) for p in programs}
    return {
        "n": float(n),
        "executable": executable / n,
        "exec_rate": exec_rate / n,
        "success": sum(successes) / len(successes) if successes else float("nan"),
        "gcr": sum(gcrs) / len(gcrs) if gcrs else float("nan"),
        "distinct_outputs": float(len(distinct)),
        "distinct_gold": float(len(gold)),
        "distinct_ratio": len(distinct) / max(1, len(gold)),
    }
