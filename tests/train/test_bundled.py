"""The bundled checkpoints (scripts/build_checkpoints.sh): in sync with today's split, small,
and the inference adapter reproduces the grammar-constrained validation numbers of their cards."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.card import read_card

pytestmark = pytest.mark.models

ROOT = Path(__file__).resolve().parents[2] / "checkpoints"
NAMES = ("apm-bart-il", "apm-bart-reinforce", "sum-blip")


def _card(name: str) -> dict[str, Any]:
    card = read_card(ROOT / name)
    assert card is not None, name
    return card


def test_bundled_checkpoints_are_small_safetensors_with_cards() -> None:
    files = [p for p in ROOT.rglob("*") if p.is_file()]  # zero-shot ones included
    assert sum(p.stat().st_size for p in files) <= 20 * 2**20
    for name in (*NAMES, "apm-bart-zeroshot", "sum-blip-zeroshot"):
        assert (ROOT / name / "model.safetensors").is_file()
        assert not list((ROOT / name).glob("*.bin"))
        assert not (ROOT / name / "checkpoint-last").exists()
        assert _card(name)["elapsed_s"] is None  # reproducible build (SOURCE_DATE_EPOCH)


def test_bundled_cards_match_the_current_split_and_chain() -> None:
    from vheval.data import load_benchmark
    from vheval.models.train.data import split_episodes

    splits = split_episodes(load_benchmark("demo").episodes)
    il, rl, sum_ = (_card(n) for n in NAMES)
    for card in (il, rl):
        assert card["data"]["train_episodes"] == [e.id for e in splits.train]
        assert card["data"]["val_episodes"] == [e.id for e in splits.val]
        assert card["decoding"]["grammar"] is True
    assert il["objective"] == "il" and il["init"]["checkpoint"] == "tiny"
    assert rl["objective"] == "reinforce" and rl["init"]["checkpoint"] == "checkpoints/apm-bart-il"
    assert rl["init"]["data_hash"] == il["data"]["hash"]
    assert sum_["kind"] == "sum" and sum_["data"]["render"] == {"size": [384, 288],
                                                              "geometry": True}
    assert (sum_["data"]["n_train"], sum_["data"]["n_val"]) == (len(splits.train),
                                                               len(splits.val))


@pytest.mark.parametrize("name", ["apm-bart-il", "apm-bart-reinforce"])
def test_adapter_reproduces_the_cards_constrained_validation(name: str) -> None:
    from vheval.data import load_benchmark, load_graph
    from vheval.models import build_predictor
    from vheval.models.train.data import apm_examples, episode_summary, split_episodes
    from vheval.models.train.evaluate import episode_contexts, score_programs
    from vheval.models.types import ActionRequest

    bench = load_benchmark("demo")
    val = split_episodes(bench.episodes).val
    apm = build_predictor(f"bart={ROOT / name}")
    assert apm.describe()["decoding"]["grammar"]["reached_rule"] is True
    reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description,
                          episode_summary(e, load_graph(e.graph), "oracle"),
                          graph=load_graph(e.graph)) for e in val]
    programs = apm.predict(reqs)
    scores = score_programs(apm_examples(val), programs, episode_contexts(val))
    final = _card(name)["final_validation"]
    for key in ("executable", "exec_rate", "success", "gcr", "distinct_outputs"):
        assert scores[key] == pytest.approx(final[key]), key
