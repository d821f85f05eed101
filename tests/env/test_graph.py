"""EnvGraph loading, errors, journal and copies."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from vheval.env import EnvGraph
from vheval.errors import GraphError


def _tiny(**over: Any) -> dict[str, Any]:
    g: dict[str, Any] = {
        "nodes": [
            {"id": 1, "class_name": "kitchen", "category": "Rooms", "properties": [],
             "states": []},
            {"id": 2, "class_name": "character", "category": "Characters", "properties": [],
             "states": []},
            {"id": 3, "class_name": "cup", "category": "Props", "properties": ["GRABBABLE"],
             "states": ["CLEAN"]},
        ],
        "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1},
                  {"from_id": 3, "relation_type": "inside", "to_id": 1}],
    }
    g.update(over)
    return g


def test_loads_and_indexes() -> None:
    g = EnvGraph.from_dict(_tiny())
    assert g.character == 2 and g.ids_of_class("cup") == [3]
    assert g.out(3, "INSIDE") == {1} and g.inc(1, "INSIDE") == {2, 3}
    assert g.states(3) == frozenset({"CLEAN"}) and g.rooms() == [1]
    back = EnvGraph.from_dict(g.to_dict())
    assert back.edge_set() == g.edge_set() and back.state_set() == g.state_set()


def test_init_and_final_file_uses_init_graph() -> None:
    g = EnvGraph.from_dict({"init_graph": _tiny(), "final_graph": {"nodes": [], "edges": []}})
    assert g.character == 2


@pytest.mark.parametrize(
    ("graph", "fragment"),
    [
        (_tiny(edges=[{"from_id": 3, "relation_type": "NEAR", "to_id": 1}]), "NEAR"),
        (_tiny(edges=[{"from_id": 3, "relation_type": "ON", "to_id": 99}]), "99"),
        (_tiny(edges=[{"from_id": 98, "relation_type": "ON", "to_id": 1}]), "98"),
        (_tiny(nodes=[{"id": 1, "class_name": "kitchen", "properties": [], "states": []}],
               edges=[]), "character"),
        (_tiny(nodes=[{"id": 2, "class_name": "character", "properties": [],
                       "states": ["FLYING"]}], edges=[]), "FLYING"),
        ({"nodes": "x"}, "nodes"),
    ],
)
def test_malformed_graphs_name_the_culprit(graph: dict[str, Any], fragment: str) -> None:
    with pytest.raises(GraphError, match=fragment):
        EnvGraph.from_dict(graph)


def test_duplicate_edges_dedupe() -> None:
    data = _tiny()
    data["edges"].append({"from_id": 2, "relation_type": "INSIDE", "to_id": 1})
    g = EnvGraph.from_dict(data)
    assert len(list(g.edges())) == 2


def test_duplicate_node_id_is_a_graph_error_naming_both() -> None:
    data = _tiny()
    data["nodes"].append({"id": 3, "class_name": "mug", "properties": [], "states": []})
    with pytest.raises(GraphError, match=r"duplicate node id 3: node #\d+ \(\w+\) and node #3 \(mug\)"):
        EnvGraph.from_dict(data)


def test_two_character_nodes_are_a_graph_error_naming_them() -> None:
    data = _tiny()
    data["nodes"].append({"id": 9, "class_name": "character", "properties": [], "states": []})
    with pytest.raises(GraphError, match=r"2 character nodes \(ids \d+, 9\)"):
        EnvGraph.from_dict(data)


def test_journal_rollback_and_copy_are_independent() -> None:
    g = EnvGraph.from_dict(_tiny())
    before = (g.edge_set(), g.state_set())
    mark = g.begin()
    g.add_edge(2, "CLOSE", 3)
    g.remove_edge(3, "INSIDE", 1)
    g.set_states(3, {"DIRTY"})
    g.set_memory(("origin", 3), (1, "ON"))
    changes = g.journal_since(mark)
    assert len(changes) == 4
    c = g.copy()
    g.rollback(mark)
    g.end()
    assert (g.edge_set(), g.state_set()) == before and g.memory(("origin", 3)) is None
    assert c.has_edge(2, "CLOSE", 3) and c.states(3) == frozenset({"DIRTY"})
    replay = EnvGraph.from_dict(_tiny())
    replay.apply(changes)
    assert replay.edge_set() == c.edge_set() and replay.state_set() == c.state_set()


def _eager_index(data: dict[str, Any]) -> tuple[dict[int, dict[str, list[int]]],
                                                dict[int, dict[str, list[int]]]]:
    """The adjacency built the plain way (every edge in file order, duplicates skipped), as
    lists in each set's iteration order: what the lazy per-node index must reproduce."""
    seen: set[tuple[int, str, int]] = set()
    out: dict[int, dict[str, set[int]]] = {n["id"]: {} for n in data["nodes"]}
    inc: dict[int, dict[str, set[int]]] = {n["id"]: {} for n in data["nodes"]}
    for e in data["edges"]:
        key = (e["from_id"], e["relation_type"], e["to_id"])
        if key in seen:
            continue
        seen.add(key)
        out[key[0]].setdefault(key[1], set()).add(key[2])
        inc[key[2]].setdefault(key[1], set()).add(key[0])

    def as_lists(idx: dict[int, dict[str, set[int]]]) -> dict[int, dict[str, list[int]]]:
        return {n: {r: list(s) for r, s in d.items()} for n, d in idx.items()}

    return as_lists(out), as_lists(inc)


def test_lazy_index_is_the_eager_index_iteration_order_included(shared_vh: Path) -> None:
    data = json.loads((shared_vh / "example_graphs" / "TestScene1_graph.json").read_text())
    out, inc = _eager_index(data)
    g = EnvGraph.from_dict(data)
    assert not g._out and not g._in  # nothing indexed before the first query
    for nid in reversed(list(g.nodes)):  # any query order builds the same sets
        assert {r: list(g.out(nid, r)) for r in out[nid]} == out[nid]
        assert {r: list(g.inc(nid, r)) for r in inc[nid]} == inc[nid]
    full = EnvGraph.from_dict(data).index_all()
    assert {n: {r: list(s) for r, s in d.items()} for n, d in full._out.items()} == out


def test_mutating_unindexed_nodes_and_copies_of_a_partial_index() -> None:
    data = _tiny()
    g = EnvGraph.from_dict(data)
    g.add_edge(3, "ON", 2)  # neither end indexed yet: built from the file first, then changed
    assert g.out(3, "INSIDE") == {1} and g.out(3, "ON") == {2} and g.inc(2, "ON") == {3}
    c = g.copy()  # node 1's index not built yet in g: the copy builds it from the file edges
    c.remove_edge(2, "INSIDE", 1)
    assert c.inc(1, "INSIDE") == {3} and g.inc(1, "INSIDE") == {2, 3}
    with pytest.raises(KeyError):
        g.out(99, "ON")


@pytest.mark.parametrize(
    ("edge", "fragment"),
    [({"from_id": 3, "to_id": 1}, "needs integer"),
     ({"from_id": "x", "relation_type": "ON", "to_id": 1}, "needs integer"),
     (["not", "an", "object"], "needs integer"),
     ({"from_id": 3, "relation_type": ["ON"], "to_id": 1}, "needs integer")],
)
def test_edges_off_the_fast_path_are_named(edge: Any, fragment: str) -> None:
    with pytest.raises(GraphError, match=rf"edge #2 .*{fragment}"):
        EnvGraph.from_dict(_tiny(edges=_tiny()["edges"] + [edge]))


def test_edges_off_the_fast_path_that_are_valid_load_as_before() -> None:
    g = EnvGraph.from_dict(_tiny(edges=[{"from_id": 2.0, "relation_type": "inside", "to_id": "1"},
                                        {"from_id": 3, "relation_type": "ON", "to_id": 1}]))
    assert g.edge_set() == {(2, "INSIDE", 1), (3, "ON", 1)} and g.out(2, "INSIDE") == {1}
