"""``run(config)``: the main job. Validate everything, roll out, append records, score, resume.

Order matters: every check that can fail on user input (config, benchmark, envs, model specs and
checkpoints, observation manifest, run-directory identity) happens in :func:`prepare`, before any
episode is run. After that, failures are per episode and recorded. See docs/design/pipeline.md.
"""

from __future__ import annotations

import itertools
import json
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.data.episode import Episode
from vheval.digest import file_sha256
from vheval.errors import ConfigError, DataError, RunStopped
from vheval.pipeline.cache import OutputCache, stable_hash
from vheval.pipeline.config import RunConfig
from vheval.pipeline.labels import run_labels
from vheval.pipeline.manifest import (
    data_hash,
    describe_models,
    git_commit,
    now_iso,
    package_versions,
)
from vheval.pipeline.observe import (
    ObservationSaver,
    ObservationSource,
    PrerenderedObservations,
    RenderedObservations,
)
from vheval.pipeline.progress import RunProgress, phase
from vheval.pipeline.records import check_records, episode_set_digest
from vheval.pipeline.rollout import (
    EpisodeInput,
    Models,
    episode_fingerprint,
    rollout_closed,
    rollout_open,
)
from vheval.pipeline.rundir import SCHEMA_VERSION, RunDir, read_numbered_records
from vheval.pipeline.scoring import score_records
from vheval.pipeline.selection import Selection, episode_inputs, select

__all__ = ["Plan", "RunResult", "cache_path", "prepare", "run", "spec_fingerprints"]



@dataclass(frozen=True, slots=True)
class RunResult:
    """What a finished run produced."""

    run_dir: Path
    """The run directory (manifest.json, records.jsonl, scores.json)."""
    scores: dict[str, Any]
    """The scores.json document."""
    n_records: int
    """Records scored (one per selected (episode, seed))."""
    n_new: int
    """Records produced by this invocation (the rest were resumed)."""
    cache_hits: int
    """Model outputs served from the cache."""
    cache_misses: int
    """Model outputs computed."""
    rollout_s: float
    """Seconds spent rolling out episodes (excludes loading and scoring)."""
    elapsed_s: float
    """Seconds for the whole call."""
    n_train: int = 0
    """Episodes in the training split (excluded from evaluation with ``eval_set="held-out"``)."""
    warnings: tuple[str, ...] = ()
    """What the user must know about these numbers (also in the manifest's ``warnings``): a
    closed loop over a checkpoint trained for whole programs, episodes failed for a reason of
    their own adapter (``sum:*`` / ``apm:*``, e.g. a precomputed file without their line)."""
    usage: dict[str, int] | None = None
    """An LLM APM's requests, retries, cached replies and tokens in this session (None for
    other APMs; also the manifest's ``llm_usage``)."""


@dataclass(slots=True)
class Plan:
    """Everything a run needs, checked: the selection, the models, the observation source."""

    config: RunConfig
    benchmark: Any
    episodes: list[Episode]
    train: list[Episode]
    models: Models
    geometry: dict[str, dict[str, Any] | None] = field(default_factory=dict)
    equivalence: dict[str, tuple[str, ...]] | None = None
    """Class-name equivalence for grounding ``(script_id)`` references (benchmark resources)."""
    warnings: list[str] = field(default_factory=list)
    """Settings-level warnings found while preparing (see :attr:`RunResult.warnings`)."""


def cache_path() -> Path:
    """The shared model-output cache file (``vheval.paths.cache_dir()/outputs-v2.sqlite``).

    v2: rows carry digests (see :mod:`vheval.pipeline.cache`); a new name, so an older vheval
    sharing the cache folder keeps its own file instead of fighting over one layout.
    """
    from vheval.paths import cache_dir

    return cache_dir() / "outputs-v2.sqlite"


def _fit(predictor: Any, train: Sequence[Episode], evaluated: Sequence[Episode]) -> str:
    """Fit the APM: on the training split, or on the evaluated episodes for adapters that declare
    ``fit_on = "eval"`` (``gold`` looks programs up by episode id). Returns the fingerprint of
    the episodes given (the ``training`` input of the APM's cache keys)."""
    target = getattr(predictor, "fit_on", "train")
    given = list(evaluated) if target == "eval" else list(train)
    predictor.fit(given)
    return stable_hash([episode_fingerprint(ep) for ep in given])


def _apply_beams(model: Any, num_beams: int) -> None:
    """``--num-beams K``: beam search with the adapter's own token budget (K = 1 keeps the
    adapter's default decoding). ``decoding`` is the protocol's declared, read-at-call setting."""
    from vheval.models.types import Decoding

    current = getattr(model, "decoding", None)
    if num_beams > 1 and isinstance(current, Decoding):
        model.decoding = Decoding.beam(num_beams, max_new_tokens=current.max_new_tokens)


def _apply_dtype(model: Any, dtype: str) -> None:
    """``--dtype``: cast a neural adapter's weights (``set_dtype``); adapters without weights
    (oracle, retrieval, gold, precomputed) compute the same either way (a setting warning
    says so)."""
    if dtype != "float32" and hasattr(model, "set_dtype"):
        model.set_dtype(dtype)


def prepare(config: RunConfig, *, cache: OutputCache | None = None,
            selection: Selection | None = None) -> Plan:
    """Load and check everything (benchmark, selection, models, observations, cache).

    Raises:
        ConfigError, DataError, AdapterError: before any episode runs.
    """
    from vheval.data import load_graph
    from vheval.models import build_predictor, build_summarizer

    if config.threads is not None:
        from vheval.models.threads import set_threads

        set_threads(config.threads)
    chosen = selection or select(config)
    benchmark, train, episodes = chosen.benchmark, chosen.train, chosen.episodes
    if config.device != "cpu":  # also for adapters that would never use it: say so before work
        from vheval.models._hf import check_device

        check_device(config.device)
    summarizer = build_summarizer(config.sum, device=config.device,
                                  allow_pickle=config.allow_pickle,
                                  trust_remote_code=config.trust_remote_code)
    predictor = build_predictor(config.apm, device=config.device,
                                allow_pickle=config.allow_pickle,
                                trust_remote_code=config.trust_remote_code)
    if cache is None:
        cache = OutputCache(cache_path(), enabled=config.cache)
    from vheval.models.llm.adapter import configure_predictor

    configure_predictor(predictor, config.llm, cache, num_beams=config.num_beams,
                        id_mode=config.id_mode)
    _apply_beams(summarizer, config.num_beams)
    _apply_beams(predictor, config.num_beams)
    _apply_dtype(summarizer, config.dtype)
    _apply_dtype(predictor, config.dtype)
    fit_hash = _fit(predictor, train, episodes)
    geometry: dict[str, dict[str, Any] | None] = {}
    source: ObservationSource
    if config.observations is not None:
        source = PrerenderedObservations(config.observations)
    else:
        for env_id, info in (getattr(benchmark, "envs", {}) or {}).items():
            geo = getattr(info, "geometry", None)
            geometry[env_id] = load_graph(geo) if geo is not None else None
        source = RenderedObservations(geometry)
    models = Models(summarizer, predictor, cache, source, config.view, config.max_output_chars,
                    fit_hash=fit_hash)
    if config.coupling == "latent":
        from vheval.models.latent import build_coupling

        models.latent = build_coupling(summarizer, predictor)
    return Plan(config, benchmark, episodes, train, models, geometry, _equivalence(benchmark),
                setting_warnings(config, models))


def setting_warnings(config: RunConfig, models: Models) -> list[str]:
    """Warnings about a combination of settings that runs but may not measure what is meant."""
    out: list[str] = []
    if config.dtype != "float32":
        unused = [str(getattr(m, "name", type(m).__name__))
                  for m in (models.summarizer, models.predictor)
                  if not hasattr(m, "set_dtype")]
        if unused:
            out.append(f"--dtype {config.dtype} is not used by {', '.join(map(repr, unused))} "
                       "(no neural weights)")
    if config.observations is not None and "image" not in models.sum_deps:
        out.append(f"--observations is not read: the {models.summarizer.name!r} SUM does not "
                   "look at images (only the run directory's thumbnails come from it)")
    if config.mode == "closed":
        trained = _card_mode(models.predictor)
        if trained == "program":
            out.append(f"the APM checkpoint {config.apm!r} was trained for mode: program (whole "
                       "programs), not next_step: a closed loop asks it for one step at a time, "
                       "so expect repeated or degenerate steps (retrain it with `vheval train apm "
                       "--mode next_step`, or use --mode open)")
    return out


def _card_mode(predictor: Any) -> str | None:
    """The ``mode`` an APM checkpoint's training card says it was trained for, if any."""
    from vheval.models.train.card import read_card

    path = getattr(getattr(predictor, "checkpoint", None), "path", None)
    card = read_card(path) if path is not None else None
    settings = (card or {}).get("settings")
    mode = settings.get("mode") if isinstance(settings, dict) else None
    return mode if isinstance(mode, str) else None


#: at most this many episode ids are named per warning (the records hold all of them)
_NAMED = 5


def record_warnings(records: Sequence[dict[str, Any]]) -> list[str]:
    """One warning per adapter-declared failure category (``sum:*`` / ``apm:*``) in ``records``,
    with its count and the first episode ids."""
    by_cat: dict[str, list[str]] = {}
    for rec in records:
        cat = rec.get("error_category")
        if isinstance(cat, str) and cat.startswith(("sum:", "apm:")):
            by_cat.setdefault(cat, []).append(f"{rec.get('episode_id')} (seed {rec.get('seed')})")
    out = []
    for cat, ids in sorted(by_cat.items()):
        named = ", ".join(ids[:_NAMED]) + (f" and {len(ids) - _NAMED} more" if len(ids) > _NAMED
                                           else "")
        out.append(f"{len(ids)} of {len(records)} records failed with {cat}: {named} "
                   "(see their error in records.jsonl)")
    return out


def _equivalence(benchmark: Any) -> dict[str, tuple[str, ...]] | None:
    """The benchmark's class-name equivalence, when its data root has ``resources/``."""
    from vheval.data import load_resources

    root = getattr(benchmark, "root", "")
    if not root or not (Path(root) / "resources").is_dir():
        return None
    return load_resources(root).equivalence


def _saver(plan: Plan, run_dir: Path) -> ObservationSaver | None:
    if not plan.config.save_observations:
        return None
    store = None
    if plan.config.cache:
        from vheval.paths import cache_dir

        store = cache_dir() / "observations"
    return ObservationSaver(plan.models.source, plan.config.view, run_dir, store)


def rollout(plan: Plan, inputs: Sequence[EpisodeInput], save: Any = None) -> list[dict[str, Any]]:
    """Roll out one batch in the configured mode."""
    cfg = plan.config
    if cfg.mode == "open":
        return rollout_open(plan.models, inputs, semantics=cfg.semantics,
                            equivalence=plan.equivalence, save_observation=save,
                            id_mode=cfg.id_mode)
    return rollout_closed(plan.models, inputs, semantics=cfg.semantics, max_steps=cfg.max_steps,
                          equivalence=plan.equivalence, save_observation=save,
                          id_mode=cfg.id_mode)


def run(config: RunConfig, *, progress: bool | None = None,
        cache: OutputCache | None = None) -> RunResult:
    """Run (or resume) ``config``; returns the run directory and its scores.

    A rerun of the same command finds ``records.jsonl`` in the same run directory, skips the
    finished ``(episode, seed)`` pairs and scores all of them together, so the result equals an
    uninterrupted run.

    Args:
        config: the settings.
        progress: show the progress bar (default ``config.progress``).
        cache: an open output cache to use (benchmarks); default the user's cache file.

    Raises:
        ConfigError, DataError, AdapterError: before any episode runs.
    """
    started = time.perf_counter()
    selection = select(config)
    done = _completed(config, selection, started)
    if done is not None:
        return done
    plan = prepare(config, cache=cache, selection=selection)
    try:
        return _execute(plan, started, config.progress if progress is None else progress)
    finally:
        if cache is None:
            plan.models.cache.close()


def _execute(plan: Plan, started: float, show: bool) -> RunResult:
    config = plan.config
    run_dir = config.run_dir()
    name = config.name or run_dir.name
    with RunDir(run_dir, config.config_hash()) as rd:
        finished = rd.finished()
        order = {ep.id: i for i, ep in enumerate(plan.episodes)}
        todo = [(seed, ep) for seed in config.seeds for ep in plan.episodes
                if (ep.id, seed) not in finished]
        old = rd.read_manifest() or {}
        manifest = _manifest(plan, name, old)
        if finished and old.get("models") not in (None, manifest["models"]):
            raise ConfigError(
                f"{run_dir} was written with other model checkpoints or settings "
                f"(describe() differs: {old.get('models')} vs {manifest['models']})",
                hint="use another --output directory, or delete that one to start over",
            )
        session = manifest["sessions"][-1]
        if todo:  # a run with nothing left to do is only rewritten if its scores change
            rd.write_manifest(manifest)
        save = _saver(plan, run_dir)
        train_ids = frozenset(ep.id for ep in plan.train)
        new: list[dict[str, Any]] = []
        t0 = time.perf_counter()
        try:
            with RunProgress(len(todo), enabled=show) as bar:
                for seed, chunk in _batches(todo, config.batch_size):
                    plan.models.use_seed(seed)
                    inputs = list(episode_inputs(chunk, seed, train_ids))
                    for record in rollout(plan, inputs, save):
                        rd.append(record)
                        new.append(record)
                    bar.advance(len(chunk))
            rollout_s = time.perf_counter() - t0
            wanted = {(ep.id, seed) for seed in config.seeds for ep in plan.episodes}
            records = [r for k, r in finished.items() if k in wanted] + new
            records.sort(key=lambda r: (int(r["seed"]), order.get(str(r["episode_id"]), 0)))
            digest = stable_hash(records)
            labels = run_labels(config.objective, config.regime, plan.models.predictor,
                                plan.models.summarizer, config.coupling)
            scores = _previous_scores(rd, old, digest, labels) if not new else None
            if scores is not None:
                # reused as it is (e.g. another commit, or files copied with new mtimes):
                # read-only, its manifest still says how and when it was made
                stats = plan.models.cache
                return RunResult(run_dir, scores, len(records), 0, stats.hits, stats.misses,
                                 time.perf_counter() - t0, time.perf_counter() - started,
                                 len(plan.train))
            if scores is None:
                with phase(f"scoring {len(records)} records (text metrics, execution)...",
                           enabled=show):
                    scores = score_records(records, config, name=name, labels=labels)
        except BaseException as exc:  # Ctrl-C or a crash: finished records stay; say so
            status = ("interrupted" if isinstance(exc, KeyboardInterrupt)
                      else "stopped" if isinstance(exc, RunStopped) else "failed")
            session.update(ended_at=now_iso(), new_records=len(new), status=status,
                           error=None if isinstance(exc, KeyboardInterrupt) else repr(exc)[:500])
            _record_usage(plan, manifest, session)
            manifest.update(status=session["status"])  # not left saying "running"
            rd.write_manifest(manifest)
            raise
        rd.write_scores(scores)
        stats = plan.models.cache
        warnings = [*plan.warnings, *record_warnings(records)]
        manifest.update(ended_at=now_iso(), status="complete", n_records=len(records),
                        records_digest=digest, warnings=warnings,
                        episodes_digest=episode_set_digest(
                            (str(r["episode_id"]), r["seed"]) for r in records))
        session.update(ended_at=manifest["ended_at"], status="complete", new_records=len(new),
                       cache_hits=stats.hits, cache_misses=stats.misses,
                       rollout_s=round(rollout_s, 3))
        usage = _record_usage(plan, manifest, session)
        rd.write_manifest(manifest)
    return RunResult(run_dir, scores, len(records), len(new), stats.hits, stats.misses,
                     rollout_s, time.perf_counter() - started, len(plan.train), tuple(warnings),
                     usage)


def _record_usage(plan: Plan, manifest: dict[str, Any], session: dict[str, Any]
                  ) -> dict[str, int] | None:
    """An LLM APM's usage this session into ``session["llm_usage"]``, and the sum over every
    session of the run directory into ``manifest["llm_usage"]`` (what the run cost)."""
    usage_fn = getattr(plan.models.predictor, "usage", None)
    usage = usage_fn() if callable(usage_fn) else None
    if not isinstance(usage, dict) or not usage:
        return None
    session["llm_usage"] = usage
    total: dict[str, int] = {}
    for past in manifest.get("sessions", []):
        for key, value in (past.get("llm_usage") or {}).items():
            if key != "max_in_flight" and isinstance(value, int):
                total[key] = total.get(key, 0) + value
    manifest["llm_usage"] = total
    return usage


def _completed(config: RunConfig, selection: Selection, started: float) -> RunResult | None:
    """The stored result when the run directory already holds this exact run, complete.

    "Exact": same settings hash, data and training-split hashes, package versions and git
    commit, the same checkpoint files (content digest of every file under a ``NAME=PATH``
    argument), every selected (episode, seed) recorded and the records' digest unchanged. Then
    nothing is loaded, run or scored: a rerun of the same command returns in about a second.
    """
    run_dir = config.run_dir()
    try:
        old = json.loads((run_dir / "manifest.json").read_text(encoding="utf-8"))
        scores = json.loads((run_dir / "scores.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(old, dict) or not isinstance(scores, dict):
        return None
    bench = old.get("benchmark") or {}
    same = (
        old.get("status") == "complete"
        and old.get("config_hash") == config.config_hash()
        and bench.get("data_hash") == data_hash(selection.episodes)
        and bench.get("train_hash") == data_hash(selection.train)
        and old.get("versions") == package_versions()
        and old.get("git_commit") == git_commit()
        and old.get("spec_fingerprints") == spec_fingerprints(config)
    )
    if not same or scores.get("text_scored") is False:
        return None
    wanted = [(ep.id, seed) for seed in config.seeds for ep in selection.episodes]
    try:
        by_key = {(str(r["episode_id"]), r["seed"]): r for r in check_records(
            read_numbered_records(run_dir / "records.jsonl"), run_dir / "records.jsonl")}
    except DataError:
        return None  # not reusable; the resume path reports it (RunDir.finished)
    if any(k not in by_key for k in wanted):
        return None
    order = {ep.id: i for i, ep in enumerate(selection.episodes)}
    records = sorted((by_key[k] for k in wanted),
                     key=lambda r: (int(r["seed"]), order.get(str(r["episode_id"]), 0)))
    if stable_hash(records) != old.get("records_digest"):
        return None
    warnings = old.get("warnings")
    return RunResult(run_dir, scores, len(records), 0, 0, 0, 0.0, time.perf_counter() - started,
                     len(selection.train),
                     tuple(str(w) for w in warnings) if isinstance(warnings, list) else ())


def spec_fingerprints(config: RunConfig) -> dict[str, Any]:
    """What the ``--sum``/``--apm`` arguments point at: for an existing file or folder, the
    relative path and content digest of each file (``vheval.digest``; no model import). Size
    and mtime are not enough: a file rewritten at the same size with its mtime restored
    (``touch -r``) once returned the old run's results."""
    out: dict[str, Any] = {}
    for role, spec in (("sum", config.sum), ("apm", config.apm)):
        _, _, arg = spec.partition("=")
        path = Path(arg).expanduser() if arg else None
        if path is None or not path.exists():
            out[role] = {"spec": spec}
            continue
        files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
        out[role] = {"spec": spec, "files": [
            [str(p.relative_to(path)) if p != path else p.name, p.stat().st_size,
             "sha256:" + file_sha256(p)] for p in files]}
    return out


def _previous_scores(rd: RunDir, old: dict[str, Any], digest: str,
                     labels: tuple[str, str]) -> dict[str, Any] | None:
    """scores.json of a complete run over exactly these records (a rerun re-scores nothing),
    unless its objective / regime labels are not the ones derived now (a relabelled regime
    vocabulary rescores, so no table keeps a stale label)."""
    if old.get("status") != "complete" or old.get("records_digest") != digest:
        return None
    try:
        scores = json.loads(rd.scores_path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError, UnicodeDecodeError):
        return None
    if not isinstance(scores, dict) or scores.get("text_scored") is False:
        return None  # scored without Java last time: try again
    config = scores.get("config")
    if not isinstance(config, dict) or (config.get("objective"), config.get("regime")) != labels:
        return None
    return scores


def _batches(todo: Sequence[tuple[int, Episode]], size: int
             ) -> Iterator[tuple[int, list[Episode]]]:
    """Consecutive chunks of at most ``size`` episodes sharing one seed."""
    for seed, group in itertools.groupby(todo, key=lambda item: item[0]):
        eps = [ep for _, ep in group]
        for start in range(0, len(eps), size):
            yield seed, eps[start : start + size]


def _manifest(plan: Plan, name: str, old: dict[str, Any]) -> dict[str, Any]:
    cfg = plan.config
    sessions = list(old.get("sessions", []))
    sessions.append({"started_at": now_iso(), "ended_at": None, "status": "running"})
    return {
        "schema_version": SCHEMA_VERSION,
        "name": name,
        "config_hash": cfg.config_hash(),
        "config": cfg.to_json(),
        "seeds": list(cfg.seeds),
        "argv": list(sys.argv),  # how this session was started (the config is authoritative)
        "benchmark": {"name": cfg.benchmark, "n_episodes": len(plan.episodes),
                      "n_train": len(plan.train),
                      "data_hash": data_hash(plan.episodes),
                      "train_hash": data_hash(plan.train)},
        "models": describe_models(plan.models.summarizer, plan.models.predictor),
        "coupling": (plan.models.latent.describe() if plan.models.latent is not None
                     else {"coupling": "text"}),
        "decoding": {"sum": plan.models.sum_id["decoding"], "apm": plan.models.apm_id["decoding"]},
        "versions": package_versions(),
        "spec_fingerprints": spec_fingerprints(cfg),
        "git_commit": git_commit(),
        "started_at": old.get("started_at") or sessions[0]["started_at"],
        "ended_at": None,
        "status": "running",
        "output_depends_on": {"sum": sorted(plan.models.sum_deps),
                              "apm": sorted(plan.models.apm_deps)},
        "warnings": list(plan.warnings),
        "sessions": sessions,
    }
