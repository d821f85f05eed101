"""Loaders for the official layouts, on the shared data and on small broken inputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vheval.data import (
    GraphRef,
    benchmark_from_layout,
    find_layout,
    index_programs,
    load_goal_specs,
    load_graph,
    load_resources,
    open_source,
    parse_program_file,
)
from vheval.data.graphs import read_json
from vheval.errors import DataError


def test_shared_layout_is_found(shared_vh: Path) -> None:
    layout = find_layout(shared_vh)
    assert layout.scenes() == [1, 2, 3, 4, 5, 6, 7]
    assert layout.programs is not None and layout.programs.name.endswith(".tar.xz")
    assert layout.goal_file is not None and layout.resources_dir is not None
    geo = read_json(layout.geometry_graph(3))  # type: ignore[arg-type]
    assert all("bounding_box" in n for n in geo["nodes"])


def test_shared_program_index(program_archive: Path) -> None:
    index = index_programs(open_source(program_archive))
    assert len(index.records) == 518 and index.problems == ()
    rec = index.records[0]
    assert rec.scene == "TrimmedTestScene1_graph" and rec.scene_number == 1
    assert rec.graphs_member is not None and rec.graphs_member.endswith(f"file{rec.program_id}.json")
    assert rec.initstate_member is None  # this subset has no initstate/


def test_program_text_and_graph_round_trip(program_archive: Path,
                                          tar_reference: dict[str, bytes],
                                          members: tuple[str, str]) -> None:
    txt, graph_member = members
    raw = tar_reference[txt].decode("utf-8")
    pf = parse_program_file(tar_reference[txt], txt)
    lines = raw.splitlines()
    assert pf.title == lines[0] == "Drink"
    assert pf.description == lines[1]
    assert list(pf.steps) == [ln.strip() for ln in lines[2:] if ln.strip()]
    assert pf.steps[0] == "[WALK] <dining_room> (1.201)"
    ref = GraphRef(str(program_archive), graph_member, "init_graph")
    assert load_graph(ref) == json.loads(tar_reference[graph_member])["init_graph"]
    assert load_graph(ref) is load_graph(ref)  # cached per process


def test_shared_goal_specs(shared_vh: Path) -> None:
    specs = load_goal_specs(shared_vh / "eai" / "task_state_LTL_formula_accurate.json")
    # 342 entries, 4 of them with no conditions (not a goal: left out, vheval.env.goals)
    assert len(specs) == 338
    assert (1, "339_1") not in specs
    spec = specs[(1, "27_2")]
    assert spec.title == "Wash clothes" and spec.vh_goal["actions"] == []
    assert {"id": 1001, "class_name": "washing_machine", "state": "ON"} in spec.vh_goal["goal"]


def test_shared_resources(shared_vh: Path) -> None:
    res = load_resources(shared_vh)
    assert res.equivalence["bowl"] == ("dish_bowl",)
    assert "GRABBABLE" in res.properties["address_book"]
    assert res.equivalent_classes("bowl") == ("bowl", "dish_bowl")
    assert res.placing and res.states


def test_shared_episodes_attach_goals(shared_vh: Path) -> None:
    bench = benchmark_from_layout(find_layout(shared_vh), name="scene1")
    assert len(bench.episodes) == 518
    assert sum(e.goal is not None for e in bench.episodes) == 338  # 342 less 4 empty goals
    assert list(bench.envs) == [f"env{k}" for k in range(1, 8)]
    e = next(x for x in bench.episodes if x.id == "env1/file628_2")
    assert e.task_title == "Drink" and e.graph.key == "init_graph"


# --- failure modes -------------------------------------------------------------------------
def test_non_utf8_program_names_file_and_line() -> None:
    with pytest.raises(DataError) as exc:
        parse_program_file(b"Title\nDesc\n\n[WALK] <caf\xe9> (1.1)\n", "x/file1_1.txt")
    assert exc.value.path == "x/file1_1.txt" and exc.value.line == 4
    assert "UTF-8" in str(exc.value) and exc.value.hint


def test_step_line_without_bracket_is_rejected() -> None:
    with pytest.raises(DataError) as exc:
        parse_program_file(b"Title\nDesc\n\nWALK kitchen\n", "f.txt")
    assert exc.value.line == 4 and "expected a step line" in str(exc.value)


def test_empty_program_file_is_rejected() -> None:
    with pytest.raises(DataError, match="empty title"):
        parse_program_file(b"", "f.txt")


def test_malformed_json_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "TrimmedTestScene1_graph.json"
    bad.write_text('{"nodes": [],\n "edges": [\n')
    with pytest.raises(DataError) as exc:
        load_graph(GraphRef(str(bad)))
    assert exc.value.path == str(bad) and exc.value.line == 3
    assert "malformed JSON" in str(exc.value)


def test_graph_without_nodes_or_key(tmp_path: Path) -> None:
    f = tmp_path / "g.json"
    f.write_text(json.dumps({"init_graph": {"nodes": []}}))
    with pytest.raises(DataError, match="'nodes' and 'edges'"):
        load_graph(GraphRef(str(f), "", "init_graph"))
    with pytest.raises(DataError, match="top-level key 'final_graph'"):
        load_graph(GraphRef(str(f), "", "final_graph"))


def test_wrong_layout(tmp_path: Path) -> None:
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "readme.txt").write_text("hi")
    with pytest.raises(DataError, match="no program files found") as exc:
        index_programs(open_source(tmp_path))
    assert "executable_programs" in str(exc.value)
    with pytest.raises(DataError, match="not a VirtualHome data root"):
        find_layout(tmp_path / "stuff")
    with pytest.raises(DataError, match="data root not found"):
        find_layout(tmp_path / "absent")


def test_program_without_graphs_is_a_problem_not_a_crash(tmp_path: Path) -> None:
    d = tmp_path / "executable_programs" / "TrimmedTestScene2_graph" / "b"
    d.mkdir(parents=True)
    (d / "file5_1.txt").write_text("T\nD\n\n[WALK] <kitchen> (1.1)\n")
    index = index_programs(open_source(tmp_path))
    assert index.records[0].graphs_member is None and index.records[0].scene_number == 2
    assert "no init_and_final_graphs/TrimmedTestScene2_graph/b/file5_1.json" in index.problems[0]


def test_malformed_goal_spec(tmp_path: Path) -> None:
    f = tmp_path / "goals.json"
    f.write_text(json.dumps({"scene_1": {"Drink": {"1_1": {"tl_goal": "x"}}}}))
    with pytest.raises(DataError, match="'vh_goal'"):
        load_goal_specs(f)
    f.write_text(json.dumps({"kitchen": {}}))
    with pytest.raises(DataError, match="scene_<k>"):
        load_goal_specs(f)


def test_missing_resources(tmp_path: Path) -> None:
    (tmp_path / "resources").mkdir()
    with pytest.raises(DataError, match="missing resource file"):
        load_resources(tmp_path)


def test_optional_dataset_folders_are_paired(tmp_path: Path) -> None:
    rel = "TrimmedTestScene4_graph/b/file9_2"
    for folder, ext, body in (("executable_programs", ".txt", "T\nD\n\n[WALK] <kitchen> (1.1)\n"),
                              ("init_and_final_graphs", ".json", "{}"),
                              ("initstate", ".json", "{}"), ("withoutconds", ".txt", "T\n"),
                              ("state_list", ".json", "[]")):
        f = tmp_path / "programs_processed_precond_nograb_morepreconds" / folder / f"{rel}{ext}"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(body)
    (rec,) = index_programs(open_source(tmp_path)).records
    assert rec.program_id == "9_2" and rec.scene_number == 4
    assert rec.initstate_member and rec.initstate_member.endswith(f"initstate/{rel}.json")
    assert rec.withoutconds_member and rec.withoutconds_member.endswith(f"withoutconds/{rel}.txt")
    assert rec.state_list_member and rec.state_list_member.endswith(f"state_list/{rel}.json")
    assert rec.init_graph is not None and rec.init_graph.key == "init_graph"
