"""``vheval data build --benchmark vh7`` on a 12-program slice of the shared data."""

from __future__ import annotations

import io
import json
import os
import tarfile
from pathlib import Path

import pytest
from typer.testing import CliRunner
from vheval_cli.app import app

from vheval.data import load_benchmark, load_graph
from vheval.data.build import build_vh7, novel_titles
from vheval.data.sources import open_source

N = 12


@pytest.fixture(scope="module")
def mini_root(tmp_path_factory: pytest.TempPathFactory, shared_vh: Path,
              program_archive: Path) -> Path:
    """A data root: the 7 scene graphs, resources, goal specs and 12 programs as .tar.gz."""
    root = tmp_path_factory.mktemp("vh7root")
    for part in ("example_graphs", "resources", "eai"):
        (root / part).symlink_to(shared_vh / part)
    src = open_source(program_archive)
    txts = sorted(n for n in src.names() if n.endswith(".txt"))[:N]
    wanted = set(txts) | {t.replace("executable_programs", "init_and_final_graphs")
                          .replace(".txt", ".json") for t in txts}
    with tarfile.open(root / "programs_processed_precond_nograb_morepreconds.tar.gz",
                      "w:gz") as tf:
        for name, data in src.iter_members(lambda n: n in wanted):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            tf.addfile(info, io.BytesIO(data))
    return root


def test_build_keeps_scene1_and_regrounds_the_rest(mini_root: Path) -> None:
    from vheval.env import Goal, execute
    from vheval.program import parse_program

    report = build_vh7(mini_root, seed=3)
    assert report.path == mini_root / "benchmarks" / "vh7" / "benchmark.json"
    env1 = report.per_env["env1"]
    assert env1["programs"] == N and env1["kept"] == N and env1["dropped"] == 0
    assert env1["gold_success"] == env1["with_goal"] > 0
    for k in range(2, 8):
        row = report.per_env[f"env{k}"]
        assert row["kept"] + row["dropped"] == N
        assert sum(row["dropped_by_reason"].values()) == row["dropped"]
    saved = json.loads(report.counts_path.read_text())
    assert saved["per_env"] == json.loads(json.dumps(report.per_env))

    bench = load_benchmark("vh7", data=mini_root)
    assert len(bench.episodes) == report.kept
    assert list(bench.envs) == [f"env{k}" for k in range(1, 8)]
    for e in bench.episodes:
        graph = load_graph(e.graph)
        res = execute(e.program_text, graph, goal=None if e.goal is None else
                      Goal.from_eai(e.goal))
        assert res.executable, e.id
        if e.env_id == "env1":
            assert e.graph.key == "init_graph" and e.final_graph is not None
        else:  # the scene graph itself, ids re-bound into it
            assert e.graph.key == "" and e.graph.source.endswith(
                f"TrimmedTestScene{e.env_id[3:]}_graph.json")
            ids = {n["id"] for n in graph["nodes"]}
            refs = [r for s in parse_program(e.program_text).steps for r in s.args]
            assert refs and all(r.graph_id in ids for r in refs), e.id


def test_split_holds_out_whole_titles_by_seed(mini_root: Path) -> None:
    bench = load_benchmark("vh7", data=mini_root)
    titles = {e.task_title for e in bench.episodes}
    held = novel_titles(titles, bench.meta["seed"])
    assert held == novel_titles(titles, bench.meta["seed"])
    assert sorted(held) == bench.meta["novel_titles"]
    for e in bench.episodes:
        assert (e.split == "novel") == (e.task_title in held)


def test_read_only_root_builds_into_the_cache(mini_root: Path, tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    for part in ("example_graphs", "resources", "eai",
                 "programs_processed_precond_nograb_morepreconds.tar.gz"):
        (ro / part).symlink_to(mini_root / part)
    ro.chmod(0o555)
    try:
        res = CliRunner().invoke(app, ["data", "build", "--benchmark", "vh7", "--data", str(ro),
                                       "--seed", "1", "--json"])
        assert res.exit_code == 0, res.output
        path = Path(json.loads(res.stdout)["path"])
        assert path.is_relative_to(Path(os.environ["VHEVAL_CACHE"]))
        assert not (ro / "benchmarks").exists()
        assert len(load_benchmark("vh7", data=ro).episodes) == json.loads(res.stdout)["kept"]
    finally:
        ro.chmod(0o755)


def test_vh7_not_built_names_the_command(tmp_path: Path) -> None:
    from vheval.errors import DataError

    with pytest.raises(DataError) as exc:
        load_benchmark("vh7", data=tmp_path)
    assert exc.value.hint and "vheval data build --benchmark vh7" in exc.value.hint
