"""The latent path at real size (issue 14): BLIP-base and an APM (BERT2BERT-base, BART-base,
T5-small) built from their public configs with random weights (as ``vheval bench models``), one
training step of each latent trainer, timed, with the process's peak RSS. Not training: a
forward/backward step proves the path works at these sizes; no optimiser step (AdamW's state
would double the SUM's memory, the machine is shared).

    python scripts/real_size_latent.py PHASE APM [--batch 2]

PHASE: ``sum-il`` (SUM through the frozen APM by IL, latent), ``sum-rl`` (by REINFORCE,
latent), ``apm-il`` / ``apm-rl`` (APM on the frozen SUM's hidden states), ``build OUT`` (save
the pair as checkpoints, SUM with a linear projection, for ``vheval run --coupling latent``).
Prints one JSON line. Run each phase in its own process (peak RSS is per process).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any


def _models(apm: str) -> tuple[Any, Any, Any, Any, Any]:
    import torch

    from vheval.bench.models import _build, _demo_inputs, _processor
    from vheval.models.hub_configs import repos_for

    reqs, gold, summaries, _ = _demo_inputs()
    corpus = [*gold, *summaries, *(r.task_title + " " + r.description for r in reqs)]
    pool = repos_for("base")
    s_spec = next(s for s in pool if s.arch == "blip")
    a_spec = next(s for s in pool if s.arch == apm)  # t5: t5-small, the registry default
    torch.manual_seed(0)
    s_model, s_tok = _build(s_spec, corpus, "cpu", torch.float32)
    a_model, a_tok = _build(a_spec, corpus, "cpu", torch.float32)
    return s_spec, a_spec, (s_model, s_tok, _processor(s_spec)), (a_model, a_tok), corpus


def _adapters(apm: str, max_new: int) -> tuple[Any, Any, Any, Any]:
    from vheval.models.checkpoint import Checkpoint
    from vheval.models.hf_apm import HFSeq2Seq
    from vheval.models.hf_sum import HFCaptioner
    from vheval.models.types import Decoding

    s_spec, a_spec, (s_model, s_tok, proc), (a_model, a_tok), _ = _models(apm)
    ckpt = Checkpoint("random", Path("."), True, "sha256:random")
    cap = HFCaptioner("blip", ckpt, s_model, proc, s_tok, "cpu", Decoding(max_new_tokens=40))
    apm_ad = HFSeq2Seq(a_spec.arch, ckpt, a_model, a_tok, "cpu", Decoding(max_new_tokens=max_new))
    return s_spec, a_spec, cap, apm_ad


def _demo(n: int) -> tuple[list[Any], list[Any], list[Any]]:
    from vheval.data import load_benchmark, load_graph
    from vheval.models.train.data import apm_examples, caption_examples, split_episodes
    from vheval.models.train.sum import benchmark_geometry
    from vheval.models.types import ActionRequest

    bench = load_benchmark("demo")
    eps = split_episodes(list(bench.episodes)).train[:n]
    graphs = {e.id: load_graph(e.graph) for e in eps}
    caps = caption_examples(eps, size=(384, 288), graph_of=lambda e: graphs[e.id],
                            geometry_of=benchmark_geometry(bench))
    ex = apm_examples(eps, graph_of=lambda e: graphs[e.id])
    reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description, "", (), "program",
                          dict(graphs[e.id])) for e in eps]
    return caps, ex, reqs


def _grad_norm(params: Any) -> float:
    return float(sum(float(p.grad.abs().sum()) for p in params if p.grad is not None))


def _step(phase: str, apm: str, batch: int) -> dict[str, Any]:
    import torch

    from vheval.models.latent import apm_width, make_projection, sum_width
    from vheval.models.train.apm import ApmTrainSettings
    from vheval.models.train.imitation import ImitationConfig
    from vheval.models.train.reinforce import ReinforceConfig
    from vheval.models.train.through_apm import (
        ThroughApmSettings,
        _il_step,
        _Pair,
        _reinforce_step,
    )

    torch.set_num_threads(1)
    s_spec, a_spec, cap, apm_ad = _adapters(apm, 64)
    caps, ex, reqs = _demo(batch)
    px = cap.processor(images=[c.image.convert("RGB") for c in caps],
                       return_tensors="pt")["pixel_values"]
    proj = make_projection(sum_width(cap.model), apm_width(apm_ad.model), "linear", seed=0)
    out: dict[str, Any] = {"phase": phase, "sum": s_spec.repo, "apm": a_spec.repo,
                           "batch": batch, "sum_params_m": round(sum(
                               p.numel() for p in cap.model.parameters()) / 1e6, 1),
                           "apm_params_m": round(sum(
                               p.numel() for p in apm_ad.model.parameters()) / 1e6, 1)}
    t0 = time.perf_counter()
    if phase.startswith("sum-"):
        for p in apm_ad.model.parameters():
            p.requires_grad_(False)
        apm_ad.model.eval()
        objective = "il" if phase == "sum-il" else "reinforce"
        settings = ThroughApmSettings(out=Path("/tmp/unused"), apm="x=y", init="x",
                                      objective=objective, batch_size=batch, samples=2,
                                      max_caption_tokens=40)  # type: ignore[arg-type]
        pair = _Pair("blip", cap, apm_ad, proj, "latent", 40)
        cap.model.train()
        if objective == "il":
            step = _il_step(settings, pair, px, ex, reqs)
        else:
            calls: list[str] = []

            def reward(example: Any, program: str) -> float:  # random weights: vary it, so
                calls.append(program)  # the advantage (and the gradient) is not zero
                return float(len(calls) % 2)

            step = _reinforce_step(settings, pair, px, ex, reqs, reward)
        result = step(0)
        t_fwd = time.perf_counter() - t0
        result.loss.backward()
        out |= {"sum_grad_abs_sum": _grad_norm(cap.model.parameters()),
                "projection_grad_abs_sum": _grad_norm(proj.parameters()),
                "apm_grads_none": all(p.grad is None for p in apm_ad.model.parameters())}
    else:
        from vheval.models.train.apm_on_sum import (
            _latent_il_step,
            _latent_reinforce_step,
            _sum_hidden,
        )

        cap.model.eval()
        for p in cap.model.parameters():
            p.requires_grad_(False)
        hidden = _sum_hidden(cap, caps)
        t0 = time.perf_counter()  # the SUM's states are computed once, before training
        settings_a = ApmTrainSettings(out=Path("/tmp/unused"), arch=a_spec.arch,
                                      imitation=ImitationConfig(batch_size=batch),
                                      reinforce=ReinforceConfig(batch_size=batch, samples=2,
                                                                max_new_tokens=64))
        apm_ad.model.train()
        if phase == "apm-il":
            step = _latent_il_step(settings_a, apm_ad.model, apm_ad.tokenizer, proj, hidden,
                                   ex, reqs)
        else:
            calls: list[str] = []

            def reward(example: Any, program: str) -> float:
                calls.append(program)
                return float(len(calls) % 2)

            step = _latent_reinforce_step(settings_a, apm_ad.model, apm_ad.tokenizer, proj,
                                          hidden, ex, reqs, reward, None, 64)
        result = step(0)
        t_fwd = time.perf_counter() - t0
        result.loss.backward()
        out |= {"apm_grad_abs_sum": _grad_norm(apm_ad.model.parameters()),
                "projection_grad_abs_sum": _grad_norm(proj.parameters())}
    total = time.perf_counter() - t0
    from vheval.bench.models import _peak_rss_mb

    out |= {"loss": float(result.loss), "logs": result.logs, "forward_s": round(t_fwd, 2),
            "step_s": round(total, 2), "s_per_episode": round(total / batch, 2),
            "peak_rss_mb": _peak_rss_mb()}
    return out


def _save(apm: str, out: Path) -> dict[str, Any]:
    """The pair as checkpoint folders (random weights, real configs), SUM with a linear
    projection into the APM's width (as a SUM trained through that APM carries)."""
    import torch

    from vheval.models.latent import apm_width, make_projection, save_projection, sum_width

    s_spec, _a_spec, (s_model, s_tok, _), (a_model, a_tok), _ = _models(apm)
    sdir, adir = out / "sum-blip-base", out / f"apm-{apm}-base"
    s_model.save_pretrained(sdir, safe_serialization=True)
    s_tok.save_pretrained(sdir)
    (sdir / "preprocessor_config.json").write_text(json.dumps(s_spec.processor, indent=2))
    a_model.save_pretrained(adir, safe_serialization=True)
    a_tok.save_pretrained(adir)
    torch.manual_seed(0)
    save_projection(make_projection(sum_width(s_model), apm_width(a_model), "linear"), sdir)
    return {"sum": str(sdir), "apm": str(adir)}


def main(argv: list[str]) -> None:
    phase, arg = argv[0], argv[1]
    batch = int(argv[argv.index("--batch") + 1]) if "--batch" in argv else 2
    if phase == "build":
        print(json.dumps(_save(argv[2] if len(argv) > 2 else "bert", Path(arg))))
    else:
        print(json.dumps(_step(phase, arg, batch)))


if __name__ == "__main__":
    main(sys.argv[1:])
