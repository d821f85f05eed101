"""train_apm end to end on the embedded demo benchmark: splits, card, reload, REINFORCE from IL."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.apm import ApmTrainSettings, load_apm, train_apm, untie_output_embeddings
from vheval.models.train.card import CARD_FILE, read_card
from vheval.models.train.imitation import ImitationConfig
from vheval.models.train.loop import LoopConfig
from vheval.models.train.reinforce import ReinforceConfig

pytestmark = pytest.mark.models


@pytest.mark.parametrize("arch", ["bart", "t5", "bert"])
def test_untied_weights_survive_save_and_load(arch: str, tmp_path: Path,
                                              tiny_factory: Any) -> None:
    import torch

    model, tokenizer = load_apm(arch, tiny_factory(arch))
    assert untie_output_embeddings(model)
    out, inp = model.get_output_embeddings(), model.get_input_embeddings()
    assert out.weight.data_ptr() != inp.weight.data_ptr()
    with torch.no_grad():
        out.weight.add_(1.0)  # now different from the input embeddings
    model.save_pretrained(tmp_path, safe_serialization=True)
    tokenizer.save_pretrained(tmp_path)
    again, _ = load_apm(arch, tmp_path)
    expected, got = model.state_dict(), again.state_dict()
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        assert torch.equal(value, got[key]), key  # nothing re-initialised on load


@pytest.fixture(scope="module")
def il_run(tmp_path_factory: pytest.TempPathFactory) -> Any:
    out = tmp_path_factory.mktemp("apm-il")
    settings = ApmTrainSettings(out=out, loop=LoopConfig(steps=40, lr=3e-3, log_every=10),
                                imitation=ImitationConfig(batch_size=16))
    return train_apm(settings, progress=False)


def test_imitation_on_demo_writes_a_loadable_checkpoint_and_card(il_run: Any) -> None:
    from vheval.data import load_benchmark
    from vheval.models import build_predictor
    from vheval.models.types import ActionRequest

    out: Path = il_run.out
    card = read_card(out)
    assert card is not None and card == json.loads((out / CARD_FILE).read_text())
    assert card["kind"] == "apm" and card["objective"] == "il" and card["arch"] == "bart"
    assert card["data"]["hash"].startswith("sha256:")
    assert [p["step"] for p in card["curve"]] == [10.0, 20.0, 30.0, 40.0]
    assert card["final_validation"]["n"] == card["data"]["n_val"] > 0
    bench = load_benchmark("demo")
    novel = {e.id for e in bench.episodes if e.split == "novel"}
    train, val = set(card["data"]["train_episodes"]), set(card["data"]["val_episodes"])
    assert novel and not (train & novel) and not (val & novel) and not (train & val)
    assert (out / "model.safetensors").is_file() and not list(out.glob("*.bin"))

    apm = build_predictor(f"bart={out}")  # what `vheval run --apm bart=DIR` builds
    ep = bench.episodes[0]
    text = apm.predict([ActionRequest(ep.id, ep.env_id, ep.task_title, ep.description,
                                      "I am in the kitchen.")])[0]
    assert isinstance(text, str) and text.strip()


def test_reinforce_starts_from_the_imitation_checkpoint(il_run: Any, tmp_path: Path) -> None:
    settings = ApmTrainSettings(
        out=tmp_path, init=str(il_run.out), objective="reinforce", reward="exec",
        loop=LoopConfig(steps=3, lr=1e-4, log_every=1),
        reinforce=ReinforceConfig(batch_size=4, samples=2, baseline="mean"))
    report = train_apm(settings, progress=False)
    card = report.card
    assert card["objective"] == "reinforce" and card["init"]["objective"] == "il"
    assert card["init"]["data_hash"] == il_run.card["data"]["hash"]
    for point in card["curve"]:
        assert 0.0 <= point["reward_mean"] <= 1.0 and point["reward_std"] >= 0.0
        assert 0.0 <= point["baseline"] <= 1.0


def test_reinforce_needs_program_mode(tmp_path: Path) -> None:
    from vheval.errors import ConfigError

    with pytest.raises(ConfigError, match="whole programs"):
        ApmTrainSettings(out=tmp_path, objective="reinforce", mode="next_step")


def test_card_rebuilds_the_validation_grammar(il_run: Any) -> None:
    from vheval.models.train.apm import grammar_from_card

    model, tokenizer = load_apm("bart", il_run.out)
    vocab = int(model.get_output_embeddings().weight.shape[0])
    grammar = grammar_from_card(il_run.out, tokenizer, vocab)
    assert grammar is not None and grammar.navigation
    decoding = il_run.card["decoding"]
    assert decoding["grammar_version"] == 2  # the token-trie grammar: verbs by name
    assert set(grammar.navigation) == set(decoding["navigation_verbs"])
    assert set(grammar.verbs) == set(decoding["arities"])


def test_next_step_pairs_end_with_end_token(tmp_path: Path) -> None:
    settings = ApmTrainSettings(out=tmp_path, mode="next_step",
                                loop=LoopConfig(steps=2, log_every=1),
                                imitation=ImitationConfig(batch_size=8))
    report = train_apm(settings, progress=False)
    assert report.card["data"]["mode"] == "next_step"
    assert report.card["data"]["n_train"] > len(report.card["data"]["train_episodes"])
    assert report.card["decoding"]["max_steps"] == 1
    assert "val_loss" in report.validation


def test_reinforce_with_beam_samples(il_run: Any, tmp_path: Path) -> None:
    settings = ApmTrainSettings(
        out=tmp_path, init=str(il_run.out), objective="reinforce", reward="gcr",
        loop=LoopConfig(steps=2, lr=1e-4, log_every=1),
        reinforce=ReinforceConfig(batch_size=2, samples=2, strategy="beam", baseline="greedy"))
    report = train_apm(settings, progress=False)
    assert all("greedy_reward" in p for p in report.card["curve"])


def test_both_mode_trains_program_and_next_step_pairs_and_decodes_programs(
        tmp_path: Path) -> None:
    settings = ApmTrainSettings(out=tmp_path, mode="both", loop=LoopConfig(steps=2, log_every=1),
                                imitation=ImitationConfig(batch_size=8))
    report = train_apm(settings, progress=False)
    data, decoding = report.card["data"], report.card["decoding"]
    n_eps = len(data["train_episodes"])
    assert data["n_train"] > 2 * n_eps  # one program pair + (steps + END) pairs per episode
    assert decoding["max_steps"] is None and "END" not in decoding["arities"]
    assert decoding["navigation_verbs"]  # learned from whole programs
    assert "executable" in report.validation  # validated as whole programs
