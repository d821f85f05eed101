"""The Ray backend: shards of runs as actor tasks, assembled and scored on the driver.

Imported only for ``--backend ray`` (it imports Ray). The driver (this process):

1. returns every finished run untouched (the local fast path, nothing sent to Ray);
2. plans each other run's shards (:mod:`.shards`) from what its run directory and shard folders
   already hold, and sends the missing ones to an actor per SUM/APM pair (``num_gpus=1`` for a
   neural pair on ``--device cuda``, else ``num_cpus=1``); an actor loads its models once and
   keeps them for every shard of the pair (:class:`~.worker.PairWorker`); a killed worker is
   restarted and its shard retried, resuming from the shard's own records file;
3. assembles each run's records.jsonl in the local order, then scores every run of the grid in
   one ``score_many`` call (one tokenizer pass, one METEOR JVM) where the records are, and
   writes scores.json and manifest.json as a local run does.

Run directories must be on storage the driver and every worker share (the grid's runs_dir); the
model-output cache is each worker's own (``$VHEVAL_CACHE`` or the user cache dir of that node).
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import ray
from ray.exceptions import RayError, RayTaskError

from vheval.errors import ConfigError, VhevalError
from vheval.pipeline.backends.progress import GridProgress, WorkerStats
from vheval.pipeline.backends.shards import (
    assemble_records,
    gather,
    plan_shards,
    remove_shards,
    wanted_pairs,
)
from vheval.pipeline.backends.worker import PairWorker, ShardReport, ShardTask
from vheval.pipeline.cache import stable_hash
from vheval.pipeline.config import RunConfig
from vheval.pipeline.manifest import now_iso
from vheval.pipeline.rundir import RunDir
from vheval.pipeline.runner import (
    RunResult,
    _completed,
    _manifest,
    _previous_scores,
    record_warnings,
)
from vheval.pipeline.scoring import ScoreJob, score_many
from vheval.pipeline.selection import Selection, select
from vheval.terminal import make_console

__all__ = ["GridStats", "RayBackend", "WorkerFailure", "connect", "resources_for"]

_log = logging.getLogger(__name__)

#: SUM / APM registry names that run no neural model (they never ask for a GPU)
_BASELINES = frozenset({"oracle", "precomputed", "retrieval", "gold", "noop"})
#: how often a killed worker is restarted and its shard retried
MAX_RETRIES = 3


class WorkerFailure(RuntimeError):
    """A shard failed for a reason that is not a vheval error (its worker died too often)."""


def resources_for(config: RunConfig) -> dict[str, float]:
    """Ray resource requests of the actor that runs ``config``'s pair: one GPU when a neural
    model runs on CUDA, one CPU otherwise."""
    names = {spec.partition("=")[0].strip().lower() for spec in (config.sum, config.apm)}
    if config.device == "cuda" and names - _BASELINES:
        return {"num_cpus": 1, "num_gpus": 1}
    return {"num_cpus": 1, "num_gpus": 0}


def _pair_key(config: RunConfig) -> tuple[Any, ...]:
    """Runs with the same key share one actor (same models, built the same way)."""
    return (config.sum, config.apm, config.device, config.allow_pickle,
            config.trust_remote_code, config.num_beams, config.threads)


@ray.remote
class _PairActor:
    """One SUM/APM pair's worker process (see :class:`~.worker.PairWorker`)."""

    def __init__(self) -> None:
        node = ray.get_runtime_context().get_node_id()
        self.worker = PairWorker(node=node[:8])

    def run_shard(self, task: ShardTask, sink: Any) -> ShardReport:
        cell = task.config.config_hash()
        sent: list[Any] = []

        def on_batch(n: int, seconds: float) -> None:
            sent.append(sink.add.remote(cell, self.worker.label, n, seconds))

        report = self.worker.run_shard(task, on_batch)
        with contextlib.suppress(RayError):  # progress only: never fails a shard
            ray.get(sent)  # counted before the driver sees the report: its totals are exact
        return report

    def ping(self) -> str:
        return self.worker.label


@ray.remote(num_cpus=0)
class _Sink:
    """Episodes done per run and per worker, as the workers report them (driver progress)."""

    def __init__(self) -> None:
        self.cells: dict[str, int] = {}
        self.workers: dict[str, list[float]] = {}

    def add(self, cell: str, worker: str, n: int, seconds: float) -> None:
        self.cells[cell] = self.cells.get(cell, 0) + n
        stats = self.workers.setdefault(worker, [0, 0.0])
        stats[0] += n
        stats[1] += seconds

    def snapshot(self) -> tuple[dict[str, int], dict[str, list[float]]]:
        return self.cells, self.workers


@dataclass(slots=True)
class _Cell:
    """One run of the grid on its way through the backend."""

    config: RunConfig
    selection: Selection
    rd: RunDir | None = None
    old: dict[str, Any] = field(default_factory=dict)
    existing: list[dict[str, Any]] = field(default_factory=list)
    tasks: list[ShardTask] = field(default_factory=list)
    reports: list[ShardReport] = field(default_factory=list)
    done: RunResult | None = None
    error: BaseException | None = None
    records: list[dict[str, Any]] = field(default_factory=list)
    manifest: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.config.name or self.config.run_dir().name

    @property
    def dir(self) -> RunDir:
        """The open (locked) run directory."""
        if self.rd is None:
            raise RuntimeError(f"run {self.name}: its directory was not opened (not planned)")
        return self.rd

    @property
    def n_todo(self) -> int:
        return sum(len(t.pairs) for t in self.tasks)


@dataclass(slots=True)
class GridStats:
    """What the last ``run_many`` did (for ``vheval bench grid`` and the tests)."""

    tasks: int = 0
    """Actor tasks sent (shards, plus model-describe calls for runs with nothing to roll out)."""
    actors: int = 0
    reused: int = 0
    """Runs returned by the finished-run fast path (no task)."""
    workers: dict[str, WorkerStats] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)
    seconds: dict[str, float] = field(default_factory=dict)
    """Driver wall time per phase: ``plan``, ``connect`` (Ray start or join), ``dispatch``
    (actors and shards, assembly), ``score`` (scoring and writing every run)."""


@dataclass(slots=True)
class RayBackend:
    """Runs a grid's runs on a Ray cluster (``address``; None starts a local one)."""

    address: str | None = None
    shards: int = 1
    """Shards per run (each at most this many; a run with fewer batches gets fewer)."""
    progress: bool = True
    name: str = "ray"
    stats: GridStats = field(default_factory=GridStats)

    def run_many(self, configs: Sequence[RunConfig]) -> list[RunResult]:
        """Run (or reuse) every config; results in the configs' order.

        Raises:
            VhevalError: the first user error of a shard (the others still finish and are kept).
            WorkerFailure: a shard whose worker died more than MAX_RETRIES times.
        """
        self.stats = GridStats()
        started = time.perf_counter()
        cells = [_Cell(cfg, select(cfg)) for cfg in configs]
        for cell in cells:
            cell.done = _completed(cell.config, cell.selection, started)
        self.stats.reused = sum(c.done is not None for c in cells)
        clock = _Clock(self.stats.seconds)
        try:
            todo = [c for c in cells if c.done is None]
            for cell in todo:
                self._plan(cell)
            clock.lap("plan")
            if todo:
                with self._session():
                    clock.lap("connect")
                    self._dispatch(todo)
                    clock.lap("dispatch")
            self._finish([c for c in todo if c.error is None], started)
            clock.lap("score")
        finally:
            for cell in cells:
                if cell.rd is not None:
                    cell.rd.close()
        for cell in cells:
            if cell.error is not None:  # the first failure; every other run is written
                raise cell.error
        return [c.done for c in cells if c.done is not None]

    def _session(self) -> contextlib.AbstractContextManager[None]:
        """The Ray connection the dispatch runs in."""
        return connect(self.address)

    # -- planning ---------------------------------------------------------------------------

    def _plan(self, cell: _Cell) -> None:
        cfg = cell.config
        cell.rd = RunDir(cfg.run_dir(), cfg.config_hash())
        cell.old = cell.rd.read_manifest() or {}
        finished = cell.rd.finished()
        cell.existing = list(finished.values())
        held = set(finished) | set(gather(cfg.run_dir(), cfg.config_hash()))
        ids = [ep.id for ep in cell.selection.episodes]
        old_models = cell.old.get("models") if held else None
        cwd = os.getcwd()
        for shard in plan_shards(cfg, ids, self.shards):
            pairs = tuple(p for p in shard.pairs if (p[1], p[0]) not in held)
            if pairs:
                cell.tasks.append(ShardTask(cfg, shard.name, pairs, cwd, old_models))
        if not cell.tasks:  # everything is rolled out: only the models' description is needed
            cell.tasks.append(ShardTask(cfg, "describe", (), cwd, old_models))

    # -- dispatch ---------------------------------------------------------------------------

    def _dispatch(self, cells: list[_Cell]) -> None:
        sink = _Sink.remote()  # type: ignore[attr-defined]
        capacity = _capacity()
        by_pair: dict[tuple[Any, ...], list[tuple[_Cell, ShardTask]]] = {}
        for cell in cells:
            for task in cell.tasks:
                by_pair.setdefault(_pair_key(cell.config), []).append((cell, task))
        for items in by_pair.values():
            kind = "GPU" if resources_for(items[0][0].config)["num_gpus"] else "CPU"
            if capacity.get(kind, 0) < 1:
                raise ConfigError(
                    f"run {items[0][0].name} asks for a {kind} per worker and the Ray cluster "
                    f"has none ({capacity})", hint="add such a node, or use --device cpu")
        pending: dict[Any, tuple[_Cell, ShardTask, Any]] = {}
        left: dict[Any, int] = {}  # actor -> its tasks not back yet
        for items in by_pair.values():
            res = resources_for(items[0][0].config)
            n = min(len(items), capacity["GPU" if res["num_gpus"] else "CPU"])
            pool = [_PairActor.options(  # type: ignore[attr-defined]
                max_restarts=MAX_RETRIES, max_task_retries=MAX_RETRIES, **res).remote()
                for _ in range(n)]
            for i, (cell, task) in enumerate(items):
                actor = pool[i % n]
                pending[actor.run_shard.remote(task, sink)] = (cell, task, actor)
                left[actor] = left.get(actor, 0) + 1
        self.stats.tasks, self.stats.actors = len(pending), len(left)
        totals = {c.config.config_hash(): c.n_todo for c in cells}
        remaining = {id(c): len(c.tasks) for c in cells}
        with GridProgress(len(cells), sum(totals.values()), enabled=self.progress) as bar:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
                for ref in ready:
                    cell, task, actor = pending.pop(ref)
                    self._collect(cell, task, ref, bar)
                    remaining[id(cell)] -= 1
                    if remaining[id(cell)] == 0 and cell.error is None:
                        self._assemble(cell)
                        bar.cell_done()
                    left[actor] -= 1
                    if left[actor] == 0:
                        # an idle actor would hold its CPU/GPU while another pair's actor
                        # waits for one (with more actors than slots: a deadlock)
                        ray.kill(actor)
                with contextlib.suppress(RayError):
                    done, workers = ray.get(sink.snapshot.remote(), timeout=5)
                    bar.update(sum(min(n, totals.get(c, 0)) for c, n in done.items()),
                               {w: WorkerStats(int(s[0]), float(s[1])) for w, s in workers.items()})
            self.stats.workers = dict(bar.workers)
        ray.kill(sink)

    def _collect(self, cell: _Cell, task: ShardTask, ref: Any, bar: GridProgress) -> None:
        try:
            cell.reports.append(ray.get(ref))
            return
        except RayTaskError as exc:
            cause = exc.cause if isinstance(exc.cause, BaseException) else exc
            error: BaseException = cause if isinstance(cause, VhevalError) else WorkerFailure(
                f"run {cell.name} shard {task.shard}: {type(cause).__name__}: {cause}")
        except RayError as exc:  # the worker died more often than it may be restarted
            error = WorkerFailure(f"run {cell.name} shard {task.shard}: worker lost after "
                                  f"{MAX_RETRIES} retries: {type(exc).__name__}: {exc}")
        message = f"failed: run {cell.name} ({cell.config.run_dir()}) shard {task.shard}: " \
                  f"{getattr(error, 'message', None) or error}"
        self.stats.failures.append(message)
        bar.failure(message)
        _log.warning("%s", message)
        if cell.error is None:
            cell.error = error
            self._mark_failed(cell, error)

    # -- assembly and scoring ---------------------------------------------------------------

    def _assemble(self, cell: _Cell) -> None:
        """The run's records.jsonl in local order, from its own records and its shards'.

        Order matters for a driver killed in between: the manifest first (a run directory
        with records but no manifest is refused on resume), then records.jsonl (atomic), then
        the shard folders go (until then a rerun still finds every record in them).
        """
        cfg, rd = cell.config, cell.dir
        episodes = cell.selection.episodes
        first = cell.reports[0]
        cell.manifest = _manifest(_plan_view(cfg, cell.selection, first), cell.name, cell.old)
        cell.manifest["sessions"][-1]["backend"] = {
            "name": "ray", "shards": [r.shard for r in cell.reports],
            "workers": sorted({f"{r.node}/{r.worker}" for r in cell.reports})}
        rd.write_manifest(cell.manifest)
        order = wanted_pairs(cfg, [ep.id for ep in episodes])
        found = gather(rd.path, cfg.config_hash())
        ordered = assemble_records(rd.records_path, cell.existing, found, order)
        remove_shards(rd.path)
        rank = {ep.id: i for i, ep in enumerate(episodes)}
        cell.records = sorted(ordered, key=lambda r: (int(r["seed"]),
                                                      rank.get(str(r["episode_id"]), 0)))

    def _finish(self, cells: list[_Cell], started: float) -> None:
        jobs: list[tuple[_Cell, ScoreJob]] = []
        scores: dict[int, dict[str, Any]] = {}
        for cell in cells:
            digest = stable_hash(cell.records)
            new = sum(r.n_new for r in cell.reports)
            previous = (_previous_scores(cell.dir, cell.old, digest, cell.reports[0].labels)
                        if not new else None)
            if previous is not None:
                scores[id(cell)] = previous
            else:
                jobs.append((cell, ScoreJob(cell.records, cell.config, cell.name,
                                            cell.reports[0].labels)))
        if jobs and self.progress:
            _log.info("scoring %d run(s) in one pass", len(jobs))
            _stderr(f"scoring {len(jobs)} run(s) in one pass (one tokenizer run, one METEOR JVM)")
        for (cell, _), doc in zip(jobs, score_many([j for _, j in jobs]), strict=True):
            scores[id(cell)] = doc
        for cell in cells:
            reports = cell.reports
            hits = sum(r.cache_hits for r in reports)
            misses = sum(r.cache_misses for r in reports)
            rollout_s = sum(r.rollout_s for r in reports)
            new = sum(r.n_new for r in reports)
            cell.dir.write_scores(scores[id(cell)])
            manifest = cell.manifest
            warnings = [*reports[0].warnings, *record_warnings(cell.records)]
            manifest.update(ended_at=now_iso(), status="complete", n_records=len(cell.records),
                            records_digest=stable_hash(cell.records), warnings=warnings)
            manifest["sessions"][-1].update(
                ended_at=manifest["ended_at"], status="complete", new_records=new,
                cache_hits=hits, cache_misses=misses, rollout_s=round(rollout_s, 3))
            cell.dir.write_manifest(manifest)
            cell.done = RunResult(cell.dir.path, scores[id(cell)], len(cell.records), new, hits,
                                  misses, rollout_s, time.perf_counter() - started,
                                  reports[0].n_train, tuple(warnings))

    def _mark_failed(self, cell: _Cell, error: BaseException) -> None:
        """Record the failure in the run's manifest (when it has one), as a local run does."""
        old = cell.dir.read_manifest()
        if not old:
            return
        sessions = list(old.get("sessions", []))
        sessions.append({"started_at": now_iso(), "ended_at": now_iso(), "status": "failed",
                         "backend": {"name": "ray"}, "error": repr(error)[:500]})
        cell.dir.write_manifest({**old, "sessions": sessions})

    # -- measurements -----------------------------------------------------------------------

    def task_overhead(self, n: int = 50) -> dict[str, float]:
        """Seconds to start one actor and per no-op actor task (mean of ``n`` round trips)."""
        with connect(self.address):
            t0 = time.perf_counter()
            actor = _PairActor.options(num_cpus=1).remote()  # type: ignore[attr-defined]
            ray.get(actor.ping.remote())
            start_s = time.perf_counter() - t0
            t1 = time.perf_counter()
            for _ in range(n):
                ray.get(actor.ping.remote())
            per_task = (time.perf_counter() - t1) / n
            ray.kill(actor)
        return {"actor_start_s": start_s, "per_task_s": per_task, "n": float(n)}


class _Clock:
    """Wall time between laps, into a dict (phase -> seconds)."""

    def __init__(self, into: dict[str, float]) -> None:
        self.into = into
        self.t = time.perf_counter()

    def lap(self, phase: str) -> None:
        now = time.perf_counter()
        self.into[phase] = round(now - self.t, 3)
        self.t = now


@dataclass(slots=True)
class _Described:
    """A model seen through the description its worker reported (for the run manifest)."""

    info: dict[str, Any]

    def describe(self) -> dict[str, Any]:
        return self.info


def _plan_view(config: RunConfig, selection: Selection, report: ShardReport) -> Any:
    """What ``runner._manifest`` reads of a Plan, from the driver's selection and a worker's
    report (the driver never builds the models)."""
    models = SimpleNamespace(summarizer=_Described(report.models["sum"]),
                             predictor=_Described(report.models["apm"]),
                             sum_id={"decoding": report.decoding["sum"]},
                             apm_id={"decoding": report.decoding["apm"]},
                             latent=_Described(report.coupling)
                             if report.coupling.get("coupling") != "text" else None,
                             sum_deps=report.deps.get("sum", frozenset()),
                             apm_deps=report.deps.get("apm", frozenset()))
    return SimpleNamespace(config=config, episodes=selection.episodes, train=selection.train,
                           models=models, warnings=list(report.warnings))


def _stderr(message: str) -> None:
    make_console(stderr=True).print(message, highlight=False, markup=False)


def _capacity() -> dict[str, int]:
    res = ray.cluster_resources()
    return {"CPU": int(res.get("CPU", 1)), "GPU": int(res.get("GPU", 0))}


def _forwarded_env() -> dict[str, str]:
    """vheval's own settings (cache, data, threads, Java, ...) for every worker process."""
    return {k: v for k, v in os.environ.items() if k.startswith("VHEVAL_")}


@contextlib.contextmanager
def connect(address: str | None) -> Iterator[None]:
    """Connect to ``address`` (``auto`` or ``host:port``), or start a private local Ray bound to
    127.0.0.1 without a dashboard; disconnect (and stop what was started) afterwards. An
    already-connected process (a test, a notebook) is used as it is."""
    if ray.is_initialized():
        yield
        return
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    options: dict[str, Any] = {
        "include_dashboard": False, "log_to_driver": False, "configure_logging": False,
        "runtime_env": {"env_vars": _forwarded_env()},
    }
    if address is None:  # never join a cluster someone else started on this machine
        options.update(address="local", num_cpus=os.cpu_count() or 1,
                       object_store_memory=200 * 1024 * 1024, _node_ip_address="127.0.0.1")
    else:
        options["address"] = address
    ray.init(**options)
    try:
        yield
    finally:
        ray.shutdown()

