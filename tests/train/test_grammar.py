"""Grammar-constrained decoding: the state machine, the masks, and constrained generation."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.models.train.data import ApmExample
from vheval.models.train.grammar import (
    ProgramGrammar,
    arities_from_programs,
    format_program_tokens,
)

from .train_helpers import word_tokenizer

pytestmark = pytest.mark.models


def _grammar(tokenizer: Any, examples: list[ApmExample], min_steps: int = 1) -> ProgramGrammar:
    return ProgramGrammar.from_vocab(
        tokenizer.get_vocab(), vocab_size=len(tokenizer), eos_id=tokenizer.eos_token_id,
        special_ids=tokenizer.all_special_ids,
        arities=arities_from_programs(e.target for e in examples), min_steps=min_steps)


def test_arities_are_learned_from_programs() -> None:
    programs = ["[WALK] <kitchen> (1)\n[PUTIN] <cup> (1) <sink> (2)", "[STANDUP]\n[Walk] <bed> (1.5)"]
    assert arities_from_programs(programs) == {"PUTIN": (2,), "STANDUP": (0,), "WALK": (1,)}


def test_format_puts_each_step_on_a_line() -> None:
    text = " [WALK] <kitchen> (1)  [PUTIN] <cup> (1) <sink> (1) "
    assert format_program_tokens(text) == "[WALK] <kitchen> (1)\n[PUTIN] <cup> (1) <sink> (1)"


def test_specials_are_not_objects(tokenizer: Any, examples: list[ApmExample]) -> None:
    g = _grammar(tokenizer, examples)
    assert "mask" not in g.objects and "s" not in g.objects and "pad" not in g.objects and "/s" not in g.objects
    assert {"cup", "sink", "kitchen", "lamp"} <= set(g.objects)


def test_state_machine_follows_step_structure(tokenizer: Any, examples: list[ApmExample]) -> None:
    g = _grammar(tokenizer, examples)

    def after(text: str) -> set[str]:
        return set(g.expect(tokenizer(text, add_special_tokens=False)["input_ids"]))

    assert after("") == {"verb"}  # min_steps=1: no empty program
    assert after("[WALK]") == {"object"}
    assert after("[WALK] <cup>") == {"open"}  # the tiny tokenizer splits ids: ( 1 )
    assert after("[WALK] <cup> (") == {"digit"}
    assert after("[WALK] <cup> (1") == {"digit", "dot", "close"}
    assert after("[WALK] <cup> (1.") == {"digit"}
    assert after("[WALK] <cup> (1)") == {"verb", "sep", "end"}
    assert after("[WALK] <cup> (1)\n") == {"verb", "end"}  # one separator between steps
    assert after("[WALK] <cup> (1)\n[PUTIN] <cup> (1)") == {"object"}  # PUTIN takes two
    assert after("[WALK] <cup> (1)\n[PUTIN] <cup> (1) <sink> (12)") == {"verb", "sep", "end"}
    assert g.expect([*tokenizer("[WALK] <cup> (1)")["input_ids"]]) == {"end"}  # ends with </s>


def test_whole_word_ids_and_single_step_limit(examples: list[ApmExample]) -> None:
    tok = word_tokenizer([e.source for e in examples] + [e.target for e in examples])
    g = ProgramGrammar.from_vocab(
        tok.get_vocab(), vocab_size=len(tok), eos_id=tok.eos_token_id,
        special_ids=tok.all_special_ids, arities=arities_from_programs(e.target for e in examples),
        max_steps=1)
    v = tok.get_vocab()
    assert g.expect([v["[WALK]"], v["<cup>"]]) == {"id"}
    assert g.expect([v["[WALK]"], v["<cup>"], v["(1)"]]) == {"end"}


@pytest.mark.parametrize("kind", ["tiny", "whole-ids"])
def test_every_gold_token_is_allowed(kind: str, tokenizer: Any,
                                     examples: list[ApmExample]) -> None:
    if kind == "whole-ids":
        tokenizer = word_tokenizer([e.source for e in examples] + [e.target for e in examples])
    g = _grammar(tokenizer, examples)
    for ex in examples:
        ids = tokenizer(ex.target, add_special_tokens=False)["input_ids"] + [tokenizer.eos_token_id]
        objects = g.object_mask(ex.objects)
        for t, tok in enumerate(ids):
            assert bool(g.allowed_mask(ids[:t], objects)[tok]), (ex.target, t)


def test_object_mask_keeps_only_scene_objects(tokenizer: Any, examples: list[ApmExample]) -> None:
    g = _grammar(tokenizer, examples)
    v = tokenizer.get_vocab()
    walk = tokenizer("[WALK]", add_special_tokens=False)["input_ids"]
    mask = g.allowed_mask(walk, g.object_mask(("kitchen", "cup")))
    allowed = {tok.lstrip("\u2581") for tok, i in v.items() if mask[i]}
    assert allowed == {"<kitchen>", "<cup>"}
    assert g.object_mask(("no_such_thing",)) is None  # never an empty choice


def test_sequence_masks_match_step_masks(tokenizer: Any, examples: list[ApmExample]) -> None:
    import torch

    g = _grammar(tokenizer, examples)
    ids = [2] + tokenizer(examples[0].target, add_special_tokens=False)["input_ids"] + [2]
    seq = torch.tensor([ids])
    obj = g.object_mask(examples[0].objects)
    masks = g.sequence_masks(seq, [obj])
    assert masks.shape == (1, len(ids) - 1, len(tokenizer))
    for t in range(len(ids) - 1):
        assert torch.equal(masks[0, t], g.allowed_mask(ids[1 : t + 1], obj))


def test_constrained_generation_is_well_formed(tokenizer: Any, examples: list[ApmExample],
                                               model_factory: Any) -> None:
    """An untrained model, sampled under the grammar, still writes parseable programs that
    name only scene objects."""
    import torch

    from vheval.models.train.seq2seq import (
        decode_programs,
        encode_sources,
        generate_sequences,
        special_ids,
    )
    from vheval.program.parser import parse_program

    model = model_factory().eval()
    g = _grammar(tokenizer, examples)
    ids = special_ids(model, tokenizer)
    src, mask = encode_sources(tokenizer, [e.source for e in examples])
    objects = [g.object_mask(e.objects) for e in examples]
    torch.manual_seed(0)
    seqs = generate_sequences(model, src, mask, ids, strategy="sample", k=3, max_new_tokens=20,
                              grammar=g, objects=objects)
    texts = decode_programs(tokenizer, seqs)
    assert len(texts) == 3 * len(examples)
    for r, text in enumerate(texts):
        program = parse_program(text)
        assert program.steps, text
        scene = set(examples[r // 3].objects)
        for step in program.steps:
            assert all(a.name in scene for a in step.args), text
        assert not [p for p in program.problems if p.fatal][:-1], text  # only a truncated tail


def test_reached_rule_learned_from_programs() -> None:
    from vheval.models.train.grammar import navigation_verbs_from_programs

    programs = [("[WALK] <kitchen> (1)\n[WALK] <cup> (1)\n[GRAB] <cup> (1)\n"
                "[FIND] <sink> (1)\n[PUTBACK] <cup> (1) <sink> (1)")]
    assert navigation_verbs_from_programs(programs) == {"WALK", "FIND"}


def test_reached_rule_limits_objects_of_non_navigation_verbs(
        tokenizer: Any, examples: list[ApmExample]) -> None:
    g = ProgramGrammar.from_vocab(
        tokenizer.get_vocab(), vocab_size=len(tokenizer), eos_id=tokenizer.eos_token_id,
        special_ids=tokenizer.all_special_ids,
        arities=arities_from_programs(e.target for e in examples), navigation=["WALK"])
    v = tokenizer.get_vocab()

    def allowed_objects(text: str) -> set[str]:
        mask = g.allowed_mask(tokenizer(text, add_special_tokens=False)["input_ids"])
        return {t.lstrip("\u2581") for t, i in v.items() if mask[i] and t.lstrip("\u2581")[:1] == "<"
                and i not in tokenizer.all_special_ids}

    assert "<sink>" in allowed_objects("[WALK]")  # navigation: any object
    assert allowed_objects("[WALK] <kitchen> (1)\n[WALK] <cup> (1)\n[GRAB]") == {"<kitchen>", "<cup>"}
    first = g.allowed_mask([])
    assert bool(first[v["\u2581[WALK]"]]) and not bool(first[v["\u2581[GRAB]"]])  # nothing reached


def test_every_demo_gold_program_satisfies_the_full_grammar() -> None:
    """Scene objects + reached rule never exclude a gold program of the demo benchmark."""
    from vheval.data import load_benchmark, load_graph
    from vheval.models.tiny import train_tokenizer
    from vheval.models.train.data import normalise_program, scene_classes
    from vheval.models.train.grammar import navigation_verbs_from_programs

    bench = load_benchmark("demo")
    targets = [normalise_program(e.program_text) for e in bench.episodes]
    tok = train_tokenizer(targets)
    g = ProgramGrammar.from_vocab(
        tok.get_vocab(), vocab_size=len(tok), eos_id=tok.eos_token_id,
        special_ids=tok.all_special_ids, arities=arities_from_programs(targets),
        navigation=navigation_verbs_from_programs(targets))
    for ep, target in zip(bench.episodes, targets, strict=True):
        ids = tok(target, add_special_tokens=False)["input_ids"] + [tok.eos_token_id]
        objects = g.object_mask(scene_classes(load_graph(ep.graph)))
        for t, token in enumerate(ids):
            assert bool(g.allowed_mask(ids[:t], objects)[token]), (ep.id, t)
