"""SUM/APM models: the protocols, registries, builders and baselines.

Importing this package never imports torch; Hugging Face adapters load on first ``build_*``.
See docs/design/models.md.
"""

from __future__ import annotations

from .checkpoint import DEFAULT_CHECKPOINTS, Checkpoint, checkpoint_digest, resolve_checkpoint
from .prompt import TEMPLATE_VERSION, apm_input
from .registry import PREDICTORS, SUMMARIZERS, build_predictor, build_summarizer, parse_spec
from .types import (
    END_TOKEN,
    ActionPredictor,
    ActionRequest,
    Decoding,
    Mode,
    Observation,
    SceneSummarizer,
    Strategy,
)

__all__ = [
    "DEFAULT_CHECKPOINTS",
    "END_TOKEN",
    "PREDICTORS",
    "SUMMARIZERS",
    "TEMPLATE_VERSION",
    "ActionPredictor",
    "ActionRequest",
    "Checkpoint",
    "Decoding",
    "Mode",
    "Observation",
    "SceneSummarizer",
    "Strategy",
    "apm_input",
    "build_predictor",
    "build_summarizer",
    "checkpoint_digest",
    "parse_spec",
    "resolve_checkpoint",
]
