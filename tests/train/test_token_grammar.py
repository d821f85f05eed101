"""The token-trie grammar with every tokenizer family: hub files, pieces, soundness, gold reach."""

from __future__ import annotations

import json
import random
from functools import cache
from pathlib import Path
from typing import Any

import pytest

from vheval.errors import ConfigError
from vheval.models.tokenizers import FAMILIES, family_of, program_text, train_family_tokenizer
from vheval.models.train.grammar import (
    GrammarLogitsProcessor,
    arities_from_programs,
    navigation_verbs_from_programs,
)
from vheval.models.train.token_grammar import SceneObjects, StepTrieGrammar, ids_from_programs

pytestmark = pytest.mark.models

HUB_FILES = {
    "word": {"tokenizer.json", "tokenizer_config.json"},
    "bpe": {"vocab.json", "merges.txt", "tokenizer.json", "tokenizer_config.json",
            "special_tokens_map.json"},
    "wordpiece": {"vocab.txt", "tokenizer.json", "tokenizer_config.json",
                  "special_tokens_map.json"},
    "unigram": {"spiece.model", "tokenizer.json", "tokenizer_config.json",
                "special_tokens_map.json"},
}


@cache
def _demo() -> tuple[list[str], list[str], list[tuple[str, ...]]]:
    """(tokenizer texts, gold programs, scene classes per program) of the demo."""
    from vheval.data import load_benchmark
    from vheval.models.train.data import apm_examples

    ex = apm_examples(load_benchmark("demo").episodes)
    objects = sorted({o for e in ex for o in e.objects})
    texts = [e.source for e in ex] + [e.target for e in ex] + [" ".join(f"<{o}>" for o in objects)]
    return texts, [e.target for e in ex], [e.objects for e in ex]


@cache
def _tokenizer(family: str, folder: str) -> Any:
    return train_family_tokenizer(family, _demo()[0], Path(folder), vocab_size=1000)


def _grammar(tokenizer: Any, targets: list[str]) -> StepTrieGrammar:
    objects = sorted({o for objs in _demo()[2] for o in objs})
    return StepTrieGrammar.build(
        tokenizer, vocab_size=len(tokenizer), eos_id=tokenizer.eos_token_id,
        special_ids=tokenizer.all_special_ids, arities=arities_from_programs(targets),
        ids=ids_from_programs(targets), objects=objects,
        navigation=navigation_verbs_from_programs(targets))


@pytest.fixture(scope="module")
def tok_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("tokenizers")


@pytest.mark.parametrize("family", FAMILIES)
def test_families_save_the_hub_files_and_split_objects(family: str, tok_dir: Path) -> None:
    from transformers import AutoTokenizer

    folder = tok_dir / family
    tok = _tokenizer(family, str(folder))
    assert HUB_FILES[family] <= {p.name for p in folder.iterdir()}
    again = AutoTokenizer.from_pretrained(str(folder), local_files_only=True)
    assert family_of(again) == family
    text = "[PUTIN] <kitchen_cabinet> (1)"
    assert again(text)["input_ids"] == tok(text)["input_ids"]
    pieces = again.convert_ids_to_tokens(again(" <kitchen_cabinet>",
                                               add_special_tokens=False)["input_ids"])
    if family == "word":
        assert len(pieces) == 1
    else:
        assert len(pieces) >= 3, pieces  # the object is several pieces
    # decoding restores the canonical program layout
    gold = _demo()[1][0]
    decoded = again.decode(again(gold)["input_ids"], skip_special_tokens=True)
    assert program_text(again, decoded) == gold
    if family in ("word", "bpe"):
        assert decoded == gold  # exact decoders: nothing to restore
    if family != "word":
        special = json.loads((folder / "special_tokens_map.json").read_text())
        assert again.convert_tokens_to_ids(special["eos_token"]) == 2


@pytest.mark.parametrize("family", FAMILIES)
def test_every_gold_program_is_reachable_token_for_token(family: str, tok_dir: Path) -> None:
    tok = _tokenizer(family, str(tok_dir / family))
    targets = _demo()[1]
    grammar = _grammar(tok, targets)
    assert grammar.check_targets(targets) == []
    # a program naming an object that is not in the scene is not
    scene = SceneObjects(frozenset(("bathroom", "sink")))
    toks = tok("[WALK] <kitchen> (1)", add_special_tokens=False)["input_ids"]
    allowed_after = [grammar.allowed_tokens(toks[:t], scene)[0] for t in range(len(toks))]
    assert any(toks[t] not in allowed_after[t] for t in range(len(toks)))


@pytest.mark.parametrize("family", FAMILIES)
def test_random_constrained_walks_decode_to_valid_programs(family: str, tok_dir: Path) -> None:
    from vheval.program.parser import parse_program

    tok = _tokenizer(family, str(tok_dir / family))
    targets, scenes = _demo()[1], _demo()[2]
    grammar = _grammar(tok, targets)
    nav = grammar.navigation or frozenset()
    rng = random.Random(0)
    for walk in range(12):
        scene = scenes[walk % len(scenes)]
        constraint = grammar.object_mask(scene)
        seq: list[int] = []
        for _ in range(400):
            allowed, end = grammar.allowed_tokens(seq, constraint)
            choices = sorted(allowed) + ([tok.eos_token_id] if end else [])
            assert choices, seq
            nxt = rng.choice(choices)
            if nxt == tok.eos_token_id and len(seq) > 0:
                break
            seq.append(nxt)
        else:
            pytest.fail("walk did not end")
        text = program_text(tok, tok.decode(seq, skip_special_tokens=True))
        program = parse_program(text)
        assert not program.problems, (text, program.problems)
        assert program.steps
        reached: set[str] = set()
        for step in program.steps:
            names = {a.name for a in step.args}
            assert names <= set(scene), (text, scene)
            if step.action not in nav and step.args:
                assert names <= reached, text  # the reached-objects rule
            reached |= names


def test_processor_masks_generate_and_sequence_masks_agree(tok_dir: Path) -> None:
    import torch

    tok = _tokenizer("bpe", str(tok_dir / "bpe"))
    grammar = _grammar(tok, _demo()[1])
    scene = grammar.object_mask(_demo()[2][0])
    gold = tok(_demo()[1][0], add_special_tokens=False)["input_ids"]
    seq = torch.tensor([[2, *gold, tok.eos_token_id]])
    masks = grammar.sequence_masks(seq, [scene])
    assert bool(masks[0, torch.arange(seq.shape[1] - 1), seq[0, 1:]].all())
    scores = torch.zeros(1, len(tok))
    out = GrammarLogitsProcessor(grammar, [scene])(seq[:, :3], scores)
    assert torch.equal(~torch.isinf(out[0]), grammar.allowed_mask(seq[0, 1:3].tolist(), scene))


def test_a_tokenizer_that_merges_across_steps_is_refused() -> None:
    from tokenizers import Tokenizer, models, trainers
    from transformers import PreTrainedTokenizerFast

    raw = Tokenizer(models.BPE(unk_token="<unk>"))  # no pre-tokenizer: merges cross spaces
    raw.train_from_iterator(_demo()[1] * 3, trainers.BpeTrainer(
        vocab_size=3000, special_tokens=["<pad>", "<s>", "</s>", "<unk>"], show_progress=False))
    tok = PreTrainedTokenizerFast(tokenizer_object=raw, pad_token="<pad>", bos_token="<s>",
                                  eos_token="</s>", unk_token="<unk>")
    with pytest.raises(ConfigError, match="merges"):
        _grammar(tok, _demo()[1])
