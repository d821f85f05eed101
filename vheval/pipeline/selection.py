"""Which episodes a run evaluates, and what each one brings to its rollout.

The training split is the one ``vheval train`` uses (``split_episodes`` with its defaults);
by default only episodes outside it are evaluated (docs/design/pipeline.md, "Which episodes").
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from vheval.data.episode import Episode
from vheval.errors import ConfigError, VhevalError
from vheval.pipeline.config import RunConfig
from vheval.pipeline.rollout import EpisodeInput

__all__ = ["SPLIT_SEED", "VAL_FRACTION", "Selection", "episode_inputs", "reference_source",
           "reference_summaries", "select", "training_episodes"]

_log = logging.getLogger(__name__)


def _select(config: RunConfig, benchmark: Any, train_ids: set[str],
            partition: dict[str, str] | None = None) -> list[Episode]:
    episodes = list(benchmark.episodes)
    known = sorted({ep.env_id for ep in episodes} | set(getattr(benchmark, "envs", {}) or {}))
    if config.envs is not None:
        unknown = [e for e in config.envs if e not in known]
        if unknown:
            raise ConfigError(
                f"benchmark {config.benchmark!r} has no environment {', '.join(unknown)}",
                hint=f"choose from {', '.join(known)} (as --envs 1,2 or env1,env2)",
            )
        wanted = set(config.envs)
        episodes = [ep for ep in episodes if ep.env_id in wanted]
    if config.eval_set == "held-out":
        episodes = [ep for ep in episodes if ep.id not in train_ids]
    elif config.eval_set in ("test", "validation"):
        parts = partition or {}
        episodes = [ep for ep in episodes if parts.get(ep.id) == config.eval_set]
    if config.split != "all":
        episodes = [ep for ep in episodes if ep.split == config.split]
    if config.limit is not None:
        episodes = episodes[: config.limit]
    if not episodes:
        raise ConfigError(
            f"no episode of benchmark {config.benchmark!r} matches envs={config.envs or 'all'} "
            f"split={config.split} eval_set={config.eval_set}",
        )
    return episodes


#: the held-out share and seed of ``vheval train`` (``split_episodes`` defaults): a run's
#: training split is exactly the one fine-tuned checkpoints were trained on
VAL_FRACTION = 0.25
SPLIT_SEED = 0


def training_episodes(benchmark: Any) -> list[Episode]:
    """The training split: in-distribution episodes not held out by ``split_episodes``, the same
    partition ``vheval train`` uses. Fitting APMs (retrieval) index only these."""
    from vheval.models.train.data import split_episodes

    splits = split_episodes(list(benchmark.episodes), val_fraction=VAL_FRACTION, seed=SPLIT_SEED)
    return list(splits.train)


@dataclass(frozen=True, slots=True)
class Selection:
    """The benchmark, its training split and the episodes a run evaluates."""

    benchmark: Any
    train: list[Episode]
    episodes: list[Episode]


def select(config: RunConfig) -> Selection:
    """Load the benchmark and select the run's episodes (no model is built).

    Raises:
        ConfigError, DataError: unknown benchmark or environment, empty selection.
    """
    from vheval.data import load_benchmark
    from vheval.models.train.data import split_episodes

    benchmark = load_benchmark(config.benchmark, data=config.data, benchmarks=config.benchmarks)
    splits = split_episodes(list(benchmark.episodes), val_fraction=VAL_FRACTION, seed=SPLIT_SEED)
    train = list(splits.train)
    partition = {ep.id: name for name, eps in (
        ("validation", splits.val + splits.novel), ("test", splits.test + splits.test_novel))
        for ep in eps}
    return Selection(benchmark, train, _select(config, benchmark, {ep.id for ep in train},
                                               partition))


def episode_inputs(episodes: Sequence[Episode], seed: int,
                   train_ids: frozenset[str] = frozenset()) -> Iterator[EpisodeInput]:
    """Load each episode's initial graph, goal and gold program (goal errors -> no goal)."""
    from vheval.data import load_graph
    from vheval.env import Goal
    from vheval.models.oracle import oracle_summary
    from vheval.program import parse_program

    for ep in episodes:
        graph = load_graph(ep.graph)
        goal = None
        try:
            if ep.goal:
                goal = Goal.from_eai(ep.goal)
            elif ep.final_graph is not None:
                goal = Goal.from_graphs(graph, load_graph(ep.final_graph))
        except VhevalError as exc:
            _log.warning("episode %s: goal unusable (%s); success is not scored", ep.id, exc)
        refs = reference_summaries(ep, graph, oracle_summary)
        yield EpisodeInput(ep, seed, graph, goal, parse_program(ep.program_text), refs,
                           seen_in_training=ep.id in train_ids,
                           reference_source=reference_source(ep))


def reference_source(ep: Episode) -> str:
    """``authored`` when the benchmark carries reference summaries for ``ep``, else
    ``oracle-text`` (see :func:`reference_summaries`)."""
    meta = ep.meta or {}
    refs = meta.get("reference_summaries")
    if isinstance(refs, (list, tuple)) and any(isinstance(r, str) and r.strip() for r in refs):
        return "authored"
    if any(isinstance(meta.get(k), str) and meta[k].strip() for k in ("reference_summary", "summary")):
        return "authored"
    return "oracle-text"


def reference_summaries(ep: Episode, graph: dict[str, Any], oracle: Any) -> tuple[str, ...]:
    """The caption targets: the benchmark's reference summaries (``meta["reference_summaries"]``
    or ``meta["reference_summary"]``), else the oracle text of the initial state (what a perfect
    SUM would say)."""
    meta = ep.meta or {}
    refs = meta.get("reference_summaries")
    if isinstance(refs, (list, tuple)):
        kept = tuple(str(r) for r in refs if isinstance(r, str) and r.strip())
        if kept:
            return kept
    for key in ("reference_summary", "summary"):
        if isinstance(meta.get(key), str) and meta[key].strip():
            return (str(meta[key]),)
    return (str(oracle(graph)),)
