"""The embedded demo benchmark: shape, official formats, gold programs, reproducibility."""

from __future__ import annotations

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import pytest

from vheval.data import find_layout, load_benchmark, load_graph, load_resources, open_source
from vheval.data.inventory import inventory
from vheval.paths import demo_root

ROOMS = {"bathroom", "bedroom", "kitchen", "livingroom"}


@pytest.fixture(scope="module")
def demo():  # type: ignore[no-untyped-def]
    return load_benchmark("demo")


def test_seven_envs_and_about_fifty_episodes(demo) -> None:  # type: ignore[no-untyped-def]
    assert demo.name == "demo"
    assert list(demo.envs) == [f"env{k}" for k in range(1, 8)]
    per_env = Counter(e.env_id for e in demo.episodes)
    assert set(per_env) == set(demo.envs)
    assert all(6 <= n <= 10 for n in per_env.values()), per_env
    assert 45 <= len(demo.episodes) <= 60
    assert len({e.id for e in demo.episodes}) == len(demo.episodes)


def test_split_holds_out_whole_titles(demo) -> None:  # type: ignore[no-untyped-def]
    novel = {e.task_title for e in demo.episodes if e.split == "novel"}
    seen = {e.task_title for e in demo.episodes if e.split == "in-distribution"}
    assert novel and seen and not novel & seen
    assert sum(e.split == "novel" for e in demo.episodes) >= 5


def test_episodes_carry_goals_and_summaries(demo) -> None:  # type: ignore[no-untyped-def]
    lengths = {len(e.program_text.splitlines()) for e in demo.episodes}
    assert min(lengths) <= 4 and max(lengths) >= 10  # several task lengths
    for e in demo.episodes:
        assert e.task_title and e.description
        assert e.program_text.startswith("[WALK]")
        assert e.goal is not None and "goal" in e.goal and "actions" in e.goal
        refs = e.meta["reference_summaries"]
        assert 1 <= len(refs) <= 3 and all(isinstance(r, str) and r for r in refs)
        assert e.final_graph is not None and e.graph.key == "init_graph"


def test_apartments_look_like_virtualhome(demo) -> None:  # type: ignore[no-untyped-def]
    for env in demo.envs.values():
        g = load_graph(env.graph)
        rooms = {n["class_name"] for n in g["nodes"] if n["category"] == "Rooms"}
        assert rooms == ROOMS
        assert sum(n["class_name"] == "character" for n in g["nodes"]) == 1
        rels = {e["relation_type"] for e in g["edges"]}
        assert {"INSIDE", "ON", "CLOSE", "FACING", "BETWEEN"} <= rels
        assert env.geometry is not None
        geo = load_graph(env.geometry)
        assert [n["id"] for n in geo["nodes"]] == [n["id"] for n in g["nodes"]]
        for n in geo["nodes"]:
            box = n["bounding_box"]
            assert len(box["center"]) == 3 and all(s > 0 for s in box["size"])


def test_resources_cover_every_demo_class(demo) -> None:  # type: ignore[no-untyped-def]
    res = load_resources(demo_root())
    for env in demo.envs.values():
        for n in load_graph(env.graph)["nodes"]:
            assert sorted(res.properties[n["class_name"]]) == sorted(n["properties"])


@pytest.mark.parametrize("semantics", ["vh-dataset", "vh-current"])
def test_every_gold_program_executes_and_succeeds(demo, semantics: str) -> None:  # type: ignore[no-untyped-def]
    from vheval.env import Goal, execute

    for e in demo.episodes:
        res = execute(e.program_text, load_graph(e.graph), semantics=semantics,
                      goal=Goal.from_eai(e.goal))
        assert res.executable and res.success, (e.id, res.first_failed_step, res.error)


def test_final_graphs_are_the_interpreters(demo) -> None:  # type: ignore[no-untyped-def]
    from vheval.env import execute

    for e in demo.episodes[::7]:
        assert e.final_graph is not None
        final = execute(e.program_text, load_graph(e.graph)).final_graph()
        want = load_graph(e.final_graph)
        key = lambda g: ({(n["id"], tuple(sorted(n["states"]))) for n in g["nodes"]},
                         {(x["from_id"], x["relation_type"], x["to_id"]) for x in g["edges"]})
        assert key(final) == key(want), e.id


def test_every_loader_reads_the_fixture() -> None:
    inv = inventory(demo_root())
    assert inv.problems == []
    assert inv.to_json()["scenes"] == list(range(1, 8))
    assert inv.programs == inv.goal_specs == inv.goal_specs_matched == inv.graph_files
    layout = find_layout(demo_root())
    assert layout.programs is not None and layout.programs.suffix == ".zip"
    assert len(open_source(layout.programs).names()) == 2 * inv.programs


def test_fixture_is_what_the_generator_writes(tmp_path: Path,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    script = Path(__file__).resolve().parents[2] / "scripts" / "build_demo.py"
    spec = importlib.util.spec_from_file_location("build_demo", script)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "build_demo", mod)
    spec.loader.exec_module(mod)
    mod.build(tmp_path, 7)
    committed = demo_root()
    produced = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    assert produced == sorted(p.relative_to(committed) for p in committed.rglob("*")
                              if p.is_file())
    for rel in produced:
        assert (tmp_path / rel).read_bytes() == (committed / rel).read_bytes(), rel


def test_fixture_is_small() -> None:
    total = sum(p.stat().st_size for p in demo_root().rglob("*") if p.is_file())
    assert total < 600_000
