"""What a rollout feeds the models, and the keys their outputs are cached and deduplicated by.

:class:`Models` holds a run's SUM and APM with what their outputs depend on
(``output_depends_on``, :func:`vheval.models.types.output_dependencies`); :meth:`Models.sum_input`
and :meth:`Models.apm_input` hash exactly those inputs. See docs/design/pipeline.md, "Cache".
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from vheval.data.episode import Episode
from vheval.models.types import ActionPredictor, SceneSummarizer, output_dependencies
from vheval.pipeline.cache import OutputCache, stable_hash
from vheval.pipeline.observe import ObservationSource, graph_hash

if TYPE_CHECKING:
    from vheval.pipeline.rollout import _Ask

__all__ = ["EpisodeInput", "Models", "episode_fingerprint"]


@dataclass(slots=True)
class Models:
    """The SUM and APM of a run with everything needed to key their outputs."""

    summarizer: SceneSummarizer
    predictor: ActionPredictor
    cache: OutputCache
    source: ObservationSource
    view: str
    cap: int
    """Most characters kept from a model output."""
    fit_hash: str = ""
    """Fingerprint of the episodes the APM was fitted on (the ``training`` input)."""
    sum_id: dict[str, Any] = field(default_factory=dict)
    apm_id: dict[str, Any] = field(default_factory=dict)
    sum_deps: frozenset[str] = frozenset()
    """What the SUM's output depends on (:func:`~vheval.models.types.output_dependencies`)."""
    apm_deps: frozenset[str] = frozenset()
    """What the APM's output depends on."""
    latent: Any = None
    """``--coupling latent``: the :class:`vheval.models.latent.LatentCoupling` the APM calls go
    through (None: text coupling, the APM reads the summary)."""

    def __post_init__(self) -> None:
        self.sum_id = _identity(self.summarizer)
        self.apm_id = _identity(self.predictor)
        self.sum_deps = output_dependencies(self.summarizer, "sum")
        self.apm_deps = output_dependencies(self.predictor, "apm")

    def use_seed(self, seed: int) -> None:
        """Run seed ``seed``: adapters that sample decode with it (so seeds differ and stay
        cacheable); greedy and beam adapters are unchanged."""
        from dataclasses import replace

        from vheval.models.types import Decoding

        for model in (self.summarizer, self.predictor):
            decoding = getattr(model, "decoding", None)
            if isinstance(decoding, Decoding) and decoding.strategy == "sample" \
                    and decoding.seed != seed:
                model.decoding = replace(decoding, seed=seed)
        self.sum_id = _identity(self.summarizer)
        self.apm_id = _identity(self.predictor)

    def sum_input(self, inp: EpisodeInput, step: int, state_hash: str) -> str:
        """The hash of exactly what the SUM's output depends on at ``(inp, step)``: the dedupe
        and cache key of the call (with the adapter's identity and decoding)."""
        deps = self.sum_deps
        parts: dict[str, Any] = {"depends_on": sorted(deps)}
        if "image" in deps:
            parts["image"] = self.source.key(inp.episode.id, step, self.view, state_hash,
                                             inp.episode.env_id)
        if "state" in deps:
            parts["state"] = state_hash
        if "episode" in deps:
            parts["episode"] = [inp.fingerprint, step, self.view]
        return stable_hash(parts)

    def apm_input(self, ask: _Ask) -> str:
        """The hash of exactly what the APM's output depends on for ``ask``."""
        deps, ep = self.apm_deps, ask.inp.episode
        parts: dict[str, Any] = {"depends_on": sorted(deps)}
        values: dict[str, Any] = {
            "episode": ask.inp.fingerprint, "env": ep.env_id,
            "task": [ep.task_title, ep.description], "summary": ask.summary,
            "history": list(ask.history), "mode": ask.mode, "state": ask.state_hash,
            "training": self.fit_hash,
        }
        for name in sorted(deps):
            parts[name] = values[name]
        return stable_hash(parts)


def _identity(model: Any) -> dict[str, Any]:
    """What names a model in cache keys: ``describe()`` (registry name, arguments, checkpoint
    digest), plus the digest of its checkpoint's tokenizer/processor files, and its decoding."""
    described = dict(model.describe())
    path = getattr(getattr(model, "checkpoint", None), "path", None)
    if isinstance(path, Path) and path.is_dir():
        from vheval.models.checkpoint import assets_digest

        described["assets_digest"] = assets_digest(path)
    decoding = getattr(model, "decoding", None)
    to_dict = getattr(decoding, "to_dict", None)
    dec = to_dict() if callable(to_dict) else None
    return {"describe": described, "decoding": dec}


@dataclass(slots=True)
class EpisodeInput:
    """One (episode, seed) to roll out, with its loaded initial state and goal."""

    episode: Episode
    seed: int
    graph: dict[str, Any]
    """Initial state (never mutated)."""
    goal: Any
    """``vheval.env.Goal`` or None."""
    gold: Any
    """The parsed gold program."""
    reference_summaries: tuple[str, ...]
    """Caption targets for the initial observation (the first is ``reference_summary``)."""
    state_hash: str = ""
    """Hash of ``graph`` (computed when empty)."""
    seen_in_training: bool = False
    """The episode is in the training split the APM was fitted on (``--eval-set all``)."""
    reference_source: str = "authored"
    """Where the caption targets come from: ``authored`` (the benchmark's) or ``oracle-text``
    (no references in the benchmark: the oracle's text of the initial state, so the ``oracle``
    SUM scores perfectly by construction)."""

    fingerprint: str = ""
    """Hash of the episode's id and content (:func:`episode_fingerprint`; computed when empty)."""

    def __post_init__(self) -> None:
        if not self.state_hash:
            self.state_hash = graph_hash(self.graph)
        if not self.fingerprint:
            self.fingerprint = episode_fingerprint(self.episode)


def episode_fingerprint(ep: Episode) -> str:
    """What identifies an episode to a model: its id and content (title, description, gold
    program, goal), so a rebuilt benchmark that reuses an id with new content never hits the
    old outputs."""
    return stable_hash({"id": ep.id, "env": ep.env_id, "title": ep.task_title,
                        "description": ep.description, "program": ep.program_text,
                        "goal": ep.goal})
