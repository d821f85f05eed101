"""The values and protocols at the models boundary (see docs/design/interfaces.md, "models").

Nothing here imports torch: the pipeline and the CLI import these names freely.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, Literal, Protocol, runtime_checkable

from vheval.errors import ConfigError

if TYPE_CHECKING:
    from PIL.Image import Image

    from vheval.data.episode import Episode

__all__ = [
    "END_TOKEN",
    "ActionPredictor",
    "ActionRequest",
    "Decoding",
    "Mode",
    "Observation",
    "SceneSummarizer",
    "Strategy",
]

Strategy = Literal["greedy", "beam", "sample"]
Mode = Literal["program", "next_step"]

#: what an APM returns in ``next_step`` mode when it has nothing more to do
END_TOKEN = "[END]"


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
    """A SUM: a batch of observations in, one summary text per observation out."""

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
    """An APM: a batch of requests in, one raw (untrusted) program text per request out."""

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
