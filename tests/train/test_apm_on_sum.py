"""``vheval train apm --sum CKPT --coupling text|latent`` (issue 14): the APM's inputs are the
frozen SUM's outputs on the training observations, cached in the output folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.errors import ConfigError

pytestmark = [pytest.mark.models, pytest.mark.slow]

SUM = "blip=bundled:sum-blip-latent-il"
ROOT = Path(__file__).resolve().parents[2] / "checkpoints"


def _settings(out: Path, **kw: object) -> object:
    from vheval.models.train.apm import apm_settings

    return apm_settings(out, arch="bert", steps=2, **kw)  # type: ignore[arg-type]


def test_text_coupling_trains_on_the_sums_captions(tmp_path: Path) -> None:
    from vheval.data import load_benchmark
    from vheval.models import build_summarizer
    from vheval.models.train.apm_on_sum import SUM_OUTPUTS, train_apm_on_sum
    from vheval.models.train.data import split_episodes

    report = train_apm_on_sum(_settings(tmp_path / "t"), sum_spec=SUM,  # type: ignore[arg-type]
                              coupling="text", progress=False)
    card = report.card
    assert card["coupling"] == "text"
    assert card["trained_on_sum"]["label"] == "bundled:sum-blip-latent-il"
    stored = json.loads((tmp_path / "t" / SUM_OUTPUTS).read_text())
    assert stored["sum_digest"] == build_summarizer(SUM).describe()["checkpoint_digest"]
    splits = split_episodes(load_benchmark("demo").episodes)
    assert set(stored["captions"]) == {e.id for e in [*splits.train, *splits.val]}
    # the inputs carry the SUM's captions, not the oracle text
    assert card["data"]["summaries"] == "oracle"  # settings field unchanged; summary_of wins
    assert card["data"]["hash"] != json.loads(
        (ROOT / "apm-bert-il" / "training_card.json").read_text())["data"]["hash"]


def test_latent_coupling_uses_the_sums_projection_frozen(tmp_path: Path) -> None:
    from vheval.models.train.apm_on_sum import train_apm_on_sum

    report = train_apm_on_sum(_settings(tmp_path / "l"), sum_spec=SUM,  # type: ignore[arg-type]
                              coupling="latent", progress=False)
    assert report.card["coupling"] == "latent"
    assert report.card["projection"]["from"] == "sum"
    assert not (tmp_path / "l" / "latent_projection.json").exists()  # stays with the SUM
    assert report.card["decoding"]["grammar"] is True


def test_latent_reinforce_trains_from_the_il_apm_and_run_decodes_with_its_grammar(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--objective reinforce over latent inputs: rewards logged, the APM's weights move, the
    SUM's projection stays with the SUM, and the card's grammar is the one ``vheval run``
    rebuilds (token-trie, version 2)."""
    import torch
    from safetensors.torch import load_file

    from vheval.models.train.apm_on_sum import train_apm_on_sum
    from vheval.pipeline import RunConfig, run

    il = train_apm_on_sum(_settings(tmp_path / "il"), sum_spec=SUM,  # type: ignore[arg-type]
                          coupling="latent", progress=False)
    rl = train_apm_on_sum(_settings(tmp_path / "rl", objective="reinforce", init=str(il.out),
                                    batch_size=2, samples=2),  # type: ignore[arg-type]
                          sum_spec=SUM, coupling="latent", progress=False)
    card = rl.card
    assert card["objective"] == "reinforce" and card["coupling"] == "latent"
    assert card["init"]["checkpoint"] == str(il.out)
    assert card["projection"]["from"] == "sum"
    assert not (tmp_path / "rl" / "latent_projection.json").exists()
    assert {"reward_mean", "reward_std", "baseline"} <= set(card["curve"][-1])
    assert card["decoding"]["grammar_version"] == 2 and card["decoding"]["objects"]
    before, after = (load_file(str(d / "model.safetensors")) for d in (il.out, rl.out))
    assert any(not torch.equal(before[k], after[k]) for k in before)
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    result = run(RunConfig(sum=SUM, apm=f"bert={rl.out}", coupling="latent", limit=2,
                           output=tmp_path / "run", progress=False))
    assert result.scores["rows"]


def test_next_step_targets_over_latent_inputs_are_refused(tmp_path: Path) -> None:
    from vheval.models.train.apm_on_sum import train_apm_on_sum

    with pytest.raises(ConfigError, match="next-step"):
        train_apm_on_sum(_settings(tmp_path / "r", mode="next_step"),  # type: ignore[arg-type]
                         sum_spec=SUM, coupling="latent", progress=False)
