"""The SUM/APM registries and the ``name`` / ``name=ARG`` spec builders.

Each entry is a factory ``(arg, *, device, allow_pickle, trust_remote_code, decoding) -> model``
named by a lazy ``"module:attr"`` string, so listing adapters (or ``vheval --help``) imports no
torch. Third-party packages add adapters through the ``vheval.sum`` / ``vheval.apm`` entry-point
groups with the same factory signature.
"""

from __future__ import annotations

from typing import Any, Protocol

from vheval.errors import AdapterError, ConfigError
from vheval.registry import Registry

from .types import ActionPredictor, Decoding, SceneSummarizer

__all__ = [
    "PREDICTORS",
    "SUMMARIZERS",
    "PredictorFactory",
    "SummarizerFactory",
    "build_predictor",
    "build_summarizer",
    "parse_spec",
]


class SummarizerFactory(Protocol):
    """What a ``vheval.sum`` entry resolves to."""

    def __call__(
        self,
        arg: str | None,
        *,
        device: str,
        allow_pickle: bool,
        trust_remote_code: bool,
        decoding: Decoding | None,
    ) -> SceneSummarizer: ...


class PredictorFactory(Protocol):
    """What a ``vheval.apm`` entry resolves to."""

    def __call__(
        self,
        arg: str | None,
        *,
        device: str,
        allow_pickle: bool,
        trust_remote_code: bool,
        decoding: Decoding | None,
    ) -> ActionPredictor: ...


SUMMARIZERS: Registry[SummarizerFactory] = Registry("summarizer", "vheval.sum")
PREDICTORS: Registry[PredictorFactory] = Registry("action predictor", "vheval.apm")

_HF_SUM = "vheval.models.hf_sum"
_HF_APM = "vheval.models.hf_apm"
SUMMARIZERS.add("blip", f"{_HF_SUM}:build_blip", help="BlipForConditionalGeneration captioner")
SUMMARIZERS.add("git", f"{_HF_SUM}:build_git", help="GIT (GitForCausalLM) captioner")
SUMMARIZERS.add(
    "vision-encoder-decoder",
    f"{_HF_SUM}:build_vision_encoder_decoder",
    help="any VisionEncoderDecoderModel (e.g. ViT+GPT2)",
)
SUMMARIZERS.add("hf", f"{_HF_SUM}:build_hf", help="any image-to-text checkpoint (hf=PATH|org/name)")
SUMMARIZERS.add("oracle", "vheval.models.oracle:build", help="summary computed from the graph state")
SUMMARIZERS.add(
    "precomputed", "vheval.models.precomputed:build", help="summaries from a JSONL (precomputed=PATH)"
)

PREDICTORS.add("bart", f"{_HF_APM}:build_bart", help="BART seq2seq")
PREDICTORS.add("t5", f"{_HF_APM}:build_t5", help="T5 seq2seq")
PREDICTORS.add("bert", f"{_HF_APM}:build_bert", help="bert2bert EncoderDecoderModel")
PREDICTORS.add("roberta", f"{_HF_APM}:build_roberta", help="roberta2roberta EncoderDecoderModel")
PREDICTORS.add("hf", f"{_HF_APM}:build_hf", help="any seq2seq checkpoint (hf=PATH|org/name)")
PREDICTORS.add(
    "retrieval", "vheval.models.retrieval:build", help="TF-IDF nearest training program, re-grounded"
)
PREDICTORS.add("gold", "vheval.models.gold:build", help="the gold program (sanity check)")
PREDICTORS.add(
    "openai", "vheval.models.llm.adapter:build",
    help="any OpenAI-compatible chat-completions endpoint (openai=MODEL --base-url URL)",
)
PREDICTORS.add("noop", "vheval.models.noop:build",
               help="the empty program: the do-nothing baseline (success floor)")


def parse_spec(spec: str) -> tuple[str, str | None]:
    """Split ``"name"`` / ``"name=ARG"`` into ``(name, arg)``; the name is lower-cased.

    Raises:
        ConfigError: empty name or empty argument after ``=``.
    """
    name, sep, arg = spec.strip().partition("=")
    name = name.strip().lower()
    if not name:
        raise ConfigError(f"model spec {spec!r} has no adapter name", hint="use NAME or NAME=PATH")
    if sep and not arg.strip():
        raise ConfigError(f"model spec {spec!r} has an empty value after '='")
    return name, (arg.strip() if sep else None)


def build_summarizer(
    spec: str,
    *,
    device: str = "cpu",
    allow_pickle: bool = False,
    trust_remote_code: bool = False,
    decoding: Decoding | None = None,
) -> SceneSummarizer:
    """Build the SUM named by ``spec`` (``blip``, ``blip=PATH``, ``oracle``...).

    Raises:
        ConfigError: unknown adapter name.
        AdapterError: checkpoint or input file missing/unsafe (before any work).
    """
    model: SceneSummarizer = _build(SUMMARIZERS, SceneSummarizer, "summarizer", spec, device=device,
                                    allow_pickle=allow_pickle,
                                    trust_remote_code=trust_remote_code, decoding=decoding)
    return model


def build_predictor(
    spec: str,
    *,
    device: str = "cpu",
    allow_pickle: bool = False,
    trust_remote_code: bool = False,
    decoding: Decoding | None = None,
) -> ActionPredictor:
    """Build the APM named by ``spec`` (``bart``, ``bart=PATH``, ``retrieval``, ``gold``...).

    Raises:
        ConfigError: unknown adapter name.
        AdapterError: checkpoint missing/unsafe (before any work).
    """
    model: ActionPredictor = _build(PREDICTORS, ActionPredictor, "action predictor", spec,
                                    device=device, allow_pickle=allow_pickle,
                                    trust_remote_code=trust_remote_code, decoding=decoding)
    return model


def _build(registry: Registry[Any], protocol: type, kind: str, spec: str, **options: Any) -> Any:
    """Resolve ``spec`` in ``registry``, call its factory, check the result implements
    ``protocol`` (a runtime-checkable Protocol)."""
    name, arg = parse_spec(spec)
    model = registry.get(name)(arg, **options)
    if not isinstance(model, protocol):
        raise AdapterError(f"{kind} {name!r} does not implement {protocol.__name__}")
    return model
