"""Fine-tuning SUM and APM checkpoints: imitation, REINFORCE with interpreter rewards, captioning.

See docs/design/training.md. Nothing here imports torch at import time.
"""

from __future__ import annotations

from .data import ApmExample, CaptionExample, EpisodeSplits, apm_examples, split_episodes
from .grammar import GrammarLogitsProcessor, ProgramGrammar, arities_from_programs
from .imitation import ImitationConfig, imitation_step_fn, predict_programs
from .loop import LoopConfig, LoopResult, StepOutput, TrainingDiverged, run_loop
from .reinforce import ReinforceConfig, interpreter_reward, reinforce_loss, reinforce_step_fn

__all__ = [
    "ApmExample",
    "CaptionExample",
    "EpisodeSplits",
    "GrammarLogitsProcessor",
    "ImitationConfig",
    "LoopConfig",
    "LoopResult",
    "ProgramGrammar",
    "ReinforceConfig",
    "StepOutput",
    "TrainingDiverged",
    "apm_examples",
    "arities_from_programs",
    "imitation_step_fn",
    "interpreter_reward",
    "predict_programs",
    "reinforce_loss",
    "reinforce_step_fn",
    "run_loop",
    "split_episodes",
]
