"""Imitation: token cross-entropy on (APM input -> gold program / next step) pairs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from vheval.errors import ConfigError

from .data import ApmExample
from .grammar import DecodingGrammar
from .loop import StepOutput, batch_indices
from .seq2seq import (
    SpecialIds,
    decode_programs,
    encode_sources,
    encode_targets,
    generate_sequences,
    special_ids,
    token_cross_entropy,
)

if TYPE_CHECKING:
    import torch

__all__ = ["ImitationConfig", "imitation_step_fn", "predict_programs", "validation_loss"]


@dataclass(frozen=True, slots=True)
class ImitationConfig:
    """Objective settings for imitation."""

    batch_size: int = 16
    """Pairs per step."""
    label_smoothing: float = 0.1
    """Cross-entropy label smoothing (0 disables)."""
    max_source_length: int = 256
    """Encoder truncation (tokens)."""
    max_target_length: int = 128
    """Decoder truncation (tokens, including eos)."""
    decoder_dropout: float = 0.0
    """Probability of replacing each teacher-forced decoder input token (not the start token)
    with ``<unk>``: the decoder can then not predict a program from its own prefix alone and
    must read the encoder (word dropout, a remedy for collapse to one program)."""

    def __post_init__(self) -> None:
        if self.batch_size < 1:
            raise ConfigError(f"batch_size must be >= 1, got {self.batch_size}")
        if not 0 <= self.label_smoothing < 1:
            raise ConfigError(f"label_smoothing must be in [0, 1), got {self.label_smoothing}")
        if not 0 <= self.decoder_dropout < 1:
            raise ConfigError(f"decoder_dropout must be in [0, 1), got {self.decoder_dropout}")


@dataclass(frozen=True, slots=True)
class _Encoded:
    input_ids: torch.Tensor
    attention_mask: torch.Tensor
    decoder_input_ids: torch.Tensor
    labels: torch.Tensor


def _encode(tokenizer: Any, examples: Sequence[ApmExample], ids: SpecialIds,
            config: ImitationConfig) -> _Encoded:
    src, mask = encode_sources(tokenizer, [e.source for e in examples],
                               max_length=config.max_source_length)
    dec, lab = encode_targets(tokenizer, [e.target for e in examples], ids,
                              max_length=config.max_target_length)
    return _Encoded(src, mask, dec, lab)


def _word_dropout(enc: _Encoded, p: float, unk: int) -> _Encoded:
    import torch

    dec = enc.decoder_input_ids.clone()
    drop = torch.rand(dec.shape) < p  # seeded per step by the loop
    drop[:, 0] = False
    drop &= enc.labels != -100  # real positions only (the decoder input at t is label t-1)
    dec[drop] = unk
    return _Encoded(enc.input_ids, enc.attention_mask, dec, enc.labels)


def _loss(model: Any, enc: _Encoded, label_smoothing: float) -> torch.Tensor:
    logits = model(input_ids=enc.input_ids, attention_mask=enc.attention_mask,
                   decoder_input_ids=enc.decoder_input_ids).logits
    return token_cross_entropy(logits, enc.labels, label_smoothing=label_smoothing)


def imitation_step_fn(model: Any, tokenizer: Any, examples: Sequence[ApmExample],
                      config: ImitationConfig, *, seed: int) -> Callable[[int], StepOutput]:
    """``step -> StepOutput`` for :func:`vheval.models.train.loop.run_loop`.

    Raises:
        ConfigError: no examples.
    """
    if not examples:
        raise ConfigError("imitation needs at least one training pair")
    ids = special_ids(model, tokenizer)
    data = list(examples)

    unk = tokenizer.unk_token_id if tokenizer.unk_token_id is not None else ids.pad

    def step(i: int) -> StepOutput:
        batch = [data[j] for j in batch_indices(len(data), config.batch_size, i, seed)]
        enc = _encode(tokenizer, batch, ids, config)
        if config.decoder_dropout > 0:
            enc = _word_dropout(enc, config.decoder_dropout, int(unk))
        return StepOutput(_loss(model, enc, config.label_smoothing))

    return step


def validation_loss(model: Any, tokenizer: Any, examples: Sequence[ApmExample],
                    config: ImitationConfig) -> float:
    """Mean token cross-entropy (no smoothing) over ``examples``, in batches."""
    import torch

    ids = special_ids(model, tokenizer)
    total, n = 0.0, 0
    with torch.no_grad():
        for s in range(0, len(examples), config.batch_size):
            chunk = examples[s : s + config.batch_size]
            enc = _encode(tokenizer, chunk, ids, config)
            tokens = int((enc.labels != -100).sum())
            total += float(_loss(model, enc, 0.0)) * tokens
            n += tokens
    return total / max(1, n)


def predict_programs(
    model: Any,
    tokenizer: Any,
    examples: Sequence[ApmExample],
    *,
    grammar: DecodingGrammar | None = None,
    batch_size: int = 32,
    num_beams: int = 1,
    max_new_tokens: int = 96,
    max_source_length: int = 256,
) -> list[str]:
    """Greedy (or beam) programs for ``examples``, optionally grammar-constrained to each
    example's scene objects."""
    ids = special_ids(model, tokenizer)
    out: list[str] = []
    was_training = model.training
    model.eval()
    for s in range(0, len(examples), batch_size):
        chunk = examples[s : s + batch_size]
        src, mask = encode_sources(tokenizer, [e.source for e in chunk],
                                   max_length=max_source_length)
        objects = [grammar.object_mask(e.objects) for e in chunk] if grammar else []
        seqs = generate_sequences(model, src, mask, ids,
                                  strategy="beam" if num_beams > 1 else "greedy",
                                  k=num_beams, max_new_tokens=max_new_tokens,
                                  grammar=grammar, objects=objects)
        if num_beams > 1:
            seqs = seqs.view(len(chunk), num_beams, -1)[:, 0]
        out.extend(decode_programs(tokenizer, seqs))
    if was_training:
        model.train()
    return out
