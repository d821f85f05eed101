"""The Ray backend on a real two-node Ray cluster on this machine (``ray.cluster_utils.Cluster``:
a head and a second raylet, one CPU each, bound to 127.0.0.1, no dashboard, no usage stats).

The grid is the demo grid's settings (reports/demo_grid.toml: benchmark, mode, view, split) on
its cheapest cells: the two baselines behind the oracle SUM, and the bundled BLIP in front of
retrieval (a neural model loaded in a worker), on three environments and two seeds (the whole
demo grid takes over a minute of CPU per backend on this shared machine).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from vheval.pipeline.backends.shards import SHARDS_DIR
from vheval.pipeline.backends.worker import FAULT_ENV
from vheval.pipeline.rundir import read_records
from vheval.report.grid import run_grid

ray = pytest.importorskip("ray", reason="the ray extra is not installed (pip install 'vheval[ray]')")

pytestmark = [pytest.mark.slow, pytest.mark.java, pytest.mark.models]

REPO = Path(__file__).resolve().parents[2]
FAST = ["Bleu_1", "Bleu_4", "ROUGE_L", "CIDEr"]


@pytest.fixture(scope="module")
def cluster() -> Iterator[str]:
    """A two-node cluster for this module; its address. Always shut down."""
    from ray._private import ray_constants
    from ray.cluster_utils import Cluster

    saved = os.environ.get("RAY_USAGE_STATS_ENABLED")
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"
    # ray.init rewrites a 127.0.0.1 address to this machine's outward IP unless Ray runs in its
    # single-machine mode (the variable's name is historical); the nodes stay on 127.0.0.1
    loopback = pytest.MonkeyPatch()
    loopback.setattr(ray_constants, "ENABLE_RAY_CLUSTER", False)
    node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "include_dashboard": False,
            "object_store_memory": 80 * 1024 * 1024}
    nodes = Cluster(initialize_head=True, head_node_args=node, enable_token_auth=False)
    try:
        nodes.add_node(**node)
        nodes.wait_for_nodes()
        yield str(nodes.address)
    finally:
        if ray.is_initialized():
            ray.shutdown()
        nodes.shutdown()
        loopback.undo()
        if saved is None:
            os.environ.pop("RAY_USAGE_STATS_ENABLED", None)
        else:
            os.environ["RAY_USAGE_STATS_ENABLED"] = saved


def _grid(folder: Path, *, metrics: list[str] | None = None) -> Path:
    """The cheap demo grid (see the module docstring) in ``folder``; runs go to folder/runs."""
    demo = tomllib.loads((REPO / "reports" / "demo_grid.toml").read_text(encoding="utf-8"))
    run = dict(demo["run"])
    if metrics:
        run["metrics"] = metrics
    lines = [f"name = {json.dumps(demo['name'])}", f"title = {json.dumps(demo['title'])}",
             'runs_dir = "runs"', "[grid]", 'sum = ["oracle"]', 'apm = ["retrieval", "gold"]',
             f"envs = {json.dumps(demo['grid']['envs'][:3])}", "decoding_seeds = [0, 1]",
             f"split = {json.dumps(demo['grid']['split'])}", "[run]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in run.items()]
    lines += ["[[cells]]", 'sum = ["blip=bundled:sum-blip"]', 'apm = ["retrieval"]']
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "grid.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _outputs(root: Path) -> dict[str, bytes]:
    """Every run's records and scores, and every table/report file, paths made relative."""
    out: dict[str, bytes] = {}
    for run_dir in sorted((root / "runs").iterdir()):
        for name in ("records.jsonl", "scores.json"):
            out[f"{run_dir.name}/{name}"] = (run_dir / name).read_bytes()
    for path in sorted((root / "out").rglob("*")):
        if path.is_file() and path.name != "grid_manifest.json":
            out[str(path.relative_to(root))] = path.read_bytes().replace(
                str(root).encode(), b"ROOT")
    return out


def _no_duplicates(root: Path) -> None:
    for run_dir in (root / "runs").iterdir():
        keys = [(r["episode_id"], r["seed"]) for r in read_records(run_dir / "records.jsonl")]
        assert len(keys) == len(set(keys)), f"duplicate records in {run_dir}"
        assert not (run_dir / SHARDS_DIR).exists()


@pytest.fixture(scope="module")
def local(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The cheap grid run by the local backend (FAST metrics: the METEOR JVM would double the
    module's time; test_backends checks that one scoring pass over many runs, METEOR
    included, equals scoring each run alone)."""
    base = tmp_path_factory.mktemp("local")
    old = os.environ.get("VHEVAL_CACHE")
    os.environ["VHEVAL_CACHE"] = str(base / "cache")
    try:
        roots = {"fast": base / "fast"}
        run_grid(_grid(roots["fast"], metrics=FAST), roots["fast"] / "out")
    finally:
        if old is None:
            os.environ.pop("VHEVAL_CACHE", None)
        else:
            os.environ["VHEVAL_CACHE"] = old
    return roots


def _ray_grid(root: Path, address: str, **options: Any) -> Any:
    from vheval.pipeline.backends.ray_backend import RayBackend

    backend = RayBackend(address=address, progress=False, **options)
    run_grid(root / "grid.toml", root / "out", backend=backend)
    return backend.stats


def test_ray_grid_equals_the_local_grid(cluster: str, local: dict[str, Path], tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    root = tmp_path / "fast"
    _grid(root, metrics=FAST)
    stats = _ray_grid(root, cluster, shards=2)
    expected = _outputs(local["fast"])
    got = _outputs(root)
    assert sorted(got) == sorted(expected)
    for name in expected:
        if name.endswith("scores.json"):
            assert json.loads(got[name])["rows"] == json.loads(expected[name])["rows"], name
        assert got[name] == expected[name], name
    _no_duplicates(root)
    assert len({w.split("/")[0] for w in stats.workers}) == 2  # both nodes rolled out
    assert sum(s.episodes for s in stats.workers.values()) == sum(
        len(read_records(p / "records.jsonl")) for p in (root / "runs").iterdir())
    assert stats.failures == []
    # a rerun reuses every finished cell without sending anything to the cluster
    again = _ray_grid(root, cluster, shards=2)
    assert again.reused == 3 and again.tasks == 0
    assert _outputs(root) == expected


def test_a_killed_worker_changes_nothing(cluster: str, local: dict[str, Path], tmp_path: Path,
                                         monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    marker = tmp_path / "killed"
    monkeypatch.setenv(FAULT_ENV, f"3:{marker}")  # forwarded to every worker process
    root = tmp_path / "fast"
    _grid(root, metrics=FAST)
    stats = _ray_grid(root, cluster, shards=2)
    assert marker.exists(), "no worker was killed"
    killed = marker.read_text()
    assert stats.failures == []
    assert _outputs(root) == _outputs(local["fast"])
    _no_duplicates(root)
    sessions = [json.loads((p / "manifest.json").read_text())["sessions"][-1]
                for p in (root / "runs").iterdir()]
    workers = {w for s in sessions for w in s["backend"]["workers"]}
    assert not any(w.endswith(f":{killed}") for w in workers)  # the retry ran elsewhere


def test_driver_killed_mid_grid_then_rerun(cluster: str, local: dict[str, Path], tmp_path: Path,
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    """SIGKILL the driver once a first run is assembled; the rerun rolls out only the rest."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("VHEVAL_CACHE", str(cache))
    root = tmp_path / "fast"
    grid = _grid(root, metrics=FAST)
    code = ("import sys; from vheval.pipeline.backends.ray_backend import RayBackend; "
            "from vheval.report.grid import run_grid; "
            "run_grid(sys.argv[1], sys.argv[2], backend=RayBackend(address=sys.argv[3], "
            "progress=False))")
    driver = subprocess.Popen([sys.executable, "-c", code, str(grid), str(root / "out"),
                               cluster], cwd=REPO, env={**os.environ, "VHEVAL_CACHE": str(cache),
                                                 "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"})
    runs = root / "runs"
    deadline = time.monotonic() + 120
    assembled: set[str] = set()
    while time.monotonic() < deadline and driver.poll() is None and not assembled:
        if runs.is_dir():
            assembled = {p.name for p in runs.iterdir() if (p / "records.jsonl").is_file()
                         and (p / "records.jsonl").stat().st_size and not (p / SHARDS_DIR).exists()}
        time.sleep(0.05)
    driver.send_signal(signal.SIGKILL)
    driver.wait(timeout=30)
    assert assembled, "the driver finished or stalled before a run was assembled"
    assert not (root / "out" / "grid_manifest.json").exists()
    stats = _ray_grid(root, cluster)
    assert stats.failures == []
    for name in assembled:  # finished cells were not rolled out again
        session = json.loads((runs / name / "manifest.json").read_text())["sessions"][-1]
        assert session["new_records"] == 0, name
    assert _outputs(root) == _outputs(local["fast"])
    _no_duplicates(root)


def test_cli_run_with_shards_equals_a_local_run(cluster: str, tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    from typer.testing import CliRunner
    from vheval_cli.app import app

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    args = ["run", "--sum", "oracle", "--apm", "retrieval", "--envs", "1,2,3", "--seeds", "0,1",
            "--batch-size", "2", "--metrics", ",".join(FAST), "--no-progress"]
    local = CliRunner().invoke(app, [*args, "--output", str(tmp_path / "local" / "run")])
    assert local.exit_code == 0, local.output
    sharded = CliRunner().invoke(app, [*args, "--output", str(tmp_path / "ray" / "run"),
                                       "--backend", "ray", "--address", cluster,
                                       "--shards", "3"])
    assert sharded.exit_code == 0, sharded.output
    for name in ("records.jsonl", "scores.json"):
        assert (tmp_path / "ray" / "run" / name).read_bytes() == \
            (tmp_path / "local" / "run" / name).read_bytes()
    manifest = json.loads((tmp_path / "ray" / "run" / "manifest.json").read_text())
    assert len(manifest["sessions"][-1]["backend"]["shards"]) == 3


def test_a_failing_run_is_reported_and_the_others_finish(cluster: str, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    from vheval.errors import VhevalError
    from vheval.pipeline.backends.ray_backend import RayBackend
    from vheval.pipeline.config import RunConfig

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    base = {"sum": "oracle", "envs": ("env1",), "metrics": tuple(FAST), "progress": False}
    good = RunConfig(**base, apm="retrieval", output=tmp_path / "good")
    bad = RunConfig(**base, apm=f"bart={tmp_path / 'no-such-checkpoint'}", output=tmp_path / "bad")
    backend = RayBackend(address=cluster, progress=False)
    with pytest.raises(VhevalError) as info:
        backend.run_many([bad, good])
    assert info.value.exit_code == 2  # a user error keeps its exit code across the cluster
    assert (tmp_path / "good" / "scores.json").is_file()
    assert not (tmp_path / "bad" / "scores.json").exists()
    [failure] = backend.stats.failures
    assert str(tmp_path / "bad") in failure and "no-such-checkpoint" in failure
