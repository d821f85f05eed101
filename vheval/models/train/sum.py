"""``vheval train sum``: fine-tune a captioner (SUM) with cross-entropy on observation -> summary.

Pairs come from :func:`caption_examples` (the schematic renderer's view of each training
episode's initial state, captioned by its reference summary or the oracle summary). Images are
preprocessed once. The loss is token cross-entropy computed here from the logits (same label
smoothing for every architecture; BLIP's built-in loss hard-codes 0.1):

- ``blip`` / ``git``: causal text decoder over ``<s> caption </s>``; position t predicts t+1
  (GIT's logits also cover the image tokens, which are dropped);
- ``vision-encoder-decoder``: decoder input ``[start] caption``, labels ``caption </s>``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

from .card import versions, write_card
from .data import CaptionExample, SummarySource, caption_examples, data_hash, split_episodes
from .loop import LoopConfig, LoopResult, StepOutput, batch_indices, run_loop
from .seq2seq import encode_targets, special_ids, token_cross_entropy

if TYPE_CHECKING:
    import torch

    from vheval.data.episode import Episode

__all__ = [
    "SUM_ARCHS",
    "SumArch",
    "SumTrainReport",
    "SumTrainSettings",
    "benchmark_geometry",
    "caption_loss",
    "caption_step_fn",
    "train_sum",
    "word_f1",
]

SUM_ARCHS = ("blip", "git", "vision-encoder-decoder")
SumArch = Literal["blip", "git", "vision-encoder-decoder"]


@dataclass(frozen=True, slots=True)
class SumTrainSettings:
    """Everything ``vheval train sum`` takes (recorded in the card)."""

    out: Path
    """Output folder."""
    arch: SumArch = "blip"
    """``blip``, ``git`` or ``vision-encoder-decoder``."""
    init: str = "tiny"
    """``tiny`` or a checkpoint folder."""
    benchmark: str = "demo"
    """Benchmark name."""
    data: Path | None = None
    """Data root (None: default)."""
    view: str = "auto"
    """Camera mode of the rendered observations."""
    summaries: SummarySource = "oracle"
    """Caption targets: ``oracle`` summaries or the episodes' ``reference`` summaries."""
    image_size: tuple[int, int] = (384, 288)
    """Render size: the size ``vheval run`` renders observations at (the renderer's default),
    so training and inference images match before the processor resizes them."""
    batch_size: int = 8
    """Pairs per step."""
    label_smoothing: float = 0.0
    """Cross-entropy label smoothing."""
    max_caption_tokens: int = 96
    """Caption truncation (tokens)."""
    val_fraction: float = 0.25
    """Share of in-distribution episodes held out."""
    split_seed: int = 0
    """Seed of the held-out selection."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    """Optimiser settings."""

    def __post_init__(self) -> None:
        if self.arch not in SUM_ARCHS:
            raise ConfigError(f"unknown SUM architecture {self.arch!r}",
                              hint=f"choose one of: {', '.join(SUM_ARCHS)}")
        if self.batch_size < 1:
            raise ConfigError(f"batch_size must be >= 1, got {self.batch_size}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["out"], d["data"] = str(self.out), None if self.data is None else str(self.data)
        return d


@dataclass(frozen=True, slots=True)
class SumTrainReport:
    """What a finished SUM training run reports."""

    out: Path
    """The checkpoint folder."""
    card: dict[str, Any]
    """The card as written."""
    validation: dict[str, float]
    """Final validation metrics."""
    loop: LoopResult
    """Curve and timings."""


#: measured defaults on the demo (docs/design/training.md)
SUM_DEFAULTS = {"steps": 400, "lr": 3e-3, "batch_size": 8}


def sum_settings(
    out: Path,
    *,
    arch: str = "blip",
    init: str = "tiny",
    benchmark: str = "demo",
    data: Path | None = None,
    view: str = "auto",
    summaries: str = "oracle",
    steps: int | None = None,
    lr: float | None = None,
    batch_size: int | None = None,
    label_smoothing: float = 0.0,
    seed: int = 0,
    threads: int | None = 1,
) -> SumTrainSettings:
    """Settings from CLI-style options (unset ones take :data:`SUM_DEFAULTS`).

    Raises:
        ConfigError: an invalid choice.
    """
    if summaries not in ("oracle", "reference"):
        raise ConfigError(f"summaries must be oracle or reference, got {summaries!r}")
    loop = LoopConfig(steps=int(SUM_DEFAULTS["steps"] if steps is None else steps), lr=float(SUM_DEFAULTS["lr"] if lr is None else lr),
                      seed=seed, threads=threads, log_every=10, checkpoint_every=50)
    return SumTrainSettings(out=out, arch=arch, init=init,  # type: ignore[arg-type]
                            benchmark=benchmark, data=data, view=view,
                            summaries=summaries,  # type: ignore[arg-type]
                            batch_size=int(SUM_DEFAULTS["batch_size"] if batch_size is None else batch_size),
                            label_smoothing=label_smoothing, loop=loop)


def word_f1(hyp: str, ref: str) -> float:
    """Bag-of-words F1 (lower-cased whitespace tokens): a cheap validation signal, not a COCO
    metric (those live in ``vheval.metrics``)."""
    from collections import Counter

    h, r = Counter(hyp.lower().split()), Counter(ref.lower().split())
    common = sum((h & r).values())
    if not h or not r or not common:
        return 0.0
    p, rec = common / sum(h.values()), common / sum(r.values())
    return 2 * p * rec / (p + rec)


def caption_loss(arch: str, model: Any, tokenizer: Any, pixel_values: torch.Tensor,
                 captions: Sequence[str], *, label_smoothing: float = 0.0,
                 max_tokens: int = 96) -> torch.Tensor:
    """Token cross-entropy of ``captions`` given the images (see module docstring)."""
    if arch == "vision-encoder-decoder":
        ids = special_ids(model, tokenizer)
        dec, labels = encode_targets(tokenizer, captions, ids, max_length=max_tokens)
        logits = model(pixel_values=pixel_values, decoder_input_ids=dec).logits
        return token_cross_entropy(logits, labels, label_smoothing=label_smoothing)
    enc = tokenizer(list(captions), padding=True, truncation=True, max_length=max_tokens,
                    return_tensors="pt", return_token_type_ids=False)
    input_ids, mask = enc["input_ids"], enc["attention_mask"]
    logits = model(pixel_values=pixel_values, input_ids=input_ids,
                   attention_mask=mask).logits
    logits = logits[:, -input_ids.shape[1] :, :]  # GIT prepends the image tokens
    labels = input_ids[:, 1:].masked_fill(mask[:, 1:] == 0, -100)
    return token_cross_entropy(logits[:, :-1], labels, label_smoothing=label_smoothing)


def caption_step_fn(arch: str, model: Any, tokenizer: Any, pixel_values: torch.Tensor,
                    captions: Sequence[str], *, batch_size: int, seed: int,
                    label_smoothing: float = 0.0,
                    max_tokens: int = 96) -> Callable[[int], StepOutput]:
    """``step -> StepOutput`` over preprocessed images and their captions."""
    if len(captions) == 0:
        raise ConfigError("SUM training needs at least one image-caption pair")

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(captions), batch_size, i, seed)
        return StepOutput(caption_loss(arch, model, tokenizer, pixel_values[idx],
                                       [captions[j] for j in idx],
                                       label_smoothing=label_smoothing, max_tokens=max_tokens))

    return step


def _load(arch: str, folder: str | Path) -> Any:
    from vheval.models import hf_sum

    build = {"blip": hf_sum.build_blip, "git": hf_sum.build_git,
             "vision-encoder-decoder": hf_sum.build_vision_encoder_decoder}[arch]
    return build(str(folder), device="cpu", allow_pickle=False, trust_remote_code=False,
                 decoding=None)


def train_sum(
    settings: SumTrainSettings,
    *,
    episodes: Sequence[Episode] | None = None,
    graph_of: Callable[[Episode], Mapping[str, Any]] | None = None,
    geometry_of: Callable[[Episode], Mapping[str, Any] | None] | None = None,
    examples: tuple[Sequence[CaptionExample], Sequence[CaptionExample]] | None = None,
    progress: bool = True,
) -> SumTrainReport:
    """Train a SUM; write checkpoint, tokenizer, image processor and card to ``settings.out``.

    Args:
        settings: what to train.
        episodes: benchmark episodes (default: :func:`vheval.data.load_benchmark`).
        graph_of: episode -> initial graph (default: :func:`vheval.data.load_graph`).
        geometry_of: episode -> its environment's geometry graph (default, when the benchmark
            is loaded here: the benchmark's, as ``vheval run`` renders with).
        examples: (train, val) pairs given directly (skips rendering; for pre-rendered data).
        progress: show the progress bar.
    """
    import torch

    t0 = time.perf_counter()
    if settings.loop.threads:
        torch.set_num_threads(settings.loop.threads)
    if examples is None:
        if episodes is None:
            from vheval.data import load_benchmark

            bench = load_benchmark(settings.benchmark, data=settings.data)
            episodes = bench.episodes
            if geometry_of is None:
                geometry_of = benchmark_geometry(bench)

        splits = split_episodes(episodes, val_fraction=settings.val_fraction,
                                seed=settings.split_seed)
        split_record: dict[str, Any] | None = splits.record()
        train = caption_examples(splits.train, view=settings.view, summaries=settings.summaries,
                                 size=settings.image_size, graph_of=graph_of,
                                 geometry_of=geometry_of)
        val = caption_examples(splits.val, view=settings.view, summaries=settings.summaries,
                               size=settings.image_size, graph_of=graph_of,
                               geometry_of=geometry_of)
    else:
        train, val = list(examples[0]), list(examples[1])
        split_record = None  # examples given by the caller: its split, not ours
    captioner, info = _init(settings, train)
    model, tokenizer, processor = captioner.model, captioner.tokenizer, captioner.processor

    def pixels(items: Sequence[CaptionExample]) -> torch.Tensor:
        if not items:
            return torch.zeros(0)
        out: torch.Tensor = processor(images=[e.image.convert("RGB") for e in items],
                                      return_tensors="pt")["pixel_values"]
        return out

    train_px, val_px = pixels(train), pixels(val)
    train_caps = [e.caption for e in train]

    def evaluate() -> dict[str, float]:
        if not val:
            return {}
        loss = float(caption_loss(settings.arch, model, tokenizer, val_px,
                                  [e.caption for e in val],
                                  max_tokens=settings.max_caption_tokens))
        from vheval.models.types import Observation

        hyps = captioner.summarize([Observation(e.episode_id, e.step, e.view, e.image)
                                    for e in val])
        f1 = sum(word_f1(h, e.caption) for h, e in zip(hyps, val, strict=True)) / len(val)
        return {"val_loss": loss, "word_f1": f1, "distinct_outputs": float(len(set(hyps))),
                "n": float(len(val))}

    step_fn = caption_step_fn(settings.arch, model, tokenizer, train_px, train_caps,
                              batch_size=settings.batch_size, seed=settings.loop.seed,
                              label_smoothing=settings.label_smoothing,
                              max_tokens=settings.max_caption_tokens)
    fingerprint = {"settings": {k: v for k, v in settings.to_dict().items() if k != "out"},
                   "data": data_hash(train), "init": info}
    result = run_loop(model, step_fn, settings.loop, out=settings.out, fingerprint=fingerprint,
                      evaluate=evaluate if val else None, progress=progress,
                      description=f"train sum {settings.arch}")
    final = result.final_validation
    model.save_pretrained(settings.out, safe_serialization=True)
    tokenizer.save_pretrained(settings.out)
    processor.save_pretrained(settings.out)
    card = {
        "kind": "sum", "arch": settings.arch, "objective": "ce", "regime": "fine-tuned",
        "init": info, "settings": settings.to_dict(), "seed": settings.loop.seed,
        "data": {"benchmark": settings.benchmark, "hash": data_hash(train), "n_train": len(train),
                 "n_val": len(val), "view": settings.view, "summaries": settings.summaries,
                 "render": {"size": list(settings.image_size),
                            "geometry": examples is None and geometry_of is not None},
                 "split": split_record},
        "curve": result.curve, "validation": result.validation, "final_validation": final,
        "resumed_from_step": result.resumed_from,
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(),
    }
    write_card(settings.out, card)
    return SumTrainReport(settings.out, card, final, result)


def benchmark_geometry(bench: Any) -> Callable[[Episode], Mapping[str, Any] | None]:
    """``episode -> geometry graph or None`` from the benchmark's environments, loaded once per
    environment (what ``vheval run`` passes to the renderer)."""
    from vheval.data import load_graph

    cache: dict[str, Mapping[str, Any] | None] = {}

    def geometry_of(ep: Episode) -> Mapping[str, Any] | None:
        if ep.env_id not in cache:
            info = (getattr(bench, "envs", {}) or {}).get(ep.env_id)
            geo = None if info is None else getattr(info, "geometry", None)
            cache[ep.env_id] = None if geo is None else load_graph(geo)
        return cache[ep.env_id]

    return geometry_of


def _init(settings: SumTrainSettings, train: Sequence[CaptionExample]) -> tuple[Any, dict[str, Any]]:
    if settings.init != "tiny":
        return _load(settings.arch, settings.init), {"checkpoint": settings.init}
    from vheval.models.tiny import build_tiny

    with tempfile.TemporaryDirectory(prefix="vheval-tiny-") as tmp:
        folder = build_tiny(settings.arch, Path(tmp), texts=[e.caption for e in train],
                            seed=settings.loop.seed)
        captioner = _load(settings.arch, folder)
    return captioner, {"checkpoint": "tiny", "seed": settings.loop.seed}
