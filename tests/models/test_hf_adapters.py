"""The Hugging Face adapters end to end on tiny checkpoints: build -> save -> build_* -> predict.

The strongest check: a tiny model is overfitted on two examples with a plain torch loop, saved
with save_pretrained, and the adapter loaded from that folder must reproduce both targets
exactly (weights, tokenizer, template, image processor and decoding all on the real path).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("torch")
pytest.importorskip("transformers")

import torch
from PIL import Image

from vheval.errors import AdapterError, ConfigError
from vheval.models import (
    ActionRequest,
    Decoding,
    Observation,
    apm_input,
    build_predictor,
    build_summarizer,
    checkpoint_digest,
)
from vheval.models.threads import requested_threads, set_threads
from vheval.models.tiny import APM_ARCHS, SUM_ARCHS, build_tiny, train_tokenizer

pytestmark = pytest.mark.models

REQS = [
    ActionRequest("a", "env1", "Wash cup", "", "I am in the kitchen."),
    ActionRequest("b", "env1", "Watch TV", "", "I am near the sofa."),
]
PROGS = ["[WALK] <kitchen> (1.42)\n[GRAB] <cup> (1.2)", "[WALK] <sofa> (1.5)\n[SWITCHON] <tv> (1.4)"]
IMAGES = [Image.new("RGB", (40, 30), (220, 20, 20)), Image.new("RGB", (40, 30), (20, 20, 220))]
CAPTIONS = ["I am in the kitchen.", "Near me: the sofa (off)."]


@pytest.fixture(autouse=True, scope="module")
def _one_thread() -> Any:
    set_threads(1)
    yield
    set_threads(None)


def _overfit(arch: str, folder: Path, steps: int) -> None:
    """Train the tiny checkpoint in ``folder`` on the two examples and save it back."""
    from transformers import (
        AutoImageProcessor,
        AutoModelForImageTextToText,
        AutoModelForSeq2SeqLM,
        AutoTokenizer,
    )

    torch.manual_seed(0)
    tok = AutoTokenizer.from_pretrained(folder)
    if arch in APM_ARCHS:
        model = AutoModelForSeq2SeqLM.from_pretrained(folder)
        enc = tok([apm_input(r) for r in REQS], padding=True, return_tensors="pt",
                  return_token_type_ids=False)
        labels = tok(PROGS, padding=True, return_tensors="pt")["input_ids"]
        inputs: dict[str, Any] = dict(enc)
    else:
        model = AutoModelForImageTextToText.from_pretrained(folder)
        proc = AutoImageProcessor.from_pretrained(folder, backend="pil")
        ids = tok(CAPTIONS, padding=True, return_tensors="pt")
        labels = ids["input_ids"].clone()
        inputs = {"pixel_values": proc(images=IMAGES, return_tensors="pt")["pixel_values"]}
        if arch != "vision-encoder-decoder":
            inputs.update(input_ids=ids["input_ids"], attention_mask=ids["attention_mask"])
    labels[labels == tok.pad_token_id] = -100
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    model.eval()  # no dropout: this memorises two examples, it is not a training recipe
    for _ in range(steps):
        model(**inputs, labels=labels).loss.backward()
        opt.step()
        opt.zero_grad()
    model.save_pretrained(folder)


@pytest.fixture(scope="module")
def tiny_dirs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("tiny")
    texts = [apm_input(r) for r in REQS] + PROGS + CAPTIONS
    return {arch: build_tiny(arch, root / arch, texts=texts) for arch in SUM_ARCHS + APM_ARCHS}


def test_tokenizer_keeps_verbs_and_objects_whole_and_round_trips() -> None:
    tok = train_tokenizer(PROGS + CAPTIONS)
    pieces = tok.tokenize(PROGS[0])
    assert "\u2581[WALK]" in pieces and "\u2581<kitchen>" in pieces and "\u2581[GRAB]" in pieces
    for text in PROGS + CAPTIONS:
        assert tok.decode(tok(text)["input_ids"], skip_special_tokens=True) == text


@pytest.mark.parametrize("arch", SUM_ARCHS + APM_ARCHS)
def test_tiny_checkpoints_are_small_safetensors(arch: str, tiny_dirs: dict[str, Path]) -> None:
    folder = tiny_dirs[arch]
    weights = sorted(p.name for p in folder.iterdir() if "model" in p.name and "config" not in p.name)
    assert weights == ["model.safetensors"]
    assert (folder / "model.safetensors").stat().st_size < 1_500_000
    assert (folder / "preprocessor_config.json").is_file() == (arch in SUM_ARCHS)


def test_tiny_build_is_seeded(tmp_path: Path) -> None:
    a, b, c = (build_tiny("t5", tmp_path / n, seed=s) for n, s in (("a", 0), ("b", 0), ("c", 1)))
    assert checkpoint_digest(a) == checkpoint_digest(b) != checkpoint_digest(c)
    with pytest.raises(ConfigError):
        build_tiny("gpt9", tmp_path / "x")


@pytest.mark.parametrize("arch", APM_ARCHS)
def test_overfitted_apm_reproduces_its_targets(arch: str, tiny_dirs: dict[str, Path]) -> None:
    _overfit(arch, tiny_dirs[arch], steps=150)
    apm = build_predictor(f"{arch}={tiny_dirs[arch]}")
    assert apm.predict(REQS) == PROGS
    assert apm.describe()["checkpoint_digest"] == checkpoint_digest(tiny_dirs[arch])
    assert apm.predict([]) == []


@pytest.mark.parametrize("arch", SUM_ARCHS)
def test_overfitted_sum_reproduces_its_captions(arch: str, tiny_dirs: dict[str, Path]) -> None:
    _overfit(arch, tiny_dirs[arch], steps=100)
    sum_ = build_summarizer(f"{arch}={tiny_dirs[arch]}")
    obs = [Observation("e", i, "auto", image=im) for i, im in enumerate(IMAGES)]
    assert sum_.summarize(obs) == CAPTIONS
    # batch order does not matter
    assert sum_.summarize(obs[::-1]) == CAPTIONS[::-1]


def test_generic_hf_adapters_load_the_same_folders(tiny_dirs: dict[str, Path]) -> None:
    apm = build_predictor(f"hf={tiny_dirs['t5']}")
    assert apm.name == "hf" and len(apm.predict(REQS)) == 2
    sum_ = build_summarizer(f"hf={tiny_dirs['blip']}")
    assert len(sum_.summarize([Observation("e", 0, "auto", image=IMAGES[0])])) == 1


def test_sampling_is_seeded_per_input_and_beam_is_deterministic(tiny_dirs: dict[str, Path]) -> None:
    folder = tiny_dirs["roberta"]
    def sample(seed: int) -> Any:
        return build_predictor(f"roberta={folder}",
                               decoding=Decoding("sample", 1, 12, seed=seed, temperature=2.0))
    s0 = sample(0)
    both = s0.predict(REQS)
    assert both == sample(0).predict(REQS)
    assert s0.predict(REQS[1:]) == both[1:]  # independent of the batch it was in
    assert sample(1).predict(REQS) != both
    beam = build_predictor(f"roberta={folder}", decoding=Decoding("beam", 3, 12))
    assert beam.predict(REQS) == beam.predict(REQS)
    assert beam.describe()["decoding"]["num_beams"] == 3


def test_bert_warm_starts_from_a_plain_bert(tiny_dirs: dict[str, Path], tmp_path: Path) -> None:
    from transformers import AutoTokenizer, EncoderDecoderModel

    pair = EncoderDecoderModel.from_pretrained(tiny_dirs["bert"])
    pair.encoder.save_pretrained(tmp_path)
    AutoTokenizer.from_pretrained(tiny_dirs["bert"]).save_pretrained(tmp_path)
    apm = build_predictor(f"bert={tmp_path}", decoding=Decoding(max_new_tokens=5))
    assert apm.describe()["args"]["warm_start"] is True
    assert all(isinstance(t, str) for t in apm.predict(REQS))


def test_pickle_weights_need_allow_pickle(tiny_dirs: dict[str, Path], tmp_path: Path) -> None:
    from safetensors.torch import load_file

    for name in ("config.json", "generation_config.json", "tokenizer.json", "tokenizer_config.json"):
        (tmp_path / name).write_bytes((tiny_dirs["t5"] / name).read_bytes())
    torch.save(load_file(tiny_dirs["t5"] / "model.safetensors"), tmp_path / "pytorch_model.bin")
    with pytest.raises(AdapterError, match="allow-pickle"):
        build_predictor(f"t5={tmp_path}")
    apm = build_predictor(f"t5={tmp_path}", allow_pickle=True)
    assert apm.predict(REQS) == build_predictor(f"t5={tiny_dirs['t5']}").predict(REQS)


def test_captioner_without_image_and_bad_device(tiny_dirs: dict[str, Path]) -> None:
    sum_ = build_summarizer(f"git={tiny_dirs['git']}")
    with pytest.raises(AdapterError, match="needs an image"):
        sum_.summarize([Observation("e", 0, "auto")])
    corrupt = tiny_dirs["git"].parent / "corrupt.png"
    corrupt.write_bytes(b"\x89PNG not really")
    with pytest.raises(AdapterError, match="cannot read image"):
        sum_.summarize([Observation("e", 0, "auto", image_path=str(corrupt))])
    good = tiny_dirs["git"].parent / "good.png"
    IMAGES[0].save(good)
    assert sum_.summarize([Observation("e", 0, "auto", image_path=str(good))]) == \
        sum_.summarize([Observation("e", 0, "auto", image=IMAGES[0])])
    if not torch.cuda.is_available():
        with pytest.raises(AdapterError, match="CUDA is not available"):
            build_predictor(f"t5={tiny_dirs['t5']}", device="cuda")


def test_thread_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    assert torch.get_num_threads() == 1
    set_threads(None)
    monkeypatch.setenv("VHEVAL_THREADS", "2")
    assert requested_threads() == 2
    monkeypatch.setenv("VHEVAL_THREADS", "two")
    with pytest.raises(ConfigError):
        requested_threads()
    monkeypatch.delenv("VHEVAL_THREADS")
    set_threads(1)


def test_generation_errors_become_adapter_errors() -> None:
    from vheval.models import _hf

    def broken(rows: slice, kwargs: dict[str, Any]) -> Any:
        raise RuntimeError("shape mismatch")

    with pytest.raises(AdapterError, match="generation failed .*shape mismatch"):
        _hf.generate(broken, 2, Decoding(), [b"a", b"b"])
    assert _hf.generation_kwargs(Decoding("sample", seed=1, temperature=0.7)) == {
        "max_new_tokens": 64, "do_sample": True, "num_beams": 1, "temperature": 0.7,
        "top_k": 0, "top_p": 1.0}


def test_every_builtin_describes_itself_in_one_json_shape(tiny_dirs: dict[str, Path],
                                                          tmp_path: Path) -> None:
    import json

    from vheval.models import PREDICTORS, SUMMARIZERS

    jsonl = tmp_path / "s.jsonl"
    jsonl.write_text('{"episode_id": "a", "step": 0, "summary": "x"}\n')
    sum_args = {"precomputed": str(jsonl), "hf": str(tiny_dirs["blip"])}
    apm_args = {"hf": str(tiny_dirs["bart"])}
    built = [build_summarizer(f"{n}={sum_args.get(n, tiny_dirs.get(n, ''))}".rstrip("="))
             for n in SUMMARIZERS.names()]
    # openai needs a live endpoint (a model name and --base-url): tests/llm builds it
    built += [build_predictor(f"{n}={apm_args.get(n, tiny_dirs.get(n, ''))}".rstrip("="))
              for n in PREDICTORS.names() if n != "openai"]
    for model in built:
        d = model.describe()
        # image captioners also record their image processor (what the files made it do)
        extra = {"processor"} if hasattr(model, "processor") else set()
        assert set(d) == {"name", "args", "checkpoint_digest", "decoding"} | extra, model.name
        assert d["name"] == model.name and isinstance(d["checkpoint_digest"], str)
        json.dumps(d)


def test_card_grammar_constrains_decoding_to_scene_steps(tmp_path: Path) -> None:
    """A checkpoint whose training card declares a grammar decodes only well-formed steps over
    the request's scene objects (an untrained model, unconstrained, emits neither)."""
    from vheval.models.train.card import write_card
    from vheval.program.parser import parse_program

    scene = {"nodes": [{"id": 1, "class_name": "kitchen"}, {"id": 2, "class_name": "cup"}]}
    reqs = [ActionRequest(r.episode_id, r.env_id, r.task_title, r.description, r.summary,
                          graph=scene) for r in REQS]
    folder = build_tiny("bart", tmp_path / "bart",
                        texts=[apm_input(r) for r in REQS] + PROGS + ["<tv> <sofa> <sink>"])
    free = build_predictor(f"bart={folder}")
    unconstrained = free.predict(reqs)
    arities = {"WALK": [1], "GRAB": [1], "SWITCHON": [1]}
    write_card(folder, {"kind": "apm", "decoding": {"grammar": True, "arities": arities,
                                                    "navigation_verbs": ["WALK"],
                                                    "max_steps": None}})
    apm = build_predictor(f"bart={folder}")
    described = apm.describe()
    assert described["decoding"]["grammar"]["reached_rule"] is True
    assert "grammar" not in free.describe()["decoding"]
    assert described != free.describe()
    outputs = apm.predict(reqs)
    assert outputs != unconstrained
    for text in outputs:
        lines = [ln for ln in text.splitlines() if ln.strip()]
        assert lines, text
        steps = parse_program(text).steps
        assert len(steps) == len(lines), text  # every line is a step
        reached: set[str] = set()
        for step in steps:
            assert step.action in arities and len(step.args) in arities[step.action], text
            names = {a.name for a in step.args}
            assert names <= {"kitchen", "cup"}, text
            if step.action != "WALK":
                assert names <= reached, text
            reached |= names
