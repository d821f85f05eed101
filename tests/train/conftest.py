"""Tiny seq2seq models and a word-level tokenizer for the training tests (built in memory)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest

from vheval.models.train.data import ApmExample

SCENE_A = ("kitchen", "cup", "sink", "fridge")
SCENE_B = ("bedroom", "book", "bed", "lamp")

#: two scenes, two tasks each: the right program depends on the input
PAIRS: list[tuple[str, str, tuple[str, ...]]] = [
    ("task: wash cup | scene: kitchen cup sink", ("[WALK] <kitchen> (1)\n[GRAB] <cup> (1)\n"
     "[PUTIN] <cup> (1) <sink> (1)"), SCENE_A),
    ("task: open fridge | scene: kitchen fridge", "[WALK] <kitchen> (1)\n[OPEN] <fridge> (1)",
     SCENE_A),
    ("task: read book | scene: bedroom book bed", ("[WALK] <bedroom> (1)\n[GRAB] <book> (1)\n"
     "[READ] <book> (1)"), SCENE_B),
    ("task: turn on lamp | scene: bedroom lamp", "[WALK] <bedroom> (1)\n[SWITCHON] <lamp> (1)",
     SCENE_B),
]


def make_examples() -> list[ApmExample]:
    return [ApmExample(f"ep{i}", "env1", s, t, objs) for i, (s, t, objs) in enumerate(PAIRS)]


def word_tokenizer(texts: Sequence[str]) -> Any:
    """A word-level tokenizer keeping ``[WALK]``, ``<cup>`` and ``(1)`` whole."""
    from tokenizers import Tokenizer, models, pre_tokenizers, processors, trainers
    from transformers import PreTrainedTokenizerFast

    specials = ["<pad>", "<s>", "</s>", "<unk>"]
    tok = Tokenizer(models.WordLevel(unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.WhitespaceSplit()
    tok.train_from_iterator(list(texts), trainers.WordLevelTrainer(special_tokens=specials))
    tok.post_processor = processors.TemplateProcessing(
        single="<s> $A </s>", special_tokens=[("<s>", 1), ("</s>", 2)])
    return PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", bos_token="<s>",
                                   eos_token="</s>", unk_token="<unk>")


def tiny_bart(tokenizer: Any, *, seed: int = 0, dropout: float = 0.0) -> Any:
    import torch
    from transformers import BartConfig, BartForConditionalGeneration

    torch.manual_seed(seed)
    cfg = BartConfig(vocab_size=len(tokenizer), d_model=64, encoder_layers=2, decoder_layers=2,
                     encoder_attention_heads=2, decoder_attention_heads=2, encoder_ffn_dim=128,
                     decoder_ffn_dim=128, max_position_embeddings=128, pad_token_id=0,
                     bos_token_id=1, eos_token_id=2, decoder_start_token_id=2,
                     forced_bos_token_id=None, dropout=dropout, attention_dropout=0.0)
    return BartForConditionalGeneration(cfg)


@pytest.fixture()
def examples() -> list[ApmExample]:
    return make_examples()


@pytest.fixture()
def tokenizer(examples: list[ApmExample]) -> Any:
    return word_tokenizer([e.source for e in examples] + [e.target for e in examples])


@pytest.fixture()
def model_factory(tokenizer: Any) -> Callable[..., Any]:
    def make(**kw: Any) -> Any:
        return tiny_bart(tokenizer, **kw)

    return make
