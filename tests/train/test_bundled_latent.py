"""The bundled latent pair (scripts/build_checkpoints.sh, issue 14): a tiny bert2bert APM and a
BLIP SUM trained through it with latent coupling; small, carded, and runnable offline."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.card import read_card

pytestmark = pytest.mark.models

ROOT = Path(__file__).resolve().parents[2] / "checkpoints"
APM, SUM = "apm-bert-il", "sum-blip-latent-il"
SPECS = {"sum": f"blip=bundled:{SUM}", "apm": f"bert=bundled:{APM}"}


def _card(name: str) -> dict[str, Any]:
    card = read_card(ROOT / name)
    assert card is not None, name
    return card


def test_latent_pair_is_small_and_carded() -> None:
    files = [p for name in (APM, SUM) for p in (ROOT / name).rglob("*") if p.is_file()]
    assert sum(p.stat().st_size for p in files) <= 20 * 2**20
    for name in (APM, SUM):
        assert (ROOT / name / "model.safetensors").is_file()
        assert not (ROOT / name / "checkpoint-last").exists()
        assert _card(name)["elapsed_s"] is None  # reproducible build (SOURCE_DATE_EPOCH)
    card = _card(SUM)
    assert card["coupling"] == "latent" and card["objective"] == "il"
    assert card["trained_through_apm"] == f"bundled:{APM}"
    assert card["apm"]["frozen"] is True
    assert card["init"]["checkpoint"] == "checkpoints/sum-blip"
    proj = json.loads((ROOT / SUM / "latent_projection.json").read_text())
    assert proj["kind"] == "linear" and proj["digest"] == card["projection"]["digest"]
    assert (ROOT / SUM / "latent_projection" / "projection.safetensors").is_file()
    assert not (ROOT / APM / "latent_projection.json").exists()  # one projection per pair


def test_latent_pair_cards_match_the_current_split() -> None:
    from vheval.data import load_benchmark
    from vheval.models.train.data import split_episodes

    splits = split_episodes(load_benchmark("demo").episodes)
    for name in (APM, SUM):
        data = _card(name)["data"]
        assert data["train_episodes"] == [e.id for e in splits.train]
        assert data["val_episodes"] == [e.id for e in splits.val]
    assert _card(APM)["arch"] == "bert" and _card(APM)["decoding"]["grammar"] is True


@pytest.mark.slow
def test_latent_run_offline_labels_and_cache_key(tmp_path: Path) -> None:
    """``vheval run --coupling latent`` on the demo: captions recorded and scored, labels name
    the APM that trained the SUM, and the APM cache key holds the projection digest."""
    from safetensors.torch import load_file, save_file

    from vheval.models.latent import load_projection, projection_digest
    from vheval.pipeline import RunConfig, run
    from vheval.pipeline.cache import OutputCache

    cache = OutputCache(tmp_path / "cache.sqlite")
    sum_dir = tmp_path / "sum"  # a copy whose projection this test changes in place
    shutil.copytree(ROOT / SUM, sum_dir)
    base = {**SPECS, "sum": f"blip={sum_dir}", "coupling": "latent", "limit": 4,
            "metrics": ("Bleu_4",), "progress": False}
    first = run(RunConfig(output=tmp_path / "a", **base), cache=cache)  # type: ignore[arg-type]
    records = [json.loads(line) for line in (first.run_dir / "records.jsonl").open()]
    assert len(records) == 4 and all(r["summary"] for r in records)
    assert all(r["predicted_program"] for r in records)
    config = first.scores["config"]
    assert config["coupling"] == "latent" and config["objective"] == "il"
    assert config["regime"] == f"SUM trained through bundled:{APM}, latent coupling"
    assert any(r["target"] == "caption" for r in first.scores["rows"])
    manifest = json.loads((first.run_dir / "manifest.json").read_text())
    assert manifest["coupling"]["projection"]["source"] == "sum"
    assert manifest["config"]["coupling"] == "latent"
    # one caption per distinct observation (episodes may share an initial state), then one
    # latent APM call per episode
    n_captions = first.cache_misses - 4
    assert 1 <= n_captions <= 4

    again = run(RunConfig(output=tmp_path / "b", **base), cache=cache)  # type: ignore[arg-type]
    # (the cache's counters accumulate over the runs that share it)
    assert (again.cache_hits, again.cache_misses) == (n_captions + 4, n_captions + 4)

    # same SUM weights and folder (captions cached), another projection: every APM call is
    # recomputed, because its key holds the projection digest and the observation
    before = projection_digest(load_projection(sum_dir))
    weights = load_file(str(sum_dir / "latent_projection" / "projection.safetensors"))
    weights["weight"] = weights["weight"] * 0.5
    save_file(weights, str(sum_dir / "latent_projection" / "projection.safetensors"))
    card = json.loads((sum_dir / "latent_projection.json").read_text())
    card["digest"] = None
    (sum_dir / "latent_projection.json").write_text(json.dumps(card))
    assert projection_digest(load_projection(sum_dir)) != before
    changed = run(RunConfig(output=tmp_path / "c", **base), cache=cache)  # type: ignore[arg-type]
    assert (changed.cache_hits - again.cache_hits, changed.cache_misses - again.cache_misses) \
        == (n_captions, 4)


def test_latent_coupling_refuses_text_only_models(tmp_path: Path) -> None:
    from vheval.errors import ConfigError
    from vheval.pipeline import RunConfig, run

    with pytest.raises(ConfigError, match="neural SUM and APM"):
        run(RunConfig(sum="oracle", apm=SPECS["apm"], coupling="latent", limit=1,
                      output=tmp_path / "x", progress=False))
