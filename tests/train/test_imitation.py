"""Imitation: cross-entropy decreases and the model learns input-dependent programs."""

from __future__ import annotations

from typing import Any

import pytest

from vheval.models.train.data import ApmExample
from vheval.models.train.grammar import ProgramGrammar, arities_from_programs
from vheval.models.train.imitation import (
    ImitationConfig,
    imitation_step_fn,
    predict_programs,
    validation_loss,
)
from vheval.models.train.loop import LoopConfig, run_loop
from vheval.models.train.seq2seq import encode_targets, special_ids, token_cross_entropy

pytestmark = pytest.mark.models


def test_targets_start_from_decoder_start_without_bos(tokenizer: Any, model_factory: Any) -> None:
    ids = special_ids(model_factory(), tokenizer)
    dec, lab = encode_targets(tokenizer, ["[WALK] <kitchen> (1)", ("[WALK] <bedroom> (1)\n"
                                          "[SWITCHON] <lamp> (1)")], ids)
    first = tokenizer("[WALK] <kitchen> (1)", add_special_tokens=False)["input_ids"]
    n = len(first)  # ( 1 ) are three tokens for the tiny tokenizer
    assert dec[0, : n + 1].tolist() == [ids.start, *first]
    assert lab[0, : n + 1].tolist() == [*first, ids.eos]
    assert set(dec[0, n + 1 :].tolist()) == {ids.pad}
    assert set(lab[0, n + 1 :].tolist()) == {-100}
    assert tokenizer.bos_token_id not in lab[1].tolist() + dec[1].tolist()  # no <s>


def test_label_smoothing_matches_definition() -> None:
    import torch

    logits = torch.tensor([[[2.0, 0.0, -1.0]]])
    labels = torch.tensor([[0]])
    logp = torch.log_softmax(logits[0, 0], -1)
    eps = 0.3
    expected = -(1 - eps) * logp[0] - eps * logp.mean()
    got = token_cross_entropy(logits, labels, label_smoothing=eps)
    assert float(got) == pytest.approx(float(expected), rel=1e-6)


def test_loss_decreases_and_outputs_depend_on_input(
    tokenizer: Any, examples: list[ApmExample], model_factory: Any
) -> None:
    model = model_factory()
    cfg = ImitationConfig(batch_size=4, label_smoothing=0.0)
    before = validation_loss(model, tokenizer, examples, cfg)
    result = run_loop(model, imitation_step_fn(model, tokenizer, examples, cfg, seed=0),
                      LoopConfig(steps=120, lr=3e-3, log_every=20), progress=False)
    after = validation_loss(model, tokenizer, examples, cfg)
    assert after < 0.25 * before
    assert result.curve[-1]["loss"] < result.curve[0]["loss"]
    grammar = ProgramGrammar.from_vocab(
        tokenizer.get_vocab(), vocab_size=len(tokenizer), eos_id=tokenizer.eos_token_id,
        special_ids=tokenizer.all_special_ids, arities=arities_from_programs(e.target for e in examples))
    predicted = predict_programs(model, tokenizer, examples, grammar=grammar)
    assert predicted == [e.target for e in examples]
