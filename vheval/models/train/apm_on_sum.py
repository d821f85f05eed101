"""``vheval train apm --sum CKPT --coupling text|latent``: an APM trained on a frozen SUM's outputs.

The paper fine-tunes the APM "with the fine-tuned SUM": the APM's inputs are what the frozen SUM
produces on the training observations (rendered exactly as ``vheval run`` renders them), not the
reference or oracle summaries. The SUM's outputs are computed once per run (the SUM is frozen)
and written to ``sum_outputs.json`` in the output folder, keyed by the SUM's checkpoint digest,
so a resumed or repeated run reuses them.

- ``text``: the SUM's greedy captions replace the summary in the APM input template; everything
  else is :func:`vheval.models.train.apm.train_apm` (imitation or REINFORCE).
- ``latent`` (imitation): the SUM's last decoder hidden states over its caption, through the
  projection (the SUM's own, frozen, when it has one; else a new one trained with the APM and
  saved in the APM folder), are the APM encoder's ``inputs_embeds`` (:mod:`vheval.models.latent`).
  REINFORCE over latent inputs is refused (not implemented; use text coupling).
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from vheval.errors import ConfigError

from .card import versions, write_card
from .data import apm_examples, caption_examples, data_hash, split_episodes
from .through_apm import PROJECTION_MODULE

if TYPE_CHECKING:
    from vheval.data.episode import Episode

    from .apm import ApmTrainSettings, TrainReport

__all__ = ["SUM_OUTPUTS", "train_apm_on_sum"]

SUM_OUTPUTS = "sum_outputs.json"


def _sum_label(spec: str) -> str:
    from .through_apm import apm_label

    return apm_label(spec)


def train_apm_on_sum(settings: ApmTrainSettings, *, sum_spec: str, coupling: str = "text",
                     projection: str = "auto", progress: bool = True) -> TrainReport:
    """Train an APM on the frozen SUM ``sum_spec``'s outputs (see the module docstring).

    Raises:
        ConfigError: a non-neural SUM, latent coupling with REINFORCE or next-step targets.
    """
    from vheval.data import load_benchmark, load_graph
    from vheval.models import build_summarizer

    from .apm import train_apm
    from .sum import benchmark_geometry

    if coupling not in ("text", "latent"):
        raise ConfigError(f"coupling must be text or latent, got {coupling!r}")
    if coupling == "latent" and (settings.objective != "il" or settings.mode != "program"):
        raise ConfigError(
            "--sum with --coupling latent trains the APM by imitation on whole programs only "
            f"(got --objective {settings.objective} --mode {settings.mode}); REINFORCE and "
            "next-step targets over latent inputs are not implemented",
            hint="use --objective il --mode program, or --coupling text")
    bench = load_benchmark(settings.benchmark, data=settings.data)
    episodes = list(bench.episodes)
    splits = split_episodes(episodes, val_fraction=settings.val_fraction,
                            seed=settings.split_seed)
    captioner: Any = build_summarizer(sum_spec)
    if not hasattr(captioner, "generate_ids"):
        raise ConfigError(f"--sum {sum_spec!r} is not a neural captioner",
                          hint="use blip/git/vision-encoder-decoder=CHECKPOINT")
    graphs = {e.id: load_graph(e.graph) for e in episodes}
    used = [*splits.train, *splits.val]
    caps = caption_examples(used, view="auto", size=(384, 288),
                            graph_of=lambda e: graphs[e.id], geometry_of=benchmark_geometry(bench))
    sums = _captions(captioner, caps, settings.out)
    extra = {"coupling": coupling, "trained_on_sum": {
        "spec": sum_spec, "label": _sum_label(sum_spec), "digest": captioner.checkpoint.digest,
        "frozen": True}}
    if coupling == "text":
        return train_apm(settings, episodes=episodes, graph_of=lambda e: graphs[e.id],
                         progress=progress, summary_of=lambda e: sums[e.id], card_extra=extra)
    return _train_latent(settings, captioner, caps, sums, splits, graphs, extra, projection,
                         progress)


def _captions(captioner: Any, caps: Sequence[Any], out: Path) -> dict[str, str]:
    """The SUM's greedy captions per episode, cached in ``out/sum_outputs.json``."""
    from vheval.models.types import Observation

    path = out / SUM_OUTPUTS
    digest = captioner.checkpoint.digest
    try:
        stored = json.loads(path.read_text())
        if stored.get("sum_digest") == digest and set(stored["captions"]) >= {
                c.episode_id for c in caps}:
            return {str(k): str(v) for k, v in stored["captions"].items()}
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    texts = captioner.summarize([Observation(c.episode_id, 0, c.view, c.image) for c in caps])
    result = {c.episode_id: t for c, t in zip(caps, texts, strict=True)}
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"sum_digest": digest, "captions": result}, indent=2,
                               sort_keys=True) + "\n")
    return result


def _train_latent(settings: ApmTrainSettings, captioner: Any, caps: Sequence[Any],
                  sums: Mapping[str, str], splits: Any, graphs: Mapping[str, Any],
                  extra: dict[str, Any], projection: str, progress: bool) -> TrainReport:
    import torch

    from vheval.models.hf_apm import HFSeq2Seq
    from vheval.models.latent import (
        PROJECTION_CARD,
        apm_embeds,
        apm_width,
        caption_hidden,
        caption_token_ids,
        load_projection,
        make_projection,
        projection_digest,
        save_projection,
        sum_width,
    )
    from vheval.models.types import ActionRequest, Observation

    from .apm import TrainReport, _init_model, build_grammar, untie_output_embeddings
    from .evaluate import episode_contexts, score_programs
    from .loop import StepOutput, batch_indices, run_loop
    from .seq2seq import encode_targets, special_ids, token_cross_entropy

    t0 = time.perf_counter()
    if settings.loop.threads:
        torch.set_num_threads(settings.loop.threads)

    def graph_of(e: Episode) -> Mapping[str, Any]:
        graph: Mapping[str, Any] = graphs[e.id]
        return graph

    train = apm_examples(splits.train, graph_of=graph_of, summary_of=lambda e: sums[e.id])
    val = apm_examples(splits.val, graph_of=graph_of, summary_of=lambda e: sums[e.id])
    hidden: dict[str, Any] = {}
    with torch.no_grad():
        for c in caps:  # the frozen SUM's states, once
            seqs, px = captioner.generate_ids([Observation(c.episode_id, 0, c.view, c.image)])
            tokens = caption_token_ids(seqs, model=captioner.model,
                                       tokenizer=captioner.tokenizer)
            h, m = caption_hidden(captioner.name, captioner.model, captioner.tokenizer, px,
                                  tokens)
            hidden[c.episode_id] = h[0, : int(m[0].sum())].detach()
    model, tokenizer, init_info = _init_model(settings, train, [graphs[e.id] for e in
                                                                  splits.train])
    if settings.untie_embeddings:
        untie_output_embeddings(model)
    sum_dir = captioner.checkpoint.path
    d_sum, d_apm = sum_width(captioner.model), apm_width(model)
    own = (sum_dir / PROJECTION_CARD).is_file()
    proj = load_projection(sum_dir) if own else make_projection(
        d_sum, d_apm, projection, seed=settings.loop.seed)  # type: ignore[arg-type]
    if (proj.d_sum, proj.d_apm) != (d_sum, d_apm):
        raise ConfigError(f"the projection in {sum_dir} maps {proj.d_sum}->{proj.d_apm}; this "
                          f"APM's embedding size is {d_apm}")
    for p in proj.parameters():
        p.requires_grad_(not own)
    vocab = int(model.get_output_embeddings().weight.shape[0])
    grammar = (build_grammar(tokenizer, vocab, [e.target for e in train],
                             reached=settings.reached_rule) if settings.grammar else None)
    ids = special_ids(model, tokenizer)

    def request(e: Episode) -> ActionRequest:
        return ActionRequest(e.id, e.env_id, e.task_title, e.description, sums[e.id], (),
                             "program", dict(graphs[e.id]))

    train_reqs = [request(e) for e in splits.train]
    val_reqs = [request(e) for e in splits.val]
    val_ctx = episode_contexts(splits.val, graph_of)
    cfg = settings.imitation

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(train), cfg.batch_size, i, settings.loop.seed)
        lat = [proj(hidden[train[j].episode_id]) for j in idx]
        embeds, mask = apm_embeds(model, tokenizer, [train_reqs[j] for j in idx], lat)
        dec, lab = encode_targets(tokenizer, [train[j].target for j in idx], ids,
                                  max_length=cfg.max_target_length)
        logits = model(inputs_embeds=embeds, attention_mask=mask, decoder_input_ids=dec).logits
        return StepOutput(token_cross_entropy(logits, lab, label_smoothing=cfg.label_smoothing))

    def evaluate() -> dict[str, float]:
        if not val:
            return {}
        adapter = HFSeq2Seq(settings.arch, cast(Any, None), model, tokenizer, grammar=grammar)
        programs = adapter.predict_embeds(val_reqs, [proj(hidden[e.episode_id]) for e in val])
        return score_programs(val, programs, val_ctx)

    params = list(model.parameters())
    if not own:
        model.add_module(PROJECTION_MODULE, proj)
        params = list(model.parameters())
    extra = {**extra, "projection": {"kind": "identity" if not list(proj.parameters())
                                     else "linear", "from": "sum" if own else "trained here"}}
    fingerprint = {"settings": {k: v for k, v in settings.to_dict().items() if k != "out"},
                   "data": data_hash(train), "init": init_info, "extra": extra}
    try:
        result = run_loop(model, step, settings.loop, out=settings.out, fingerprint=fingerprint,
                          evaluate=evaluate if val else None, progress=progress,
                          parameters=params,
                          description=f"train apm {settings.arch} il on {extra['trained_on_sum']['label']} (latent)")
    finally:
        if hasattr(model, PROJECTION_MODULE):
            delattr(model, PROJECTION_MODULE)
    final = result.final_validation
    model.save_pretrained(settings.out, safe_serialization=True)
    tokenizer.save_pretrained(settings.out)
    if not own:
        save_projection(proj, settings.out,
                        extra={"trained_with_sum": extra["trained_on_sum"]["label"]})
    extra["projection"]["digest"] = projection_digest(proj)
    from .grammar import arities_from_programs, navigation_verbs_from_programs

    targets = [e.target for e in train]
    card = {
        "kind": "apm", "arch": settings.arch, "objective": "il", "regime": "fine-tuned",
        "init": init_info, "settings": settings.to_dict(), "seed": settings.loop.seed,
        "data": {"benchmark": settings.benchmark, "hash": data_hash(train),
                 "n_train": len(train), "n_val": len(val),
                 "summaries": f"sum:{extra['trained_on_sum']['label']}", "mode": "program",
                 "train_episodes": [e.id for e in splits.train],
                 "val_episodes": [e.id for e in splits.val],
                 "novel_episodes_excluded": len(splits.novel) + len(splits.test_novel),
                 "split": splits.record()},
        "decoding": {"grammar": grammar is not None, "scene_objects": "graph",
                     "arities": arities_from_programs(targets),
                     "navigation_verbs": sorted(navigation_verbs_from_programs(targets))
                     if settings.reached_rule else None,
                     "max_steps": None, "strategy": "greedy"},
        "curve": result.curve, "validation": result.validation, "final_validation": final,
        "resumed_from_step": result.resumed_from,
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(), **extra,
    }
    write_card(settings.out, card)
    return TrainReport(settings.out, card, final, result)
