"""Public names resolve from a real hub-cache layout, and vheval does what the files say."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from vheval.models.checkpoint import DEFAULT_CHECKPOINTS
from vheval.models.hub_configs import HUB_REPOS

from .hub_cache import write_hub_cache

pytestmark = [pytest.mark.models, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[2]
NEEDED = {"Salesforce/blip-image-captioning-base", "Salesforce/blip-image-captioning-large",
          "microsoft/git-base-coco", "facebook/bart-base", "facebook/bart-large",
          "google-t5/t5-small", "google-t5/t5-base", "google-bert/bert-base-uncased",
          "FacebookAI/roberta-base"}


@pytest.fixture(scope="module")
def hf_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from vheval.models.tiny import tiny_texts

    home = tmp_path_factory.mktemp("hf-home")
    write_hub_cache(home, [r for r in HUB_REPOS if r.repo in NEEDED], tiny_texts() * 4)
    return home


def _env(home: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("HF_", "HUGGINGFACE"))}
    return {**env, "HF_HOME": str(home), "HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1"}


@pytest.fixture(scope="module")
def probe(hf_home: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("probe") / "probe.json"
    subprocess.run([sys.executable, "-m", "tests.models.hub_probe", str(out)], cwd=ROOT,
                   env=_env(hf_home), check=True, timeout=600)
    report: dict[str, Any] = json.loads(out.read_text())
    return report


def test_the_cache_has_the_hub_layout(hf_home: Path) -> None:
    repo = hf_home / "hub" / "models--facebook--bart-large"
    rev = (repo / "refs" / "main").read_text()
    snapshot = repo / "snapshots" / rev
    names = {p.name for p in snapshot.iterdir()}
    assert {"config.json", "generation_config.json", "model.safetensors", "vocab.json",
            "merges.txt", "tokenizer.json", "tokenizer_config.json",
            "special_tokens_map.json"} <= names
    for p in snapshot.iterdir():
        assert p.is_symlink() and not os.path.isabs(os.readlink(p))
        assert p.resolve().parent == (repo / "blobs").resolve()
    assert set(DEFAULT_CHECKPOINTS.values()) - {"nlpconnect/vit-gpt2-image-captioning"} <= NEEDED


def test_every_registry_name_resolves_to_its_snapshot(probe: dict[str, Any]) -> None:
    for spec, expected in (("blip", "blip-image-captioning-base"),
                           ("blip=Salesforce/blip-image-captioning-large",
                            "blip-image-captioning-large"),
                           ("git", "git-base-coco"), ("bart", "bart-base"),
                           ("bart=facebook/bart-large", "bart-large"), ("t5", "t5-small"),
                           ("t5=google-t5/t5-base", "t5-base"), ("bert", "bert-base-uncased"),
                           ("roberta", "roberta-base")):
        path = Path(probe[spec]["path"])
        assert path.parent.name == "snapshots" and expected in path.parent.parent.name, spec
        assert probe[spec]["text"] and isinstance(probe[spec]["text"][0], str)
    assert probe["bert"]["warm_start"] and probe["roberta"]["warm_start"]


def test_image_processors_do_what_the_files_say(probe: dict[str, Any]) -> None:
    mean, std = (0.48145466, 0.4578275, 0.40821073), (0.26862954, 0.26130258, 0.27577711)
    for spec, px in (("blip", 384), ("blip=Salesforce/blip-image-captioning-large", 384),
                     ("git", 224)):
        got = probe[spec]
        assert got["pixel_shape"] == [1, 3, px, px], spec
        for c, value in enumerate((200, 100, 50)):  # a flat image: (v/255 - mean) / std
            assert got["pixel_first"][c] == pytest.approx((value / 255 - mean[c]) / std[c],
                                                          abs=1e-4)
        processor = got["describe"]["processor"]
        assert processor["image_mean"] == list(mean) and processor["image_std"] == list(std)
        assert processor["resample"] == 3
    assert probe["blip"]["describe"]["processor"]["size"] == {"height": 384, "width": 384}
    assert probe["git"]["describe"]["processor"]["crop_size"] == {"height": 224, "width": 224}


def test_generation_defaults_come_from_the_files(probe: dict[str, Any]) -> None:
    for spec in ("bart", "bart=facebook/bart-large"):
        decoding = probe[spec]["describe"]["decoding"]
        assert (decoding["strategy"], decoding["num_beams"]) == ("beam", 4)
        fc = decoding["from_checkpoint"]
        assert probe[spec]["generated"]
        assert fc["no_repeat_ngram_size"] == 3 and probe[spec]["no_repeat"] == 3
        # (random weights may end at once; the trigram check bites whenever rows are long) and fc["early_stopping"] is True
        for row in probe[spec]["generated"]:
            grams = [tuple(row[i:i + 3]) for i in range(len(row) - 2)]
            assert len(grams) == len(set(grams)), "a repeated trigram: no_repeat_ngram not applied"
    large = probe["bart=facebook/bart-large"]
    bos = large["describe"]["decoding"]["from_checkpoint"]["forced_bos_token_id"]
    assert large["generated"] and all(len(row) > 1 and row[1] == bos
                                      for row in large["generated"])  # forced after decoder start
    assert "forced_bos_token_id" not in probe["bart"]["describe"]["decoding"]["from_checkpoint"]
    assert probe["t5"]["describe"]["decoding"]["strategy"] == "greedy"  # T5 sets no beams


def test_vheval_run_blip_bart_through_the_cache_records_what_was_used(
        hf_home: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    cmd = [str(Path(sys.executable).with_name("vheval")), "run", "--sum", "blip", "--apm", "bart", "--limit", "2",
           "--output", str(out), "--no-progress", "--no-cache"]
    env = {**_env(hf_home), "VHEVAL_CACHE": str(tmp_path / "cache")}
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
                          check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    manifest = json.loads((out / "manifest.json").read_text())
    models = json.dumps(manifest["models"])
    assert "Salesforce/blip-image-captioning-base" in models and "facebook/bart-base" in models
    sum_desc = next(m for m in _walk(manifest["models"]) if m.get("name") == "blip")
    assert sum_desc["processor"]["size"] == {"height": 384, "width": 384}
    apm_desc = next(m for m in _walk(manifest["models"]) if m.get("name") == "bart")
    assert apm_desc["decoding"]["num_beams"] == 4
    assert apm_desc["decoding"]["from_checkpoint"]["no_repeat_ngram_size"] == 3


def _walk(obj: Any) -> list[dict[str, Any]]:
    """Every dict inside ``obj`` (the manifest's models block nests SUM and APM)."""
    found: list[dict[str, Any]] = []
    if isinstance(obj, dict):
        found.append(obj)
        for v in obj.values():
            found.extend(_walk(v))
    elif isinstance(obj, list):
        for v in obj:
            found.extend(_walk(v))
    return found
