"""SUM cross-entropy: each tiny captioner's loss falls and it learns image-dependent captions."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.models.train.data import CaptionExample
from vheval.models.train.loop import LoopConfig
from vheval.models.train.sum import SumTrainSettings, train_sum, word_f1

pytestmark = pytest.mark.models


def _pairs() -> list[CaptionExample]:
    from PIL import Image

    colours = {"red": (220, 30, 30), "blue": (30, 30, 220), "green": (30, 200, 30)}
    return [CaptionExample(f"ep-{name}", 0, "auto", Image.new("RGB", (48, 48), rgb),
                           f"I am in the {name} room.")
            for name, rgb in colours.items()]


def test_word_f1() -> None:
    assert word_f1("the red room", "the red room") == 1.0
    assert word_f1("a b", "c d") == 0.0
    assert word_f1("a b", "a c") == pytest.approx(0.5)


@pytest.mark.parametrize("arch", ["blip", "git", "vision-encoder-decoder"])
def test_caption_training_learns_image_dependent_captions(arch: str, tmp_path: Path) -> None:
    pairs = _pairs()
    settings = SumTrainSettings(out=tmp_path / arch, arch=arch,  # type: ignore[arg-type]
                                batch_size=3, loop=LoopConfig(steps=60, lr=5e-3, log_every=10))
    report = train_sum(settings, examples=(pairs, pairs), progress=False)
    curve = report.loop.curve
    assert curve[-1]["loss"] < 0.5 * curve[0]["loss"]
    assert report.validation["word_f1"] > 0.9
    assert report.validation["distinct_outputs"] == 3.0
    assert (tmp_path / arch / "model.safetensors").is_file()
    card = report.card
    assert card["kind"] == "sum" and card["arch"] == arch and card["data"]["hash"].startswith("sha256:")

    # the folder loads through the inference adapter, as `vheval run --sum ARCH=DIR` does
    from vheval.models import build_summarizer
    from vheval.models.types import Observation

    sum_model = build_summarizer(f"{arch}={tmp_path / arch}")
    texts = sum_model.summarize([Observation(p.episode_id, 0, "auto", p.image) for p in pairs])
    assert texts == [p.caption for p in pairs]


def test_caption_pairs_render_the_demo_benchmark(tmp_path: Path) -> None:
    settings = SumTrainSettings(out=tmp_path, arch="blip", batch_size=4,
                                loop=LoopConfig(steps=2, log_every=1))
    report = train_sum(settings, progress=False)
    from vheval.data import load_benchmark
    from vheval.models.train.data import split_episodes

    splits = split_episodes(load_benchmark("demo").episodes)
    data = report.card["data"]
    assert (data["n_train"], data["n_val"]) == (len(splits.train), len(splits.val))
    assert data["view"] == "auto"
    # rendered like `vheval run` renders: its size, the benchmark geometry
    assert data["render"] == {"size": [384, 288], "geometry": True}
    assert 0.0 <= report.validation["word_f1"] <= 1.0
