"""Each sub-word tokenizer family end to end: IL, REINFORCE, SUM training, the grammar from the
card, and ``vheval run`` with the trained checkpoint (tiny models, small vocabularies)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.apm import ApmTrainSettings, train_apm
from vheval.models.train.imitation import ImitationConfig
from vheval.models.train.loop import LoopConfig
from vheval.models.train.reinforce import ReinforceConfig

pytestmark = [pytest.mark.models, pytest.mark.slow]

#: (tokenizer family, APM architecture it is usually paired with)
PAIRS = (("bpe", "bart"), ("wordpiece", "bert"), ("unigram", "t5"))


def _loop(steps: int) -> LoopConfig:
    return LoopConfig(steps=steps, lr=3e-3, log_every=steps, checkpoint_every=0)


@pytest.fixture(scope="module", params=PAIRS, ids=[p[0] for p in PAIRS])
def il_rl(request: pytest.FixtureRequest,
          tmp_path_factory: pytest.TempPathFactory) -> tuple[str, str, Any, Any]:
    family, arch = request.param
    il = train_apm(ApmTrainSettings(
        out=tmp_path_factory.mktemp(f"il-{family}"), arch=arch, tokenizer=family,
        vocab_size=300, loop=_loop(6), imitation=ImitationConfig(batch_size=8)), progress=False)
    rl = train_apm(ApmTrainSettings(
        out=tmp_path_factory.mktemp(f"rl-{family}"), arch=arch, init=str(il.out),
        objective="reinforce", loop=LoopConfig(steps=2, lr=5e-4, log_every=1,
                                               checkpoint_every=0),
        reinforce=ReinforceConfig(batch_size=2, samples=2)), progress=False)
    return family, arch, il, rl


def _requests(n: int = 3) -> tuple[list[Any], list[Any]]:
    from vheval.data import load_benchmark, load_graph
    from vheval.models.train.data import episode_summary, split_episodes
    from vheval.models.types import ActionRequest

    val = split_episodes(load_benchmark("demo").episodes).val[:n]
    reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description,
                          episode_summary(e, load_graph(e.graph), "oracle"),
                          graph=load_graph(e.graph)) for e in val]
    return val, reqs


def test_cards_record_the_family_and_the_token_grammar(il_rl: tuple[str, str, Any, Any]) -> None:
    family, _, il, rl = il_rl
    for report in (il, rl):
        card = report.card
        assert card["tokenizer"]["family"] == family
        assert card["decoding"]["grammar"] is True and card["decoding"]["grammar_version"] == 2
        assert card["decoding"]["ids"] and card["decoding"]["objects"]
        assert card["decoding"]["max_new_tokens"] > 96  # sub-word programs are longer
        assert set(card["final_validation"]) >= {"executable", "success", "distinct_outputs"}
    assert il.card["init"]["tokenizer"]["family"] == family
    assert rl.card["objective"] == "reinforce" and rl.card["init"]["checkpoint"] == str(il.out)
    assert {"reward_mean", "baseline"} <= set(rl.card["curve"][-1])


def test_the_adapter_decodes_grammatical_programs_with_the_cards_grammar(
        il_rl: tuple[str, str, Any, Any]) -> None:
    from vheval.models import build_predictor
    from vheval.models.train.data import scene_classes
    from vheval.program.parser import parse_program

    family, arch, _, rl = il_rl
    apm = build_predictor(f"{arch}={rl.out}")
    assert apm.describe()["decoding"]["grammar"]["version"] == 2
    _, reqs = _requests()
    for req, text in zip(reqs, apm.predict(reqs), strict=True):
        lines = text.splitlines()
        assert lines, family
        complete = "\n".join(lines[:-1] if len(lines) > 1 else lines)
        program = parse_program(complete)
        assert program.steps and not program.problems, (family, text[:300])
        scene = set(scene_classes(req.graph))
        assert {a.name for s in program.steps for a in s.args} <= scene, family


def test_vheval_run_with_the_trained_checkpoint(il_rl: tuple[str, str, Any, Any],
                                                tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.pipeline import RunConfig, run

    family, arch, il, _ = il_rl
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    result = run(RunConfig(sum="oracle", apm=f"{arch}={il.out}", limit=2,
                           output=tmp_path / "run", progress=False))
    assert (result.run_dir / "records.jsonl").is_file()
    assert result.scores["rows"], family


@pytest.mark.parametrize("family", ["bpe", "wordpiece", "unigram"])
def test_sum_trains_and_captions_with_each_family(family: str, tmp_path: Path) -> None:
    from PIL import Image

    from vheval.models import build_summarizer
    from vheval.models.tiny import build_tiny
    from vheval.models.tokenizers import family_of
    from vheval.models.train.sum import SumTrainSettings, train_sum
    from vheval.models.types import Observation

    init = build_tiny("blip", tmp_path / "init", tokenizer=family, vocab_size=300,
                      texts=["I am in the kitchen. Near me: the fridge (closed)."] * 4)
    report = train_sum(SumTrainSettings(out=tmp_path / "sum", init=str(init), batch_size=4,
                                        loop=_loop(2)), progress=False)
    captioner = build_summarizer(f"blip={report.out}")
    assert family_of(captioner.tokenizer) == family
    image = Image.new("RGB", (384, 288), (90, 120, 30))
    (caption,) = captioner.summarize([Observation("e", 0, "first_person", image=image)])
    assert isinstance(caption, str)
