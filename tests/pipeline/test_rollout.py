"""Rollouts on a real VirtualHome scene with misbehaving adapters: every failure is classified."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.env import Goal, execute
from vheval.models import build_predictor, build_summarizer
from vheval.pipeline.cache import OutputCache
from vheval.pipeline.observe import PrerenderedObservations
from vheval.pipeline.rollout import EpisodeInput, Models, rollout_closed, rollout_open
from vheval.program import parse_program

from .pipeline_helpers import GOLD, PixelSummarizer, Scripted, make_episode, write_manifest


def _inputs(scene1: tuple[Path, dict[str, Any]], n: int, goal: bool = True) -> list[EpisodeInput]:
    path, graph = scene1
    final = execute(GOLD, graph).final_graph()
    return [EpisodeInput(make_episode(path, i), 0, graph,
                         Goal.from_graphs(graph, final) if goal else None,
                         parse_program(GOLD), ("reference",)) for i in range(n)]


def _models(tmp_path: Path, predictor: Any, manifest_kinds: dict[str, str | None],
            cap: int = 4096, summarizer: Any = None) -> Models:
    """Models over a pre-rendered manifest; the SUM reads the images (``PixelSummarizer``)
    unless the test names another."""
    source = PrerenderedObservations(write_manifest(tmp_path, manifest_kinds))
    return Models(summarizer or PixelSummarizer(), predictor, OutputCache(None, enabled=False),
                  source, "auto", cap)


def test_open_loop_classifies_each_bad_output(scene1: tuple[Path, dict[str, Any]],
                                              tmp_path: Path) -> None:
    inputs = _inputs(scene1, 8)
    script = {
        "t/1": "",  # empty
        "t/2": "lorem ipsum <<<>>> ((( no steps here",  # garbage
        "t/3": "[WALK] <home_office> (1.319)\n" * 400_000,  # ~12 MB
        "t/4": RuntimeError("CUDA out of memory (simulated)"),  # adapter exception
        "t/5": "[SWITCHON] <computer> (1.417)",  # precondition fails
        "t/6": "[GRAB] <unicorn> (1)",  # hallucinated
    }
    kinds: dict[str, str | None] = {f"t/{i}": "ok" for i in range(8)}
    kinds["t/7"] = "corrupt"
    recs = rollout_open(_models(tmp_path, Scripted(script), kinds), inputs, semantics="vh-dataset")
    by = {r["episode_id"]: r for r in recs}
    assert by["t/0"]["executable"] and by["t/0"]["success"] and by["t/0"]["failure_stage"] is None
    assert by["t/0"]["summary"].startswith("an image of 16x16 pixels")
    assert (by["t/1"]["error_category"], by["t/1"]["failure_stage"]) == ("empty_output", "action")
    assert not by["t/1"]["executable"] and by["t/1"]["exec_rate"] == 0.0
    assert (by["t/2"]["error_category"], by["t/2"]["failure_stage"]) == ("parse_error", "action")
    assert by["t/3"]["output_truncated"] and len(by["t/3"]["predicted_program"]) == 4096
    assert by["t/3"]["failure_stage"] != "summary"
    assert by["t/4"]["error_category"] == "adapter_error:action"
    assert "out of memory" in by["t/4"]["error"] and by["t/4"]["failure_stage"] == "action"
    assert by["t/5"]["error_category"].startswith("precondition:")
    assert by["t/5"]["failure_stage"] == "execution" and by["t/5"]["first_failed_step"] == 0
    assert (by["t/6"]["error_category"], by["t/6"]["failure_stage"]) == (
        "hallucinated_object", "execution")
    assert (by["t/7"]["error_category"], by["t/7"]["failure_stage"]) == (
        "observation:corrupt", "summary")
    assert by["t/7"]["summary"] is None
    assert [r["episode_id"] for r in recs] == [f"t/{i}" for i in range(8)]


def test_missing_image_fails_only_its_episode(scene1: tuple[Path, dict[str, Any]],
                                              tmp_path: Path) -> None:
    inputs = _inputs(scene1, 3)
    kinds: dict[str, str | None] = {"t/0": "ok", "t/1": None}  # t/1 file absent, t/2 unlisted
    recs = rollout_open(_models(tmp_path, Scripted({}), kinds), inputs, semantics="vh-dataset")
    assert [r["failure_stage"] for r in recs] == [None, "summary", "summary"]
    assert [r["error_category"] for r in recs] == [
        None, "observation:missing", "observation:missing"]


def test_closed_loop_gold_reaches_the_goal_and_stops(scene1: tuple[Path, dict[str, Any]],
                                                     tmp_path: Path) -> None:
    inputs = _inputs(scene1, 2)
    gold = build_predictor("gold")
    gold.fit([inp.episode for inp in inputs])
    models = Models(build_summarizer("oracle"), gold, OutputCache(None, enabled=False),
                    PrerenderedObservations(write_manifest(tmp_path, {})), "auto", 4096)
    # closed loop observes every step: use a source that has every step
    models.source = _AllSteps(tmp_path)
    recs = rollout_closed(models, inputs, semantics="vh-dataset", max_steps=10)
    for rec in recs:
        assert rec["executable"] and rec["success"] and rec["gcr"] == 1.0
        assert [s["ok"] for s in rec["steps"]] == [True, True, True]
        assert rec["exec_rate"] == 1.0 and rec["failure_stage"] is None
        assert rec["predicted_program"].splitlines()[0] == "[WALK] <home_office> (1.319)"
        # each step was summarised from the state it acted in
        assert rec["steps"][2]["summary"] != rec["steps"][0]["summary"]


def test_closed_loop_failures_and_end_token(scene1: tuple[Path, dict[str, Any]],
                                            tmp_path: Path) -> None:
    inputs = _inputs(scene1, 4, goal=False)

    def after(k: int, line: str) -> Any:
        return lambda req: line if len(req.history) == k else "[WALK] <home_office> (1.319)"

    script = {
        "t/0": after(1, "[END]"),  # one step, then END
        "t/1": after(1, "[GRAB] <unicorn> (1)"),  # fails at step 1
        "t/2": after(0, "%%%% garbage"),  # unparsable at step 0
        # never ends (two steps in turn): max_steps
        "t/3": lambda req: ("[WALK] <home_office> (1.319)" if len(req.history) % 2 == 0
                            else "[WALK] <computer> (1.417)"),
    }
    models = Models(build_summarizer("oracle"), Scripted(script), OutputCache(None, enabled=False),
                    _AllSteps(tmp_path), "auto", 4096)
    recs = {r["episode_id"]: r for r in rollout_closed(models, inputs, semantics="vh-dataset",
                                                        max_steps=5)}
    assert recs["t/0"]["executable"] and len(recs["t/0"]["steps"]) == 1
    assert recs["t/1"]["first_failed_step"] == 1 and recs["t/1"]["exec_rate"] == 0.5
    assert (recs["t/1"]["error_category"], recs["t/1"]["failure_stage"]) == (
        "hallucinated_object", "execution")
    assert (recs["t/2"]["failure_stage"], recs["t/2"]["first_failed_step"]) == ("action", 0)
    # per step: which stage failed, and the summary the step was decided on
    assert [s["failure_stage"] for s in recs["t/1"]["steps"]] == [None, "execution"]
    assert recs["t/2"]["steps"][0]["failure_stage"] == "action"
    assert all(s["summary"].startswith("I am in") for s in recs["t/1"]["steps"])
    assert recs["t/3"]["executable"] and len(recs["t/3"]["steps"]) == 5


class _AllSteps(PrerenderedObservations):
    """Every (episode, step) maps to one valid image (closed-loop tests)."""

    def __init__(self, root: Path) -> None:
        from PIL import Image

        self.manifest = root / "none.jsonl"
        self.entries = {}
        self._hashes = {}
        self._image = root / "any.png"
        Image.new("RGB", (8, 8)).save(self._image)

    def _path(self, episode_id: str, step: int, view: str) -> Path:
        return self._image


@pytest.fixture(autouse=True)
def _quiet_logs(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level("ERROR")


def test_closed_loop_summary_failure_mid_episode(scene1: tuple[Path, dict[str, Any]],
                                                 tmp_path: Path) -> None:
    """The image of step 1 is missing: the episode stops there, blamed on the summary stage."""
    inputs = _inputs(scene1, 1, goal=False)

    class StepZeroOnly(_AllSteps):
        def _path(self, episode_id: str, step: int, view: str) -> Path:
            return self._image if step == 0 else tmp_path / "missing.png"

    def gold_step(req: Any) -> str:
        return GOLD.splitlines()[len(req.history)]

    models = Models(PixelSummarizer(), Scripted({"t/0": gold_step}),
                    OutputCache(None, enabled=False), StepZeroOnly(tmp_path), "auto", 4096)
    (rec,) = rollout_closed(models, inputs, semantics="vh-dataset", max_steps=5)
    assert [s["ok"] for s in rec["steps"]] == [True, False]
    assert (rec["failure_stage"], rec["error_category"]) == ("summary", "observation:missing")
    assert rec["first_failed_step"] == 1 and rec["exec_rate"] == 0.5


def test_sampling_adapters_decode_with_the_run_seed(scene1: tuple[Path, dict[str, Any]],
                                                    tmp_path: Path) -> None:
    from vheval.models.types import Decoding

    class Sampler(Scripted):
        def predict(self, requests: Any) -> list[Any]:
            seed = self.decoding.seed
            self.calls.append(len(requests))
            return ["[WALK] <home_office> (1.319)" if seed == 0 else "[GRAB] <unicorn> (1)"
                    for _ in requests]

    sampler = Sampler({}, decoding=Decoding("sample", seed=7))
    cache = OutputCache(tmp_path / "c.sqlite")
    models = Models(build_summarizer("oracle"), sampler, cache, _AllSteps(tmp_path), "auto", 99)
    out = {}
    for seed in (0, 1, 0):
        models.use_seed(seed)
        (rec,) = rollout_open(models, _inputs(scene1, 1), semantics="vh-dataset")
        out.setdefault(seed, []).append(rec["executable"])
    assert out == {0: [True, True], 1: [False]}
    assert len(sampler.calls) == 2  # the second seed-0 pass is served from the cache


def test_closed_loop_stops_a_step_repeated_past_the_limit(scene1: tuple[Path, dict[str, Any]],
                                                          tmp_path: Path) -> None:
    """An APM repeating one step (a program-mode checkpoint in a closed loop) is stopped with
    its own category instead of scoring 100% executed until max_steps."""
    from vheval.pipeline.rollout import REPEAT_LIMIT

    inputs = _inputs(scene1, 2, goal=False)
    walk = "[WALK] <home_office> (1.319)"
    twice = lambda req: walk if len(req.history) < 2 else "[END]"
    models = Models(build_summarizer("oracle"), Scripted({"t/0": lambda req: walk, "t/1": twice}),
                    OutputCache(None, enabled=False), _AllSteps(tmp_path), "auto", 4096)
    recs = {r["episode_id"]: r for r in rollout_closed(models, inputs, semantics="vh-dataset",
                                                        max_steps=30)}
    rec = recs["t/0"]
    assert [s["ok"] for s in rec["steps"]] == [True] * REPEAT_LIMIT + [False]
    assert (rec["error_category"], rec["failure_stage"]) == ("apm:repeated_step", "action")
    assert rec["first_failed_step"] == REPEAT_LIMIT and not rec["executable"]
    assert rec["exec_rate"] == REPEAT_LIMIT / (REPEAT_LIMIT + 1)
    assert rec["predicted_program"].splitlines() == [walk] * (REPEAT_LIMIT + 1)
    # repeating a step up to the limit is allowed (the dataset does it)
    assert recs["t/1"]["executable"] and len(recs["t/1"]["steps"]) == 2
