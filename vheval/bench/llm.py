"""``vheval bench llm``: requests/s and tokens/s of the ``openai`` APM against one endpoint,
``max_concurrency`` requests in flight against one at a time, same server, same run.

Both sides send the same requests (the ``vh-program`` prompt for the first ``requests``
held-out demo episodes, oracle summaries, greedy, ``max_tokens``) through
:class:`vheval.models.llm.adapter.OpenAIPlanner` with no cache, alternating one-at-a-time and
concurrent passes ``repeats`` times; each row is the median pass. Greedy replies should be the
same on both sides (``outputs_equal``; a server that batches may differ in the last bits).
Without ``base_url`` the bench trains the tiny chat LM (:mod:`vheval.models.llm.tiny`) and
starts ``transformers serve`` for it on 127.0.0.1 (optionally with continuous batching).
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

__all__ = ["LLMBenchRow", "bench_llm"]


@dataclass(frozen=True, slots=True)
class LLMBenchRow:
    """One side of the comparison (median pass)."""

    mode: str
    """``one-at-a-time`` or ``concurrent``."""
    concurrency: int
    """Requests in flight at once."""
    requests: int
    """Requests per pass."""
    wall_s: float
    """Median seconds per pass."""
    requests_per_s: float
    completion_tokens_per_s: float
    total_tokens_per_s: float
    """Prompt + completion tokens per second."""
    speedup: float
    """Requests/s over the one-at-a-time side's."""
    outputs_equal: bool
    """Every reply equals the one-at-a-time reply to the same request."""
    server: str
    """What answered (``transformers serve (tiny chat LM)`` or the base URL)."""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def _requests(n: int) -> list[Any]:
    from vheval.data import load_benchmark
    from vheval.models.oracle import OracleSummarizer
    from vheval.models.types import ActionRequest, Observation
    from vheval.pipeline.selection import training_episodes

    bench = load_benchmark("demo")
    train = {ep.id for ep in training_episodes(bench)}
    episodes = [ep for ep in bench.episodes if ep.id not in train][:n]
    from vheval.data import load_graph

    oracle = OracleSummarizer()
    out = []
    for ep in episodes:
        graph = load_graph(ep.graph)
        summary = oracle.summarize([Observation(ep.id, 0, "auto", graph=graph)])[0]
        out.append(ActionRequest(ep.id, ep.env_id, ep.task_title, ep.description, summary,
                                 graph=graph))
    return out


def _pass(planner: Any, requests: Sequence[Any]) -> tuple[float, list[str], dict[str, int]]:
    before = dict(planner.usage())
    t0 = time.perf_counter()
    texts = planner.predict(list(requests))
    wall = time.perf_counter() - t0
    after = planner.usage()
    return wall, texts, {k: after[k] - before.get(k, 0) for k in after if k != "max_in_flight"}


def bench_llm(*, base_url: str | None = None, model: str | None = None, requests: int = 12,
              concurrency: int = 8, repeats: int = 3, max_tokens: int = 64,
              continuous_batching: bool = False,
              log: Callable[[str], None] = lambda _msg: None) -> list[LLMBenchRow]:
    """Measure both sides; returns ``[one-at-a-time, concurrent]``.

    Raises:
        ConfigError: ``base_url`` without ``model`` (or the reverse), bad counts.
        AdapterError: the endpoint cannot be reached.
    """
    from vheval.errors import ConfigError

    if (base_url is None) != (model is None):
        raise ConfigError("--base-url and --model go together (or neither: a local tiny server)")
    if min(requests, concurrency, repeats, max_tokens) < 1:
        raise ConfigError("--requests, --concurrency, --repeats and --max-tokens must be >= 1")
    asks = _requests(requests)
    if base_url is not None and model is not None:
        return _measure(base_url, model, asks, concurrency, repeats, max_tokens, base_url, log)
    from vheval.data import load_benchmark
    from vheval.models.llm.serve import LocalServer
    from vheval.models.llm.tiny import build_tiny_chat_lm
    from vheval.pipeline.selection import training_episodes

    with tempfile.TemporaryDirectory(prefix="vheval-bench-llm-") as tmp:
        log("training the tiny chat LM...")
        lm = build_tiny_chat_lm(training_episodes(load_benchmark("demo")), Path(tmp) / "lm")
        extra = ("--continuous-batching",) if continuous_batching else ()
        log("starting transformers serve on 127.0.0.1...")
        with LocalServer(lm, log=Path(tmp) / "serve.log", extra_args=extra) as srv:
            name = "transformers serve (tiny chat LM" + (
                ", continuous batching)" if continuous_batching else ")")
            return _measure(srv.base_url, str(lm), asks, concurrency, repeats, max_tokens,
                            name, log)


def _measure(base_url: str, model: str, asks: Sequence[Any], concurrency: int, repeats: int,
             max_tokens: int, server: str, log: Callable[[str], None]) -> list[LLMBenchRow]:
    from vheval.models.llm.adapter import OpenAIPlanner
    from vheval.models.llm.settings import LLMSettings

    def planner(c: int, *, check: bool = False) -> Any:
        """A fresh planner per pass: nothing cached or remembered from an earlier pass."""
        p = OpenAIPlanner(model)
        p.configure(LLMSettings(base_url=base_url, max_tokens=max_tokens, max_concurrency=c),
                    None, preflight=check)
        return p

    planner(1, check=True).predict(list(asks[:1]))  # warm-up (model load, first request)
    walls: dict[int, list[float]] = {1: [], concurrency: []}
    usage: dict[int, list[dict[str, int]]] = {1: [], concurrency: []}
    outputs: dict[int, list[str]] = {}
    for r in range(repeats):
        for c in (1, concurrency) if r % 2 == 0 else (concurrency, 1):
            wall, texts, used = _pass(planner(c), asks)
            walls[c].append(wall)
            usage[c].append(used)
            outputs.setdefault(c, texts)
            log(f"pass {r + 1}/{repeats}, concurrency {c}: {wall:.2f} s")
    rows = []
    base_rps = None
    for c in (1, concurrency):
        i = walls[c].index(sorted(walls[c])[len(walls[c]) // 2])  # the median pass
        wall, used = walls[c][i], usage[c][i]
        rps = len(asks) / wall
        base_rps = base_rps or rps
        rows.append(LLMBenchRow(
            mode="one-at-a-time" if c == 1 else "concurrent", concurrency=c,
            requests=len(asks), wall_s=round(wall, 3), requests_per_s=round(rps, 3),
            completion_tokens_per_s=round(used["completion_tokens"] / wall, 1),
            total_tokens_per_s=round(used["total_tokens"] / wall, 1),
            speedup=round(rps / base_rps, 2), outputs_equal=outputs[c] == outputs[1],
            server=server))
    return rows
