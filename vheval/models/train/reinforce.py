"""REINFORCE with interpreter rewards (self-critical or mean-of-k baseline).

For each input, ``k`` programs are drawn from the (grammar-constrained) policy, executed, and
rewarded with executability, success or goal-condition recall; the loss is

    L = -(1/k) * sum_i (r_i - b) * log P(w_i | x)   [+ il_weight * cross-entropy on gold]

averaged over the inputs of the batch, with ``b`` the reward of the greedy decode
(self-critical sequence training) or the mean reward of the ``k`` samples. Sampling and scoring
run with dropout off so that ``log P`` is the probability of the policy that drew the sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

from .data import ApmExample
from .evaluate import EpisodeContext
from .grammar import DecodingGrammar
from .loop import StepOutput, batch_indices
from .seq2seq import (
    decode_programs,
    encode_sources,
    encode_targets,
    generate_sequences,
    sequence_logprob,
    special_ids,
    token_cross_entropy,
)

if TYPE_CHECKING:
    import torch

__all__ = [
    "BaselineKind",
    "ReinforceConfig",
    "RewardFn",
    "RewardKind",
    "interpreter_reward",
    "reinforce_loss",
    "reinforce_step_fn",
]

RewardKind = Literal["exec", "success", "gcr"]
BaselineKind = Literal["greedy", "mean"]
#: (example, program text) -> reward in [0, 1]
RewardFn = Callable[[ApmExample, str], float]


@dataclass(frozen=True, slots=True)
class ReinforceConfig:
    """Objective settings for REINFORCE."""

    batch_size: int = 8
    """Inputs per step (each expanded into ``samples`` sequences)."""
    samples: int = 4
    """k: sequences per input."""
    strategy: Literal["sample", "beam"] = "sample"
    """How the k sequences are drawn: ancestral sampling or the k best beams."""
    baseline: BaselineKind = "greedy"
    """``greedy``: reward of the greedy decode (self-critical); ``mean``: mean of the k."""
    temperature: float = 1.0
    """Sampling temperature."""
    max_new_tokens: int = 96
    """Longest sampled program (tokens)."""
    max_source_length: int = 256
    """Encoder truncation (tokens)."""
    il_weight: float = 0.0
    """Weight of the imitation cross-entropy on the same batch's gold programs, added to the
    REINFORCE loss (0: pure REINFORCE). Keeps the policy near the demonstrations: with an
    executability reward alone the policy drifts to trivially executable programs (all
    ``[WALK]``), see docs/design/training.md."""
    label_smoothing: float = 0.0
    """Label smoothing of that cross-entropy term."""

    def __post_init__(self) -> None:
        if self.il_weight < 0:
            raise ConfigError(f"il_weight must be >= 0, got {self.il_weight}")
        if self.samples < 1:
            raise ConfigError(f"samples must be >= 1, got {self.samples}")
        if self.strategy == "beam" and self.samples < 2:
            raise ConfigError("beam sampling needs samples >= 2")
        if self.baseline not in ("greedy", "mean"):
            raise ConfigError(f"baseline must be greedy or mean, got {self.baseline!r}")
        if self.baseline == "mean" and self.samples < 2:
            raise ConfigError("the mean-of-k baseline needs samples >= 2 (else every advantage is 0)")
        if not self.temperature > 0:
            raise ConfigError(f"temperature must be > 0, got {self.temperature}")


def reinforce_loss(logp: torch.Tensor, rewards: torch.Tensor,
                   baseline: torch.Tensor) -> torch.Tensor:
    """``mean_over_inputs( -(1/k) * sum_i (r_i - b) * logp_i )``.

    Args:
        logp: ``[B, k]`` sequence log-probabilities (with gradient).
        rewards: ``[B, k]`` rewards (no gradient).
        baseline: ``[B]`` or ``[B, 1]`` baselines (no gradient).
    """
    b = baseline.reshape(-1, 1).to(logp.dtype)
    advantage = (rewards.to(logp.dtype) - b).detach()
    return (-(advantage * logp).mean(dim=1)).mean()


def reinforce_step_fn(
    model: Any,
    tokenizer: Any,
    examples: Sequence[ApmExample],
    reward: RewardFn,
    config: ReinforceConfig,
    *,
    seed: int,
    grammar: DecodingGrammar | None = None,
) -> Callable[[int], StepOutput]:
    """``step -> StepOutput`` (logs ``reward_mean``, ``reward_std``, ``baseline``,
    ``greedy_reward``) for :func:`vheval.models.train.loop.run_loop`."""
    import torch

    if not examples:
        raise ConfigError("REINFORCE needs at least one training input")
    ids = special_ids(model, tokenizer)
    data = list(examples)
    k = config.samples

    def step(i: int) -> StepOutput:
        batch = [data[j] for j in batch_indices(len(data), config.batch_size, i, seed)]
        model.eval()  # no dropout: log P is the probability of the sampling policy
        src, mask = encode_sources(tokenizer, [e.source for e in batch],
                                   max_length=config.max_source_length)
        objects = [grammar.object_mask(e.objects) for e in batch] if grammar else []
        seqs = generate_sequences(model, src, mask, ids, strategy=config.strategy, k=k,
                                  temperature=config.temperature,
                                  max_new_tokens=config.max_new_tokens,
                                  grammar=grammar, objects=objects)
        texts = decode_programs(tokenizer, seqs)
        rewards = torch.tensor([reward(batch[r // k], t) for r, t in enumerate(texts)],
                               dtype=torch.float32).view(len(batch), k)
        greedy_r = torch.full((len(batch),), float("nan"))
        if config.baseline == "greedy":
            g = generate_sequences(model, src, mask, ids, strategy="greedy",
                                   max_new_tokens=config.max_new_tokens,
                                   grammar=grammar, objects=objects)
            greedy_r = torch.tensor([reward(e, t) for e, t in
                                     zip(batch, decode_programs(tokenizer, g), strict=True)])
            baseline = greedy_r
        else:
            baseline = rewards.mean(dim=1)
        rep_src = src.repeat_interleave(k, dim=0)
        rep_mask = mask.repeat_interleave(k, dim=0)
        masks = grammar.sequence_masks(seqs, objects) if grammar is not None else None
        logp = sequence_logprob(model, rep_src, rep_mask, seqs, ids, masks=masks).view(len(batch), k)
        loss = reinforce_loss(logp, rewards, baseline)
        logs: dict[str, float] = {}
        if config.il_weight > 0:
            model.train()
            dec, lab = encode_targets(tokenizer, [e.target for e in batch], ids)
            logits = model(input_ids=src, attention_mask=mask, decoder_input_ids=dec).logits
            ce = token_cross_entropy(logits, lab, label_smoothing=config.label_smoothing)
            logs["il_loss"] = float(ce.detach())
            loss = loss + config.il_weight * ce
        logs |= {
            "reward_mean": float(rewards.mean()),
            "reward_std": float(rewards.std(unbiased=False)),
            "baseline": float(baseline.mean()),
        }
        if config.baseline == "greedy":
            logs["greedy_reward"] = float(greedy_r.mean())
        return StepOutput(loss, logs)

    return step


def interpreter_reward(
    kind: RewardKind,
    contexts: Mapping[str, EpisodeContext],
    *,
    semantics: str = "vh-dataset",
) -> RewardFn:
    """A reward that executes each program with :func:`vheval.env.execute` (memoised).

    Args:
        kind: ``exec`` (1 when the whole program executes), ``success`` (goal reached) or
            ``gcr`` (goal-condition recall); episodes without a goal score 0 for the last two.
        contexts: episode id -> initial graph, goal and gold (:func:`episode_contexts`).
        semantics: the executor semantics.

    Raises:
        ConfigError: unknown ``kind``.
    """
    if kind not in ("exec", "success", "gcr"):
        raise ConfigError(f"reward must be exec, success or gcr, got {kind!r}")
    from vheval.env import execute

    memo: dict[tuple[str, str], float] = {}

    def reward(example: ApmExample, text: str) -> float:
        key = (example.episode_id, text)
        if key not in memo:
            ctx = contexts[example.episode_id]
            result = execute(text, ctx.graph, semantics=semantics, goal=ctx.goal, gold=ctx.gold,
                             id_mode="class")
            if kind == "exec":
                value = 1.0 if result.executable and result.n_steps > 0 else 0.0
            elif kind == "success":
                value = 1.0 if result.success else 0.0
            else:
                value = float(result.gcr) if result.gcr is not None else 0.0
            memo[key] = value if math.isfinite(value) else 0.0
        return memo[key]

    return reward
