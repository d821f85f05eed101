"""Shared builders for the training tests (importable: pytest puts this folder on sys.path)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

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
    """A whitespace word-level tokenizer keeping ``(1)`` whole (the other id spelling the
    grammar supports; the tiny tokenizer splits ids into digits)."""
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
