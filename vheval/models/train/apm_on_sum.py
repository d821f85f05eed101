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
- ``latent`` (REINFORCE, from an imitation APM ``--init``): k programs sampled per input from
  the APM reading those embeddings, rewarded by the interpreter, as ``vheval train apm
  --objective reinforce`` does on text; the projection of the init APM (or a new one) is
  trained with it, the SUM's own stays frozen. The card's ``decoding`` block is
  :func:`train_apm`'s (token-trie grammar, any tokenizer family).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

from vheval.errors import ConfigError

from .card import versions, write_card
from .data import apm_examples, caption_examples, data_hash, split_episodes
from .loop import StepOutput, batch_indices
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
        ConfigError: a non-neural SUM, latent coupling with next-step targets, an ambiguous
            or mismatched projection.
    """
    from vheval.data import load_benchmark, load_graph
    from vheval.models import build_summarizer

    from .apm import train_apm
    from .sum import benchmark_geometry

    if coupling not in ("text", "latent"):
        raise ConfigError(f"coupling must be text or latent, got {coupling!r}")
    if coupling == "latent" and settings.mode != "program":
        raise ConfigError(
            "--sum with --coupling latent trains the APM on whole programs only (got --mode "
            f"{settings.mode}); next-step targets over latent inputs are not implemented",
            hint="use --mode program, or --coupling text")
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
    from vheval.models.latent import projection_digest, save_projection
    from vheval.models.tokenizers import family_of
    from vheval.models.types import ActionRequest, Decoding

    from .apm import TrainReport, _init_model, build_grammar, untie_output_embeddings
    from .evaluate import episode_contexts, score_programs
    from .grammars import generation_budget
    from .loop import run_loop
    from .reinforce import interpreter_reward

    t0 = time.perf_counter()
    if settings.loop.threads:
        torch.set_num_threads(settings.loop.threads)

    def graph_of(e: Episode) -> Mapping[str, Any]:
        graph: Mapping[str, Any] = graphs[e.id]
        return graph

    train = apm_examples(splits.train, graph_of=graph_of, summary_of=lambda e: sums[e.id])
    val = apm_examples(splits.val, graph_of=graph_of, summary_of=lambda e: sums[e.id])
    hidden = _sum_hidden(captioner, caps)
    model, tokenizer, init_info = _init_model(settings, train, list(graphs.values()))
    if settings.untie_embeddings:
        untie_output_embeddings(model)
    proj, origin = _latent_projection(settings, captioner, model, projection)
    targets = [e.target for e in train]
    vocab = int(model.get_output_embeddings().weight.shape[0])
    grammar = (build_grammar(tokenizer, vocab, targets, reached=settings.reached_rule,
                             objects=sorted({o for e in train for o in e.objects}))
               if settings.grammar else None)
    budget = generation_budget(tokenizer, targets)

    def request(e: Episode) -> ActionRequest:
        return ActionRequest(e.id, e.env_id, e.task_title, e.description, sums[e.id], (),
                             "program", dict(graphs[e.id]))

    train_reqs = [request(e) for e in splits.train]
    val_reqs = [request(e) for e in splits.val]
    val_ctx = episode_contexts(splits.val, graph_of)
    if settings.objective == "il":
        step = _latent_il_step(settings, model, tokenizer, proj, hidden, train, train_reqs)
    else:
        reward = interpreter_reward(settings.reward, episode_contexts(splits.train, graph_of))
        step = _latent_reinforce_step(settings, model, tokenizer, proj, hidden, train,
                                      train_reqs, reward, grammar, budget)

    def evaluate() -> dict[str, float]:
        if not val:
            return {}
        adapter = HFSeq2Seq(settings.arch, cast(Any, None), model, tokenizer, grammar=grammar,
                            decoding=Decoding(max_new_tokens=budget))
        programs = adapter.predict_embeds(val_reqs, [proj(hidden[e.episode_id]) for e in val])
        return score_programs(val, programs, val_ctx)

    trainable = origin != "sum"
    for p in proj.parameters():
        p.requires_grad_(trainable)
    if trainable:  # saved in checkpoint-last with the model (resume), removed before saving
        model.add_module(PROJECTION_MODULE, proj)
    params = list(model.parameters())
    extra = {**extra, "projection": {"kind": "identity" if not list(proj.parameters())
                                     else "linear", "from": origin}}
    fingerprint = {"settings": {k: v for k, v in settings.to_dict().items() if k != "out"},
                   "data": data_hash(train), "init": init_info, "extra": extra}
    label = extra["trained_on_sum"]["label"]
    try:
        result = run_loop(model, step, settings.loop, out=settings.out, fingerprint=fingerprint,
                          evaluate=evaluate if val else None, progress=progress,
                          parameters=params, description=f"train apm {settings.arch} "
                          f"{settings.objective} on {label} (latent)")
    finally:
        if hasattr(model, PROJECTION_MODULE):
            delattr(model, PROJECTION_MODULE)
    final = result.final_validation
    model.save_pretrained(settings.out, safe_serialization=True)
    tokenizer.save_pretrained(settings.out)
    if trainable:
        save_projection(proj, settings.out, extra={"trained_with_sum": label})
    extra["projection"]["digest"] = projection_digest(proj)
    card = {
        "kind": "apm", "arch": settings.arch, "objective": settings.objective,
        "regime": "fine-tuned", "init": init_info, "settings": settings.to_dict(),
        "seed": settings.loop.seed,
        "data": {"benchmark": settings.benchmark, "hash": data_hash(train),
                 "n_train": len(train), "n_val": len(val), "summaries": f"sum:{label}",
                 "mode": "program", "train_episodes": [e.id for e in splits.train],
                 "val_episodes": [e.id for e in splits.val],
                 "novel_episodes_excluded": len(splits.novel) + len(splits.test_novel),
                 "split": splits.record()},
        "tokenizer": {"family": family_of(tokenizer), "vocab_size": len(tokenizer)},
        "decoding": _decoding_card(grammar, targets, settings.reached_rule, budget),
        "curve": result.curve, "validation": result.validation, "final_validation": final,
        "resumed_from_step": result.resumed_from,
        "elapsed_s": round(time.perf_counter() - t0, 2), "versions": versions(), **extra,
    }
    write_card(settings.out, card)
    return TrainReport(settings.out, card, final, result)


def _sum_hidden(captioner: Any, caps: Sequence[Any]) -> dict[str, Any]:
    """The frozen SUM's hidden states over its greedy caption, per episode (computed once)."""
    import torch

    from vheval.models.latent import caption_hidden, caption_token_ids
    from vheval.models.types import Observation

    hidden: dict[str, Any] = {}
    with torch.no_grad():
        for c in caps:
            seqs, px = captioner.generate_ids([Observation(c.episode_id, 0, c.view, c.image)])
            tokens = caption_token_ids(seqs, model=captioner.model,
                                       tokenizer=captioner.tokenizer)
            h, m = caption_hidden(captioner.name, captioner.model, captioner.tokenizer, px,
                                  tokens)
            hidden[c.episode_id] = h[0, : int(m[0].sum())].detach()
    return hidden


def _latent_projection(settings: ApmTrainSettings, captioner: Any, model: Any,
                       kind: str) -> tuple[Any, str]:
    """``(projection, origin)``: the SUM's own (``sum``, kept frozen), the init APM's
    (``init``, trained further), or a new one (``trained here``).

    Raises:
        ConfigError: both hold one, or its widths do not fit this pair.
    """
    from vheval.models.latent import (
        apm_width,
        find_projection,
        load_projection,
        make_projection,
        sum_width,
    )

    init_dir = None if settings.init == "tiny" else Path(settings.init)
    folder, source = find_projection(captioner.checkpoint.path, init_dir)
    d_sum, d_apm = sum_width(captioner.model), apm_width(model)
    if folder is None:
        return make_projection(d_sum, d_apm, kind, seed=settings.loop.seed), "trained here"  # type: ignore[arg-type]
    proj = load_projection(folder)
    if (proj.d_sum, proj.d_apm) != (d_sum, d_apm):
        raise ConfigError(f"the projection in {folder} maps {proj.d_sum}->{proj.d_apm}; this "
                          f"SUM's hidden size is {d_sum} and the APM's embedding size {d_apm}")
    return proj, "sum" if source == "sum" else "init"


def _decoding_card(grammar: Any, targets: Sequence[str], reached: bool,
                   budget: int) -> dict[str, Any]:
    """The card's ``decoding`` block, as :func:`train_apm` writes it (so ``vheval run`` decodes
    with the grammar the validation used, for any tokenizer family)."""
    from .grammar import arities_from_programs, navigation_verbs_from_programs
    from .token_grammar import GRAMMAR_VERSION, ids_from_programs

    return {"grammar": grammar is not None, "scene_objects": "graph",
            "grammar_version": GRAMMAR_VERSION, "ids": list(ids_from_programs(targets)),
            "objects": sorted(grammar.objects) if grammar is not None else None,
            "arities": arities_from_programs(targets),
            "navigation_verbs": sorted(navigation_verbs_from_programs(targets))
            if reached else None,
            "max_steps": None, "strategy": "greedy", "max_new_tokens": budget}


def _latent_il_step(settings: ApmTrainSettings, model: Any, tokenizer: Any, proj: Any,
                    hidden: Mapping[str, Any], train: Sequence[Any],
                    requests: Sequence[Any]) -> Callable[[int], StepOutput]:
    """APM token cross-entropy on the gold program given the projected SUM states."""
    from vheval.models.latent import apm_embeds

    from .seq2seq import encode_targets, special_ids, token_cross_entropy

    ids, cfg = special_ids(model, tokenizer), settings.imitation

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(train), cfg.batch_size, i, settings.loop.seed)
        lat = [proj(hidden[train[j].episode_id]) for j in idx]
        embeds, mask = apm_embeds(model, tokenizer, [requests[j] for j in idx], lat)
        dec, lab = encode_targets(tokenizer, [train[j].target for j in idx], ids,
                                  max_length=cfg.max_target_length)
        logits = model(inputs_embeds=embeds, attention_mask=mask, decoder_input_ids=dec).logits
        return StepOutput(token_cross_entropy(logits, lab, label_smoothing=cfg.label_smoothing))

    return step


def _latent_reinforce_step(settings: ApmTrainSettings, model: Any, tokenizer: Any, proj: Any,
                           hidden: Mapping[str, Any], train: Sequence[Any],
                           requests: Sequence[Any], reward: Callable[[Any, str], float],
                           grammar: Any, budget: int) -> Callable[[int], StepOutput]:
    """REINFORCE over latent inputs: as :func:`~.reinforce.reinforce_step_fn` (k samples per
    input, greedy or mean-of-k baseline, grammar-constrained sampling and scoring, optional
    imitation term), with the APM reading the projected SUM states as ``inputs_embeds``; a
    trainable projection gets the policy gradient too (the policy is APM o P)."""
    import torch

    from vheval.models.latent import apm_embeds

    from .reinforce import reinforce_loss
    from .seq2seq import (
        decode_programs,
        encode_targets,
        generate_sequences,
        sequence_logprob,
        special_ids,
        token_cross_entropy,
    )

    cfg = replace(settings.reinforce,
                  max_new_tokens=max(settings.reinforce.max_new_tokens, budget))
    ids, k = special_ids(model, tokenizer), cfg.samples

    def step(i: int) -> StepOutput:
        idx = batch_indices(len(train), cfg.batch_size, i, settings.loop.seed)
        batch = [train[j] for j in idx]
        model.eval()  # no dropout: log P is the probability of the sampling policy
        lat = [proj(hidden[e.episode_id]) for e in batch]
        embeds, mask = apm_embeds(model, tokenizer, [requests[j] for j in idx], lat,
                                  max_length=cfg.max_source_length)
        objects = [grammar.object_mask(e.objects) for e in batch] if grammar else []
        decode = {"grammar": grammar, "objects": objects, "max_new_tokens": cfg.max_new_tokens,
                  "inputs_embeds": embeds.detach()}
        seqs = generate_sequences(model, None, mask, ids, strategy=cfg.strategy, k=k,
                                  temperature=cfg.temperature, **decode)
        rewards = torch.tensor([reward(batch[r // k], t) for r, t in
                                enumerate(decode_programs(tokenizer, seqs))],
                               dtype=torch.float32).view(len(batch), k)
        logs: dict[str, float] = {}
        if cfg.baseline == "greedy":
            g = generate_sequences(model, None, mask, ids, strategy="greedy", **decode)
            baseline = torch.tensor([reward(e, t) for e, t in
                                     zip(batch, decode_programs(tokenizer, g), strict=True)])
            logs["greedy_reward"] = float(baseline.mean())
        else:
            baseline = rewards.mean(dim=1)
        masks = grammar.sequence_masks(seqs, objects) if grammar is not None else None
        logp = sequence_logprob(model, None, mask.repeat_interleave(k, dim=0), seqs, ids,
                                masks=masks, inputs_embeds=embeds.repeat_interleave(k, dim=0))
        loss = reinforce_loss(logp.view(len(batch), k), rewards, baseline)
        if cfg.il_weight > 0:
            model.train()
            dec, lab = encode_targets(tokenizer, [e.target for e in batch], ids)
            logits = model(inputs_embeds=embeds, attention_mask=mask,
                           decoder_input_ids=dec).logits
            ce = token_cross_entropy(logits, lab, label_smoothing=cfg.label_smoothing)
            logs["il_loss"] = float(ce.detach())
            loss = loss + cfg.il_weight * ce
        logs |= {"reward_mean": float(rewards.mean()),
                 "reward_std": float(rewards.std(unbiased=False)),
                 "baseline": float(baseline.mean())}
        return StepOutput(loss, logs)

    return step
