"""Random-weight models from the public repos' configs (:mod:`vheval.models.hub_configs`).

``real`` scale keeps every size of the config (what ``vheval bench models`` times); ``tiny``
shrinks widths and depths to a few units but keeps what changes the pipeline's behaviour:
image size and patch size, the processor, the generation settings, the tokenizer family.
:func:`save_spec_checkpoint` writes the files the hub repo ships (for the hub cache tests).
torch / transformers are imported inside the functions.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

from .hub_configs import RepoSpec

__all__ = ["model_from_spec", "save_spec_checkpoint", "special_ids_of"]

_TINY = {"hidden_size": 32, "d_model": 32, "intermediate_size": 64, "encoder_ffn_dim": 64,
         "decoder_ffn_dim": 64, "d_ff": 64, "d_kv": 16, "num_hidden_layers": 1,
         "encoder_layers": 1, "decoder_layers": 1, "num_layers": 1, "num_decoder_layers": 1,
         "num_attention_heads": 2, "encoder_attention_heads": 2, "decoder_attention_heads": 2,
         "num_heads": 2, "projection_dim": 32, "image_text_hidden_size": 32,
         "encoder_hidden_size": 32}


def _shrink(cfg: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in cfg.items():
        if isinstance(value, Mapping):
            out[key] = _shrink(value)
        else:
            out[key] = _TINY.get(key, value)
    return out


def special_ids_of(tokenizer: Any) -> dict[str, int]:
    """pad / bos (or cls) / eos (or sep) ids of a tokenizer."""
    bos = tokenizer.bos_token_id if tokenizer.bos_token_id is not None else tokenizer.cls_token_id
    eos = tokenizer.eos_token_id if tokenizer.eos_token_id is not None else tokenizer.sep_token_id
    if tokenizer.pad_token_id is None or bos is None or eos is None:
        raise ConfigError("the tokenizer needs pad, bos/cls and eos/sep tokens")
    return {"pad": int(tokenizer.pad_token_id), "bos": int(bos), "eos": int(eos)}


def model_from_spec(spec: RepoSpec, *, vocab_size: int | None = None,
                    ids: Mapping[str, int] | None = None, tiny: bool = False,
                    plain_encoder: bool = False) -> Any:
    """The repo's architecture with random weights (eval mode).

    Args:
        spec: the repo.
        vocab_size: output vocabulary (default: the config's).
        ids: ``pad`` / ``bos`` / ``eos`` token ids (default: the repo's usual 0/1/2 layout).
        tiny: shrink widths and depths (image and patch sizes kept).
        plain_encoder: for ``bert`` / ``roberta``: the plain masked-LM checkpoint the hub repo
            holds (vheval warm-starts an encoder-decoder from it) instead of an
            ``EncoderDecoderModel`` (bert2bert).
    """
    import importlib

    tf: Any = importlib.import_module("transformers")
    cfg = _shrink(spec.config) if tiny else dict(spec.config)
    cfg = {k: v for k, v in cfg.items() if k not in ("model_type", "architectures")}
    ids = dict(ids or {"pad": 1, "bos": 0, "eos": 2})
    if vocab_size is not None:
        if "text_config" in cfg:
            cfg["text_config"] = {**cfg["text_config"], "vocab_size": vocab_size}
        else:
            cfg["vocab_size"] = vocab_size
    common = {"pad_token_id": ids["pad"], "bos_token_id": ids["bos"], "eos_token_id": ids["eos"]}
    if spec.arch == "bart":
        gen = _generation(spec, ids)
        config = tf.BartConfig(**cfg, **common, decoder_start_token_id=ids["eos"],
                               forced_eos_token_id=ids["eos"],
                               forced_bos_token_id=gen.get("forced_bos_token_id"))
        model = tf.BartForConditionalGeneration(config)
    elif spec.arch == "t5":
        config = tf.T5Config(**cfg, **common, decoder_start_token_id=ids["pad"])
        model = tf.T5ForConditionalGeneration(config)
    elif spec.arch in ("bert", "roberta"):
        model = _bert_like(tf, spec.arch, cfg, common, ids, plain_encoder)
    elif spec.arch == "blip":
        text = {**cfg["text_config"], **common, "sep_token_id": ids["eos"]}
        config = tf.BlipConfig(text_config=text, vision_config=cfg["vision_config"],
                               **{k: v for k, v in cfg.items()
                                  if k not in ("text_config", "vision_config")})
        model = tf.BlipForConditionalGeneration(config)
    elif spec.arch == "git":
        config = tf.GitConfig(**cfg, **common)
        model = tf.GitForCausalLM(config)
    else:
        raise ConfigError(f"no model builder for {spec.arch!r} ({spec.repo})")
    gen = _generation(spec, ids)
    start = {"bart": ids["eos"], "t5": ids["pad"], "bert": ids["bos"], "roberta": ids["bos"]}
    model.generation_config = tf.GenerationConfig(
        **common, decoder_start_token_id=start.get(spec.arch), **gen)
    return model.eval()


def _generation(spec: RepoSpec, ids: Mapping[str, int]) -> dict[str, Any]:
    """The repo's generation settings (``"bos"`` placeholders resolved to the bos id)."""
    return {k: ids["bos"] if v == "bos" else v for k, v in spec.generation.items()}


def _bert_like(tf: Any, arch: str, cfg: dict[str, Any], common: dict[str, int],
               ids: Mapping[str, int], plain: bool) -> Any:
    cls = tf.BertConfig if arch == "bert" else tf.RobertaConfig
    if plain:
        head = tf.BertForMaskedLM if arch == "bert" else tf.RobertaForMaskedLM
        return head(cls(**cfg, **common))
    enc = cls(**cfg, **common)
    dec = cls(**cfg, **common, is_decoder=True, add_cross_attention=True)
    config = tf.EncoderDecoderConfig.from_encoder_decoder_configs(enc, dec)
    config.decoder_start_token_id, config.pad_token_id = ids["bos"], ids["pad"]
    config.eos_token_id, config.vocab_size = ids["eos"], cfg["vocab_size"]
    return tf.EncoderDecoderModel(config=config)


def save_spec_checkpoint(spec: RepoSpec, out_dir: str | Path, *, texts: Iterable[str],
                         vocab_size: int = 600, seed: int = 0, tiny: bool = True,
                         min_new_tokens: int | None = None) -> Path:
    """A tiny checkpoint with the repo's files: ``config.json``, ``generation_config.json``,
    ``model.safetensors``, the family's tokenizer files with the repo's ``tokenizer_config``
    options, ``special_tokens_map.json`` and (SUM) ``preprocessor_config.json``.

    ``tiny=False`` keeps the config's real sizes and output vocabulary (``vocab_size`` is then
    only the tokenizer's); ``min_new_tokens`` goes into ``generation_config.json`` (random
    weights stop anywhere: a timing run fixes their least output length)."""
    import torch
    from transformers import AutoTokenizer

    from ._hf import quiet
    from .tokenizers import train_family_tokenizer

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    train_family_tokenizer(spec.family, texts, out, vocab_size=vocab_size,
                           prefix_bos=spec.arch in ("blip", "git"))
    path = out / "tokenizer_config.json"
    data = json.loads(path.read_text())
    path.write_text(json.dumps({**data, **spec.tokenizer_config}, indent=2) + "\n")
    tokenizer = AutoTokenizer.from_pretrained(str(out), local_files_only=True)
    quiet()
    torch.manual_seed(seed)
    model = model_from_spec(spec, vocab_size=len(tokenizer) if tiny else None,
                            ids=special_ids_of(tokenizer), tiny=tiny,
                            plain_encoder=spec.arch in ("bert", "roberta"))
    if min_new_tokens is not None:
        model.generation_config.min_new_tokens = min_new_tokens
    model.save_pretrained(out, safe_serialization=True)
    if spec.processor is not None:
        (out / "preprocessor_config.json").write_text(json.dumps(spec.processor, indent=2) + "\n")
    return out
