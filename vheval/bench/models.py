"""``vheval bench models``: the SUM / APM adapters at real size against the naive loop.

Each architecture is built at its real size from its public config
(:mod:`vheval.models.hub_configs`) with random weights: no download, and the architecture,
vocabulary and sequence lengths are what cost time. Inputs are the demo benchmark's (APM:
:func:`vheval.models.prompt.apm_input` with oracle summaries; SUM: the rendered initial
observations at the run size 384x288). Tokenizers of each model's family are trained on the
demo corpus (small vocabularies; the output layer keeps the config's vocabulary size).

Random weights do not emit the end token where a trained model would (random BART emits it
first, random T5 never): every output is made exactly as long as the mean of the benchmark's
gold programs (APM) or oracle summaries (SUM, at most 40) in the model's own tokenizer
(``min_new_tokens`` = ``max_new_tokens``, stated in every row as ``max_new_tokens``), so both
loops do the same work per item.

Per model: the naive loop a user writes (tokenizer / image processor and ``generate`` per
episode, batch 1) over the same inputs (or only the first ``naive_items``: then the two rates
are over different inputs and only indicative), then vheval's adapter
(``inference_mode``, KV cache, dedup; APM inputs sorted by length into buckets of the batch
size, outputs in input order) at each batch size over ``items`` inputs; greedy decoding, so outputs must be equal (``outputs_equal`` compares the naive
items). ``peak_rss_mb`` is the process's peak so far (it only grows: models run in order).
"""

from __future__ import annotations

import resource
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError

__all__ = ["ModelBenchRow", "bench_models", "distinct_observation_bench", "observations_of",
           "resolve_device"]

APM_MODELS = ("bart", "t5", "bert")
SUM_MODELS = ("blip", "git")
#: the latent SUM -> projection -> APM pipeline (:mod:`vheval.bench.latent_models`)
LATENT_MODELS = ("latent",)


@dataclass(frozen=True, slots=True)
class ModelBenchRow:
    """One model, size and batch size."""

    role: str
    model: str
    size: str
    repo: str
    batch: int
    items: int
    items_per_s: float
    naive_items_per_s: float
    speedup: float
    outputs_equal: bool
    peak_rss_mb: float
    max_new_tokens: int
    device: str
    dtype: str
    threads: int
    cpu_speedup: float = 0.0
    """``speedup`` over process CPU seconds instead of wall seconds: with one thread each side
    it is far less sensitive to the other processes of a shared machine."""

    def to_json(self) -> dict[str, Any]:
        """JSON-able form."""
        return asdict(self)


def observations_of(episodes: Sequence[Any]) -> list[Any]:
    """The initial observation of each episode, rendered as ``vheval run`` does (384x288)."""
    from vheval.data import load_graph
    from vheval.env.render import render
    from vheval.models.types import Observation

    cache: dict[str, Any] = {}
    out = []
    for e in episodes:
        key = str(e.graph)
        if key not in cache:
            cache[key] = render(load_graph(e.graph))
        out.append(Observation(e.id, 0, "auto", image=cache[key]))
    return out


def _peak_rss_mb() -> float:
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return round(kb / (1024 * 1024) if sys.platform == "darwin" else kb / 1024, 1)


def resolve_device(device: str) -> str:
    """``auto`` -> ``cuda`` when present, else ``cpu`` (:func:`vheval.models.devices.resolve_device`)."""
    from vheval.models.devices import resolve_device as resolve

    return resolve(device)


def _dtype(name: str, device: str) -> Any:
    from vheval.models.devices import check_dtype, torch_dtype

    check_dtype(name, device)
    return torch_dtype(name)


def _demo_inputs() -> tuple[list[Any], list[str], list[str], list[Any]]:
    """(APM requests, gold programs, oracle summaries, rendered initial observations)."""
    from vheval.data import load_benchmark, load_graph
    from vheval.env.render import render
    from vheval.models.train.data import episode_summary, normalise_program
    from vheval.models.types import ActionRequest, Observation

    eps = load_benchmark("demo").episodes
    graphs = [load_graph(e.graph) for e in eps]
    summaries = [episode_summary(e, g, "oracle") for e, g in zip(eps, graphs, strict=True)]
    reqs = [ActionRequest(e.id, e.env_id, e.task_title, e.description, s)
            for e, s in zip(eps, summaries, strict=True)]
    gold = [normalise_program(e.program_text) for e in eps]
    obs = [Observation(e.id, 0, "auto", image=render(g)) for e, g in zip(eps, graphs, strict=True)]
    return reqs, gold, summaries, obs


def _mean_tokens(tokenizer: Any, texts: Sequence[str], cap: int) -> int:
    lengths = [len(tokenizer(t, add_special_tokens=False)["input_ids"]) + 1 for t in texts]
    return max(1, min(cap, round(sum(lengths) / max(1, len(lengths)))))


def _build(spec: Any, corpus: list[str], device: str, dtype: Any,
           tiny: bool = False) -> tuple[Any, Any]:
    from vheval.models.spec_build import model_from_spec, special_ids_of
    from vheval.models.tokenizers import train_family_tokenizer

    tokenizer = train_family_tokenizer(spec.family, corpus, vocab_size=2000,
                                       prefix_bos=spec.arch in ("blip", "git"))
    model = model_from_spec(spec, ids=special_ids_of(tokenizer), tiny=tiny)
    return model.to(device=device, dtype=dtype).eval(), tokenizer


def _exact_length(model: Any, cap: int) -> int:
    """Make every output exactly ``cap`` new tokens long (``min_new_tokens`` in the model's
    generation config, which both loops' ``generate`` reads) and return ``cap``.

    A random-weight decoder with tied embeddings mostly repeats its input token, and BART's
    decoder starts from the end token: without this, random BART emits ``</s>`` first and
    both loops time the encoder plus one step (every output empty)."""
    model.generation_config.min_new_tokens = cap
    return cap


def _timed_cpu(fn: Callable[[], list[Any]]) -> tuple[list[Any], float, float]:
    """``(outputs, wall seconds, process CPU seconds)``."""
    c0 = time.process_time()
    out, wall = _timed(fn)
    return out, wall, time.process_time() - c0


def _timed(fn: Callable[[], list[Any]]) -> tuple[list[Any], float]:
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _apm_rows(spec: Any, reqs: list[Any], gold: list[str], corpus: list[str], *,
              batches: Sequence[int], items: int, naive_items: int, device: str,
              dtype: Any, threads: int, tiny: bool) -> list[ModelBenchRow]:
    import torch

    from vheval.models.checkpoint import Checkpoint
    from vheval.models.hf_apm import HFSeq2Seq
    from vheval.models.prompt import apm_input
    from vheval.models.types import Decoding

    model, tokenizer = _build(spec, corpus, device, dtype, tiny)
    cap = _exact_length(model, _mean_tokens(tokenizer, gold, 256))
    texts = [apm_input(r) for r in reqs[:items]]

    def naive() -> list[str]:
        out = []
        for text in texts[:naive_items]:
            enc = tokenizer(text, return_tensors="pt", truncation=True, max_length=512,
                            return_token_type_ids=False).to(device)
            ids = model.generate(**enc, max_new_tokens=cap, do_sample=False, num_beams=1)
            out.append(tokenizer.decode(ids[0], skip_special_tokens=True).strip())
        return out

    base, t_naive, c_naive = _timed_cpu(naive)
    adapter = HFSeq2Seq(spec.arch, Checkpoint(spec.repo, Path("."), True, "sha256:random"),
                        model, tokenizer, device, Decoding(max_new_tokens=cap))
    rows = []
    for b in batches:
        def batched(b: int = b) -> list[str]:
            adapter.bucket = b  # all inputs at once: sorted by length into buckets of b
            with torch.inference_mode():
                return adapter.predict(reqs[:items])

        got, t, c = _timed_cpu(batched)
        rows.append(_row("apm", spec, b, got, t, c, base, t_naive, c_naive, cap, device,
                         dtype, threads))
    return rows


def _row(role: str, spec: Any, batch: int, got: list[str], t: float, c: float,
         base: list[str], t_naive: float, c_naive: float, cap: int, device: str, dtype: Any,
         threads: int) -> ModelBenchRow:
    """One measured row: batched against naive, in items per wall second and per CPU second."""
    rate, naive_rate = len(got) / t, len(base) / t_naive
    cpu_ratio = (len(got) / max(c, 1e-9)) / (len(base) / max(c_naive, 1e-9))
    return ModelBenchRow(role, spec.arch, spec.size, spec.repo, batch, len(got), round(rate, 3),
                         round(naive_rate, 3), round(rate / naive_rate, 2),
                         got[: len(base)] == base, _peak_rss_mb(), cap, device,
                         str(dtype).split(".")[-1], threads, round(cpu_ratio, 2))


def _sum_rows(spec: Any, obs: list[Any], summaries: list[str], corpus: list[str], *,
              batches: Sequence[int], items: int, naive_items: int, device: str,
              dtype: Any, threads: int, tiny: bool) -> list[ModelBenchRow]:
    import torch

    from vheval.models.checkpoint import Checkpoint
    from vheval.models.hf_sum import HFCaptioner
    from vheval.models.types import Decoding

    model, tokenizer = _build(spec, corpus, device, dtype, tiny)
    processor = _processor(spec)
    cap = _exact_length(model, _mean_tokens(tokenizer, summaries, 40))
    distinct = _distinct(obs)[:items]

    def naive() -> list[str]:
        out = []
        for o in distinct[:naive_items]:
            pixels = processor(images=o.image.convert("RGB"),
                               return_tensors="pt")["pixel_values"].to(device, dtype=dtype)
            ids = model.generate(pixel_values=pixels, max_new_tokens=cap, do_sample=False,
                                 num_beams=1)
            out.append(tokenizer.decode(ids[0], skip_special_tokens=True).strip())
        return out

    base, t_naive, c_naive = _timed_cpu(naive)
    adapter = HFCaptioner(spec.arch, Checkpoint(spec.repo, Path("."), True, "sha256:random"),
                          model, processor, tokenizer, device, Decoding(max_new_tokens=cap))
    rows = []
    for b in batches:
        def batched(b: int = b) -> list[str]:
            out: list[str] = []
            with torch.inference_mode():
                for s in range(0, len(distinct), b):
                    out.extend(adapter.summarize(distinct[s : s + b]))
            return out

        got, t, c = _timed_cpu(batched)
        rows.append(_row("sum", spec, b, got, t, c, base, t_naive, c_naive, cap, device,
                         dtype, threads))
    return rows


def _distinct(obs: list[Any]) -> list[Any]:
    """Observations with distinct images (batching is measured on distinct inputs)."""
    seen: set[bytes] = set()
    out = []
    for o in obs:
        key = o.image.tobytes()
        if key not in seen:
            seen.add(key)
            out.append(o)
    return out


def _processor(spec: Any) -> Any:
    """The repo's image processor (PIL backend), from its preprocessor_config values."""
    import importlib

    tf: Any = importlib.import_module("transformers")
    cfg = dict(spec.processor or {})
    kind = cfg.pop("image_processor_type")
    cfg.pop("processor_class", None)
    return getattr(tf, f"{kind}Pil")(**cfg)


def bench_models(size: str = "base", *, models: Sequence[str] | None = None,
                 batches: Sequence[int] = (1, 8, 32), items: int = 32, naive_items: int | None = None,
                 device: str = "auto", dtype: str = "float32",
                 threads: int = 1, tiny: bool = False) -> list[ModelBenchRow]:
    """Rows for every model of ``size`` (``tiny``: shrunk configs, for tests).

    Raises:
        ConfigError: unknown size, model, device or dtype.
    """
    import torch

    from vheval.models.hub_configs import repos_for

    if size not in ("base", "large"):
        raise ConfigError(f"size must be base or large, got {size!r}")
    chosen = tuple(models or (*SUM_MODELS, *APM_MODELS, *LATENT_MODELS))
    unknown = set(chosen) - set(SUM_MODELS + APM_MODELS + LATENT_MODELS)
    if unknown:
        raise ConfigError(f"unknown models {sorted(unknown)}",
                          hint=f"choose from {', '.join(SUM_MODELS + APM_MODELS + LATENT_MODELS)}")
    dev = resolve_device(device)
    torch_dtype = _dtype(dtype, dev)
    if threads > 0:
        torch.set_num_threads(threads)
    reqs, gold, summaries, obs = _demo_inputs()
    corpus = [*gold, *summaries, *(r.task_title + " " + r.description for r in reqs)]
    pool = repos_for(size)
    rows: list[ModelBenchRow] = []
    naive_n = items if naive_items is None else min(naive_items, items)
    torch.manual_seed(0)
    for name in chosen:
        if name in LATENT_MODELS:
            from .latent_models import latent_rows

            rows += latent_rows(size, lambda arch: _spec_of(pool, arch, size), batches=batches,
                                items=items, naive_items=naive_n, device=dev,
                                dtype=torch_dtype, threads=int(torch.get_num_threads()),
                                tiny=tiny)
            continue
        spec = next((s for s in pool if s.arch == name), None)
        if spec is None:
            raise ConfigError(f"no {size} config for {name}")
        n_threads = int(torch.get_num_threads())
        if name in SUM_MODELS:
            rows += _sum_rows(spec, obs, summaries, corpus, batches=batches, items=items,
                              naive_items=naive_n, device=dev, dtype=torch_dtype,
                              threads=n_threads, tiny=tiny)
        else:
            rows += _apm_rows(spec, reqs, gold, corpus, batches=batches, items=items,
                              naive_items=naive_n, device=dev, dtype=torch_dtype,
                              threads=n_threads, tiny=tiny)
    return rows


def _spec_of(pool: Sequence[Any], arch: str, size: str) -> Any:
    spec = next((s for s in pool if s.arch == arch), None)
    if spec is None:
        raise ConfigError(f"no {size} config for {arch}")
    return spec


def distinct_observation_bench(observations: Sequence[Any], captioner: Any, *,
                               naive_items: int = 4) -> dict[str, Any]:
    """SUM episodes per second over ``observations`` (one per episode): the naive loop
    (processor + ``generate`` per episode, measured on the first ``naive_items``) vs the
    adapter, which computes each distinct observation once."""
    import torch

    naive_obs = list(observations[:naive_items])

    def naive() -> list[str]:
        out: list[str] = []
        for o in naive_obs:
            pixels = captioner.processor(images=o.image.convert("RGB"),
                                         return_tensors="pt")["pixel_values"]
            ids = captioner.model.generate(pixel_values=pixels.to(captioner.device),
                                           max_new_tokens=captioner.decoding.max_new_tokens,
                                           do_sample=False, num_beams=1)
            out.append(captioner.tokenizer.decode(ids[0], skip_special_tokens=True).strip())
        return out

    base, t_naive = _timed(naive)
    with torch.inference_mode():
        got, t = _timed(lambda: captioner.summarize(list(observations)))
    naive_rate, rate = len(base) / t_naive, len(got) / t
    return {"episodes": len(got), "distinct": captioner.last_distinct,
            "episodes_per_s": round(rate, 3), "naive_episodes_per_s": round(naive_rate, 3),
            "speedup": round(rate / naive_rate, 2), "outputs_equal": got[: len(base)] == base,
            "peak_rss_mb": _peak_rss_mb()}
