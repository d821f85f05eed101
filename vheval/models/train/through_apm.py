"""``vheval train sum --apm NAME=CKPT``: fine-tune a SUM through a frozen APM (the seed method).

Two objectives, both warm-started from a captioning-CE SUM (``--init DIR``):

- ``il`` (``--coupling latent`` only): the SUM decodes its caption (greedy, no gradient), its
  last decoder hidden states over those tokens pass through the projection into the frozen
  APM's ``inputs_embeds`` (:mod:`vheval.models.latent`), and the loss is the APM's token
  cross-entropy on the gold program. Gradients reach the SUM (decoder, and the vision encoder
  through cross-attention) and the projection; the APM's weights are frozen (``requires_grad``
  off, eval mode, not in the optimiser). ``--coupling text`` is refused: the APM would read a
  sampled caption, which is discrete, so no gradient reaches the SUM (no straight-through or
  Gumbel estimator is offered).
- ``reinforce`` (``--coupling text`` or ``latent``): per observation the SUM samples ``k``
  captions (ancestral, full softmax), the frozen APM decodes one program from each (greedy, the
  grammar of its card), the interpreter rewards it (exec / success / gcr, as for the APM), and
  ``-(1/k) sum_i (r_i - b) log P_SUM(caption_i | image)`` is minimised with ``b`` the reward of
  the greedy caption (self-critical) or the mean of the k. Logged per step: ``reward_mean``,
  ``reward_std``, ``baseline``, ``greedy_reward``. With latent coupling the projection (from the
  init SUM, or the identity at equal widths) is frozen: the reward is not differentiable.

The output folder is a normal SUM checkpoint (``vheval run --sum blip=DIR``) plus, for latent
coupling, the projection; its card records ``coupling`` and ``trained_through_apm``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from vheval.errors import ConfigError

from .card import read_card, versions, write_card
from .data import apm_examples, caption_examples, data_hash, split_episodes
from .evaluate import episode_contexts, score_programs
from .loop import LoopConfig, StepOutput, batch_indices, run_loop
from .reinforce import BaselineKind, RewardKind, interpreter_reward, reinforce_loss
from .seq2seq import encode_targets, special_ids, token_cross_entropy
from .sum import SumTrainReport, benchmark_geometry, word_f1

if TYPE_CHECKING:
    import torch

    from vheval.data.episode import Episode
    from vheval.models.types import ActionRequest

__all__ = [
    "THROUGH_DEFAULTS",
    "ThroughApmSettings",
    "apm_label",
    "caption_logprob",
    "through_settings",
    "train_sum_through_apm",
]

#: measured on the demo (docs/design/training.md, "SUM trained through a frozen APM")
THROUGH_DEFAULTS = {"il": {"steps": 200, "lr": 1e-3, "batch_size": 8},
                    "reinforce": {"steps": 100, "lr": 5e-4, "batch_size": 8}}
#: the name a trained projection is registered under on the model being trained, so that the
#: loop's checkpoint-last saves and resumes it (removed before the final save)
PROJECTION_MODULE = "vheval_latent_projection"


@dataclass(frozen=True, slots=True)
class ThroughApmSettings:
    """Everything ``vheval train sum --apm ...`` takes (recorded in the card)."""

    out: Path
    """Output folder."""
    apm: str
    """The frozen APM, ``NAME=CKPT`` (e.g. ``bert=bundled:apm-bert-il``)."""
    init: str
    """The captioning-CE SUM to start from (a checkpoint folder or ``bundled:NAME``)."""
    arch: str = "blip"
    """SUM architecture: ``blip``, ``git`` or ``vision-encoder-decoder``."""
    objective: Literal["il", "reinforce"] = "il"
    """``il`` (APM cross-entropy through the latent path) or ``reinforce`` (interpreter reward)."""
    coupling: Literal["text", "latent"] = "latent"
    """How the APM reads the SUM (``vheval.models.latent``)."""
    projection: Literal["auto", "linear", "identity"] = "auto"
    """Latent projection when the init SUM has none: ``auto`` = identity at equal widths."""
    benchmark: str = "demo"
    """Benchmark name."""
    data: Path | None = None
    """Data root."""
    view: str = "auto"
    """Camera mode of the rendered observations."""
    image_size: tuple[int, int] = (384, 288)
    """Render size (as ``vheval run``)."""
    batch_size: int = 8
    """Observations per step."""
    samples: int = 4
    """REINFORCE: captions sampled per observation (k)."""
    baseline: BaselineKind = "mean"
    """REINFORCE baseline: ``greedy`` (self-critical) or ``mean`` of the k rewards."""
    reward: RewardKind = "exec"
    """REINFORCE reward: ``exec``, ``success`` or ``gcr``."""
    temperature: float = 1.0
    """REINFORCE sampling temperature."""
    max_caption_tokens: int = 40
    """Longest decoded caption (the SUM adapter's default)."""
    label_smoothing: float = 0.0
    """IL: APM cross-entropy label smoothing."""
    val_fraction: float = 0.25
    """Share of in-distribution episodes held out."""
    split_seed: int = 0
    """Seed of the held-out selection."""
    loop: LoopConfig = field(default_factory=LoopConfig)
    """Optimiser settings."""

    def __post_init__(self) -> None:
        from .sum import SUM_ARCHS

        if self.arch not in SUM_ARCHS:
            raise ConfigError(f"unknown SUM architecture {self.arch!r}",
                              hint=f"choose one of: {', '.join(SUM_ARCHS)}")
        if self.objective not in ("il", "reinforce"):
            raise ConfigError(f"objective must be il or reinforce, got {self.objective!r}")
        if self.coupling not in ("text", "latent"):
            raise ConfigError(f"coupling must be text or latent, got {self.coupling!r}")
        if self.objective == "il" and self.coupling == "text":
            raise ConfigError(
                "--objective il --coupling text cannot train the SUM: the APM would read the "
                "caption the SUM sampled, a sequence of discrete tokens, so the APM's loss has "
                "no gradient with respect to the SUM (no straight-through or Gumbel estimator "
                "is implemented)",
                hint="use --coupling latent (hidden states into the APM), or --objective "
                "reinforce (interpreter reward, works with text coupling)")
        if self.init == "tiny":
            raise ConfigError("training a SUM through an APM warm-starts from a captioning SUM",
                              hint="train one first (vheval train sum --out DIR) and pass "
                              "--init DIR (or --init bundled:sum-blip)")
        if self.samples < 1 or (self.baseline == "mean" and self.samples < 2):
            raise ConfigError(f"samples must be >= 1 (>= 2 with the mean baseline), got "
                              f"{self.samples}")
        if self.baseline not in ("greedy", "mean"):
            raise ConfigError(f"baseline must be greedy or mean, got {self.baseline!r}")
        if self.reward not in ("exec", "success", "gcr"):
            raise ConfigError(f"reward must be exec, success or gcr, got {self.reward!r}")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["out"], d["data"] = str(self.out), None if self.data is None else str(self.data)
        return d


def through_settings(out: Path, *, apm: str | None, init: str, arch: str = "blip",
                     objective: str = "il", coupling: str = "latent", projection: str = "auto",
                     benchmark: str = "demo", data: Path | None = None, view: str = "auto",
                     steps: int | None = None, lr: float | None = None,
                     batch_size: int | None = None, samples: int = 4,
                     baseline: str = "mean", reward: str = "exec", seed: int = 0,
                     threads: int | None = 1) -> ThroughApmSettings:
    """Settings from CLI-style options (unset ones take :data:`THROUGH_DEFAULTS`).

    Raises:
        ConfigError: ``--objective ce`` with an APM, il/reinforce without one, bad choices.
    """
    if objective == "ce":
        raise ConfigError("--apm trains the SUM through a frozen APM, which needs --objective "
                          "il or reinforce (ce is captioning cross-entropy, no APM involved)")
    if objective not in THROUGH_DEFAULTS:
        raise ConfigError(f"objective must be ce, il or reinforce, got {objective!r}")
    if not apm:
        raise ConfigError(f"--objective {objective} trains the SUM through a frozen APM",
                          hint="pass --apm NAME=CKPT (e.g. --apm bert=bundled:apm-bert-il)")
    base = {"beam-mean": "mean", "mean": "mean", "greedy": "greedy"}.get(baseline)
    if base is None:
        raise ConfigError(f"baseline must be greedy or beam-mean, got {baseline!r}")
    defaults = THROUGH_DEFAULTS[objective]
    loop = LoopConfig(steps=int(defaults["steps"] if steps is None else steps), lr=float(defaults["lr"] if lr is None else lr),
                      seed=seed, threads=threads, log_every=10, checkpoint_every=50)
    return ThroughApmSettings(
        out=out, apm=apm, init=init, arch=arch, objective=objective,  # type: ignore[arg-type]
        coupling=coupling, projection=projection,  # type: ignore[arg-type]
        benchmark=benchmark, data=data, view=view,
        batch_size=int(defaults["batch_size"] if batch_size is None else batch_size), samples=samples,
        baseline=base, reward=reward, loop=loop)  # type: ignore[arg-type]


def apm_label(spec: str) -> str:
    """How a card names the APM a SUM was trained through: ``bundled:NAME`` for a bundled
    checkpoint (also when given as a path into ``checkpoints/``), else the spec's argument."""
    from vheval.models.checkpoint import BUNDLED_PREFIX
    from vheval.paths import BUNDLED_CHECKPOINTS

    _, _, arg = spec.partition("=")
    if not arg or arg.startswith(BUNDLED_PREFIX):
        return arg or spec
    try:
        rel = Path(arg).resolve().relative_to(Path(BUNDLED_CHECKPOINTS).resolve())
    except ValueError:
        return arg
    return BUNDLED_PREFIX + rel.as_posix() if len(rel.parts) == 1 else arg


def caption_logprob(arch: str, model: Any, tokenizer: Any, pixel_values: torch.Tensor,
                    tokens: Sequence[Sequence[int]], ended: Sequence[bool]) -> torch.Tensor:
    """``log P(caption | image)`` per row (with gradient): the SUM's teacher-forced scores of
    ``tokens`` and, where the sample ended, of the end token."""
    import torch

    from vheval.models.latent import _start_id

    start, eos = _start_id(model, tokenizer, arch), int(tokenizer.eos_token_id)
    pad = tokenizer.pad_token_id if tokenizer.pad_token_id is not None else 0
    rows = [[start, *t, *([eos] if e else [])] for t, e in zip(tokens, ended, strict=True)]
    width = max(len(r) for r in rows)
    ids = torch.full((len(rows), width), int(pad), dtype=torch.long)
    mask = torch.zeros((len(rows), width), dtype=torch.long)
    for i, r in enumerate(rows):
        ids[i, : len(r)] = torch.tensor(r, dtype=torch.long)
        mask[i, : len(r)] = 1
    if arch == "vision-encoder-decoder":
        logits = model(pixel_values=pixel_values, decoder_input_ids=ids,
                       decoder_attention_mask=mask).logits
    else:
        logits = model(pixel_values=pixel_values, input_ids=ids, attention_mask=mask).logits
        logits = logits[:, -width:, :]  # GIT prepends the image tokens
    logp = torch.log_softmax(logits[:, :-1].float(), dim=-1).gather(
        2, ids[:, 1:].unsqueeze(-1)).squeeze(-1)
    return (logp * mask[:, 1:]).sum(dim=1)


@dataclass(slots=True)
class _Pair:
    """The trained SUM, its projection and the frozen APM, with the decode-and-predict path."""

    arch: str
    captioner: Any
    apm: Any
    projection: Any
    coupling: str
    max_tokens: int

    def generate(self, pixels: torch.Tensor, *, sample: bool = False,
                 temperature: float = 1.0) -> tuple[list[list[int]], list[bool]]:
        """Caption tokens (no gradient, dropout off) and whether each ended with eos."""
        import torch

        from vheval.models.latent import caption_token_ids

        model, tok = self.captioner.model, self.captioner.tokenizer
        was = model.training
        model.eval()
        kwargs: dict[str, Any] = {"max_new_tokens": self.max_tokens, "num_beams": 1,
                                  "do_sample": sample}
        if sample:
            kwargs.update(temperature=temperature, top_k=0, top_p=1.0)
        with torch.no_grad():
            seqs = model.generate(pixel_values=pixels, **kwargs)
        model.train(was)
        eos = int(tok.eos_token_id)
        ended = [eos in [int(t) for t in row[1:]] for row in seqs]
        return caption_token_ids(seqs, model=model, tokenizer=tok), ended

    def latents(self, pixels: torch.Tensor, tokens: Sequence[Sequence[int]]) -> list[Any]:
        from vheval.models.latent import caption_hidden, latent_vectors

        cap = self.captioner
        hidden, mask = caption_hidden(self.arch, cap.model, cap.tokenizer, pixels, tokens)
        return latent_vectors(self.projection, hidden, mask)

    def programs(self, pixels: torch.Tensor, tokens: Sequence[Sequence[int]],
                 requests: Sequence[ActionRequest]) -> list[str]:
        """The frozen APM's programs for these captions (no gradient)."""
        import torch

        if self.coupling == "text":
            texts = self.captioner.tokenizer.batch_decode(
                [list(t) for t in tokens], skip_special_tokens=True)
            reqs = [replace(r, summary=t.strip()) for r, t in zip(requests, texts, strict=True)]
            return list(self.apm.predict(reqs))
        was = self.captioner.model.training
        self.captioner.model.eval()
        with torch.no_grad():
            lat = self.latents(pixels, tokens)
            out = list(self.apm.predict_embeds(list(requests), lat))
        self.captioner.model.train(was)
        return out


def _load_pair(settings: ThroughApmSettings) -> tuple[_Pair, dict[str, Any]]:
    from vheval.models import build_predictor, build_summarizer
    from vheval.models.latent import (
        PROJECTION_CARD,
        apm_width,
        load_projection,
        make_projection,
        sum_width,
    )

    captioner: Any = build_summarizer(f"{settings.arch}={settings.init}")
    apm: Any = build_predictor(settings.apm)
    if not hasattr(apm, "predict_embeds") or not hasattr(apm, "model"):
        raise ConfigError(f"--apm {settings.apm!r} is not a neural seq2seq APM",
                          hint="use bart/t5/bert/roberta=CHECKPOINT")
    for p in apm.model.parameters():
        p.requires_grad_(False)
    apm.model.eval()
    init_dir = captioner.checkpoint.path
    proj: Any = None
    proj_info: dict[str, Any] | None = None
    if settings.coupling == "latent":
        d_sum, d_apm = sum_width(captioner.model), apm_width(apm.model)
        if (init_dir / PROJECTION_CARD).is_file():
            proj, origin = load_projection(init_dir), "init"
        elif settings.objective == "reinforce" and d_sum != d_apm:
            raise ConfigError(
                f"REINFORCE with --coupling latent keeps the projection frozen, and {init_dir} "
                f"has none while the widths differ ({d_sum} vs {d_apm})",
                hint="start from a SUM trained with --objective il --coupling latent")
        else:
            proj, origin = make_projection(d_sum, d_apm, settings.projection,
                                           seed=settings.loop.seed), "new"
        proj_info = {"kind": type(proj).__name__.lower(), "from": origin}
    init_card = read_card(init_dir) or {}
    info = {"checkpoint": settings.init, "digest": captioner.checkpoint.digest,
            "objective": init_card.get("objective"),
            "data_hash": (init_card.get("data") or {}).get("hash"),
            "apm_digest": apm.checkpoint.digest, "projection": proj_info}
    return _Pair(settings.arch, captioner, apm, proj, settings.coupling,
                 settings.max_caption_tokens), info


def train_sum_through_apm(settings: ThroughApmSettings, *,
                          episodes: Sequence[Episode] | None = None,
                          progress: bool = True) -> SumTrainReport:
    """Train a SUM through a frozen APM; write checkpoint (+ projection) and card.

    Raises:
        ConfigError: bad settings (see :class:`ThroughApmSettings`), no training data.
        TrainingDiverged: NaN/inf loss.
    """
    import torch

    from vheval.data import load_benchmark, load_graph
    from vheval.models.latent import projection_digest, save_projection
    from vheval.models.types import ActionRequest

    t0 = time.perf_counter()
    if settings.loop.threads:
        torch.set_num_threads(settings.loop.threads)
    bench = load_benchmark(settings.benchmark, data=settings.data)
    all_eps = list(episodes if episodes is not None else bench.episodes)
    geometry_of = benchmark_geometry(bench)
    splits = split_episodes(all_eps, val_fraction=settings.val_fraction,
                            seed=settings.split_seed)
    if not splits.train:
        raise ConfigError("the benchmark has no in-distribution episodes to train on")
    pair, info = _load_pair(settings)
    model, tok = pair.captioner.model, pair.captioner.tokenizer
    graphs = {e.id: load_graph(e.graph) for e in all_eps}

    def graph_of(e: Episode) -> Mapping[str, Any]:
        return graphs[e.id]

    def prepared(eps: Sequence[Episode]) -> tuple[Any, list[Any], list[Any], list[Any]]:
        caps = caption_examples(eps, view=settings.view, size=settings.image_size,
                                graph_of=graph_of, geometry_of=geometry_of)
        ex = apm_examples(eps, graph_of=graph_of)
        reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description, "", (), "program",
                              dict(graphs[e.id])) for e in eps]
        px = (pair.captioner.processor(images=[c.image.convert("RGB") for c in caps],
                                       return_tensors="pt")["pixel_values"]
              if caps else torch.zeros(0))
        return px, caps, ex, reqs

    train_px, train_caps, train_ex, train_reqs = prepared(splits.train)
    val_px, val_caps, val_ex, val_reqs = prepared(splits.val)
    val_ctx = episode_contexts(splits.val, graph_of)

    def evaluate() -> dict[str, float]:
        if not val_caps:
            return {}
        tokens, _ = pair.generate(val_px)
        programs = pair.programs(val_px, tokens, val_reqs)
        captions = [t.strip() for t in tok.batch_decode(tokens, skip_special_tokens=True)]
        out = score_programs(val_ex, programs, val_ctx)
        out["caption_word_f1"] = sum(word_f1(h, c.caption) for h, c in
                                     zip(captions, val_caps, strict=True)) / len(val_caps)
        out["distinct_captions"] = float(len(set(captions)))
        return out

    params = [p for p in model.parameters()]
    if settings.objective == "il":
        if pair.projection is not None:
            model.add_module(PROJECTION_MODULE, pair.projection)  # saved in checkpoint-last (resume)
        params = list(model.parameters())
        step_fn = _il_step(settings, pair, train_px, train_ex, train_reqs)
    else:
        contexts = episode_contexts(splits.train, graph_of)
        step_fn = _reinforce_step(settings, pair, train_px, train_ex, train_reqs,
                                  interpreter_reward(settings.reward, contexts))
        if pair.projection is not None:
            for p in pair.projection.parameters():
                p.requires_grad_(False)
    fingerprint = {"settings": {k: v for k, v in settings.to_dict().items() if k != "out"},
                   "data": data_hash(train_caps), "init": info}
    try:
        result = run_loop(model, step_fn, settings.loop, out=settings.out,
                          fingerprint=fingerprint, evaluate=evaluate if val_caps else None,
                          progress=progress, parameters=params,
                          description=f"train sum {settings.arch} through "
                          f"{apm_label(settings.apm)} ({settings.objective}, "
                          f"{settings.coupling})")
    finally:
        if hasattr(model, PROJECTION_MODULE):
            delattr(model, PROJECTION_MODULE)
    final = result.final_validation
    model.save_pretrained(settings.out, safe_serialization=True)
    tok.save_pretrained(settings.out)
    pair.captioner.processor.save_pretrained(settings.out)
    projection = None
    if pair.projection is not None:
        save_projection(pair.projection, settings.out,
                        extra={"trained_through_apm": apm_label(settings.apm)})
        projection = {"kind": "identity" if not list(pair.projection.parameters())
                      else "linear", "digest": projection_digest(pair.projection),
                      "trained": settings.objective == "il"}
    card = {
        "kind": "sum", "arch": settings.arch, "objective": settings.objective,
        "regime": "fine-tuned", "coupling": settings.coupling,
        "trained_through_apm": apm_label(settings.apm),
        "apm": {"spec": settings.apm, "digest": pair.apm.checkpoint.digest, "frozen": True},
        "projection": projection, "init": info, "settings": settings.to_dict(),
        "seed": settings.loop.seed,
        "data": {"benchmark": settings.benchmark, "hash": data_hash(train_caps),
                 "n_train": len(train_caps), "n_val": len(val_caps), "view": settings.view,
                 "train_episodes": [e.id for e in splits.train],
                 "val_episodes": [e.id for e in splits.val], "split": splits.record(),
                 "render": {"size": list(settings.image_size), "geometry": True}},
        "curve": result.curve, "validation": result.validation, "final_validation": final,
        "resumed_from_step": result.resumed_from,
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(),
    }
    write_card(settings.out, card)
    return SumTrainReport(settings.out, card, final, result)


def _il_step(settings: ThroughApmSettings, pair: _Pair, pixels: torch.Tensor,
             examples: Sequence[Any], requests: Sequence[ActionRequest]
             ) -> Callable[[int], StepOutput]:
    from vheval.models.latent import apm_embeds

    apm_model, apm_tok = pair.apm.model, pair.apm.tokenizer
    ids = special_ids(apm_model, apm_tok)

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(examples), settings.batch_size, i, settings.loop.seed)
        px = pixels[idx]
        tokens, _ = pair.generate(px)
        lat = pair.latents(px, tokens)
        embeds, mask = apm_embeds(apm_model, apm_tok, [requests[j] for j in idx], lat)
        dec, lab = encode_targets(apm_tok, [examples[j].target for j in idx], ids)
        logits = apm_model(inputs_embeds=embeds, attention_mask=mask,
                           decoder_input_ids=dec).logits
        loss = token_cross_entropy(logits, lab, label_smoothing=settings.label_smoothing)
        return StepOutput(loss, {"caption_tokens": sum(len(t) for t in tokens) / len(tokens)})

    return step


def _reinforce_step(settings: ThroughApmSettings, pair: _Pair, pixels: torch.Tensor,
                    examples: Sequence[Any], requests: Sequence[ActionRequest],
                    reward: Callable[[Any, str], float]) -> Callable[[int], StepOutput]:
    import torch

    k = settings.samples
    model, tok = pair.captioner.model, pair.captioner.tokenizer

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(examples), settings.batch_size, i, settings.loop.seed)
        px = pixels[idx]
        rep = px.repeat_interleave(k, dim=0)
        reqs = [requests[j] for j in idx for _ in range(k)]
        tokens, ended = pair.generate(rep, sample=True, temperature=settings.temperature)
        programs = pair.programs(rep, tokens, reqs)
        rewards = torch.tensor([reward(examples[idx[r // k]], p) for r, p in
                                enumerate(programs)], dtype=torch.float32).view(len(idx), k)
        g_tokens, _ = pair.generate(px)
        g_programs = pair.programs(px, g_tokens, [requests[j] for j in idx])
        greedy = torch.tensor([reward(examples[j], p) for j, p in zip(idx, g_programs,
                                                                     strict=True)])
        baseline = greedy if settings.baseline == "greedy" else rewards.mean(dim=1)
        model.eval()  # no dropout: log P is the probability of the policy that sampled
        logp = caption_logprob(settings.arch, model, tok, rep, tokens, ended).view(len(idx), k)
        loss = reinforce_loss(logp, rewards, baseline)
        return StepOutput(loss, {"reward_mean": float(rewards.mean()),
                                 "reward_std": float(rewards.std(unbiased=False)),
                                 "baseline": float(baseline.mean()),
                                 "greedy_reward": float(greedy.mean())})

    return step
