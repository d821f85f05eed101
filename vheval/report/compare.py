"""Run-vs-baseline comparison: the CI gate behind ``vheval compare``.

Per (target, metric, env) on split ``all``: the delta ``current - baseline`` (each side's mean
over its trials of each trial's decoding-seed mean), and, for metrics that are means over
episodes (execution metrics and ``error:<category>`` fractions) when both sides are run
directories with the same (episode, seed) pairs, a bootstrap interval: episodes are resampled
jointly (paired) and, when a side has several trials (training runs of one configuration, e.g.
``runs/il-seed-*``), its trials are resampled too (``vheval.metrics.stats.trial_bootstrap``);
each row says which. Corpus-level text metrics, and any comparison of bare ``scores.json``
files, get the delta only, and the result says so. See docs/design/report.md.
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
from vheval.metrics.stats import trial_bootstrap
from vheval.report.frame import (
    RunSource,
    iter_records,
    read_items,
    read_run_info,
    read_scores,
    resolve_source,
)

__all__ = [
    "EPISODE_METRICS",
    "Comparison",
    "MetricDelta",
    "compare_runs",
    "expand_side",
    "expand_trials",
    "render_comparison_markdown",
]

#: execution metrics that are means of a per-episode value (bootstrappable over episodes)
EPISODE_METRICS = ("exec_rate", "executable", "success", "gcr")

Verdict = Literal["regression", "worse", "same", "improved", "n/a"]
Method = Literal["paired-bootstrap", "paired-bootstrap+trials", "delta-only"]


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
    trials: tuple[int, int] = (1, 1)
    """Trials (runs) on the baseline and the current side."""
    baseline_runs: tuple[str, ...] = ()
    """The run directories (or scores.json files) read for the baseline, in order."""
    current_runs: tuple[str, ...] = ()
    """The same for the current side."""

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


def _load_one(path: str | Path) -> _Side:
    source = resolve_source(path)
    frame = read_scores(source.scores)
    records = None if source.records is None else tuple(iter_records(source.records))
    return _Side(source, frame[frame["split"] == "all"], records, read_items(source.scores))


@dataclass(frozen=True, slots=True)
class _Group:
    """One side of a comparison: one run per trial (a single run is one trial)."""

    trials: tuple[_Side, ...]

    @property
    def records(self) -> tuple[tuple[dict[str, Any], ...], ...] | None:
        if any(t.records is None for t in self.trials):
            return None
        return tuple(t.records for t in self.trials)  # type: ignore[misc]

    @property
    def scores(self) -> pd.DataFrame:
        return self.trials[0].scores


def expand_side(spec: str | Path | Sequence[str | Path]) -> list[Path]:
    """A side of a comparison: one run dir / scores.json, or a list of them (the trials of one
    configuration). A path is always that path: ``exp[1]`` and ``v1,2`` are directory names,
    never a pattern or a list (:func:`expand_trials` reads patterns, on request).

    Raises:
        ConfigError: an empty side, or the same run twice (it would count as two trials).
    """
    items = [spec] if isinstance(spec, str | Path) else list(spec)
    out = [Path(item) for item in items if str(item)]
    if not out:
        raise ConfigError("expected a run directory or scores.json on each side")
    seen: dict[Path, Path] = {}
    for path in out:
        real = path.resolve()
        if real in seen:
            raise ConfigError(f"{path} is given twice on one side (as {seen[real]}); each run is "
                              "one trial", hint="name each trial once")
        seen[real] = path
    return out


def expand_trials(pattern: str) -> list[Path]:
    """The trials named by a glob ``pattern`` (``vheval compare --trials 'runs/il-seed-*'``),
    sorted; only run directories and ``scores.json`` files match.

    Raises:
        ConfigError: the pattern matches nothing, or it is itself an existing path while it
            matches other paths too (``exp[1]`` when both ``exp[1]`` and ``exp1`` exist): say
            which with ``glob.escape`` or without ``--trials``.
    """
    import glob

    hits = [Path(h) for h in sorted(glob.glob(pattern))
            if Path(h).is_dir() or Path(h).suffix == ".json"]
    if not hits:
        raise ConfigError(f"--trials pattern {pattern!r} matches no run directory",
                          hint="check the pattern (quote it so the shell leaves it to vheval)")
    literal = Path(pattern)
    if literal.exists() and [h for h in hits if h.resolve() != literal.resolve()]:
        raise ConfigError(
            f"--trials pattern {pattern!r} is also the name of an existing path, and it matches "
            f"{len(hits)} path(s) ({', '.join(map(str, hits[:3]))}); which is meant is ambiguous",
            hint=f"for that one path drop --trials; for the pattern escape the name "
                 f"({glob.escape(pattern)!r} matches only itself)")
    return hits


def _config_of(side: _Side) -> tuple[str, str, str, str]:
    """(sum, apm, objective, regime) configuration of a run, its trial id removed."""
    first = side.scores.iloc[0] if len(side.scores) else None
    if first is None:
        return ("", "", "", "")
    return (str(first["sum"]), str(first["apm"]), str(first["objective"]), str(first["regime"]))


def _load(spec: str | Path | Sequence[str | Path]) -> _Group:
    trials = tuple(_load_one(p) for p in expand_side(spec))
    first = trials[0]
    for other in trials[1:]:
        if _config_of(first) != _config_of(other):
            names = ("sum", "apm", "objective", "regime")
            diff = "; ".join(f"{n} {a!r} vs {b!r}" for n, a, b in
                             zip(names, _config_of(first), _config_of(other), strict=True) if a != b)
            raise ConfigError(
                f"{first.source.run_dir or first.source.scores} and "
                f"{other.source.run_dir or other.source.scores} are runs of different "
                f"configurations ({diff}), not trials of one: pooling them would average "
                "different systems",
                hint="trials of a configuration differ only in the training seed "
                     "(checkpoints DIR/seed-N, as `vheval train --seeds` writes); compare the "
                     "configurations one against the other instead")
        if (first.records is None) != (other.records is None):
            raise ConfigError(f"{first.source.scores} and {other.source.scores}: trials of one "
                              "side must all be run directories or all be scores.json files")
        if first.records is not None and other.records is not None \
                and _pairs(first.records) != _pairs(other.records):
            raise ConfigError(f"trials {first.source.run_dir} and {other.source.run_dir} cover "
                              "different (episode, seed) pairs",
                              hint="trials of a configuration are evaluated on the same episodes")
    return _Group(trials)


def _mode(source: RunSource) -> str:
    """``open`` / ``closed`` loop of a run (scores.json config, else the manifest)."""
    import json

    for path in (source.scores, None if source.run_dir is None
                 else source.run_dir / "manifest.json"):
        if path is None or not path.is_file():
            continue
        try:
            config = json.loads(path.read_text(encoding="utf-8-sig")).get("config") or {}
        except (OSError, ValueError, AttributeError):
            continue
        if isinstance(config, dict) and isinstance(config.get("mode"), str):
            return str(config["mode"])
    return "unknown"


def _check_comparable(base: _Group, cur: _Group) -> None:
    """What ``vheval report`` refuses to pool, ``compare`` refuses to compare: runs on other
    benchmarks or semantics profiles, and open- against closed-loop runs (a setting a bare
    scores.json does not record is not held against it). Episode sets: _check_same_episodes."""
    runs = [(t.source, read_run_info(t.source.run_dir or t.source.scores))
            for t in (*base.trials, *cur.trials)]
    (src0, info0), mode0 = runs[0], _mode(runs[0][0])

    def differ(a: str, b: str) -> bool:
        return a != b and "unknown" not in (a, b)

    for src, info in runs[1:]:
        mode = _mode(src)
        what = [name for name, a, b in (("benchmark", info0.benchmark, info.benchmark),
                                        ("semantics profile", info0.semantics, info.semantics),
                                        ("loop", mode0, mode))
                if differ(a, b)]
        if what:
            raise ConfigError(
                f"{src0.run_dir or src0.scores} ({info0.benchmark}, {info0.semantics}, "
                f"{mode0} loop) and {src.run_dir or src.scores} ({info.benchmark}, "
                f"{info.semantics}, {mode} loop) differ in {' and '.join(what)}: their numbers "
                "are not comparable",
                hint="compare runs of the same benchmark, semantics profile, loop and episodes "
                     "(`vheval report` refuses to pool these too)")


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


def _check_same_episodes(base: _Group, cur: _Group) -> None:
    if base.records is not None and cur.records is not None:
        a, b = _pairs(base.records[0]), _pairs(cur.records[0])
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
    baseline: str | Path | Sequence[str | Path],
    current: str | Path | Sequence[str | Path],
    *,
    metrics: Sequence[str] | None = None,
    tolerance: float = 0.0,
    alpha: float = 0.05,
    seed: int = 0,
    n_resamples: int = 10_000,
) -> Comparison:
    """Compare ``current`` against ``baseline`` (each a run dir or ``scores.json``, or the
    trials of one configuration as a list of them; a path is always that path, see
    :func:`expand_side` and, for patterns, :func:`expand_trials`).

    Args:
        metrics: metric names (``exec_rate``, ``Bleu_4``, ``caption.Bleu_4``); default every
            metric both sides have except the ``error:*`` / ``failure_stage:*`` shares (which
            can be named; lower is better for them).
        tolerance: absolute slack in the metric's own units (fractions: 0.01 = one table point).
        alpha: 1 - confidence level of the paired bootstrap interval.
        seed: bootstrap seed (the same seed gives the same intervals).

    Raises:
        ConfigError: the runs cover different benchmarks, semantics profiles, loops, episodes
            or seeds, a side pools runs of different configurations, a requested metric is
            missing, or a bad tolerance/alpha (usage errors, exit code 2).
        DataError: a file is malformed, or its records fail the run-directory validator
            (``vheval.pipeline.records``: duplicates, values out of range, not the manifest's
            episodes).
    """
    if tolerance < 0:
        raise ConfigError(f"tolerance must be >= 0, got {tolerance}")
    if not 0.0 < alpha < 1.0:
        raise ConfigError(f"alpha must be in (0, 1), got {alpha}")
    base, cur = _load(baseline), _load(current)
    _check_comparable(base, cur)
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

    def trial_mean(group: _Group) -> dict[tuple[str, str, str], float | None]:
        per = [seed_mean(t.scores) for t in group.trials]
        out: dict[tuple[str, str, str], float | None] = {}
        for key in set.intersection(*(set(p) for p in per)):
            vals = [p[key] for p in per]
            out[key] = None if any(v is None for v in vals) else float(np.mean(vals))  # type: ignore[arg-type]
        return out

    b_vals, c_vals = trial_mean(base), trial_mean(cur)
    rows: list[MetricDelta] = []
    for key in sorted(set(b_vals) & set(c_vals), key=_order):
        if key[:2] not in wanted:
            continue
        rows.append(_row(key, b_vals[key], c_vals[key], base, cur, paired, tolerance, alpha,
                         seed, n_resamples))
    nb, nc = len(base.trials), len(cur.trials)
    how = ("paired bootstrap over episodes" if nb == nc == 1 else
           f"bootstrap over episodes (paired) and over trials ({nb} baseline, {nc} current, "
           "resampled per side)")
    note = (f"{how} for per-episode metrics (and for text metrics whose corpus value is the "
            "mean of their sentence scores, at env all); other corpus-level text metrics: "
            "delta only" if paired else
            "delta only: at least one side has no records.jsonl, so no per-episode pairing")
    return Comparison(_name(base), _name(cur), tuple(rows), tolerance,
                      alpha, seed, n_resamples, paired, note, (nb, nc), _runs(base), _runs(cur))


def _runs(group: _Group) -> tuple[str, ...]:
    return tuple(str(t.source.run_dir or t.source.scores) for t in group.trials)


def _name(group: _Group) -> str:
    runs = _runs(group)
    return runs[0] if len(runs) == 1 else f"{len(runs)} trials ({', '.join(runs)})"


def _order(key: tuple[str, str, str]) -> tuple[str, str, int, str]:
    target, metric, env = key
    return (target, metric, 0 if env == "all" else 1, env)


def _row(key: tuple[str, str, str], b: float | None, c: float | None, base: _Group, cur: _Group,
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
    method: Method = ("paired-bootstrap" if len(base.trials) == len(cur.trials) == 1
                      else "paired-bootstrap+trials")
    if paired and not episodic and env == "all":
        texts = _text_episodes(base, cur, target, metric)
        if texts is not None:
            xb, xc = texts
            res = trial_bootstrap(xc, xb, seed=seed, n_resamples=n_resamples, alpha=alpha)
            return MetricDelta(target, metric, env, float(xb.mean()), float(xc.mean()),
                               res.delta, res.low, res.high, res.n, method,
                               higher, _verdict(res.delta, res.low, res.high, higher,
                                                tolerance),
                               "over sentence-level scores (their mean is the corpus value)")
    if not episodic or base.records is None or cur.records is None:
        note = ("corpus-level metric: delta only" if paired else
                "scores only: delta only")
        return MetricDelta(target, metric, env, b, c, c - b, None, None, None, "delta-only",
                           higher, _verdict(c - b, None, None, higher, tolerance), note)
    eb = [_per_episode(recs, metric, env) for recs in base.records]
    ec = [_per_episode(recs, metric, env) for recs in cur.records]
    common = sorted(set.intersection(*(set(e) for e in eb + ec)))
    if not common:
        return MetricDelta(target, metric, env, b, c, c - b, None, None, None, "delta-only",
                           higher, _verdict(c - b, None, None, higher, tolerance),
                           "no per-episode values in records: delta only")
    xb = np.array([[e[k] for k in common] for e in eb])
    xc = np.array([[e[k] for k in common] for e in ec])
    res = trial_bootstrap(xc, xb, seed=seed, n_resamples=n_resamples, alpha=alpha)
    bm, cm = float(xb.mean()), float(xc.mean())
    return MetricDelta(target, metric, env, bm, cm, res.delta, res.low, res.high, res.n,
                       method, higher,
                       _verdict(res.delta, res.low, res.high, higher, tolerance), "")


def _text_episodes(base: _Group, cur: _Group, target: str, metric: str
                   ) -> tuple[np.ndarray, np.ndarray] | None:
    """Per-trial, per-episode (seed-averaged) sentence scores of both sides, or ``None``.

    Only when every trial carries ``items`` for the metric on the same (episode, seed) pairs
    *and* each seed's corpus value is the mean of its items (ROUGE_L, CIDEr, SPICE; not corpus
    BLEU or METEOR): then the interval is about the very number the tables show.
    """
    all_items = []
    for side in (*base.trials, *cur.trials):
        items = side.items.get((target, metric))
        if not items:
            return None
        rows = side.scores[(side.scores["env"] == "all") & (side.scores["target"] == target)
                           & (side.scores["metric"] == metric)]
        for seed_value, value in zip(rows["seed"], rows["value"], strict=True):
            vals = [v for (_, s), v in items.items() if s == seed_value]
            if not vals or not np.isfinite(value) or abs(float(np.mean(vals)) - value) > 1e-9:
                return None
        all_items.append(items)
    if any(set(i) != set(all_items[0]) for i in all_items[1:]):
        return None
    episodes = sorted({e for e, _ in all_items[0]})

    def matrix(group: list[dict[tuple[str, int], float]]) -> np.ndarray:
        rows = []
        for items in group:
            per_ep: dict[str, list[float]] = defaultdict(list)
            for (episode, _), value in items.items():
                per_ep[episode].append(value)
            rows.append([np.mean(per_ep[e]) for e in episodes])
        return np.array(rows)

    nb = len(base.trials)
    return matrix(all_items[:nb]), matrix(all_items[nb:])


def render_comparison_markdown(result: Comparison) -> str:
    """The comparison as a Markdown table (for ``$GITHUB_STEP_SUMMARY``), ×100 like the tables."""
    from vheval.report.render import render_md_template

    return render_md_template("compare.md.j2", result=result)
