"""Threads and precision on CPU at base size: BART-base (random weights, real config), greedy,
one batch of 8 demo inputs, exactly 32 new tokens; 1 vs 2 threads and float32 vs bfloat16 vs float16,
interleaved ``--repeats`` times; medians of wall and process-CPU seconds.

    python scripts/measure_cpu_settings.py [--repeats 3]

What ``vheval.models.threads`` (default 1 thread) and ``vheval.models.devices`` (reduced
precision refused on CPU) were chosen from; docs/design/models.md has the numbers.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--skip-two", action="store_true", help="leave out 2 threads")
    args = parser.parse_args()
    import torch

    from vheval.bench.models import _build, _demo_inputs
    from vheval.models.hub_configs import repos_for
    from vheval.models.prompt import apm_input

    reqs, gold, summaries, _obs = _demo_inputs()
    corpus = [*gold, *summaries, *(r.task_title + " " + r.description for r in reqs)]
    spec = next(s for s in repos_for("base") if s.arch == "bart")
    torch.manual_seed(0)
    model, tok = _build(spec, corpus, "cpu", torch.float32)
    model.generation_config.min_new_tokens = 32
    enc = tok([apm_input(r) for r in reqs[:8]], padding=True, return_tensors="pt",
              return_token_type_ids=False)
    settings = [(1, torch.float32), (2, torch.float32), (1, torch.bfloat16), (1, torch.float16)]
    if args.skip_two:
        settings.remove((2, torch.float32))
    times: dict[str, list[tuple[float, float]]] = {}
    for _ in range(args.repeats):
        for threads, dtype in settings:
            torch.set_num_threads(threads)
            model.to(dtype=dtype)
            c0, t0 = time.process_time(), time.perf_counter()
            with torch.inference_mode():
                model.generate(**enc, max_new_tokens=32, do_sample=False, num_beams=1)
            key = f"{threads} thread(s), {str(dtype).split('.')[-1]}"
            times.setdefault(key, []).append((time.perf_counter() - t0,
                                              time.process_time() - c0))
    print(f"load average {os.getloadavg()}")
    for key, rows in times.items():
        wall = statistics.median(r[0] for r in rows)
        cpu = statistics.median(r[1] for r in rows)
        print(f"{key}: wall {wall:.2f} s, cpu {cpu:.2f} s (runs: "
              + ", ".join(f"{r[0]:.2f}" for r in rows) + ")")


if __name__ == "__main__":
    main()
