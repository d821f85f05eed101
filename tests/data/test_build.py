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
from vheval.data.build import BuildReport, build_benchmark, novel_titles
from vheval.data.sources import open_source
from vheval.errors import ConfigError, DataError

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


@pytest.fixture(scope="module")
def built(mini_root: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[BuildReport, Path]:
    """vh7 built from ``mini_root`` with ``--out`` a folder of its own."""
    out = tmp_path_factory.mktemp("built")
    return build_benchmark("vh7", mini_root, seed=3, out=out), out


def test_build_keeps_scene1_and_regrounds_the_rest(mini_root: Path,
                                                   built: tuple[BuildReport, Path]) -> None:
    from vheval.env import Goal, execute
    from vheval.program import parse_program

    report, out = built
    assert report.path == out / "vh7" / "benchmark.json"
    assert not (mini_root / "benchmarks").exists()  # nothing is written inside the input
    env1 = report.per_env["env1"]
    assert env1["programs"] == N and env1["kept"] == N and env1["dropped"] == 0
    assert env1["gold_success"] == env1["with_goal"] > 0
    for k in range(2, 8):
        row = report.per_env[f"env{k}"]
        assert row["kept"] + row["dropped"] == N
        assert sum(row["dropped_by_reason"].values()) == row["dropped"]
    saved = json.loads(report.counts_path.read_text())
    assert saved["per_env"] == json.loads(json.dumps(report.per_env))

    bench = load_benchmark("vh7", data=mini_root, benchmarks=out)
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


def test_split_holds_out_whole_titles_by_seed(built: tuple[BuildReport, Path]) -> None:
    bench = load_benchmark("vh7", benchmarks=built[1])
    titles = {e.task_title for e in bench.episodes}
    held = novel_titles(titles, bench.meta["seed"])
    assert held == novel_titles(titles, bench.meta["seed"])
    assert sorted(held) == bench.meta["novel_titles"]
    for e in bench.episodes:
        assert (e.split == "novel") == (e.task_title in held)


def test_build_writes_to_vhevals_own_folder_never_into_the_input(mini_root: Path,
                                                                  tmp_path: Path) -> None:
    """A read-only (or shared) data root is only read; the default target is
    ``$VHEVAL_BENCHMARKS`` (else the user data dir), where `vheval run` looks too."""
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
        assert path == Path(os.environ["VHEVAL_BENCHMARKS"]) / "vh7" / "benchmark.json"
        assert not (ro / "benchmarks").exists()
        assert len(load_benchmark("vh7", data=ro).episodes) == json.loads(res.stdout)["kept"]
        assert len(load_benchmark("vh7").episodes) == json.loads(res.stdout)["kept"]
    finally:
        ro.chmod(0o755)


def test_build_out_and_run_benchmarks_name_one_folder(mini_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "my-benchmarks"
    res = CliRunner().invoke(app, ["data", "build", "--benchmark", "vh7", "--data",
                                   str(mini_root), "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    assert Path(json.loads(res.stdout)["path"]) == out / "vh7" / "benchmark.json"
    with pytest.raises(DataError, match="has not been built"):
        load_benchmark("vh7")  # not in the default folder
    bench = load_benchmark("vh7", benchmarks=out)
    assert bench.name == "vh7" and bench.episodes


def test_unwritable_out_is_a_config_error(mini_root: Path, tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    (locked / "vh7").write_text("a file where the folder would go")
    with pytest.raises(ConfigError, match="vh7 is a file, not a folder") as exc:
        build_benchmark("vh7", mini_root, out=locked)
    assert exc.value.message.startswith("--out") and exc.value.hint


def test_vh7_not_built_names_the_command(tmp_path: Path) -> None:
    with pytest.raises(DataError) as exc:
        load_benchmark("vh7", data=tmp_path)
    assert exc.value.hint and "vheval data build --benchmark vh7" in exc.value.hint


def test_a_missing_data_root_is_never_ignored(tmp_path: Path) -> None:
    missing = tmp_path / "no" / "such" / "root"
    for name in ("demo", "vh7"):
        with pytest.raises(ConfigError, match="data root not found") as exc:
            load_benchmark(name, data=missing)
        assert str(missing) in exc.value.message


def test_data_root_must_match_the_build(built: tuple[BuildReport, Path], tmp_path: Path) -> None:
    other = tmp_path / "other-root"
    other.mkdir()
    with pytest.raises(ConfigError, match="was built from the data root"):
        load_benchmark("vh7", data=other, benchmarks=built[1])


def test_the_demo_refuses_a_data_root(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="reads no data root") as exc:
        load_benchmark("demo", data=tmp_path)
    assert exc.value.hint and "--benchmark vh7" in exc.value.hint
