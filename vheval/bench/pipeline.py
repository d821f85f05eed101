"""``vheval bench pipeline``: episodes/s of open and closed loop, cold vs cached.

Each configuration (baselines ``oracle`` + ``retrieval``; tiny Hugging Face ``blip`` + ``bart``
built from configs when torch is installed) runs the embedded demo three times in one process on
one fresh cache file: *cold* (empty cache), *cached* (a new run directory, same cache: every model
output is a hit, the interpreter and thumbnails still run) and *rerun* (the same run directory
again: the finished run is resumed, nothing re-runs or re-scores). ``rollout_s`` excludes loading
and scoring; ``wall_s`` is the whole ``run()`` call (models loaded each time). Scoring uses
BLEU/ROUGE-L/CIDEr only (the METEOR JVM start would dominate every wall time).
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["bench_pipeline", "results_table", "tiny_specs"]

_METRICS = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "ROUGE_L", "CIDEr")


def tiny_specs(root: Path) -> tuple[str, str]:
    """Build tiny ``blip`` and ``bart`` checkpoints under ``root``; return their specs."""
    from vheval.models.tiny import build_tiny

    sum_dir = build_tiny("blip", root / "tiny-blip")
    apm_dir = build_tiny("bart", root / "tiny-bart")
    return f"blip={sum_dir}", f"bart={apm_dir}"


def _measure(label: str, sum_spec: str, apm_spec: str, mode: str, root: Path,
             limit: int | None) -> dict[str, Any]:
    from vheval.pipeline.cache import OutputCache
    from vheval.pipeline.config import RunConfig
    from vheval.pipeline.runner import run

    db = root / f"cache-{label}-{mode}.sqlite"
    out: dict[str, Any] = {"config": label, "sum": sum_spec.split("=")[0],
                           "apm": apm_spec.split("=")[0], "mode": mode}
    for phase, folder in (("cold", "a"), ("cached", "b"), ("rerun", "a")):
        cfg = RunConfig.from_mapping({
            "sum": sum_spec, "apm": apm_spec, "mode": mode, "limit": limit,
            "metrics": list(_METRICS), "output": root / f"run-{label}-{mode}-{folder}",
            "progress": False,
        }, source="bench")
        with OutputCache(db) as cache:
            result = run(cfg, cache=cache)
        eps = result.n_new / result.rollout_s if result.rollout_s > 0 else None
        out[phase] = {"episodes": result.n_new, "rollout_s": round(result.rollout_s, 4),
                      "wall_s": round(result.elapsed_s, 3),
                      "episodes_per_s": None if eps is None else round(eps, 2),
                      "cache_hits": result.cache_hits, "cache_misses": result.cache_misses}
    cold, cached = out["cold"]["rollout_s"], out["cached"]["rollout_s"]
    out["cached_speedup"] = round(cold / cached, 1) if cached > 0 else None
    out["rerun_speedup"] = round(out["cold"]["wall_s"] / out["rerun"]["wall_s"], 1)
    return out


def bench_pipeline(*, limit: int | None = None, tiny: bool = True,
                   log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Measure every configuration in both modes; returns a JSON-ready report.

    Args:
        limit: episodes per measurement (default: the whole demo benchmark).
        tiny: include tiny Hugging Face models (skipped, with a note, without torch).
        log: progress messages (one line per measurement).
    """
    say = log or (lambda _msg: None)
    report: dict[str, Any] = {"benchmark": "demo", "limit": limit, "cpu_count": os.cpu_count(),
                              "results": [], "notes": []}
    with tempfile.TemporaryDirectory(prefix="vheval-bench-") as tmp:
        root = Path(tmp)
        configs: list[tuple[str, str, str]] = [("baselines", "oracle", "retrieval")]
        if tiny:
            if importlib.util.find_spec("torch") is None:
                report["notes"].append("tiny models skipped: torch is not installed")
            else:
                say("building tiny blip and bart checkpoints ...")
                configs.append(("tiny", *tiny_specs(root)))
        for label, sum_spec, apm_spec in configs:
            for mode in ("open", "closed"):
                say(f"measuring {label} ({mode} loop) ...")
                report["results"].append(_measure(label, sum_spec, apm_spec, mode, root, limit))
    return report


def results_table(report: dict[str, Any]) -> Any:
    """A rich table of :func:`bench_pipeline`'s report."""
    from rich.table import Table

    table = Table(title="vheval bench pipeline (demo benchmark)",
                  caption="ep/s over rollout time; wall = whole run() call; "
                  "rerun = same command, same run directory")
    for col in ("SUM+APM", "mode", "n", "cold ep/s", "cached ep/s", "x", "cold wall s",
                "rerun wall s", "x"):
        table.add_column(col, justify="left" if col in ("SUM+APM", "mode") else "right",
                         no_wrap=col == "SUM+APM", min_width=16 if col == "SUM+APM" else None)
    for r in report["results"]:
        table.add_row(
            f"{r['sum']}+{r['apm']}", r["mode"], str(r["cold"]["episodes"]),
            str(r["cold"]["episodes_per_s"]), str(r["cached"]["episodes_per_s"]),
            f"{r['cached_speedup']}", str(r["cold"]["wall_s"]), str(r["rerun"]["wall_s"]),
            f"{r['rerun_speedup']}",
        )
    for note in report.get("notes", []):
        table.caption = f"{table.caption}; {note}"
    return table
