"""The public checkpoints the registry names, as their hub repos describe them (no weights).

For each repo: the architecture and its real size (``config``), the generation settings of its
``config.json`` / ``generation_config.json``, the image processor's ``preprocessor_config.json``
and the ``tokenizer_config.json`` options, plus the tokenizer family and file names it ships.
Written from the public repos (BLIP: 384 px, OpenAI-CLIP normalisation, bicubic; BART-large:
``forced_bos_token_id`` 0; BART: 4 beams, ``no_repeat_ngram_size`` 3, early stopping). Used by
``vheval bench models`` (real-size architectures with random weights) and by the tests' hub
cache fixture (the same files around tiny weights). Nothing here imports torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["HUB_REPOS", "RepoSpec", "repos_for", "tokenizer_files"]

_CLIP_MEAN = [0.48145466, 0.4578275, 0.40821073]
_CLIP_STD = [0.26862954, 0.26130258, 0.27577711]


@dataclass(frozen=True, slots=True)
class RepoSpec:
    """One public checkpoint repo."""

    repo: str
    """``org/name`` on the hub."""
    arch: str
    """vheval registry name (``blip``, ``bart``...)."""
    size: str
    """``base`` or ``large``."""
    family: str
    """Tokenizer family (:data:`vheval.models.tokenizers.FAMILIES`)."""
    config: Mapping[str, Any]
    """``config.json`` architecture keys (real sizes; ``model_type`` included)."""
    generation: Mapping[str, Any] = field(default_factory=dict)
    """Generation settings in the repo's files."""
    processor: Mapping[str, Any] | None = None
    """``preprocessor_config.json`` (SUM checkpoints)."""
    tokenizer_config: Mapping[str, Any] = field(default_factory=dict)
    """``tokenizer_config.json`` options (besides the special tokens)."""


def _blip(vision: dict[str, Any]) -> dict[str, Any]:
    return {"model_type": "blip", "architectures": ["BlipForConditionalGeneration"],
            "text_config": {"vocab_size": 30524, "hidden_size": 768, "num_hidden_layers": 12,
                            "num_attention_heads": 12, "intermediate_size": 3072,
                            "max_position_embeddings": 512,
                            "encoder_hidden_size": vision["hidden_size"]},
            "vision_config": {"image_size": 384, "patch_size": 16, **vision},
            "projection_dim": 512, "image_text_hidden_size": 256}


_BLIP_PROCESSOR = {"image_processor_type": "BlipImageProcessor", "processor_class": "BlipProcessor",
                   "do_resize": True, "size": {"height": 384, "width": 384}, "resample": 3,
                   "do_rescale": True, "rescale_factor": 0.00392156862745098,
                   "do_normalize": True, "image_mean": _CLIP_MEAN, "image_std": _CLIP_STD,
                   "do_convert_rgb": True}
_BERT_TOKENIZER = {"tokenizer_class": "BertTokenizer", "do_lower_case": True,
                   "model_max_length": 512, "strip_accents": None, "tokenize_chinese_chars": True}
_BART_GEN = {"num_beams": 4, "no_repeat_ngram_size": 3, "early_stopping": True}


def _bart(d: int, layers: int, heads: int, ffn: int) -> dict[str, Any]:
    return {"model_type": "bart", "architectures": ["BartForConditionalGeneration"],
            "vocab_size": 50265, "d_model": d, "encoder_layers": layers,
            "decoder_layers": layers, "encoder_attention_heads": heads,
            "decoder_attention_heads": heads, "encoder_ffn_dim": ffn, "decoder_ffn_dim": ffn,
            "max_position_embeddings": 1024, "scale_embedding": False}


def _t5(d: int, ff: int, layers: int, heads: int) -> dict[str, Any]:
    return {"model_type": "t5", "architectures": ["T5ForConditionalGeneration"],
            "vocab_size": 32128, "d_model": d, "d_ff": ff, "d_kv": 64, "num_layers": layers,
            "num_decoder_layers": layers, "num_heads": heads,
            "relative_attention_num_buckets": 32, "feed_forward_proj": "relu",
            "n_positions": 512}


def _bert(kind: str, vocab: int, d: int, layers: int, heads: int, ffn: int,
          positions: int) -> dict[str, Any]:
    return {"model_type": kind, "vocab_size": vocab, "hidden_size": d,
            "num_hidden_layers": layers, "num_attention_heads": heads,
            "intermediate_size": ffn, "max_position_embeddings": positions,
            "type_vocab_size": 2 if kind == "bert" else 1}


def _git(vision: dict[str, Any], d: int, layers: int, heads: int) -> dict[str, Any]:
    return {"model_type": "git", "architectures": ["GitForCausalLM"], "vocab_size": 30522,
            "hidden_size": d, "num_hidden_layers": layers, "num_attention_heads": heads,
            "intermediate_size": 4 * d, "max_position_embeddings": 1024,
            "vision_config": {"image_size": 224, **vision}}


def _clip_processor(px: int) -> dict[str, Any]:
    return {"image_processor_type": "CLIPImageProcessor", "processor_class": "GitProcessor",
            "do_resize": True, "size": {"shortest_edge": px}, "resample": 3,
            "do_center_crop": True, "crop_size": {"height": px, "width": px},
            "do_rescale": True, "rescale_factor": 0.00392156862745098, "do_normalize": True,
            "image_mean": _CLIP_MEAN, "image_std": _CLIP_STD, "do_convert_rgb": True}


HUB_REPOS: tuple[RepoSpec, ...] = (
    RepoSpec("Salesforce/blip-image-captioning-base", "blip", "base", "wordpiece",
             _blip({"hidden_size": 768, "num_hidden_layers": 12, "num_attention_heads": 12,
                    "intermediate_size": 3072}),
             processor=_BLIP_PROCESSOR,
             tokenizer_config={**_BERT_TOKENIZER, "processor_class": "BlipProcessor"}),
    RepoSpec("Salesforce/blip-image-captioning-large", "blip", "large", "wordpiece",
             _blip({"hidden_size": 1024, "num_hidden_layers": 24, "num_attention_heads": 16,
                    "intermediate_size": 4096}),
             processor=_BLIP_PROCESSOR,
             tokenizer_config={**_BERT_TOKENIZER, "processor_class": "BlipProcessor"}),
    RepoSpec("microsoft/git-base-coco", "git", "base", "wordpiece",
             _git({"hidden_size": 768, "num_hidden_layers": 12, "num_attention_heads": 12,
                   "intermediate_size": 3072, "patch_size": 16}, 768, 6, 12),
             processor=_clip_processor(224),
             tokenizer_config={**_BERT_TOKENIZER, "processor_class": "GitProcessor"}),
    RepoSpec("microsoft/git-large-coco", "git", "large", "wordpiece",
             _git({"hidden_size": 1024, "num_hidden_layers": 24, "num_attention_heads": 16,
                   "intermediate_size": 4096, "patch_size": 14}, 1024, 6, 16),
             processor=_clip_processor(224),
             tokenizer_config={**_BERT_TOKENIZER, "processor_class": "GitProcessor"}),
    RepoSpec("facebook/bart-base", "bart", "base", "bpe", _bart(768, 6, 12, 3072),
             generation=_BART_GEN,
             tokenizer_config={"tokenizer_class": "BartTokenizer", "model_max_length": 1024,
                               "add_prefix_space": False, "errors": "replace"}),
    RepoSpec("facebook/bart-large", "bart", "large", "bpe", _bart(1024, 12, 16, 4096),
             generation={**_BART_GEN, "forced_bos_token_id": "bos"},
             tokenizer_config={"tokenizer_class": "BartTokenizer", "model_max_length": 1024,
                               "add_prefix_space": False, "errors": "replace"}),
    RepoSpec("google-t5/t5-small", "t5", "small", "unigram", _t5(512, 2048, 6, 8),
             tokenizer_config={"tokenizer_class": "T5Tokenizer", "model_max_length": 512}),
    RepoSpec("google-t5/t5-base", "t5", "base", "unigram", _t5(768, 3072, 12, 12),
             tokenizer_config={"tokenizer_class": "T5Tokenizer", "model_max_length": 512}),
    RepoSpec("google-t5/t5-large", "t5", "large", "unigram", _t5(1024, 4096, 24, 16),
             tokenizer_config={"tokenizer_class": "T5Tokenizer", "model_max_length": 512}),
    RepoSpec("google-bert/bert-base-uncased", "bert", "base", "wordpiece",
             _bert("bert", 30522, 768, 12, 12, 3072, 512), tokenizer_config=_BERT_TOKENIZER),
    RepoSpec("google-bert/bert-large-uncased", "bert", "large", "wordpiece",
             _bert("bert", 30522, 1024, 24, 16, 4096, 512), tokenizer_config=_BERT_TOKENIZER),
    RepoSpec("FacebookAI/roberta-base", "roberta", "base", "bpe",
             _bert("roberta", 50265, 768, 12, 12, 3072, 514),
             tokenizer_config={"tokenizer_class": "RobertaTokenizer", "model_max_length": 512,
                               "add_prefix_space": False, "errors": "replace"}),
)


def repos_for(size: str) -> list[RepoSpec]:
    """The repos of one size (``small`` counts as base: t5-small is the registry default)."""
    return [r for r in HUB_REPOS if r.size == size or (size == "base" and r.size == "small")]


def tokenizer_files(family: str) -> tuple[str, ...]:
    """The tokenizer files a hub repo of ``family`` ships."""
    own = {"bpe": ("vocab.json", "merges.txt"), "wordpiece": ("vocab.txt",),
           "unigram": ("spiece.model",), "word": ()}[family]
    return (*own, "tokenizer.json", "tokenizer_config.json", "special_tokens_map.json")
