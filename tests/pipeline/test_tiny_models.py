"""Tiny Hugging Face SUM/APM through the real loading path: rollouts, cache hits, same records."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.env import Goal, execute
from vheval.pipeline.cache import OutputCache
from vheval.pipeline.observe import PrerenderedObservations
from vheval.pipeline.rollout import EpisodeInput, Models, rollout_closed, rollout_open
from vheval.program import parse_program

from .pipeline_helpers import GOLD, make_episode, write_manifest

pytestmark = pytest.mark.models


@pytest.fixture(scope="module")
def tiny_specs(tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str]:
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    from vheval.models.tiny import build_tiny

    root = tmp_path_factory.mktemp("tiny")
    return f"blip={build_tiny('blip', root / 'blip')}", f"bart={build_tiny('bart', root / 'bart')}"


def _models(specs: tuple[str, str], cache: OutputCache, manifest: Path) -> Models:
    from vheval.models import build_predictor, build_summarizer

    return Models(build_summarizer(specs[0]), build_predictor(specs[1]), cache,
                  PrerenderedObservations(manifest), "auto", 4096)


def test_open_loop_with_tiny_models_hits_the_cache(
    tiny_specs: tuple[str, str], scene1: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    path, graph = scene1
    goal = Goal.from_graphs(graph, execute(GOLD, graph).final_graph())
    inputs = [EpisodeInput(make_episode(path, i), 0, graph, goal, parse_program(GOLD), ("ref",))
              for i in range(4)]
    manifest = write_manifest(tmp_path, {f"t/{i}": "ok" for i in range(4)})
    db = tmp_path / "cache.sqlite"
    with OutputCache(db) as cache:
        first = rollout_open(_models(tiny_specs, cache, manifest), inputs, semantics="vh-dataset")
        # one SUM call per image (4 colours); the APM reads task + summary only (its declared
        # output_depends_on), so episodes whose summaries agree share one APM call
        calls = 4 + len({rec["summary"] for rec in first})
        assert (cache.hits, cache.misses) == (0, calls)
    with OutputCache(db) as cache:
        second = rollout_open(_models(tiny_specs, cache, manifest), inputs,
                              semantics="vh-dataset")
        assert (cache.hits, cache.misses) == (calls, 0)
    assert first == second
    for rec in first:
        assert isinstance(rec["summary"], str)  # a random tiny model says something or nothing
        assert rec["failure_stage"] in (None, "action", "execution")


def test_closed_loop_with_tiny_models_runs_and_classifies(
    tiny_specs: tuple[str, str], scene1: tuple[Path, dict[str, Any]], tmp_path: Path
) -> None:
    path, graph = scene1
    inputs = [EpisodeInput(make_episode(path, i), 0, graph, None, parse_program(GOLD), ("ref",))
              for i in range(2)]

    class Everywhere(PrerenderedObservations):
        def _path(self, episode_id: str, step: int, view: str) -> Path:
            return tmp_path / "t_0.png"

    manifest = write_manifest(tmp_path, {"t/0": "ok"})
    models = _models(tiny_specs, OutputCache(None, enabled=False), manifest)
    models.source = Everywhere(manifest)
    recs = rollout_closed(models, inputs, semantics="vh-dataset", max_steps=3)
    for rec in recs:
        assert rec["mode"] == "closed" and len(rec["steps"]) <= 3
        if rec["executable"]:
            assert rec["failure_stage"] is None
        else:
            assert rec["failure_stage"] in ("action", "execution")


@pytest.mark.java
def test_run_with_tiny_models_on_rendered_demo_observations(
    tiny_specs: tuple[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The real chain: schematic renderer -> PIL image processor -> tiny BLIP -> tiny BART."""
    from vheval.pipeline import RunConfig, read_records, run

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    settings = {"sum": tiny_specs[0], "apm": tiny_specs[1], "limit": 3, "progress": False,
                "metrics": ["Bleu_1", "CIDEr"], "view": "first-person"}
    first = run(RunConfig.from_mapping({**settings, "output": tmp_path / "a"}))
    records = read_records(first.run_dir / "records.jsonl")
    assert len(records) == 3 and all(isinstance(r["summary"], str) for r in records)
    assert all((first.run_dir / r["observation"]).is_file() for r in records)
    manifest = first.run_dir / "manifest.json"
    assert '"checkpoint_digest": "sha256:' in manifest.read_text()
    second = run(RunConfig.from_mapping({**settings, "output": tmp_path / "b"}))
    assert second.cache_misses == 0 and second.scores["rows"] == first.scores["rows"]
