"""``scores.json`` from a run's records: tidy rows per env/'all' x seed x split x target x metric.

The pipeline decides *which* texts form a cell (docs/design/interfaces.md, "Run directory");
:mod:`vheval.metrics` computes every number (one ``score_grid`` call for the whole run, so one
tokenizer pass and one METEOR JVM). CIDEr's IDF scope is the run's ``cider_scope``
(:mod:`vheval.pipeline.cider_scope`): ``split`` (default) scores CIDEr-D once over every episode
of a seed and gives each cell the mean of its episodes' item scores; ``env`` lets each cell score
its own references (null below ``MIN_IDF_DOCUMENTS`` episodes). Every other metric scores each
cell's own texts.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vheval.pipeline import cider_scope as scope_rules
from vheval.pipeline.config import RunConfig
from vheval.pipeline.rundir import SCHEMA_VERSION

__all__ = ["EXECUTION_ROW_METRICS", "ScoreJob", "cell_groups", "score_many", "score_records"]

EXECUTION_ROW_METRICS = ("exec_rate", "executable", "success", "gcr")
_SPLITS = ("in-distribution", "novel")

CellKey = tuple[str, int, str, str]  # env, seed, split, target


def cell_groups(
    records: Sequence[Mapping[str, Any]],
) -> dict[tuple[str, int, str], list[Mapping[str, Any]]]:
    """Records grouped by ``(env or "all", seed, split or "all")``, in a stable order.

    Groups with no record are absent (a benchmark without novel tasks has no novel rows).
    """
    groups: dict[tuple[str, int, str], list[Mapping[str, Any]]] = {}
    envs = sorted({str(r["env_id"]) for r in records}, key=_env_order)
    seeds = sorted({int(r["seed"]) for r in records})
    for seed in seeds:
        for env in ["all", *envs]:
            for split in ("all", *_SPLITS):
                members = [
                    r for r in records
                    if int(r["seed"]) == seed
                    and (env == "all" or r["env_id"] == env)
                    and (split == "all" or r.get("split") == split)
                ]
                if members:
                    groups[(env, seed, split)] = members
    return groups


def _env_order(env: str) -> tuple[str, int, str]:
    head = env.rstrip("0123456789")
    tail = env[len(head):]
    return (head, int(tail) if tail else -1, env)


def _text_pairs(members: Sequence[Mapping[str, Any]], target: str
                ) -> tuple[dict[str, list[str]], dict[str, str]]:
    from vheval.program import program_to_words

    refs: dict[str, list[str]] = {}
    hyps: dict[str, str] = {}
    for rec in members:
        key = str(rec["episode_id"])
        if target == "program":
            refs[key] = [program_to_words(str(rec.get("gold_program") or ""))]
            hyps[key] = program_to_words(str(rec.get("predicted_program") or ""))
        else:
            many = rec.get("reference_summaries")
            if isinstance(many, list) and many:
                refs[key] = [str(r) for r in many]
            else:
                refs[key] = [str(rec.get("reference_summary") or "")]
            hyps[key] = str(rec.get("summary") or "")
    return refs, hyps


def score_records(records: Sequence[Mapping[str, Any]], config: RunConfig, *,
                  name: str, labels: tuple[str, str] | None = None) -> dict[str, Any]:
    """Build the ``scores.json`` document for ``records`` (one per (episode, seed)).

    Rows: text metrics for targets ``program`` and ``caption`` (``value`` None when a metric is
    unavailable, e.g. SPICE without CoreNLP), and target ``execution`` with ``exec_rate``,
    ``executable``, ``success``, ``gcr`` and ``error:<category>`` fractions. ``items`` holds the
    sentence-level text scores of the ``all``/``all`` cell per seed, for paired tests.
    """
    return score_many([ScoreJob(records, config, name, labels)])[0]


@dataclass(frozen=True, slots=True)
class ScoreJob:
    """One run to score: its records, settings, name and table labels."""

    records: Sequence[Mapping[str, Any]]
    """One record per selected (episode, seed), in the run's order."""
    config: RunConfig
    """The run's settings (metrics, labels, config block of scores.json)."""
    name: str
    """The run's name in scores.json."""
    labels: tuple[str, str] | None = None
    """``(objective, regime)``; None = the config's values."""


def score_many(jobs: Sequence[ScoreJob]) -> list[dict[str, Any]]:
    """``scores.json`` documents for many runs, with one ``score_grid_detailed`` call per set of
    metrics (one tokenizer pass, one METEOR session for a whole grid; used by the distributed
    backend). Every cell scores only its own references, so each document equals
    :func:`score_records` of that run alone."""
    from vheval.errors import JavaError
    from vheval.metrics import score_grid_detailed

    grouped = [cell_groups(job.records) for job in jobs]
    by_metrics: dict[tuple[str, ...], list[int]] = {}
    for i, job in enumerate(jobs):
        by_metrics.setdefault(tuple(job.config.metrics), []).append(i)
    scored: list[dict[CellKey, Any]] = [{} for _ in jobs]
    unavailable: list[dict[str, str]] = [{} for _ in jobs]
    n_cells = [0 for _ in jobs]
    for metrics, members in by_metrics.items():
        cells: dict[tuple[int, str, int, str, str], tuple[dict[str, list[str]], dict[str, str]]]
        cells = {}
        for i in members:
            for (env, seed, split), group in grouped[i].items():
                for target in ("program", "caption"):
                    cells[(i, env, seed, split, target)] = _text_pairs(group, target)
                    n_cells[i] += 1
        try:
            result = score_grid_detailed(cells, metrics=list(metrics)) if cells else {}
        except JavaError as exc:  # no Java: text metrics are unavailable, execution still counts
            result = {}
            for i in members:
                unavailable[i] = {metric: exc.message for metric in metrics}
        for (i, env, seed, split, target), value in result.items():
            scored[i][(env, seed, split, target)] = value
    return [_document(job, grouped[i], scored[i], unavailable[i], n_cells[i] > 0)
            for i, job in enumerate(jobs)]


def _document(job: ScoreJob, groups: Mapping[tuple[str, int, str], list[Mapping[str, Any]]],
              scored: Mapping[CellKey, Any], unavailable: dict[str, str],
              any_cells: bool) -> dict[str, Any]:
    from vheval.metrics import execution_summary

    records, config, name, labels = job.records, job.config, job.name, job.labels
    scope = config.cider_scope
    rows: list[dict[str, Any]] = []
    items: list[dict[str, Any]] = []
    for (env, seed, split), members in groups.items():
        n = len(members)
        for target in ("program", "caption"):
            result = scored.get((env, seed, split, target))
            if result is None:
                rows.extend(_row(env, seed, split, target, metric, None, n)
                            for metric in config.metrics)
                continue
            unavailable.update(result.unavailable)
            for metric in config.metrics:
                value = result.corpus.get(metric)
                if metric == "CIDEr" and value is not None:
                    value = _cider(scope, scored, (env, seed, split, target), members, value)
                    if value is None:
                        unavailable["CIDEr"] = scope_rules.env_na_reason()
                rows.append(_row(env, seed, split, target, metric, value, n))
            if env == "all" and split == "all":
                for metric, values in result.items.items():
                    for ep_id, value in zip(result.ids, values, strict=True):
                        items.append({"episode_id": ep_id, "seed": seed, "target": target,
                                      "metric": metric, "value": float(value)})
        summary = execution_summary(members)
        for metric in EXECUTION_ROW_METRICS:
            rows.append(_row(env, seed, split, "execution", metric, summary[metric], n))
        for category, fraction in summary["errors"].items():
            rows.append(_row(env, seed, split, "execution", f"error:{category}", fraction, n))
        for stage in ("summary", "action", "execution"):
            count = sum(1 for r in members if r.get("failure_stage") == stage)
            rows.append(_row(env, seed, split, "execution", f"failure_stage:{stage}",
                             count / n, n))
    return {
        "schema_version": SCHEMA_VERSION,
        "config": {
            "name": name,
            "benchmark": config.benchmark,
            "sum": config.sum,
            "apm": config.apm,
            "objective": labels[0] if labels else (config.objective or "none"),
            "regime": labels[1] if labels else (config.regime or "n/a"),
            "mode": config.mode,
            "view": config.view,
            "seeds": list(config.seeds),
            "eval_set": config.eval_set,
            "semantics": config.semantics,
            **({"coupling": config.coupling}
               if getattr(config, "coupling", "text") != "text" else {}),
        },
        "cider_scope": scope,
        "cider_min_documents": scope_rules.MIN_IDF_DOCUMENTS if scope == "env" else None,
        "caption_references": sorted({str(r.get("reference_source") or "authored")
                                      for r in records}),
        "n_records": len(records),
        "unavailable": unavailable,
        "text_scored": bool(scored) or not any_cells,
        "rows": rows,
        "items": items,
    }


def _cider(scope: str, scored: Mapping[CellKey, Any], key: CellKey,
           members: Sequence[Mapping[str, Any]], own: float) -> float | None:
    """A cell's CIDEr under ``scope``: ``env``, its own value (None below the documents
    threshold); ``split``, the mean of its episodes' item scores in the seed's whole corpus (the
    ``all`` / ``all`` cell, whose own value is that mean as pycocoevalcap computes it)."""
    env, seed, split, target = key
    if scope == "env":
        return own if len(members) >= scope_rules.MIN_IDF_DOCUMENTS else None
    if env == "all" and split == "all":
        return own
    corpus = scored[("all", seed, "all", target)]
    per_item = dict(zip(corpus.ids, corpus.items["CIDEr"], strict=True))
    return scope_rules.split_cell(per_item, [str(r["episode_id"]) for r in members])


def _row(env: str, seed: int, split: str, target: str, metric: str, value: Any,
         n: int) -> dict[str, Any]:
    return {"env": env, "seed": seed, "split": split, "target": target, "metric": metric,
            "value": None if value is None else float(value), "n": n}
