"""Tensor plumbing shared by the APM objectives: encoding, decoding, token and sequence scores.

Targets are encoded without a leading ``<s>`` (the decoder starts from the model's
``decoder_start_token_id``, then program tokens, then ``</s>``), so the grammar can constrain
the very first generated token and teacher forcing sees exactly what ``generate`` produces.
Works for any ``transformers`` encoder-decoder (BART, T5, EncoderDecoderModel bert2bert).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

from .grammar import DecodingGrammar, GrammarLogitsProcessor, format_program_tokens

if TYPE_CHECKING:
    import torch

__all__ = [
    "SpecialIds",
    "decode_programs",
    "encode_sources",
    "encode_targets",
    "generate_sequences",
    "sequence_logprob",
    "special_ids",
    "token_cross_entropy",
]

DecodeStrategy = Literal["greedy", "beam", "sample"]


@dataclass(frozen=True, slots=True)
class SpecialIds:
    """The token ids the objectives need."""

    start: int
    """Decoder start token."""
    eos: int
    """End of sequence."""
    pad: int
    """Padding."""


def special_ids(model: Any, tokenizer: Any) -> SpecialIds:
    """Decoder start / eos / pad ids from the model config, falling back to the tokenizer.

    Raises:
        ConfigError: one of them is undefined in both.
    """
    cfg = model.config
    dec = getattr(cfg, "decoder", None)

    def pick(name: str, tok_name: str) -> int | None:
        for source in (cfg, dec, getattr(model, "generation_config", None)):
            value = getattr(source, name, None) if source is not None else None
            if value is not None:
                return int(value)
        value = getattr(tokenizer, tok_name, None)
        return None if value is None else int(value)

    start = pick("decoder_start_token_id", "bos_token_id")
    eos = pick("eos_token_id", "eos_token_id")
    pad = pick("pad_token_id", "pad_token_id")
    if start is None or eos is None or pad is None:
        raise ConfigError(
            f"model needs decoder_start/eos/pad token ids, got {start}/{eos}/{pad}",
            hint="set them on the config (tiny configs from vheval.models.tiny do)",
        )
    return SpecialIds(start, eos, pad)


def encode_sources(tokenizer: Any, texts: Sequence[str], *,
                   max_length: int = 256) -> tuple[torch.Tensor, torch.Tensor]:
    """``input_ids, attention_mask`` for the encoder (right-padded, truncated)."""
    enc = tokenizer(list(texts), padding=True, truncation=True, max_length=max_length,
                    return_tensors="pt")
    return enc["input_ids"], enc["attention_mask"]


def encode_targets(tokenizer: Any, texts: Sequence[str], ids: SpecialIds, *,
                   max_length: int = 128) -> tuple[torch.Tensor, torch.Tensor]:
    """``decoder_input_ids, labels``: ``[start] + t`` and ``t + [eos]``, labels padded with -100."""
    import torch

    rows = [tokenizer(t, add_special_tokens=False)["input_ids"][: max_length - 1]
            for t in texts]
    width = max(len(r) for r in rows) + 1
    dec = torch.full((len(rows), width), ids.pad, dtype=torch.long)
    lab = torch.full((len(rows), width), -100, dtype=torch.long)
    for i, r in enumerate(rows):
        dec[i, : len(r) + 1] = torch.tensor([ids.start, *r], dtype=torch.long)
        lab[i, : len(r) + 1] = torch.tensor([*r, ids.eos], dtype=torch.long)
    return dec, lab


def token_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, *,
                        label_smoothing: float = 0.0) -> torch.Tensor:
    """Mean token cross-entropy over positions whose label is not -100."""
    import torch.nn.functional as F

    return F.cross_entropy(logits.reshape(-1, logits.shape[-1]), labels.reshape(-1),
                           ignore_index=-100, label_smoothing=label_smoothing)


def generate_sequences(
    model: Any,
    input_ids: torch.Tensor | None,
    attention_mask: torch.Tensor,
    ids: SpecialIds,
    *,
    strategy: DecodeStrategy = "greedy",
    k: int = 1,
    temperature: float = 1.0,
    max_new_tokens: int = 64,
    grammar: DecodingGrammar | None = None,
    objects: Sequence[Any] = (),
    inputs_embeds: torch.Tensor | None = None,
) -> torch.Tensor:
    """Decoder sequences (``[rows, T]``, starting with the start token), ``k`` per input.

    ``sample`` draws ``k`` ancestral samples (full softmax, no top-k/top-p); ``beam`` returns
    the ``k`` best beams; ``greedy`` one sequence. With ``grammar`` every step is constrained.
    ``inputs_embeds`` (with ``input_ids`` None) feeds the encoder embeddings instead of ids
    (``--coupling latent``, :mod:`vheval.models.latent`).
    """
    import torch
    from transformers import GenerationConfig, LogitsProcessorList

    if strategy not in ("greedy", "beam", "sample"):
        raise ConfigError(f"unknown decoding strategy {strategy!r}")
    processors = LogitsProcessorList()
    if grammar is not None:
        rows = len(input_ids if input_ids is not None else attention_mask)
        processors.append(GrammarLogitsProcessor(grammar, objects or [None] * rows))
    gen = GenerationConfig(  # type: ignore[no-untyped-call]
        max_new_tokens=max_new_tokens,
        decoder_start_token_id=ids.start, eos_token_id=ids.eos, pad_token_id=ids.pad,
        bos_token_id=None, forced_bos_token_id=None, forced_eos_token_id=None,
        do_sample=strategy == "sample",
        num_beams=k if strategy == "beam" else 1,
        num_return_sequences=1 if strategy == "greedy" else k,
        temperature=temperature if strategy == "sample" else None,
        top_k=0 if strategy == "sample" else None, top_p=None,
        no_repeat_ngram_size=0, repetition_penalty=None, length_penalty=1.0,
        early_stopping=strategy == "beam",
    )
    with torch.no_grad():
        source: dict[str, Any] = {"input_ids": input_ids}
        if inputs_embeds is not None:  # the encoder once, as HFSeq2Seq.predict_embeds does
            source = {"encoder_outputs": model.get_encoder()(
                inputs_embeds=inputs_embeds, attention_mask=attention_mask, return_dict=True)}
        out = model.generate(**source, attention_mask=attention_mask,
                             generation_config=gen, logits_processor=processors)
    seqs: torch.Tensor = out if isinstance(out, torch.Tensor) else out.sequences
    return seqs


def decode_programs(tokenizer: Any, sequences: torch.Tensor) -> list[str]:
    """Program texts (one ``[VERB] ...`` per line) from generated sequences."""
    from vheval.models.tokenizers import program_text

    texts = [program_text(tokenizer, t)
             for t in tokenizer.batch_decode(sequences, skip_special_tokens=True)]
    return [format_program_tokens(t) or t.strip() for t in texts]


def sequence_logprob(
    model: Any,
    input_ids: torch.Tensor | None,
    attention_mask: torch.Tensor,
    sequences: torch.Tensor,
    ids: SpecialIds,
    *,
    masks: torch.Tensor | None = None,
    inputs_embeds: torch.Tensor | None = None,
) -> torch.Tensor:
    """``log P(w | x)`` per row (with gradient), summed over the tokens up to the first eos.

    Args:
        input_ids, attention_mask: encoder inputs, one row per sequence (repeat for k samples).
        sequences: generated decoder sequences starting with the start token.
        masks: optional ``[rows, T-1, V]`` grammar masks (:meth:`ProgramGrammar.sequence_masks`);
            scores are then under the constrained (renormalised) distribution the samples came
            from. The realised token is always allowed, so the score is finite.
        inputs_embeds: encoder input embeddings instead of ``input_ids`` (latent coupling;
            the gradient reaches whatever produced them).
    """
    import torch

    dec = sequences[:, :-1]
    tgt = sequences[:, 1:]
    source = {"input_ids": input_ids} if inputs_embeds is None else {"inputs_embeds": inputs_embeds}
    logits = model(**source, attention_mask=attention_mask, decoder_input_ids=dec).logits
    if masks is not None:
        allow = masks[:, : logits.shape[1], : logits.shape[2]].clone()
        allow.scatter_(2, tgt.unsqueeze(-1), True)
        logits = logits.masked_fill(~allow, float("-inf"))
    logp = torch.log_softmax(logits.float(), dim=-1).gather(2, tgt.unsqueeze(-1)).squeeze(-1)
    is_eos = (tgt == ids.eos).long()
    before_end = (torch.cumsum(is_eos, dim=1) - is_eos) == 0  # up to and including first eos
    valid = before_end & ((tgt != ids.pad) | (tgt == ids.eos))
    return (logp * valid).sum(dim=1)
