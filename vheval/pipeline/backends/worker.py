"""The body of a distributed worker: roll out one shard of a run (no Ray import here).

A :class:`PairWorker` serves every shard of the runs that share one SUM/APM pair. It builds each
run's :class:`~vheval.pipeline.runner.Plan` (models, observation source, output cache) once per
worker process and reuses it for every later shard of that run, so a model is loaded once per
worker process, not once per task. A shard appends to its own locked ``RunDir`` under
``<run_dir>/shards/<name>/``; a retried shard (the process was killed) reads back what it
finished and rolls out only the rest, in the same batches.
"""

from __future__ import annotations

import os
import signal
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError
from vheval.pipeline.backends.shards import SHARDS_DIR, Pair, batches
from vheval.pipeline.config import RunConfig
from vheval.pipeline.labels import run_labels
from vheval.pipeline.manifest import describe_models
from vheval.pipeline.rundir import SCHEMA_VERSION, RunDir
from vheval.pipeline.runner import _saver, prepare, rollout
from vheval.pipeline.selection import episode_inputs

__all__ = ["FAULT_ENV", "PairWorker", "ShardReport", "ShardTask"]

#: fault injection for the tests: ``N:MARKER`` makes the first worker process that has appended
#: N records in one shard (and can create the file MARKER) kill itself with SIGKILL
FAULT_ENV = "VHEVAL_FAULT_KILL_AFTER"


@dataclass(frozen=True, slots=True)
class ShardTask:
    """What a worker needs to roll out one shard."""

    config: RunConfig
    """The run's settings (``output`` is the run directory)."""
    shard: str
    """The shard folder's name."""
    pairs: tuple[Pair, ...]
    """The pairs still to roll out (none: only describe the models, for assembly)."""
    cwd: str
    """The driver's working directory: ``NAME=PATH`` specs and relative paths resolve there."""
    old_models: Any = None
    """The run manifest's ``models`` when the run directory already holds records (a resume
    with other checkpoints is refused before any rollout)."""


@dataclass(frozen=True, slots=True)
class ShardReport:
    """What a finished shard tells the driver."""

    shard: str
    n_new: int
    """Records this attempt appended."""
    cache_hits: int
    cache_misses: int
    rollout_s: float
    worker: str
    """``host:pid`` of the worker process."""
    node: str
    """The cluster node it ran on ("" outside Ray)."""
    models: dict[str, Any]
    """``describe_models`` of the pair (the run manifest's ``models``)."""
    decoding: dict[str, Any]
    """``{"sum": ..., "apm": ...}`` decoding (the run manifest's ``decoding``)."""
    labels: tuple[str, str]
    """``(objective, regime)`` for scores.json (``run_labels``)."""
    n_train: int
    coupling: dict[str, Any] = field(default_factory=lambda: {"coupling": "text"})
    """The run manifest's ``coupling`` (``LatentCoupling.describe()`` or text)."""
    deps: dict[str, frozenset[str]] = field(default_factory=dict)
    """``{"sum": ..., "apm": ...}``: what each model's output depends on (the manifest's
    ``output_depends_on``)."""
    warnings: tuple[str, ...] = ()
    """Settings-level warnings of the worker's Plan (``runner.setting_warnings``)."""


@dataclass(slots=True)
class PairWorker:
    """Rolls out shards; keeps one Plan per run (config hash) for the life of the process."""

    node: str = ""
    """The cluster node this process runs on (Ray's node id, shortened)."""
    plans: dict[str, Any] = field(default_factory=dict)
    worker: str = field(default_factory=lambda: f"{socket.gethostname()}:{os.getpid()}")

    @property
    def label(self) -> str:
        """``node/host:pid`` (the progress display's name for this process)."""
        return f"{self.node}/{self.worker}" if self.node else self.worker

    def _plan(self, config: RunConfig) -> Any:
        key = config.config_hash()
        if key not in self.plans:
            self.plans[key] = prepare(config)
        return self.plans[key]

    def run_shard(self, task: ShardTask,
                  on_batch: Callable[[int, float], None] | None = None) -> ShardReport:
        """Roll out ``task.pairs`` that the shard folder does not hold yet.

        Args:
            on_batch: called with (records, seconds) after each batch (driver progress).

        Raises:
            ConfigError: the driver's working directory is missing here, or the run directory
                was written with other checkpoints.
        """
        _enter(task.cwd)
        config = task.config
        plan = self._plan(config)
        models = describe_models(plan.models.summarizer, plan.models.predictor)
        if task.old_models is not None and task.old_models != models:
            raise ConfigError(
                f"{config.run_dir()} was written with other model checkpoints or settings "
                f"(describe() differs: {task.old_models} vs {models})",
                hint="use another output directory, or delete that one to start over",
            )
        hits, misses = plan.models.cache.hits, plan.models.cache.misses
        n_new, rollout_s = 0, 0.0
        if task.pairs:
            n_new, rollout_s = self._roll(plan, task, on_batch)
        labels = run_labels(config.objective, config.regime, plan.models.predictor,
                            plan.models.summarizer, config.coupling)
        latent = plan.models.latent
        return ShardReport(
            task.shard, n_new, plan.models.cache.hits - hits, plan.models.cache.misses - misses,
            rollout_s, self.worker, self.node, models,
            {"sum": plan.models.sum_id["decoding"], "apm": plan.models.apm_id["decoding"]},
            (str(labels[0]), str(labels[1])), len(plan.train),
            coupling=latent.describe() if latent is not None else {"coupling": "text"},
            deps={"sum": plan.models.sum_deps, "apm": plan.models.apm_deps},
            warnings=tuple(plan.warnings))

    def _roll(self, plan: Any, task: ShardTask,
              on_batch: Callable[[int, float], None] | None) -> tuple[int, float]:
        config = task.config
        run_dir = config.run_dir()
        by_id = {ep.id: ep for ep in plan.episodes}
        unknown = sorted({ep for _, ep in task.pairs if ep not in by_id})
        if unknown:
            raise ConfigError(f"{run_dir}: the worker's selection has no episode "
                              f"{', '.join(unknown[:5])} (different data on this node?)",
                              hint="every node must see the same benchmark data (--data)")
        fault = _fault()
        n_new, t_roll = 0, 0.0
        with _open_shard(run_dir / SHARDS_DIR / task.shard, config.config_hash()) as rd:
            if rd.read_manifest() is None:
                rd.write_manifest({"schema_version": SCHEMA_VERSION, "kind": "shard",
                                   "config_hash": config.config_hash(), "shard": task.shard,
                                   "pairs": [list(p) for p in task.pairs]})
            finished = rd.finished()
            todo = [p for p in task.pairs if (p[1], p[0]) not in finished]
            save = _saver(plan, run_dir)
            train_ids = frozenset(ep.id for ep in plan.train)
            for batch in batches(todo, config.batch_size):
                t0 = time.perf_counter()
                seed = batch[0][0]
                plan.models.use_seed(seed)
                inputs = list(episode_inputs([by_id[ep] for _, ep in batch], seed, train_ids))
                for record in rollout(plan, inputs, save):
                    rd.append(record)
                    n_new += 1
                    if fault is not None and n_new >= fault[0]:
                        _maybe_die(fault[1])
                took = time.perf_counter() - t0
                t_roll += took
                if on_batch is not None:
                    on_batch(len(batch), took)
        return n_new, t_roll


def _open_shard(path: Path, config_hash: str, wait_s: float = 60.0) -> RunDir:
    """The shard's locked folder; waits while a previous attempt's process still holds it (a
    worker of a killed driver is being torn down)."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return RunDir(path, config_hash)
        except ConfigError as exc:
            if "another vheval run" not in exc.message or time.monotonic() > deadline:
                raise
            time.sleep(0.5)


def _enter(cwd: str) -> None:
    """Work where the driver works (relative model paths and data resolve the same)."""
    if os.getcwd() == cwd:
        return
    if not Path(cwd).is_dir():
        raise ConfigError(
            f"the driver's working directory {cwd} does not exist on worker {socket.gethostname()}",
            hint="run vheval from a directory every node mounts at the same path "
                 "(e.g. the shared checkout), with the grid's runs_dir on shared storage",
        )
    os.chdir(cwd)


def _fault() -> tuple[int, Path] | None:
    raw = os.environ.get(FAULT_ENV)
    if not raw:
        return None
    count, _, marker = raw.partition(":")
    return int(count), Path(marker)


def _maybe_die(marker: Path) -> None:
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return  # fired once already
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    os.kill(os.getpid(), signal.SIGKILL)

