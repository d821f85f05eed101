"""Training data built from a benchmark: APM (input text -> program) and SUM (image -> caption).

Splits keep novel tasks out of training entirely. Three partitions: ``train`` (in-distribution
episodes trained on), **validation** (``val``: held-out in-distribution, ``novel``: novel-task
episodes; hyperparameters and recipes are chosen here) and **test** (``test`` /
``test_novel``: what the tables report; never looked at while choosing). The held-out episodes
are stratified by environment and chosen by a seeded hash of the episode id; held-out and novel
episodes are then each divided between validation and test, stratified by environment again. APM inputs are exactly what the
inference adapters read (:func:`vheval.models.prompt.apm_input`), with the summary from the
``oracle`` summarizer or the episode's reference summary.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError, DataError

if TYPE_CHECKING:
    from PIL.Image import Image

    from vheval.data.episode import Episode

__all__ = [
    "ApmExample",
    "CaptionExample",
    "EpisodeSplits",
    "Partition",
    "SummarySource",
    "TargetMode",
    "apm_examples",
    "caption_examples",
    "data_hash",
    "episode_summary",
    "normalise_program",
    "program_lines",
    "reference_summary",
    "scene_classes",
    "split_episodes",
]

SummarySource = Literal["oracle", "reference"]
TargetMode = Literal["program", "next_step"]


@dataclass(frozen=True, slots=True)
class ApmExample:
    """One APM training pair plus what the reward and the grammar need."""

    episode_id: str
    """Episode the pair comes from."""
    env_id: str
    """Environment id."""
    source: str
    """Model input (:func:`vheval.models.prompt.apm_input` of the request)."""
    target: str
    """Gold output: the canonical program (``program``) or the next line / ``[END]``."""
    objects: tuple[str, ...]
    """Object class names present in the scene (the grammar's object vocabulary)."""
    history: tuple[str, ...] = ()
    """Lines already executed (``next_step`` pairs)."""


@dataclass(frozen=True, slots=True)
class CaptionExample:
    """One SUM training pair: a rendered observation and its reference summary."""

    episode_id: str
    """Episode the observation comes from."""
    step: int
    """0 for the initial state."""
    view: str
    """Camera mode the image was rendered with."""
    image: Image
    """The observation."""
    caption: str
    """The reference summary."""


Partition = Literal["train", "validation", "test"]


@dataclass(frozen=True, slots=True)
class EpisodeSplits:
    """Disjoint episode sets: train; validation (same tasks, novel tasks); test (same, novel)."""

    train: tuple[Episode, ...]
    """Training episodes (in-distribution, not held out)."""
    val: tuple[Episode, ...]
    """Validation, in-distribution: held-out episodes of trained tasks (model selection)."""
    novel: tuple[Episode, ...]
    """Validation, novel tasks: never trained on (model selection)."""
    test: tuple[Episode, ...] = ()
    """Test, in-distribution: reported in the tables, never used to choose anything."""
    test_novel: tuple[Episode, ...] = ()
    """Test, novel tasks."""

    def partition(self, episode_id: str) -> Partition | None:
        """Which partition an episode id is in (None: not in these splits)."""
        for name, eps in (("train", self.train), ("validation", self.val + self.novel),
                          ("test", self.test + self.test_novel)):
            if any(e.id == episode_id for e in eps):
                return name  # type: ignore[return-value]
        return None

    def record(self) -> dict[str, Any]:
        """What a training card stores about the split: counts and the held-out ids."""
        return {"train": len(self.train),
                "validation": {"in-distribution": [e.id for e in self.val],
                               "novel": [e.id for e in self.novel]},
                "test": {"in-distribution": [e.id for e in self.test],
                         "novel": [e.id for e in self.test_novel]},
                "selected_on": "validation (test is never used to choose a setting; "
                               "docs/design/training.md)"}


def _unit(text: str, seed: int) -> float:
    digest = hashlib.sha256(f"{seed}:{text}".encode()).digest()
    return int.from_bytes(digest[:8], "big") / 2**64


def split_episodes(episodes: Sequence[Episode], *, val_fraction: float = 0.25,
                   seed: int = 0, validation_share: float = 0.5) -> EpisodeSplits:
    """Split ``episodes`` into train / validation / test (see module docstring).

    The held-out set is stratified by environment, so every environment has held-out episodes:
    the total is ``round(n * val_fraction)`` of the ``n`` in-distribution episodes, shared
    among environments by largest remainder of ``n_env * val_fraction`` (ties broken by a
    seeded hash of the environment id), each environment with two or more episodes holding at
    least one out and keeping at least one in training; within an environment the episodes
    are chosen by a seeded hash of their id. An in-distribution episode whose task title is
    also a novel task's title is held out too, so novel titles are never trained on.

    The held-out episodes, and separately the novel-task episodes, are then divided by the same
    rule into validation (``validation_share`` of them, seed ``seed + 1``) and test: every
    environment with two or more such episodes has at least one in each, and an environment
    with only one puts it in test, so the reported partition covers every environment.

    Raises:
        ConfigError: ``val_fraction`` outside [0, 1) or ``validation_share`` outside [0, 1).
    """
    if not 0 <= val_fraction < 1:
        raise ConfigError(f"val_fraction must be in [0, 1), got {val_fraction}")
    if not 0 <= validation_share < 1:
        raise ConfigError(f"validation_share must be in [0, 1), got {validation_share}")
    novel = [e for e in episodes if e.split == "novel"]
    novel_titles = {e.task_title.strip().lower() for e in novel}
    ind = [e for e in episodes if e.split != "novel"]
    forced = {e.id for e in ind if e.task_title.strip().lower() in novel_titles}
    held_ids = forced | _stratified_val_ids([e for e in ind if e.id not in forced],
                                            val_fraction, seed)
    train = tuple(e for e in ind if e.id not in held_ids)
    held = [e for e in ind if e.id in held_ids]
    val_ids = _stratified_val_ids(held, validation_share, seed + 1)
    novel_val_ids = _stratified_val_ids(novel, validation_share, seed + 1)
    return EpisodeSplits(
        train,
        tuple(e for e in held if e.id in val_ids),
        tuple(e for e in novel if e.id in novel_val_ids),
        tuple(e for e in held if e.id not in val_ids),
        tuple(e for e in novel if e.id not in novel_val_ids))


def _stratified_val_ids(ind: Sequence[Episode], val_fraction: float, seed: int) -> set[str]:
    """Ids held out by :func:`split_episodes` (largest-remainder share per environment)."""
    if val_fraction == 0 or not ind:
        return set()
    by_env: dict[str, list[Episode]] = {}
    for e in ind:
        by_env.setdefault(e.env_id, []).append(e)
    low = {env: (1 if len(eps) >= 2 else 0) for env, eps in by_env.items()}
    high = {env: max(0, len(eps) - 1) for env, eps in by_env.items()}
    quota = {env: len(eps) * val_fraction for env, eps in by_env.items()}
    share = {env: min(high[env], max(low[env], int(quota[env]))) for env in by_env}
    total = round(len(ind) * val_fraction)
    if len(ind) >= 2:
        total = min(max(1, total), len(ind) - 1)
    order = sorted(by_env, key=lambda env: (-(quota[env] - int(quota[env])), _unit(env, seed)))
    while sum(share.values()) < total:
        grow = [env for env in order if share[env] < high[env]]
        if not grow:
            break
        share[grow[0]] += 1
        order.remove(grow[0])
        order.append(grow[0])
    out: set[str] = set()
    for env, eps in by_env.items():
        ranked = sorted(eps, key=lambda e: _unit(e.id, seed))
        out.update(e.id for e in ranked[: share[env]])
    return out


def program_lines(text: str) -> list[str]:
    """Canonical step lines of ``text`` with script ids only: ``[PUTIN] <cup> (1) <sink> (1)``.

    Graph ids are dropped (they name nodes of one scene); the interpreter grounds script ids
    by class in whichever scene the program runs in.
    """
    from vheval.program.parser import parse_program

    lines = []
    for step in parse_program(text).steps:
        args = " ".join(
            f"<{a.name}> ({1 if a.script_id is None else a.script_id})" for a in step.args
        )
        lines.append(f"[{step.action}] {args}".strip())
    return lines


def normalise_program(text: str) -> str:
    """:func:`program_lines` joined by newlines."""
    return "\n".join(program_lines(text))


def scene_classes(graph: Mapping[str, Any]) -> tuple[str, ...]:
    """Sorted distinct lower-case class names of the graph's nodes (the grammar's objects)."""
    names = {str(n.get("class_name", "")).lower().replace(" ", "_")
             for n in graph.get("nodes", ()) if isinstance(n, Mapping)}
    names.discard("")
    return tuple(sorted(names))


def reference_summary(episode: Episode) -> str | None:
    """The episode's reference summary from ``meta`` (``reference_summary`` or the first of
    ``reference_summaries``), or None."""
    meta = episode.meta
    one = meta.get("reference_summary")
    if isinstance(one, str) and one.strip():
        return one
    many = meta.get("reference_summaries")
    if isinstance(many, Sequence) and not isinstance(many, str) and many:
        first = many[0]
        if isinstance(first, str):
            return first
        if isinstance(first, Mapping) and isinstance(first.get("text"), str):
            return str(first["text"])
    return None


def episode_summary(episode: Episode, graph: Mapping[str, Any], source: SummarySource) -> str:
    """The summary an APM input carries: the reference summary or the oracle text of ``graph``."""
    if source == "reference":
        ref = reference_summary(episode)
        if ref is None:
            raise DataError(f"episode {episode.id} has no reference summary",
                            hint="use --summaries oracle")
        return ref
    from vheval.models.oracle import oracle_summary

    return oracle_summary(graph)


def apm_examples(
    episodes: Iterable[Episode],
    *,
    summaries: SummarySource = "oracle",
    mode: TargetMode = "program",
    graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
    summary_of: Callable[[Episode], str] | None = None,
) -> list[ApmExample]:
    """APM pairs for ``episodes`` (program mode: one per episode; next_step: one per step + END).

    Next-step pairs use the initial-state summary for every step (the closed-loop pipeline
    re-renders; training on the initial scene keeps this builder free of the simulator).

    Args:
        episodes: the episodes (pass a split's ``train``: novel tasks must not be here).
        summaries: ``oracle`` (from the graph) or ``reference`` (from ``episode.meta``).
        mode: ``program`` or ``next_step``.
        graph_of: episode -> initial graph (default: :func:`vheval.data.load_graph`).
        summary_of: episode -> summary, overriding ``summaries`` (``vheval train apm --sum``:
            a frozen SUM's caption of the episode's observation).

    Raises:
        DataError: an episode without steps or (``reference``) without a summary.
    """
    from vheval.models.prompt import apm_input
    from vheval.models.types import END_TOKEN, ActionRequest

    if graph_of is None:
        from vheval.data import load_graph

        def graph_of(e: Episode) -> Mapping[str, Any]:
            return load_graph(e.graph)

    out: list[ApmExample] = []
    for ep in episodes:
        graph = graph_of(ep)
        lines = program_lines(ep.program_text)
        if not lines:
            raise DataError(f"episode {ep.id} has no readable program steps", path=ep.source)
        summary = summary_of(ep) if summary_of is not None else episode_summary(ep, graph,
                                                                              summaries)
        objects = scene_classes(graph)
        if mode == "program":
            req = ActionRequest(ep.id, ep.env_id, ep.task_title, ep.description, summary,
                                mode="program")
            out.append(ApmExample(ep.id, ep.env_id, apm_input(req), "\n".join(lines), objects))
            continue
        for i, line in enumerate([*lines, END_TOKEN]):
            history = tuple(lines[:i])
            req = ActionRequest(ep.id, ep.env_id, ep.task_title, ep.description, summary,
                                history=history, mode="next_step")
            out.append(ApmExample(ep.id, ep.env_id, apm_input(req), line, objects, history))
    return out


def caption_examples(
    episodes: Iterable[Episode],
    *,
    view: str = "auto",
    summaries: SummarySource = "oracle",
    size: tuple[int, int] = (224, 224),
    graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
    geometry_of: Callable[[Episode], Mapping[str, Any] | None] | None = None,
) -> list[CaptionExample]:
    """SUM pairs: the initial observation rendered with ``view`` -> its reference summary.

    The caption is the episode's reference summary, or the ``oracle`` summary of the same
    state (what a perfect captioner would write).
    """
    from vheval.env.render import render

    if graph_of is None:
        from vheval.data import load_graph

        def graph_of(e: Episode) -> Mapping[str, Any]:
            return load_graph(e.graph)

    out = []
    for ep in episodes:
        graph = graph_of(ep)
        geometry = geometry_of(ep) if geometry_of is not None else None
        image = render(dict(graph), view=view, geometry=None if geometry is None else dict(geometry),
                       size=size)
        out.append(CaptionExample(ep.id, 0, view, image, episode_summary(ep, graph, summaries)))
    return out


def data_hash(examples: Sequence[ApmExample] | Sequence[CaptionExample]) -> str:
    """``sha256:`` digest of the training pairs (images by their pixels), for the card."""
    h = hashlib.sha256()
    for ex in examples:
        if isinstance(ex, ApmExample):
            h.update(json.dumps([ex.episode_id, ex.source, ex.target]).encode())
        else:
            h.update(json.dumps([ex.episode_id, ex.step, ex.view, ex.caption]).encode())
            h.update(ex.image.tobytes())
        h.update(b"\0")
    return "sha256:" + h.hexdigest()
