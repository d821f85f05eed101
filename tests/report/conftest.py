"""Synthetic run directories for the report tests (schema of docs/design/interfaces.md).

Execution metrics in scores.json are computed here from the records by the documented rules
(mean over episodes; missing success counts 0), independently of vheval's own code, so the
report's numbers can be checked against them.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

TEXT = ("Bleu_1", "Bleu_2", "Bleu_3", "Bleu_4", "ROUGE_L", "METEOR", "CIDEr", "SPICE")
GOLD = "[WALK] <kitchen> (1)\n[GRAB] <cup> (1)\n[PUTIN] <cup> (1) <sink> (1)"


def make_records(envs: Sequence[str], seeds: Sequence[int], episodes_per_env: int,
                 rng: random.Random, *, quality: float = 0.6,
                 vary: bool = True) -> list[dict[str, Any]]:
    """Records for every (episode, seed); ``quality`` shifts success / exec rate; ``vary``
    False: the same predicted program for every episode (a collapsed APM)."""
    out = []
    for env in envs:
        for k in range(episodes_per_env):
            ep = f"{env}-ep{k}"
            split = "novel" if k % 3 == 2 else "in-distribution"
            n_gold = 1 + k % 4
            gold = "\n".join((GOLD.splitlines() * 2)[: n_gold + 1])
            for seed in seeds:
                n_steps = 3
                ok_steps = sum(rng.random() < quality for _ in range(n_steps))
                executable = ok_steps == n_steps
                fail = None if executable else ok_steps
                cat = None if executable else rng.choice(
                    ["precondition:not_close", "hallucinated_object", "parse_error"])
                out.append({
                    "schema_version": 1, "episode_id": ep, "env_id": env, "seed": seed,
                    "split": split, "task_title": f"Task {k}", "mode": "open",
                    "summary": "a kitchen with a cup", "reference_summary": "a kitchen",
                    "predicted_program": gold if vary else GOLD, "gold_program": gold,
                    "steps": [{"index": i, "text": line, "ok": fail is None or i < fail,
                               "error_category": cat if i == fail else None,
                               "error": "not close" if i == fail else None}
                              for i, line in enumerate(GOLD.splitlines())],
                    "executable": executable, "first_failed_step": fail,
                    "exec_rate": ok_steps / n_steps,
                    "success": (executable and rng.random() < 0.8) if k % 5 else None,
                    "gcr": rng.random() if k % 5 else None,
                    "error_category": cat, "failure_stage": None if executable else "execute",
                    "observation": None,
                })
    return out


def scores_from(records: Sequence[dict[str, Any]], config: dict[str, Any], rng: random.Random,
                *, spice: bool = False, items: bool = False) -> dict[str, Any]:
    """scores.json rows: execution means from the records, random text metrics.

    ``items=True`` adds sentence-level ``items`` for the all/all cell: for ROUGE_L the corpus
    value is their mean (as in pycocoevalcap), for Bleu_4 it is not.
    """
    rows: list[dict[str, Any]] = []
    item_rows: list[dict[str, Any]] = []
    envs = sorted({r["env_id"] for r in records})
    seeds = sorted({r["seed"] for r in records})
    for env in [*envs, "all"]:
        for split in ("all", "in-distribution", "novel"):
            for seed in seeds:
                recs = [r for r in records if r["seed"] == seed and (env == "all" or
                        r["env_id"] == env) and (split == "all" or r["split"] == split)]
                if not recs:
                    continue
                n = len(recs)
                execution = {
                    "exec_rate": sum(r["exec_rate"] for r in recs) / n,
                    "executable": sum(r["executable"] for r in recs) / n,
                    "success": sum(bool(r["success"]) for r in recs) / n,
                    "gcr": sum(r["gcr"] or 0.0 for r in recs) / n,
                }
                for cat in ("precondition:not_close", "hallucinated_object", "parse_error"):
                    execution[f"error:{cat}"] = sum(r["error_category"] == cat for r in recs) / n
                for metric, value in execution.items():
                    rows.append({"env": env, "seed": seed, "split": split,
                                 "target": "execution", "metric": metric, "value": value, "n": n})
                for target in ("program", "caption"):
                    for metric in TEXT:
                        value = None if metric == "SPICE" and not spice else rng.random()
                        if items and env == split == "all" and metric in ("ROUGE_L", "Bleu_4"):
                            sent = [rng.random() for _ in recs]
                            item_rows += [{"episode_id": r["episode_id"], "seed": seed,
                                           "target": target, "metric": metric, "value": v}
                                          for r, v in zip(recs, sent, strict=True)]
                            mean = sum(sent) / len(sent)
                            value = mean if metric == "ROUGE_L" else min(1.0, mean + 0.05)
                        rows.append({"env": env, "seed": seed, "split": split, "target": target,
                                     "metric": metric, "value": value, "n": n})
    doc = {"schema_version": 1, "config": config, "cider_scope": "per-env", "rows": rows}
    if items:
        doc["items"] = item_rows
    return doc


def build_run(root: Path, name: str, *, sum: str = "oracle", apm: str = "retrieval",
              objective: str = "il", regime: str = "fine-tuned",
              envs: Sequence[str] = ("env1", "env2", "env3"), seeds: Sequence[int] = (0, 1),
              episodes_per_env: int = 6, quality: float = 0.6, seed: int = 0,
              records: list[dict[str, Any]] | None = None, spice: bool = False,
              items: bool = False, benchmark: str = "demo",
              semantics: str = "vh-dataset", collapsed: bool = False) -> Path:
    """Write ``root/name/{records.jsonl,scores.json,manifest.json}`` and return the run dir."""
    rng = random.Random(seed)
    recs = records if records is not None else make_records(
        envs, seeds, episodes_per_env, rng, quality=quality, vary=not collapsed)
    config = {"name": name, "benchmark": benchmark, "sum": sum, "apm": apm,
              "objective": objective, "regime": regime, "mode": "open", "view": "auto",
              "seeds": sorted({r["seed"] for r in recs})}
    run = root / name
    run.mkdir(parents=True)
    (run / "records.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    (run / "scores.json").write_text(json.dumps(scores_from(recs, config, rng, spice=spice, items=items)))
    (run / "manifest.json").write_text(json.dumps(
        {"schema_version": 1, "config": {**config, "semantics": semantics}}))
    return run


RunFactory = Callable[..., Path]


@pytest.fixture
def make_run(tmp_path: Path) -> RunFactory:
    """``make_run(name, **build_run options) -> run dir`` under the test's tmp dir."""

    def factory(name: str, **kwargs: Any) -> Path:
        return build_run(tmp_path, name, **kwargs)

    return factory
