"""Each model call is keyed by exactly what its output depends on (``output_depends_on``).

Regression for issue 10, item 1: precomputed summaries were deduplicated and cached under the
observation's key, so episodes starting in the same state shared one summary.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.errors import AdapterError
from vheval.models import build_predictor, build_summarizer
from vheval.models.types import APM_INPUTS, SUM_INPUTS, OutputUnavailable, output_dependencies
from vheval.pipeline import RunConfig, read_records, run
from vheval.pipeline.cache import OutputCache
from vheval.pipeline.rollout import EpisodeInput, Models, rollout_open
from vheval.program import parse_program

from .pipeline_helpers import GOLD, PixelSummarizer, Scripted, make_episode
from .test_rollout import _AllSteps

FAST = ("Bleu_1",)


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    cache = tmp_path / "cache"
    monkeypatch.setenv("VHEVAL_CACHE", str(cache))
    return cache


def _demo_episodes() -> list[Any]:
    from vheval.pipeline.selection import select

    return list(select(RunConfig(sum="oracle", apm="retrieval")).episodes)


def _unique_summaries(path: Path, skip: str | None = None) -> dict[str, str]:
    table = {ep.id: f"the summary written for {ep.id} only" for ep in _demo_episodes()
             if ep.id != skip}
    path.write_text("".join(json.dumps({"episode_id": k, "step": 0, "summary": v}) + "\n"
                            for k, v in table.items()))
    return table


def _states_shared(episodes: list[Any]) -> int:
    """How many demo episodes start in a state another episode also starts in."""
    from collections import Counter

    from vheval.data import load_graph
    from vheval.pipeline.observe import graph_hash

    counts = Counter(graph_hash(load_graph(ep.graph)) for ep in episodes)
    return sum(c for c in counts.values() if c > 1)


@pytest.mark.java
@pytest.mark.parametrize("batch_size", [1, 16])
def test_every_record_carries_its_own_precomputed_summary(tmp_path: Path,
                                                          batch_size: int) -> None:
    episodes = _demo_episodes()
    assert _states_shared(episodes) >= 2  # the demo has episodes that start in one state
    path = tmp_path / "summaries.jsonl"
    table = _unique_summaries(path)
    cfg = RunConfig(sum=f"precomputed={path}", apm="retrieval", batch_size=batch_size,
                    output=tmp_path / "run", metrics=FAST, progress=False)
    result = run(cfg)
    records = read_records(result.run_dir / "records.jsonl")
    assert len(records) == len(episodes)
    assert {r["episode_id"]: r["summary"] for r in records} == table
    # the cache serves each episode its own line too
    again = run(RunConfig(sum=f"precomputed={path}", apm="retrieval", batch_size=batch_size,
                          output=tmp_path / "again", metrics=FAST, progress=False))
    assert again.cache_misses == 0
    assert {r["episode_id"]: r["summary"]
            for r in read_records(again.run_dir / "records.jsonl")} == table


@pytest.mark.java
def test_a_missing_precomputed_line_fails_that_episode_only(tmp_path: Path) -> None:
    episodes = _demo_episodes()
    victim = episodes[0].id  # env1/file41_1 on the demo: shares its start state with another
    path = tmp_path / "summaries.jsonl"
    table = _unique_summaries(path, skip=victim)
    result = run(RunConfig(sum=f"precomputed={path}", apm="retrieval", output=tmp_path / "run",
                           metrics=FAST, progress=False))
    by_id = {r["episode_id"]: r for r in read_records(result.run_dir / "records.jsonl")}
    failed = by_id.pop(victim)
    assert failed["summary"] is None and failed["predicted_program"] == ""
    assert (failed["error_category"], failed["failure_stage"]) == ("sum:missing_summary",
                                                                  "summary")
    assert victim in failed["error"] and str(path) in failed["error"]
    assert {k: r["summary"] for k, r in by_id.items()} == table
    assert all(r["error_category"] != "sum:missing_summary" for r in by_id.values())
    # said in the terminal and the manifest, not only in records.jsonl
    assert any("sum:missing_summary" in w and victim in w for w in result.warnings)
    manifest = json.loads((result.run_dir / "manifest.json").read_text())
    assert any("sum:missing_summary" in w for w in manifest["warnings"])
    rows = {(r["env"], r["metric"]): r["value"] for r in result.scores["rows"]
            if r["seed"] == 0 and r["split"] == "all" and r["target"] == "execution"}
    assert rows[("all", "error:sum:missing_summary")] == pytest.approx(1 / len(episodes))


# --- keys: built from the declared inputs only --------------------------------------------------


def _inputs(scene1: tuple[Path, dict[str, Any]], n: int,
            program: str = GOLD) -> list[EpisodeInput]:
    path, graph = scene1
    return [EpisodeInput(make_episode(path, i, program=program), 0, graph, None,
                         parse_program(program), ("reference",)) for i in range(n)]


def _models(tmp_path: Path, summarizer: Any, predictor: Any,
            cache: OutputCache | None = None) -> Models:
    return Models(summarizer, predictor, cache or OutputCache(None, enabled=False),
                  _AllSteps(tmp_path), "auto", 4096)


def test_keys_follow_the_declared_inputs(scene1: tuple[Path, dict[str, Any]],
                                         tmp_path: Path) -> None:
    a, b = _inputs(scene1, 2)  # two episodes, one start state
    pre = tmp_path / "s.jsonl"
    pre.write_text('{"episode_id": "t/0", "step": 0, "summary": "x"}\n')
    oracle = _models(tmp_path, build_summarizer("oracle"), Scripted({}))
    precomputed = _models(tmp_path, build_summarizer(f"precomputed={pre}"), Scripted({}))
    pixels = _models(tmp_path, PixelSummarizer(), Scripted({}))
    # state-only (oracle) and image-only SUMs share across the episodes; precomputed never does
    assert oracle.sum_input(a, 0, a.state_hash) == oracle.sum_input(b, 0, b.state_hash)
    assert pixels.sum_input(a, 0, a.state_hash) == pixels.sum_input(b, 0, b.state_hash)
    assert precomputed.sum_input(a, 0, a.state_hash) != precomputed.sum_input(b, 0, b.state_hash)
    # an adapter that declares nothing depends on everything: nothing is shared
    assert Scripted({}).__class__.__dict__.get("output_depends_on") is None
    assert output_dependencies(Scripted({}), "apm") == APM_INPUTS
    assert output_dependencies(object(), "sum") == SUM_INPUTS


def test_declarations_are_checked() -> None:
    class Bad:
        name = "bad"
        output_depends_on = frozenset({"image", "weather"})

    with pytest.raises(AdapterError, match="weather"):
        output_dependencies(Bad(), "sum")
    Bad.output_depends_on = frozenset()
    with pytest.raises(AdapterError, match="output_depends_on"):
        output_dependencies(Bad(), "apm")
    with pytest.raises(ValueError, match="sum:<why>"):
        OutputUnavailable("missing", "no category prefix")


def test_builtin_adapters_declare_what_they_read() -> None:
    assert output_dependencies(build_summarizer("oracle"), "sum") == {"state"}
    assert output_dependencies(build_predictor("gold"), "apm") == {"episode", "history", "mode"}
    assert "training" in output_dependencies(build_predictor("retrieval"), "apm")
    assert "episode" not in output_dependencies(build_predictor("retrieval"), "apm")


def test_gold_output_follows_the_episode_content_not_only_its_id(
        scene1: tuple[Path, dict[str, Any]], tmp_path: Path) -> None:
    """A rebuilt benchmark may reuse an episode id with another gold program: the cached
    output of the old program must not be served."""
    cache = OutputCache(tmp_path / "c.sqlite")
    short = "\n".join(GOLD.splitlines()[:1])
    for program in (GOLD, short):
        (inp,) = _inputs(scene1, 1, program=program)
        gold = build_predictor("gold")
        gold.fit([inp.episode])
        (rec,) = rollout_open(_models(tmp_path, build_summarizer("oracle"), gold, cache),
                              [inp], semantics="vh-dataset")
        assert rec["predicted_program"] == program
    cache.close()


def test_retrieval_keys_follow_its_training_episodes(scene1: tuple[Path, dict[str, Any]],
                                                     tmp_path: Path) -> None:
    """Same training ids, other programs (a rebuilt benchmark): other keys."""
    (inp,) = _inputs(scene1, 1)
    keys = []
    for program in (GOLD, "\n".join(GOLD.splitlines()[:2])):
        models = _models(tmp_path, build_summarizer("oracle"), build_predictor("retrieval"))
        train = [make_episode(scene1[0], 9, program=program)]
        from vheval.pipeline.runner import _fit

        models.fit_hash = _fit(models.predictor, train, [])
        from vheval.pipeline.rollout import _Ask, _const

        keys.append(models.apm_input(_Ask(inp, "s", (), "program", _const(inp.graph),
                                          inp.state_hash)))
    assert keys[0] != keys[1]


def test_a_sum_that_ignores_images_never_loads_them(scene1: tuple[Path, dict[str, Any]],
                                                    tmp_path: Path) -> None:
    """The oracle reads the state graph: a corrupt image it would never read does not fail
    the episode (else a cached or deduplicated output would hide what a fresh call reports)."""
    from vheval.pipeline.observe import PrerenderedObservations

    from .pipeline_helpers import write_manifest

    inputs = _inputs(scene1, 2)
    source = PrerenderedObservations(write_manifest(tmp_path, {"t/0": "corrupt", "t/1": "ok"}))
    models = Models(build_summarizer("oracle"), Scripted({}), OutputCache(None, enabled=False),
                    source, "auto", 4096)
    recs = rollout_open(models, inputs, semantics="vh-dataset")
    assert [r["error_category"] for r in recs] == [None, None]
    assert recs[0]["summary"] == recs[1]["summary"]
    pixels = Models(PixelSummarizer(), Scripted({}), OutputCache(None, enabled=False),
                    source, "auto", 4096)
    recs = rollout_open(pixels, inputs, semantics="vh-dataset")
    assert [r["error_category"] for r in recs] == ["observation:corrupt", None]


def test_cache_keys_follow_the_tokenizer_files(tmp_path: Path) -> None:
    """Weights unchanged, tokenizer edited: the outputs may differ, so the keys must."""
    import os
    from types import SimpleNamespace

    folder = tmp_path / "ckpt"
    folder.mkdir()
    (folder / "tokenizer.json").write_text('{"v": 1}')
    model = PixelSummarizer()
    holder = SimpleNamespace(name="pixels", decoding=model.decoding,
                             describe=model.describe, summarize=model.summarize,
                             output_depends_on=frozenset({"image"}),
                             checkpoint=SimpleNamespace(path=folder))
    before = _models(tmp_path, holder, Scripted({})).sum_id
    (folder / "tokenizer.json").write_text('{"v": 2}')
    os.utime(folder / "tokenizer.json", ns=(1, 1))  # a new (path, size, mtime) for the memo
    after = _models(tmp_path, holder, Scripted({})).sum_id
    assert before["describe"]["checkpoint_digest"] == after["describe"]["checkpoint_digest"]
    assert before != after


def test_closed_loop_on_a_program_mode_checkpoint_warns(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from vheval.models.train.card import write_card
    from vheval.pipeline.runner import setting_warnings

    folder = tmp_path / "ckpt"
    folder.mkdir()
    write_card(folder, {"kind": "apm", "settings": {"mode": "program"}})
    apm = SimpleNamespace(name="bart", decoding=Scripted({}).decoding,
                          describe=lambda: {"name": "bart"}, fit=lambda eps: None,
                          predict=lambda reqs: [], checkpoint=SimpleNamespace(path=folder))
    models = _models(tmp_path, build_summarizer("oracle"), apm)
    closed = RunConfig(sum="oracle", apm=f"bart={folder}", mode="closed")
    (warning,) = setting_warnings(closed, models)
    assert "mode: program" in warning and "--mode next_step" in warning
    assert setting_warnings(RunConfig(sum="oracle", apm=f"bart={folder}"), models) == []
    write_card(folder, {"kind": "apm", "settings": {"mode": "next_step"}})
    assert setting_warnings(closed, models) == []


def test_missing_images_never_share_a_key(scene1: tuple[Path, dict[str, Any]],
                                          tmp_path: Path) -> None:
    """Two episodes without their image have no content in common: their keys differ, so no
    output (or cached value) of one can answer the other."""
    from vheval.pipeline.observe import PrerenderedObservations

    from .pipeline_helpers import write_manifest

    a, b = _inputs(scene1, 2)
    source = PrerenderedObservations(write_manifest(tmp_path, {"t/0": None, "t/1": None}))
    models = Models(PixelSummarizer(), Scripted({}), OutputCache(None, enabled=False), source,
                    "auto", 4096)
    assert models.sum_input(a, 0, a.state_hash) != models.sum_input(b, 0, b.state_hash)
    recs = rollout_open(models, [a, b], semantics="vh-dataset")
    assert [r["error_category"] for r in recs] == ["observation:missing"] * 2
    assert "t_0.png" in recs[0]["error"] and "t_1.png" in recs[1]["error"]


def test_observations_a_sum_never_reads_are_a_warning(tmp_path: Path) -> None:
    from vheval.pipeline.runner import setting_warnings

    cfg = RunConfig(sum="oracle", apm="gold", observations=tmp_path / "obs.jsonl")
    (warning,) = setting_warnings(cfg, _models(tmp_path, build_summarizer("oracle"), Scripted({})))
    assert "--observations is not read" in warning and "oracle" in warning
    assert setting_warnings(cfg, _models(tmp_path, PixelSummarizer(), Scripted({}))) == []
