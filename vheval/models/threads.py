"""How many CPU threads torch may use: a setting with a measured default.

Default 1 (``DEFAULT_THREADS``): on the shared 2-core machine, one intra-op thread was faster
than two for tiny-model inference under load (measurements in docs/design/models.md). Override
with :func:`set_threads` or ``$VHEVAL_THREADS``; ``0`` leaves torch's own choice.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any

from vheval.errors import ConfigError

__all__ = ["DEFAULT_THREADS", "apply_threads", "requested_threads", "set_threads"]

DEFAULT_THREADS = 1
_requested: int | None = None


def requested_threads() -> int:
    """The thread count in force: :func:`set_threads`, else ``$VHEVAL_THREADS``, else the default.

    Raises:
        ConfigError: ``$VHEVAL_THREADS`` is not a non-negative integer.
    """
    if _requested is not None:
        return _requested
    env = os.environ.get("VHEVAL_THREADS", "").strip()
    if not env:
        return DEFAULT_THREADS
    if not (env.isascii() and env.isdigit()):
        raise ConfigError(f"VHEVAL_THREADS must be a non-negative integer, got {env!r}")
    return int(env)


def set_threads(n: int | None) -> None:
    """Choose the torch thread count (``None``: back to env/default); applied now if torch is loaded."""
    global _requested
    if n is not None and n < 0:
        raise ConfigError(f"threads must be >= 0, got {n}")
    _requested = n
    if "torch" in sys.modules:
        apply_threads()


def apply_threads() -> int:
    """Apply :func:`requested_threads` to torch (imports torch); returns torch's thread count."""
    import torch

    n = requested_threads()
    if n > 0 and torch.get_num_threads() != n:
        torch.set_num_threads(n)
    return int(torch.get_num_threads())


def benchmark_threads(
    counts: tuple[int, ...] = (1, 2), *, repeats: int = 6, batch: int = 8, new_tokens: int = 32
) -> dict[int, float]:
    """Median seconds for a tiny BART to generate ``new_tokens`` for ``batch`` inputs, per count.

    Repetitions interleave the counts (1,2 then 2,1...) so load drift hits both alike. Run with
    ``python -m vheval.models.threads``; the thread setting is restored afterwards.
    """
    import statistics
    import tempfile

    import torch

    from .prompt import apm_input
    from .registry import build_predictor
    from .tiny import build_tiny
    from .types import ActionRequest

    before = _requested
    reqs = [ActionRequest(str(i), "env1", "Wash cup", "Clean the cup in the sink.",
                          "I am in the kitchen. Near me: the fridge (closed), 2 chairs.")
            for i in range(batch)]
    times: dict[int, list[float]] = {n: [] for n in counts}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            apm: Any = build_predictor(f"bart={build_tiny('bart', tmp)}")
            enc = apm.tokenizer([apm_input(r) for r in reqs], padding=True, return_tensors="pt",
                                return_token_type_ids=False)
            for rep in range(repeats):
                for n in counts if rep % 2 == 0 else counts[::-1]:
                    set_threads(n)
                    with torch.inference_mode():
                        start = time.perf_counter()
                        apm.model.generate(**enc, min_new_tokens=new_tokens,
                                           max_new_tokens=new_tokens, do_sample=False)
                        times[n].append(time.perf_counter() - start)
    finally:
        set_threads(before)
    return {n: statistics.median(v) for n, v in times.items()}


if __name__ == "__main__":
    for count, seconds in benchmark_threads().items():
        print(f"threads={count}: {seconds:.3f} s median (tiny BART, batch 8, 32 new tokens)")
