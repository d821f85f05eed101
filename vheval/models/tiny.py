"""Tiny, randomly initialised Hugging Face checkpoints for every built-in architecture.

Hidden size 64, 2 layers, 32x32 images, a word-level tokenizer trained on the given texts; about
0.2-0.6 MB of weights each. They exercise the real ``from_pretrained`` loading path in tests
and are the ``--init tiny`` starting point for training. Everything is saved with
``save_pretrained`` (safetensors), so ``build_predictor("bart=DIR")`` loads them like any
checkpoint. Image processors are the PIL ones (no torchvision needed).

Tokenizer: ``tokenizers`` WordLevel over a pre-tokenisation that keeps program verbs
(``[WALK]``), objects (``<kitchen_table>``) and words whole, splits digits and punctuation, and
restores spaces and newlines exactly on decode (Metaspace). Special tokens: ``<pad>`` 0, ``<s>``
1, ``</s>`` 2, ``<unk>`` 3, ``<mask>`` 4; every encoding ends with ``</s>`` and, for BLIP and GIT
(whose decoders generate after ``<s>``), starts with ``<s>``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

from vheval.errors import ConfigError

__all__ = ["APM_ARCHS", "SPECIALS", "SUM_ARCHS", "build_tiny", "tiny_texts", "train_tokenizer"]

Arch = Literal["blip", "git", "vision-encoder-decoder", "bart", "t5", "bert", "roberta"]
SUM_ARCHS = ("blip", "git", "vision-encoder-decoder")
APM_ARCHS = ("bart", "t5", "bert", "roberta")
SPECIALS = ("<pad>", "<s>", "</s>", "<unk>", "<mask>")
PAD, BOS, EOS = 0, 1, 2
HIDDEN, LAYERS, HEADS, FFN, IMAGE, PATCH, POSITIONS = 64, 2, 2, 128, 32, 8, 512

_PIECES = (
    r"\u2581?\[[A-Za-z_]+\]"  # verbs
    r"|\u2581?<[^<>\u2581]+>"  # objects
    r"|\u2581?[A-Za-z_]+"  # words
    r"|\u2581?[0-9]"  # digits one by one (ids are unbounded)
    r"|\u2581?[^A-Za-z0-9_\u2581]"  # punctuation, newline
    r"|\u2581"
)


def _transformers() -> Any:
    """The transformers module, untyped (its config signatures vary between versions)."""
    import importlib

    return importlib.import_module("transformers")


def tiny_texts() -> list[str]:
    """A few program and summary lines, enough for a usable vocabulary without data."""
    return [
        "[WALK] <kitchen> (1.11)\n[GRAB] <cup> (1.2)\n[PUTIN] <cup> (1.2) <sink> (1.42)",
        "[OPEN] <fridge> (1.3)\n[SWITCHON] <tv> (1.4)\n[SIT] <sofa> (1.5)\n[END]",
        "task: Wash cup. | scene: I am in the kitchen. Near me: the fridge (closed). | done: none |"
        + " next: program",
    ]


def train_tokenizer(texts: Iterable[str], *, prefix_bos: bool = False) -> Any:
    """A ``PreTrainedTokenizerFast`` (word level) trained on ``texts``.

    ``prefix_bos`` starts every encoding with ``<s>`` (BLIP and GIT decoders generate after it).
    """
    from tokenizers import (
        Regex,
        Tokenizer,
        decoders,
        models,
        normalizers,
        pre_tokenizers,
        processors,
        trainers,
    )

    fast: Any = _transformers().PreTrainedTokenizerFast

    tok = Tokenizer(models.WordLevel(unk_token="<unk>"))
    tok.normalizer = normalizers.Sequence(
        [normalizers.NFKC(), normalizers.Replace(Regex(r"\s*\n\s*"), " \n ")]
    )
    tok.pre_tokenizer = pre_tokenizers.Sequence([
        pre_tokenizers.Metaspace(replacement="\u2581", prepend_scheme="always", split=True),
        pre_tokenizers.Split(Regex(_PIECES), behavior="isolated"),
    ])
    tok.decoder = decoders.Sequence([
        decoders.Metaspace(replacement="\u2581", prepend_scheme="always", split=True),
        decoders.Fuse(),
        decoders.Replace(" \n ", "\n"),
    ])
    trainer = trainers.WordLevelTrainer(special_tokens=list(SPECIALS), min_frequency=1)
    tok.train_from_iterator(list(texts), trainer)
    head = "<s> " if prefix_bos else ""
    tok.post_processor = processors.TemplateProcessing(
        single=f"{head}$A </s>", pair=f"{head}$A </s> $B </s>",
        special_tokens=[("<s>", BOS), ("</s>", EOS)],
    )
    return fast(
        tokenizer_object=tok, pad_token="<pad>", bos_token="<s>", eos_token="</s>",
        unk_token="<unk>", mask_token="<mask>", cls_token="<s>", sep_token="</s>",
        model_max_length=POSITIONS,
    )


def _bert_like(kind: str, vocab: int, *, decoder: bool) -> Any:
    from transformers import BertConfig, RobertaConfig

    cls = BertConfig if kind == "bert" else RobertaConfig
    return cls(
        vocab_size=vocab, hidden_size=HIDDEN, num_hidden_layers=LAYERS, num_attention_heads=HEADS,
        intermediate_size=FFN, max_position_embeddings=POSITIONS + 2, pad_token_id=PAD,
        bos_token_id=BOS, eos_token_id=EOS, is_decoder=decoder, add_cross_attention=decoder,
    )


def _vision(**extra: Any) -> dict[str, Any]:
    return dict(hidden_size=HIDDEN, intermediate_size=FFN, num_hidden_layers=LAYERS,
                num_attention_heads=HEADS, image_size=IMAGE, patch_size=PATCH, **extra)


def _model(arch: str, vocab: int) -> tuple[Any, Any | None]:
    """(model with random weights, PIL image processor or None)."""
    tf = _transformers()
    ids: dict[str, Any] = {"pad_token_id": PAD, "bos_token_id": BOS, "eos_token_id": EOS}
    if arch == "bart":
        cfg = tf.BartConfig(
            vocab_size=vocab, d_model=HIDDEN, encoder_layers=LAYERS, decoder_layers=LAYERS,
            encoder_attention_heads=HEADS, decoder_attention_heads=HEADS, encoder_ffn_dim=FFN,
            decoder_ffn_dim=FFN, max_position_embeddings=POSITIONS, decoder_start_token_id=EOS,
            forced_bos_token_id=None, forced_eos_token_id=EOS, **ids,
        )
        return tf.BartForConditionalGeneration(cfg), None
    if arch == "t5":
        cfg = tf.T5Config(
            vocab_size=vocab, d_model=HIDDEN, d_kv=HIDDEN // HEADS, d_ff=FFN, num_layers=LAYERS,
            num_decoder_layers=LAYERS, num_heads=HEADS, decoder_start_token_id=PAD, **ids,
        )
        return tf.T5ForConditionalGeneration(cfg), None
    if arch in ("bert", "roberta"):
        cfg = tf.EncoderDecoderConfig.from_encoder_decoder_configs(
            _bert_like(arch, vocab, decoder=False), _bert_like(arch, vocab, decoder=True)
        )
        cfg.decoder_start_token_id, cfg.vocab_size = BOS, vocab
        cfg.pad_token_id, cfg.eos_token_id, cfg.bos_token_id = PAD, EOS, BOS
        return tf.EncoderDecoderModel(config=cfg), None
    if arch == "blip":
        cfg = tf.BlipConfig(
            text_config=dict(vocab_size=vocab, hidden_size=HIDDEN, encoder_hidden_size=HIDDEN,
                             intermediate_size=FFN, num_hidden_layers=LAYERS,
                             num_attention_heads=HEADS, max_position_embeddings=POSITIONS,
                             sep_token_id=EOS, **ids),
            vision_config=_vision(),
            projection_dim=HIDDEN,
        )
        proc = tf.BlipImageProcessorPil(size={"height": IMAGE, "width": IMAGE})
        return tf.BlipForConditionalGeneration(cfg), proc
    if arch == "git":
        cfg = tf.GitConfig(
            vision_config=_vision(), vocab_size=vocab, hidden_size=HIDDEN,
            num_hidden_layers=LAYERS, num_attention_heads=HEADS, intermediate_size=FFN,
            max_position_embeddings=POSITIONS, **ids,
        )
        proc = tf.CLIPImageProcessorPil(size={"shortest_edge": IMAGE},
                                        crop_size={"height": IMAGE, "width": IMAGE})
        return tf.GitForCausalLM(cfg), proc
    if arch == "vision-encoder-decoder":
        enc = tf.ViTConfig(**_vision())
        dec = tf.GPT2Config(vocab_size=vocab, n_embd=HIDDEN, n_layer=LAYERS, n_head=HEADS,
                            n_inner=FFN, n_positions=POSITIONS, add_cross_attention=True,
                            is_decoder=True, **ids)
        cfg = tf.VisionEncoderDecoderConfig.from_encoder_decoder_configs(enc, dec)
        cfg.decoder_start_token_id, cfg.pad_token_id, cfg.eos_token_id = BOS, PAD, EOS
        proc = tf.ViTImageProcessorPil(size={"height": IMAGE, "width": IMAGE})
        return tf.VisionEncoderDecoderModel(config=cfg), proc
    raise ConfigError(f"no tiny configuration for {arch!r}",
                      hint=f"choose one of: {', '.join(SUM_ARCHS + APM_ARCHS)}")


def build_tiny(arch: str, out_dir: str | Path, *, texts: Iterable[str] | None = None,
               seed: int = 0, tokenizer: str = "word", vocab_size: int | None = None) -> Path:
    """Build a tiny ``arch`` checkpoint with a tokenizer trained on ``texts``; save to ``out_dir``.

    Args:
        arch: one of :data:`SUM_ARCHS` or :data:`APM_ARCHS`.
        out_dir: created if needed; receives config, safetensors weights, tokenizer, generation
            config and (for SUM) the image processor.
        texts: tokenizer training texts (programs, summaries, APM inputs); a small built-in set
            is always added so that verbs like ``[END]`` exist.
        seed: torch seed for the random initialisation (same seed, same weights).
        tokenizer: ``word`` (default) or a sub-word family of
            :mod:`vheval.models.tokenizers` (``bpe``, ``wordpiece``, ``unigram``), saved in
            that family's hub files.
        vocab_size: sub-word vocabulary size (default
            :data:`vheval.models.tokenizers.DEFAULT_VOCAB`).

    Returns:
        ``out_dir`` as a Path.
    """
    import torch

    from ._hf import quiet

    generation_config: Any = _transformers().GenerationConfig

    if arch not in SUM_ARCHS + APM_ARCHS:
        raise ConfigError(f"no tiny configuration for {arch!r}",
                          hint=f"choose one of: {', '.join(SUM_ARCHS + APM_ARCHS)}")
    corpus = [*tiny_texts(), *(texts or ())]
    out = Path(out_dir)
    if tokenizer == "word":
        tok = train_tokenizer(corpus, prefix_bos=arch in ("blip", "git"))
    else:
        from .tokenizers import DEFAULT_VOCAB, train_family_tokenizer

        out.mkdir(parents=True, exist_ok=True)
        tok = train_family_tokenizer(tokenizer, corpus, out, vocab_size=vocab_size or DEFAULT_VOCAB,
                                     prefix_bos=arch in ("blip", "git"))
    quiet()
    torch.manual_seed(seed)
    model, processor = _model(arch, len(tok))
    start = PAD if arch == "t5" else (EOS if arch == "bart" else BOS)
    model.generation_config = generation_config(
        decoder_start_token_id=start if arch not in ("blip", "git") else None,
        bos_token_id=BOS, eos_token_id=EOS, pad_token_id=PAD, max_new_tokens=64,
    )
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out, safe_serialization=True)
    tok.save_pretrained(out)
    if processor is not None:
        processor.save_pretrained(out)
    return out
