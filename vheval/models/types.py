"""The values and protocols at the models boundary (see docs/design/interfaces.md, "models").

Nothing here imports torch: the pipeline and the CLI import these names freely.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal, Protocol, runtime_checkable

from vheval.errors import AdapterError, ConfigError

if TYPE_CHECKING:
    from PIL.Image import Image

    from vheval.data.episode import Episode

__all__ = [
    "APM_INPUTS",
    "END_TOKEN",
    "SUM_INPUTS",
    "ActionPredictor",
    "ActionRequest",
    "Decoding",
    "Mode",
    "Observation",
    "OutputUnavailable",
    "SceneSummarizer",
    "Strategy",
    "output_dependencies",
]

Strategy = Literal["greedy", "beam", "sample"]
Mode = Literal["program", "next_step"]

#: what an APM returns in ``next_step`` mode when it has nothing more to do
END_TOKEN = "[END]"

#: What a SUM's output may depend on (its ``output_depends_on``): ``image`` the observation
#: image (for rendered images: render version, view, size, state and geometry; for a user's
#: file: its SHA-256 and the view), ``state`` the state graph at that step, ``episode`` which
#: episode (id and content), step and view it is. See docs/design/pipeline.md, "Cache".
SUM_INPUTS: frozenset[str] = frozenset({"image", "state", "episode"})
#: What an APM's output may depend on: ``episode`` (the episode's id and content: title,
#: description, gold program, goal), ``env`` (env id), ``task`` (title and description),
#: ``summary``, ``history``, ``mode``, ``state`` (the current state graph) and ``training``
#: (the ids and content of the episodes ``fit`` was given).
APM_INPUTS: frozenset[str] = frozenset(
    {"episode", "env", "task", "summary", "history", "mode", "state", "training"})


def output_dependencies(model: object, kind: Literal["sum", "apm"]) -> frozenset[str]:
    """What ``model``'s output depends on: its ``output_depends_on`` declaration, or, for an
    adapter that declares nothing, every input of its kind (never shared across episodes).

    The pipeline builds the dedupe and cache key of each call from exactly these inputs plus the
    adapter's ``describe()`` (checkpoint digest) and decoding, so an adapter that reads an input
    it did not declare would be served another item's output: declare generously.

    Raises:
        AdapterError: an empty declaration or an unknown input name.
    """
    allowed = SUM_INPUTS if kind == "sum" else APM_INPUTS
    declared = getattr(model, "output_depends_on", None)
    if declared is None:
        return allowed
    if isinstance(declared, str) or not all(isinstance(d, str) for d in declared):
        raise AdapterError(f"{kind.upper()} {getattr(model, 'name', model)!r} declares "
                           f"output_depends_on={declared!r}; expected a set of input names")
    deps = frozenset(declared)
    unknown = sorted(deps - allowed)
    if not deps or unknown:
        raise AdapterError(
            f"{kind.upper()} {getattr(model, 'name', model)!r} declares output_depends_on="
            f"{sorted(deps)}" + (f" with unknown input(s) {', '.join(unknown)}" if unknown else ""),
            hint=f"choose from {', '.join(sorted(allowed))}",
        )
    return deps


class OutputUnavailable(AdapterError):
    """Raised by an adapter for the items it has no output for, with that item's own failure
    category (``sum:<why>`` for a SUM, ``apm:<why>`` for an APM), e.g. ``sum:missing_summary``
    when a precomputed file has no line for an episode. The pipeline retries a failed batch
    item by item, so only those items fail, each recorded with ``category``.

    Args:
        category: ``sum:...`` or ``apm:...`` (lower-case words and underscores).
        message: what is missing and where.
    """

    def __init__(self, category: str, message: str) -> None:
        import re

        if not re.fullmatch(r"(sum|apm):[a-z_]+", category):
            raise ValueError(f"category must look like sum:<why> or apm:<why>, got {category!r}")
        super().__init__(message)
        self.category = category
        """The item's failure category (recorded as its ``error_category``)."""


@dataclass(frozen=True, slots=True)
class Decoding:
    """How a generative model decodes; part of every cache key.

    Raises:
        ConfigError: inconsistent settings (beam with one beam, sampling with temperature <= 0...).
    """

    strategy: Strategy = "greedy"
    """``greedy``, ``beam`` (``num_beams`` > 1) or ``sample`` (seeded multinomial sampling)."""
    num_beams: int = 1
    """Beam width; 1 unless ``strategy == "beam"``."""
    max_new_tokens: int = 64
    """Upper bound on generated tokens (not counting the prompt)."""
    seed: int | None = None
    """Sampling seed; required for ``sample`` so that outputs are reproducible and cacheable."""
    temperature: float = 1.0
    """Softmax temperature for ``sample``; ignored otherwise."""

    def __post_init__(self) -> None:
        if self.strategy not in ("greedy", "beam", "sample"):
            raise ConfigError(
                f"decoding strategy must be greedy, beam or sample, got {self.strategy!r}"
            )
        if self.max_new_tokens < 1:
            raise ConfigError(f"max_new_tokens must be >= 1, got {self.max_new_tokens}")
        if self.num_beams < 1:
            raise ConfigError(f"num_beams must be >= 1, got {self.num_beams}")
        if self.strategy == "beam" and self.num_beams < 2:
            raise ConfigError("beam search needs num_beams >= 2", hint="use --num-beams K with K >= 2")
        if self.strategy != "beam" and self.num_beams != 1:
            raise ConfigError(f"num_beams={self.num_beams} needs strategy 'beam', got {self.strategy!r}")
        if self.strategy == "sample":
            if self.seed is None:
                raise ConfigError("sampling needs a seed (outputs must be reproducible)")
            if not self.temperature > 0:
                raise ConfigError(f"temperature must be > 0, got {self.temperature}")

    @classmethod
    def beam(cls, k: int, *, max_new_tokens: int = 64) -> Decoding:
        """Beam search with ``k`` beams (``k == 1`` means greedy)."""
        if k == 1:
            return cls("greedy", 1, max_new_tokens)
        return cls("beam", k, max_new_tokens)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form (for manifests and cache keys)."""
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Observation:
    """What the agent perceives at one step: an image (SUM input) and/or the state graph."""

    episode_id: str
    """The episode this observation belongs to."""
    step: int
    """0 for the initial state; k after k executed steps (closed loop)."""
    view: str
    """Camera mode: ``auto``, ``first-person`` or ``front-person``."""
    image: Image | None = None
    """The rendered or loaded image; ``None`` for graph-only summarizers."""
    image_path: str | None = None
    """Where the image came from (pre-rendered manifests), for records and errors."""
    graph: dict[str, Any] | None = None
    """The current environment state; read only by the ``oracle`` summarizer."""


@dataclass(frozen=True, slots=True)
class ActionRequest:
    """One APM query: the scene summary plus the task, and the actions taken so far."""

    episode_id: str
    """The episode asked about (``gold`` looks its program up by this id)."""
    env_id: str
    """The environment id (``env1``...)."""
    task_title: str
    """Task title, e.g. ``"Wash dishes"``."""
    description: str
    """Free-text task description."""
    summary: str
    """The SUM output for the current observation."""
    history: tuple[str, ...] = ()
    """Program lines already executed (closed loop), canonical text."""
    mode: Mode = "program"
    """``program``: the whole program; ``next_step``: one line (or ``[END]``)."""
    graph: dict[str, Any] | None = None
    """The current state, for baselines that ground object references (``retrieval``)."""


@runtime_checkable
class SceneSummarizer(Protocol):
    """A SUM: a batch of observations in, one summary text per observation out.

    An adapter may also declare ``output_depends_on`` (a subset of :data:`SUM_INPUTS`); without
    it every input counts (see :func:`output_dependencies`).
    """

    name: str
    decoding: Decoding

    def describe(self) -> dict[str, Any]:
        """Registry name, arguments, checkpoint digest and decoding (cache keys, manifests)."""
        ...

    def summarize(self, observations: Sequence[Observation]) -> list[str]:
        """One summary per observation, in order."""
        ...


@runtime_checkable
class ActionPredictor(Protocol):
    """An APM: a batch of requests in, one raw (untrusted) program text per request out.

    An adapter may also declare ``output_depends_on`` (a subset of :data:`APM_INPUTS`); without
    it every input counts (see :func:`output_dependencies`).
    """

    name: str
    decoding: Decoding

    def describe(self) -> dict[str, Any]:
        """Registry name, arguments, checkpoint digest and decoding (cache keys, manifests)."""
        ...

    def fit(self, episodes: Sequence[Episode]) -> None:
        """Learn from training episodes (no-op for neural models)."""
        ...

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        """One raw program text (or next line) per request, in order."""
        ...
