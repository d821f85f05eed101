"""The latent path with each sub-word tokenizer family (issue 14 x issue 12), end to end on tiny
models: a SUM and an APM of different families, the SUM trained through the frozen APM by IL
and REINFORCE (latent), the APM trained on the fine-tuned SUM by IL and REINFORCE (latent), and
``vheval run --coupling latent`` with the result."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from vheval.models.train.loop import LoopConfig

pytestmark = [pytest.mark.models, pytest.mark.slow]

#: (APM family, APM architecture, SUM family): every family on each side once
CASES = (("bpe", "bart", "wordpiece"), ("wordpiece", "bert", "unigram"),
         ("unigram", "t5", "bpe"))
CAPTIONS = ["I am in the kitchen. Near me: the fridge (closed), the cup.",
            "I am in the bedroom. Near me: the lamp (off), the book."]


def _loop(steps: int) -> LoopConfig:
    return LoopConfig(steps=steps, lr=1e-3, log_every=1, checkpoint_every=0)


@pytest.mark.parametrize(("apm_family", "arch", "sum_family"), CASES,
                         ids=[f"{c[1]}-{c[0]}+blip-{c[2]}" for c in CASES])
def test_latent_path_with_subword_tokenizers(apm_family: str, arch: str, sum_family: str,
                                             tmp_path: Path,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.models import build_predictor, build_summarizer
    from vheval.models.latent import PROJECTION_CARD
    from vheval.models.tiny import build_tiny
    from vheval.models.tokenizers import family_of
    from vheval.models.train.apm import ApmTrainSettings, train_apm
    from vheval.models.train.apm_on_sum import train_apm_on_sum
    from vheval.models.train.imitation import ImitationConfig
    from vheval.models.train.reinforce import ReinforceConfig
    from vheval.models.train.through_apm import ThroughApmSettings, train_sum_through_apm
    from vheval.pipeline import RunConfig, run

    sum0 = build_tiny("blip", tmp_path / "sum0", tokenizer=sum_family, vocab_size=300,
                      texts=CAPTIONS * 4)
    apm = train_apm(ApmTrainSettings(out=tmp_path / "apm", arch=arch, tokenizer=apm_family,
                                     vocab_size=300, loop=_loop(3),
                                     imitation=ImitationConfig(batch_size=8)), progress=False)
    apm_spec = f"{arch}={apm.out}"
    assert family_of(build_predictor(apm_spec).tokenizer) == apm_family

    def through(name: str, **kw: Any) -> Any:
        return train_sum_through_apm(ThroughApmSettings(
            out=tmp_path / name, apm=apm_spec, batch_size=2, samples=2, max_caption_tokens=8,
            loop=_loop(2), **kw), progress=False)

    sum_il = through("sum-il", init=str(sum0), objective="il", projection="linear")
    assert (sum_il.out / PROJECTION_CARD).is_file()
    sum_rl = through("sum-rl", init=str(sum_il.out), objective="reinforce", coupling="latent")
    for report in (sum_il, sum_rl):
        assert report.card["coupling"] == "latent" and report.card["projection"]["kind"] == "linear"
        assert family_of(build_summarizer(f"blip={report.out}").tokenizer) == sum_family
    assert {"reward_mean", "baseline", "greedy_reward"} <= set(sum_rl.card["curve"][-1])

    def on_sum(name: str, **kw: Any) -> Any:
        return train_apm_on_sum(ApmTrainSettings(
            out=tmp_path / name, arch=arch, loop=_loop(2), **kw),
            sum_spec=f"blip={sum_rl.out}", coupling="latent", progress=False)

    apm_il = on_sum("apm-il", tokenizer=apm_family, vocab_size=300,
                    imitation=ImitationConfig(batch_size=4))
    apm_rl = on_sum("apm-rl", init=str(apm_il.out), objective="reinforce",
                    reinforce=ReinforceConfig(batch_size=2, samples=2))
    for report in (apm_il, apm_rl):
        assert report.card["tokenizer"]["family"] == apm_family
        assert report.card["projection"]["from"] == "sum"  # the SUM's own, frozen
        assert report.card["decoding"]["grammar_version"] == 2
        assert set(report.card["final_validation"]) >= {"executable", "success"}
    assert {"reward_mean", "baseline"} <= set(apm_rl.card["curve"][-1])

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    result = run(RunConfig(sum=f"blip={sum_rl.out}", apm=f"{arch}={apm_rl.out}",
                           coupling="latent", limit=2, output=tmp_path / "run",
                           progress=False))
    assert result.scores["rows"]
    import json

    manifest = json.loads((result.run_dir / "manifest.json").read_text())
    assert "latent" in json.dumps(manifest.get("coupling"))
