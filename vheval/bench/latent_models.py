"""``vheval bench models`` latent rows: SUM -> projection -> APM (``--coupling latent``).

The pipeline of :class:`vheval.models.latent.LatentCoupling` at real size: BLIP (its public
config, random weights) decodes a caption, its decoder's last hidden states over that caption
go through a seeded ``Linear(d_sum, d_apm)`` (what a SUM trained through an APM carries) into
the APM's ``inputs_embeds`` (BERT2BERT, BART or T5 from their configs) around the APM input
template, and the APM decodes a program. Inputs: the demo episodes with distinct initial
images (so the SUM's image dedup does not inflate the ratio), each with its own request
(oracle summary replaced by the latent caption).

The naive loop a user writes: per episode, the image processor, ``generate`` of the SUM, the
hidden states of its caption, the projection, the APM template embedded, the encoder and
``generate`` of the APM (batch 1, no gradient). vheval's pair (``LatentCoupling.predict``:
one SUM ``generate`` per batch, one teacher-forced pass for the hidden states, the APM encoder
and ``generate`` over the padded batch, length buckets) is timed at each batch size over the
same inputs in the same run; greedy decoding, so ``outputs_equal`` compares the programs.
``max_new_tokens`` is the APM's cap (the SUM's follows the SUM rows' rule: the mean oracle
summary length in its tokenizer, at most 40). Same row schema as the SUM / APM rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

__all__ = ["LATENT_APMS", "latent_rows"]

#: APMs the latent rows pair BLIP with (the paper's APM first)
LATENT_APMS = ("bert", "bart", "t5")


def _distinct_pairs(reqs: Sequence[Any], obs: Sequence[Any]) -> list[tuple[Any, Any]]:
    seen: set[bytes] = set()
    out = []
    for r, o in zip(reqs, obs, strict=True):
        key = o.image.tobytes()
        if key not in seen:
            seen.add(key)
            out.append((r, o))
    return out


def latent_rows(size: str, spec_of: Any, *, apm: str = "bert", batches: Sequence[int],
                items: int, naive_items: int, device: str, dtype: Any, threads: int,
                tiny: bool) -> list[Any]:
    """:class:`~vheval.bench.models.ModelBenchRow` rows (role ``latent``, model
    ``blip+APM``), one per batch size.

    Args:
        size: ``base`` or ``large`` (the configs of :func:`repos_for`).
        spec_of: architecture name -> :class:`~vheval.models.hub_configs.RepoSpec` of ``size``.
        apm: the APM architecture (:data:`LATENT_APMS`).

    Raises:
        ConfigError: an APM the latent rows do not pair.
    """
    import torch

    from vheval.models.checkpoint import Checkpoint
    from vheval.models.hf_apm import HFSeq2Seq
    from vheval.models.hf_sum import HFCaptioner
    from vheval.models.latent import (
        LatentCoupling,
        apm_embeds,
        apm_width,
        caption_hidden,
        caption_token_ids,
        latent_vectors,
        make_projection,
        sum_width,
    )
    from vheval.models.types import Decoding

    from .models import (
        ModelBenchRow,
        _build,
        _demo_inputs,
        _mean_tokens,
        _peak_rss_mb,
        _processor,
        _timed,
    )

    if apm not in LATENT_APMS:
        raise ConfigError(f"the latent rows pair blip with {', '.join(LATENT_APMS)}, not {apm!r}")
    reqs, gold, summaries, obs = _demo_inputs()
    corpus = [*gold, *summaries, *(r.task_title + " " + r.description for r in reqs)]
    s_spec, a_spec = spec_of("blip"), spec_of(apm)
    s_model, s_tok = _build(s_spec, corpus, device, dtype, tiny)
    a_model, a_tok = _build(a_spec, corpus, device, dtype, tiny)
    processor = _processor(s_spec)
    s_cap, a_cap = _mean_tokens(s_tok, summaries, 40), _mean_tokens(a_tok, gold, 256)
    proj = make_projection(sum_width(s_model), apm_width(a_model), "linear", seed=0)
    proj = proj.to(device=device, dtype=dtype).eval()
    pairs = _distinct_pairs(reqs, obs)[:items]

    def naive() -> list[str]:
        out = []
        with torch.no_grad():
            for req, o in pairs[:naive_items]:
                px = processor(images=o.image.convert("RGB"),
                               return_tensors="pt")["pixel_values"].to(device, dtype=dtype)
                seq = s_model.generate(pixel_values=px, max_new_tokens=s_cap, do_sample=False,
                                       num_beams=1)
                tokens = caption_token_ids(seq, model=s_model, tokenizer=s_tok)
                hidden, mask = caption_hidden("blip", s_model, s_tok, px, tokens)
                embeds, m = apm_embeds(a_model, a_tok, [req],
                                       latent_vectors(proj, hidden, mask))
                enc = a_model.get_encoder()(inputs_embeds=embeds, attention_mask=m,
                                            return_dict=True)
                ids = a_model.generate(encoder_outputs=enc, attention_mask=m,
                                       max_new_tokens=a_cap, do_sample=False, num_beams=1)
                out.append(a_tok.decode(ids[0], skip_special_tokens=True).strip())
        return out

    base, t_naive = _timed(naive)
    naive_rate = len(base) / t_naive
    ckpt = Checkpoint("random", Path("."), True, "sha256:random")
    pair = LatentCoupling(
        HFCaptioner("blip", ckpt, s_model, processor, s_tok, device,
                    Decoding(max_new_tokens=s_cap)),
        HFSeq2Seq(a_spec.arch, ckpt, a_model, a_tok, device, Decoding(max_new_tokens=a_cap)),
        proj, "bench")
    rows = []
    for b in batches:
        def batched(b: int = b) -> list[str]:
            out: list[str] = []
            for s in range(0, len(pairs), b):
                out.extend(pair.predict(pairs[s : s + b]))
            return out

        got, t = _timed(batched)
        rate = len(got) / t
        rows.append(ModelBenchRow(
            role="latent", model=f"blip+{apm}", size=size, repo=f"{s_spec.repo} -> {a_spec.repo}",
            batch=b, items=len(got), items_per_s=round(rate, 3),
            naive_items_per_s=round(naive_rate, 3), speedup=round(rate / naive_rate, 2),
            outputs_equal=got[: len(base)] == base, peak_rss_mb=_peak_rss_mb(),
            max_new_tokens=a_cap, device=device, dtype=str(dtype).split(".")[-1],
            threads=threads))
    return rows
