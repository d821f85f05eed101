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


def test_latent_reinforce_is_refused(tmp_path: Path) -> None:
    from vheval.models.train.apm_on_sum import train_apm_on_sum

    with pytest.raises(ConfigError, match="not implemented"):
        train_apm_on_sum(_settings(tmp_path / "r", objective="reinforce"),  # type: ignore[arg-type]
                         sum_spec=SUM, coupling="latent", progress=False)
