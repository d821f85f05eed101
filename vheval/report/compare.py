"""Run-vs-baseline comparison: the CI gate behind ``vheval compare``.

Per (target, metric, env) on split ``all``: the delta ``current - baseline`` (seed means), and,
for metrics that are means over episodes (execution metrics and ``error:<category>`` fractions)
when both sides are run directories with the same (episode, seed) pairs, a paired bootstrap
interval over episodes (``vheval.metrics.paired_bootstrap``; each episode's value is its mean
over seeds). Corpus-level text metrics, and any comparison of bare ``scores.json`` files, get the
delta only, and the result says so. See docs/design/report.md for the verdict rules.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from vheval.errors import ConfigError
from vheval.metrics.stats import paired_bootstrap
from vheval.report.frame import (
    RunSource,
    iter_records,
    read_items,
    read_scores,
    resolve_source,
)

__all__ = [
    "EPISODE_METRICS",
    "Comparison",
    "MetricDelta",
    "compare_runs",
    "render_comparison_markdown",
]

#: execution metrics that are means of a per-episode value (bootstrappable over episodes)
EPISODE_METRICS = ("exec_rate", "executable", "success", "gcr")

Verdict = Literal["regression", "worse", "same", "improved", "n/a"]
Method = Literal["paired-bootstrap", "delta-only"]


@dataclass(frozen=True, slots=True)
class MetricDelta:
    """One compared (target, metric, env)."""

    target: str
    metric: str
    env: str
    baseline: float | None
    """Baseline value (fraction; mean over seeds), ``None`` when unavailable."""
    current: float | None
    delta: float | None
    """``current - baseline``."""
    low: float | None
    """Lower bound of the paired bootstrap interval of ``delta`` (``None``: delta only)."""
    high: float | None
    n: int | None
    """Paired episodes behind the interval."""
    method: Method
    higher_is_better: bool
    verdict: Verdict
    note: str
    """Why there is no interval, or why n/a; empty otherwise."""


@dataclass(frozen=True, slots=True)
class Comparison:
    """The whole comparison; ``ok`` is what the CI gate tests."""

    baseline: str
    current: str
    rows: tuple[MetricDelta, ...]
    tolerance: float
    alpha: float
    seed: int
    n_resamples: int
    paired: bool
    """Whether records were paired (both sides run dirs with the same episodes)."""
    note: str

    @property
    def regressions(self) -> tuple[MetricDelta, ...]:
        """Rows that fail the gate."""
        return tuple(r for r in self.rows if r.verdict == "regression")

    @property
    def ok(self) -> bool:
        """No metric significantly worse by more than the tolerance."""
        return not self.regressions


@dataclass(frozen=True, slots=True)
class _Side:
    source: RunSource
    scores: pd.DataFrame
    records: tuple[dict[str, Any], ...] | None
    items: dict[tuple[str, str], dict[tuple[str, int], float]]


def _load(path: str | Path) -> _Side:
    source = resolve_source(path)
    frame = read_scores(source.scores)
    records = None if source.records is None else tuple(iter_records(source.records))
    return _Side(source, frame[frame["split"] == "all"], records, read_items(source.scores))


_FRACTIONS = ("error:", "failure_stage:")


def _is_fraction(metric: str) -> bool:
    """``error:<category>`` / ``failure_stage:<stage>`` shares: lower is better."""
    return metric.startswith(_FRACTIONS)


def _higher_is_better(metric: str) -> bool:
    return not _is_fraction(metric)


def _episode_value(rec: Mapping[str, Any], metric: str) -> float | None:
    """The per-episode value whose mean over episodes is the scores.json metric."""
    if metric.startswith("error:"):
        category = rec.get("error_category")
        if category is None and rec.get("executable") is False:
            category = "unknown"
        return 1.0 if category == metric[len("error:"):] else 0.0
    if metric.startswith("failure_stage:"):
        return 1.0 if rec.get("failure_stage") == metric[len("failure_stage:"):] else 0.0
    value = rec.get(metric)
    if value is None:
        # execution_summary counts a missing success / gcr as 0 (docs/design/metrics.md)
        return 0.0 if metric in ("success", "gcr") else None
    if isinstance(value, bool):
        return 1.0 if value else 0.0
    return float(value) if isinstance(value, int | float) else None


def _per_episode(records: Iterable[Mapping[str, Any]], metric: str,
                 env: str) -> dict[str, float]:
    acc: dict[str, list[float]] = defaultdict(list)
    for rec in records:
        if env != "all" and rec.get("env_id") != env:
            continue
        value = _episode_value(rec, metric)
        if value is not None:
            acc[str(rec["episode_id"])].append(value)
    return {ep: float(np.mean(v)) for ep, v in acc.items()}


def _pairs(records: Sequence[Mapping[str, Any]]) -> set[tuple[str, int]]:
    return {(str(r["episode_id"]), int(r["seed"])) for r in records}


def _check_same_episodes(base: _Side, cur: _Side) -> None:
    if base.records is not None and cur.records is not None:
        a, b = _pairs(base.records), _pairs(cur.records)
        if a != b:
            only_a, only_b = sorted(a - b), sorted(b - a)
            example = (only_a or only_b)[0]
            raise ConfigError(
                f"runs on different episodes: {len(only_a)} (episode, seed) pair(s) only in the "
                f"baseline, {len(only_b)} only in the current run (e.g. {example[0]!r} seed "
                f"{example[1]})",
                hint="compare runs of the same benchmark, split, environments and seeds",
            )
        return
    keys = ["env", "seed", "target", "metric"]
    merged = base.scores.merge(cur.scores, on=keys, suffixes=("_b", "_c"))
    envs_b, envs_c = set(base.scores["env"]), set(cur.scores["env"])
    if envs_b != envs_c:
        raise ConfigError(
            f"runs on different environments: only in the baseline {sorted(envs_b - envs_c)}, "
            f"only in the current run {sorted(envs_c - envs_b)}")
    if set(base.scores["seed"]) != set(cur.scores["seed"]):
        raise ConfigError(
            f"runs on different seeds: baseline {sorted(set(base.scores['seed']))}, current "
            f"{sorted(set(cur.scores['seed']))}")
    bad = merged[merged["n_b"] != merged["n_c"]]
    if len(bad):
        row = bad.iloc[0]
        raise ConfigError(
            f"runs on different episodes: {row['env']} seed {row['seed']} has n={row['n_b']} "
            f"in the baseline and n={row['n_c']} in the current run")


def _select(frame: pd.DataFrame, metrics: Sequence[str] | None) -> set[tuple[str, str]]:
    pairs = set(zip(frame["target"], frame["metric"], strict=True))
    if not metrics:
        return {p for p in pairs if not _is_fraction(p[1])}
    chosen: set[tuple[str, str]] = set()
    for spec in metrics:
        target, _, metric = spec.partition(".") if "." in spec else ("", "", spec)
        hit = {p for p in pairs if p[1] == metric and (not target or p[0] == target)}
        if not hit:
            raise ConfigError(
                f"metric {spec!r} is not in both runs",
                hint="available: " + ", ".join(sorted({m for _, m in pairs})) +
                     " (qualify with a target as TARGET.METRIC, e.g. caption.Bleu_4)")
        chosen |= hit
    return chosen


def _verdict(delta: float | None, low: float | None, high: float | None, higher: bool,
             tolerance: float) -> Verdict:
    if delta is None:
        return "n/a"
    sign = 1.0 if higher else -1.0
    d = sign * delta
    if low is None or high is None:
        if d < -tolerance:
            return "regression"
        return "improved" if d > tolerance else "same"
    lo, hi = sorted((sign * low, sign * high))
    if d < -tolerance:
        return "regression" if hi < 0 else "worse"
    return "improved" if d > tolerance and lo > 0 else "same"


def compare_runs(
    baseline: str | Path,
    current: str | Path,
    *,
    metrics: Sequence[str] | None = None,
    tolerance: float = 0.0,
    alpha: float = 0.05,
    seed: int = 0,
    n_resamples: int = 10_000,
) -> Comparison:
    """Compare ``current`` against ``baseline`` (each a run dir or a ``scores.json``).

    Args:
        metrics: metric names (``exec_rate``, ``Bleu_4``, ``caption.Bleu_4``); default every
            metric both sides have except the ``error:*`` / ``failure_stage:*`` shares (which
            can be named; lower is better for them).
        tolerance: absolute slack in the metric's own units (fractions: 0.01 = one table point).
        alpha: 1 - confidence level of the paired bootstrap interval.
        seed: bootstrap seed (the same seed gives the same intervals).

    Raises:
        ConfigError: the runs cover different episodes or seeds, a requested metric is missing,
            or a bad tolerance/alpha (usage errors, exit code 2).
        DataError: a file is malformed.
    """
    if tolerance < 0:
        raise ConfigError(f"tolerance must be >= 0, got {tolerance}")
    if not 0.0 < alpha < 1.0:
        raise ConfigError(f"alpha must be in (0, 1), got {alpha}")
    base, cur = _load(baseline), _load(current)
    _check_same_episodes(base, cur)
    paired = base.records is not None and cur.records is not None
    wanted = _select(base.scores, metrics) & _select(cur.scores, metrics)
    keys = ["target", "metric", "env"]

    def seed_mean(frame: pd.DataFrame) -> dict[tuple[str, str, str], float | None]:
        out: dict[tuple[str, str, str], float | None] = {}
        for key, group in frame.groupby(keys, sort=True):
            vals = group["value"].to_numpy()
            out[tuple(str(k) for k in key)] = (  # type: ignore[index]
                None if np.isnan(vals).any() else float(vals.mean()))
        return out

    b_vals, c_vals = seed_mean(base.scores), seed_mean(cur.scores)
    rows: list[MetricDelta] = []
    for key in sorted(set(b_vals) & set(c_vals), key=_order):
        if key[:2] not in wanted:
            continue
        rows.append(_row(key, b_vals[key], c_vals[key], base, cur, paired, tolerance, alpha,
                         seed, n_resamples))
    note = ("paired bootstrap over episodes for per-episode metrics (and for text metrics whose "
            "corpus value is the mean of their sentence scores, at env all); other corpus-level "
            "text metrics: delta only" if paired else
            "delta only: at least one side has no records.jsonl, so no per-episode pairing")
    return Comparison(str(baseline), str(current), tuple(rows), tolerance, alpha, seed,
                      n_resamples, paired, note)


def _order(key: tuple[str, str, str]) -> tuple[str, str, int, str]:
    target, metric, env = key
    return (target, metric, 0 if env == "all" else 1, env)


def _row(key: tuple[str, str, str], b: float | None, c: float | None, base: _Side, cur: _Side,
         paired: bool, tolerance: float, alpha: float, seed: int,
         n_resamples: int) -> MetricDelta:
    target, metric, env = key
    higher = _higher_is_better(metric)
    if b is None or c is None:
        return MetricDelta(target, metric, env, b, c, None, None, None, None, "delta-only",
                           higher, "n/a", "unavailable in "
                           + ("both runs" if b is None and c is None else
                              "the baseline" if b is None else "the current run"))
    episodic = target == "execution" and (metric in EPISODE_METRICS or _is_fraction(metric))
    if paired and not episodic and env == "all":
        texts = _text_episodes(base, cur, target, metric)
        if texts is not None:
            xb, xc = texts
            res = paired_bootstrap(xc, xb, seed=seed, n_resamples=n_resamples, alpha=alpha)
            return MetricDelta(target, metric, env, float(xb.mean()), float(xc.mean()),
                               res.delta, res.low, res.high, res.n, "paired-bootstrap",
                               higher, _verdict(res.delta, res.low, res.high, higher,
                                                tolerance),
                               "over sentence-level scores (their mean is the corpus value)")
    if not episodic or base.records is None or cur.records is None:
        note = ("corpus-level metric: delta only" if paired else
                "scores only: delta only")
        return MetricDelta(target, metric, env, b, c, c - b, None, None, None, "delta-only",
                           higher, _verdict(c - b, None, None, higher, tolerance), note)
    eb = _per_episode(base.records, metric, env)
    ec = _per_episode(cur.records, metric, env)
    common = sorted(set(eb) & set(ec))
    if not common:
        return MetricDelta(target, metric, env, b, c, c - b, None, None, None, "delta-only",
                           higher, _verdict(c - b, None, None, higher, tolerance),
                           "no per-episode values in records: delta only")
    xb = np.array([eb[e] for e in common])
    xc = np.array([ec[e] for e in common])
    res = paired_bootstrap(xc, xb, seed=seed, n_resamples=n_resamples, alpha=alpha)
    bm, cm = float(xb.mean()), float(xc.mean())
    return MetricDelta(target, metric, env, bm, cm, res.delta, res.low, res.high, res.n,
                       "paired-bootstrap", higher,
                       _verdict(res.delta, res.low, res.high, higher, tolerance), "")


def _text_episodes(base: _Side, cur: _Side, target: str, metric: str
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """Per-episode (seed-averaged) sentence scores of both sides, or ``None``.

    Only when both files carry ``items`` for the metric on the same (episode, seed) pairs *and*
    each seed's corpus value is the mean of its items (ROUGE_L, CIDEr, SPICE; not corpus BLEU
    or METEOR): then the interval is about the very number the tables show.
    """
    sides = []
    for side in (base, cur):
        items = side.items.get((target, metric))
        if not items:
            return None
        rows = side.scores[(side.scores["env"] == "all") & (side.scores["target"] == target)
                           & (side.scores["metric"] == metric)]
        for seed_value, value in zip(rows["seed"], rows["value"], strict=True):
            vals = [v for (_, s), v in items.items() if s == seed_value]
            if not vals or not np.isfinite(value) or abs(float(np.mean(vals)) - value) > 1e-9:
                return None
        sides.append(items)
    if set(sides[0]) != set(sides[1]):
        return None
    per_ep: list[dict[str, list[float]]] = [defaultdict(list), defaultdict(list)]
    for k, items in enumerate(sides):
        for (episode, _), value in items.items():
            per_ep[k][episode].append(value)
    episodes = sorted(per_ep[0])
    xb = np.array([np.mean(per_ep[0][e]) for e in episodes])
    xc = np.array([np.mean(per_ep[1][e]) for e in episodes])
    return xb, xc


def render_comparison_markdown(result: Comparison) -> str:
    """The comparison as a Markdown table (for ``$GITHUB_STEP_SUMMARY``), ×100 like the tables."""
    from vheval.report.render import render_md_template

    return render_md_template("compare.md.j2", result=result)
