"""Backends without a cluster: choosing one, shard plans, assembly, and the Ray backend's driver
logic with its shards run in this process (the Ray cluster tests are in test_ray_cluster.py)."""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from vheval.errors import ConfigError
from vheval.pipeline import RunConfig, read_records, run
from vheval.pipeline.backends import make_backend
from vheval.pipeline.backends.shards import (
    SHARDS_DIR,
    assemble_records,
    batches,
    plan_shards,
    wanted_pairs,
)

FAST = ("Bleu_1", "Bleu_4", "ROUGE_L", "CIDEr")  # no METEOR JVM: keeps these tests quick


@pytest.fixture(autouse=True)
def _own_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))


def _cfg(side: Path, **settings: Any) -> RunConfig:
    """Settings of a small run of the baselines, into ``side/run`` (the run's name is "run"
    on every side, so scores.json can be compared byte for byte)."""
    base: dict[str, Any] = {"sum": "oracle", "apm": "retrieval", "envs": ("env1", "env2"),
                            "seeds": (0, 1), "batch_size": 3, "metrics": FAST,
                            "progress": False}
    base.update(settings)
    return replace(RunConfig(**base), output=side / "run")


# -- choosing a backend ------------------------------------------------------------------------


def test_make_backend_checks_its_options(monkeypatch: pytest.MonkeyPatch) -> None:
    assert make_backend("local").name == "local"
    with pytest.raises(ConfigError, match="unknown backend 'slurm'"):
        make_backend("slurm")
    with pytest.raises(ConfigError, match="--address only apply to --backend ray"):
        make_backend("local", address="auto")
    with pytest.raises(ConfigError, match="--shards only apply"):
        make_backend("local", shards=2)
    with pytest.raises(ConfigError, match="positive integer"):
        make_backend("ray", shards=0)
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(ConfigError, match="needs Ray") as info:
        make_backend("ray")
    assert "vheval[ray]" in (info.value.hint or "")


def test_cli_rejects_ray_options_without_ray_backend(tmp_path: Path) -> None:
    from typer.testing import CliRunner
    from vheval_cli.app import app

    result = CliRunner().invoke(app, ["run", "--sum", "oracle", "--apm", "retrieval",
                                      "--shards", "2", "--output", str(tmp_path / "r")])
    assert result.exit_code == 2, result.output
    assert "--shards only apply to --backend ray" in result.output
    assert not (tmp_path / "r").exists()


# -- shard plans -------------------------------------------------------------------------------


def test_shards_are_whole_local_batches_in_local_order(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path / "r", seeds=(0, 1), batch_size=4)
    ids = [f"ep{i}" for i in range(10)]
    local = batches(wanted_pairs(cfg, ids), 4)
    assert [len(b) for b in local] == [4, 4, 2, 4, 4, 2]  # a batch never spans two seeds
    shards = plan_shards(cfg, ids, 4)
    assert [p for s in shards for p in s.pairs] == wanted_pairs(cfg, ids)
    cut = {0}
    for b in local:
        cut.add(max(cut) + len(b))
    edges = {0}
    for s in shards:
        edges.add(max(edges) + len(s.pairs))
    assert edges <= cut  # shard edges fall on batch edges
    assert [len(s.pairs) for s in shards] == [8, 6, 4, 2]
    assert [s.name for s in plan_shards(cfg, ids, 4)] == [s.name for s in shards]  # stable
    assert len(plan_shards(cfg, ids, 100)) == len(local)
    assert {s.name for s in plan_shards(cfg, ids, 3)}.isdisjoint({s.name for s in shards})
    with pytest.raises(ConfigError):
        plan_shards(cfg, ids, 0)


def test_assembly_orders_dedups_and_refuses_a_missing_pair(tmp_path: Path) -> None:
    path = tmp_path / "records.jsonl"
    rec = {(s, e): {"episode_id": e, "seed": s, "x": f"{e}/{s}", "u": "é"}
           for s in (0, 1) for e in ("b", "a")}
    order = [(0, "b"), (0, "a"), (1, "b"), (1, "a")]
    existing = [rec[(1, "a")], rec[(1, "a")] | {"x": "dup"}, {"episode_id": "z", "seed": 9}]
    found = {(e, s): r for (s, e), r in rec.items()}
    found[("a", 1)] = rec[(1, "a")] | {"x": "from a shard"}
    out = assemble_records(path, existing, found, order)
    assert [(r["seed"], r["episode_id"]) for r in out] == order
    lines = path.read_bytes().decode("utf-8").splitlines()
    assert len(lines) == 5 and json.loads(lines[3])["x"] == "a/1"  # the run's own file wins
    assert json.loads(lines[4]) == {"episode_id": "z", "seed": 9}  # other records are kept
    assert '"é"' in lines[0] and ", " not in lines[0]  # RunDir.append's encoding
    del found[("b", 0)]
    with pytest.raises(RuntimeError, match="no record for 1 pair"):
        assemble_records(tmp_path / "other.jsonl", [], found, order)


# -- the Ray backend's driver, shards run here -------------------------------------------------


class _InProcess:
    """A RayBackend whose shards run in this process, through one PairWorker per pair."""

    def __new__(cls, **kwargs: Any) -> Any:
        from vheval.pipeline.backends.ray_backend import RayBackend
        from vheval.pipeline.backends.worker import PairWorker

        class Here(RayBackend):
            def _session(self) -> contextlib.AbstractContextManager[None]:
                return contextlib.nullcontext()

            def _dispatch(self, cells: list[Any]) -> None:
                workers: dict[str, PairWorker] = {}
                for cell in cells:
                    worker = workers.setdefault(cell.config.sum + cell.config.apm, PairWorker())
                    for task in cell.tasks:
                        cell.reports.append(worker.run_shard(task))
                    self._assemble(cell)
                self.stats.tasks = sum(len(c.tasks) for c in cells)

        return Here(**kwargs)


needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                               reason="the ray extra is not installed (pip install 'vheval[ray]')")


def _files(run_dir: Path) -> dict[str, bytes]:
    return {name: (run_dir / name).read_bytes() for name in ("records.jsonl", "scores.json")}


@needs_ray
@pytest.mark.java
def test_sharded_run_is_byte_identical_to_local(tmp_path: Path) -> None:
    local = run(_cfg(tmp_path / "local"))
    backend = _InProcess(shards=3, progress=False)
    [sharded] = backend.run_many([_cfg(tmp_path / "ray")])
    assert _files(local.run_dir) == _files(sharded.run_dir)
    assert sharded.n_new == sharded.n_records == local.n_records
    assert not (sharded.run_dir / SHARDS_DIR).exists()
    manifest = json.loads((sharded.run_dir / "manifest.json").read_text())
    assert manifest["status"] == "complete"
    assert manifest["models"] == json.loads((local.run_dir / "manifest.json").read_text())["models"]
    assert len(manifest["sessions"][-1]["backend"]["shards"]) == 3
    # a rerun is the local fast path: nothing sent anywhere, the run returned as it is
    again = _InProcess(shards=3, progress=False)
    [rerun] = again.run_many([_cfg(tmp_path / "ray")])
    assert rerun.n_new == 0 and again.stats.reused == 1 and again.stats.tasks == 0
    # and a local rerun of the Ray-made directory takes the same fast path
    assert run(_cfg(tmp_path / "ray")).n_new == 0


@needs_ray
@pytest.mark.java
def test_a_torn_shard_resumes_without_duplicates(tmp_path: Path) -> None:
    """A shard killed mid-write (a torn last line) and an unassembled run: the rerun rolls out
    only what is missing and the result equals an uninterrupted local run."""
    from vheval.pipeline.backends.worker import PairWorker, ShardTask

    cfg = _cfg(tmp_path / "ray")
    local = run(_cfg(tmp_path / "local"))
    ids = [r["episode_id"] for r in read_records(local.run_dir / "records.jsonl")
           if r["seed"] == 0]
    [first, *_] = plan_shards(cfg, ids, 2)
    worker = PairWorker()
    task = ShardTask(cfg, first.name, first.pairs[:4], str(Path.cwd()))
    assert worker.run_shard(task).n_new == 4
    shard_file = cfg.run_dir() / SHARDS_DIR / first.name / "records.jsonl"
    with shard_file.open("ab") as fh:
        fh.write(b'{"episode_id": "torn')  # killed in the middle of a line
    backend = _InProcess(shards=2, progress=False)
    [result] = backend.run_many([cfg])
    assert result.n_new == local.n_records - 4
    assert _files(local.run_dir) == _files(result.run_dir)


@needs_ray
@pytest.mark.java
def test_driver_dies_before_scoring_then_rerun_rolls_out_nothing(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.pipeline.backends import ray_backend

    cfgs = [_cfg(tmp_path / "retrieval"), _cfg(tmp_path / "gold", apm="gold")]
    boom = _InProcess(shards=2, progress=False)

    def killed(*_: Any) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ray_backend.RayBackend, "_finish", killed)
    with pytest.raises(KeyboardInterrupt):
        boom.run_many(cfgs)
    assert all(not (c.run_dir() / "scores.json").exists() for c in cfgs)
    monkeypatch.undo()
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    again = _InProcess(shards=2, progress=False)
    results = again.run_many(cfgs)
    assert [r.n_new for r in results] == [0, 0]  # every record was kept
    assert again.stats.tasks == 2  # one model-describe call per run, no rollout
    for cfg, result in zip(cfgs, results, strict=True):
        local = run(_cfg(tmp_path / "local" / cfg.apm, apm=cfg.apm))
        assert _files(local.run_dir) == _files(result.run_dir)


@needs_ray
@pytest.mark.java
def test_resume_with_other_checkpoints_is_refused(tmp_path: Path) -> None:
    cfg = _cfg(tmp_path / "ray")
    run(replace(cfg, limit=None))
    manifest = cfg.run_dir() / "manifest.json"
    doc = json.loads(manifest.read_text())
    doc["models"]["apm"]["checkpoint"] = "sha256:other"
    doc["status"] = "running"
    manifest.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match="other model checkpoints"):
        _InProcess(progress=False).run_many([cfg])


# -- reporting ---------------------------------------------------------------------------------


def test_progress_shows_runs_episodes_workers_and_failures(
        capsys: pytest.CaptureFixture[str]) -> None:
    from vheval.pipeline.backends.progress import GridProgress, WorkerStats

    with GridProgress(2, 40, enabled=True) as bar:
        bar.update(25, {"n1/host:11": WorkerStats(20, 2.0), "n2/host:12": WorkerStats(5, 0.0)})
        bar.cell_done()
        bar.failure("failed: run demo-x shard 000-of-001-ab: [bold]no such checkpoint")
    err = capsys.readouterr().err
    assert "n1/host:11" in err and "10.0" in err  # 20 episodes in 2 s of rollouts
    assert "failed: run demo-x shard 000-of-001-ab: [bold]no such checkpoint" in err  # literal
    assert "25/40" in err and "1/2" in err
    assert bar.table().row_count == 2


def test_doctor_reports_ray_and_help_does_not_import_it() -> None:
    import subprocess
    import sys

    from vheval.doctor import diagnose

    [check] = [c for c in diagnose() if c.name == "ray"]
    assert check.status == ("ok" if importlib.util.find_spec("ray") else "optional")
    code = ("import sys; from typer.testing import CliRunner; from vheval_cli.app import app; "
            "CliRunner().invoke(app, ['tables', '--help']); print('ray' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


@needs_ray
def test_resource_requests_follow_the_model_specs(tmp_path: Path) -> None:
    from vheval.pipeline.backends.ray_backend import resources_for

    gpu = {"num_cpus": 1, "num_gpus": 1}
    cpu = {"num_cpus": 1, "num_gpus": 0}
    assert resources_for(_cfg(tmp_path, device="cuda", sum="blip=ckpt/s", apm="retrieval")) == gpu
    assert resources_for(_cfg(tmp_path, device="cuda", sum="oracle", apm="bart=ckpt/a")) == gpu
    assert resources_for(_cfg(tmp_path, device="cuda")) == cpu  # baselines need no GPU
    assert resources_for(_cfg(tmp_path, sum="blip=ckpt/s", apm="bart=ckpt/a")) == cpu


@pytest.mark.slow  # the METEOR JVM's start: about 30 s on the loaded shared machine
@pytest.mark.java
def test_one_scoring_pass_over_many_runs_equals_each_run_alone(tmp_path: Path) -> None:
    """What the Ray backend does once per grid (one tokenizer pass, one METEOR JVM) gives each
    run the document scoring it alone gives, METEOR and SPICE's n/a included."""
    from vheval.pipeline.scoring import ScoreJob, score_many, score_records

    jobs = []
    for apm in ("retrieval", "gold"):
        cfg = _cfg(tmp_path / apm, apm=apm, envs=("env1",), seeds=(0,))
        records = read_records(run(cfg).run_dir / "records.jsonl")
        jobs.append(ScoreJob(records, replace(cfg, metrics=RunConfig().metrics), apm,
                             ("none", "n/a")))
    together = score_many(jobs)
    alone = [score_records(j.records, j.config, name=j.name, labels=j.labels) for j in jobs]
    assert json.dumps(together) == json.dumps(alone)
    assert any(r["metric"] == "METEOR" and r["value"] is not None for r in together[0]["rows"])


@needs_ray
@pytest.mark.java
@pytest.mark.parametrize("step", ["assemble_records", "remove_shards"])
def test_driver_dies_during_assembly_then_rerun(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                step: str) -> None:
    """Killed before records.jsonl is written, or after it but before the shard folders are
    removed: the rerun rolls out nothing, finds every record once and ends as an uninterrupted
    local run."""
    from vheval.pipeline.backends import ray_backend

    def killed(*_: Any) -> None:
        raise KeyboardInterrupt

    cfg = _cfg(tmp_path / "ray")
    real = getattr(ray_backend, step)
    monkeypatch.setattr(ray_backend, step, killed)
    with pytest.raises(KeyboardInterrupt):
        _InProcess(shards=2, progress=False).run_many([cfg])
    assert (cfg.run_dir() / "manifest.json").is_file()
    assert (cfg.run_dir() / "records.jsonl").is_file() == (step == "remove_shards")
    monkeypatch.setattr(ray_backend, step, real)
    [result] = _InProcess(shards=2, progress=False).run_many([cfg])
    assert result.n_new == 0
    local = run(_cfg(tmp_path / "local"))
    assert _files(local.run_dir) == _files(result.run_dir)


def test_two_shards_saving_one_observation_at_once(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """Seeds of one episode in two shards save the same thumbnail concurrently: the loser of the
    race finds the winner's link and keeps it (it once raised SameFileError)."""
    from vheval.pipeline import observe
    from vheval.pipeline.runner import _saver, prepare
    from vheval.pipeline.selection import episode_inputs

    plan = prepare(_cfg(tmp_path / "a", envs=("env1",)))
    [inp, *_] = list(episode_inputs(plan.episodes[:1], 0))
    first = _saver(plan, tmp_path / "a")
    assert first is not None
    rel = first(inp.episode.id, inp.episode.env_id, 0, inp.graph, inp.state_hash)
    assert rel is not None
    real_link = os.link

    def racing(src: Any, dst: Any) -> None:
        real_link(src, dst)  # the other shard wins
        real_link(src, dst)  # FileExistsError for this one

    monkeypatch.setattr(observe.os, "link", racing)
    second = _saver(plan, tmp_path / "b")
    assert second is not None
    assert second(inp.episode.id, inp.episode.env_id, 0, inp.graph, inp.state_hash) == rel
    assert (tmp_path / "b" / rel).read_bytes() == (tmp_path / "a" / rel).read_bytes()
    plan.models.cache.close()
