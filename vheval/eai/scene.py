"""EAI's view of one task's scene: the objects it shows the LLM and the changes it describes.

EAI (``MotionPlanner.get_symbolic_goal_nl`` / ``get_nl_goal_string``) compares the initial state,
as its evolving graph prints it (``EnvironmentState.to_dict()``), with the dataset's final graph
as read from the file, node by node and edge by edge *as strings*; the nodes that differ and the
endpoints of the edges that differ are the task's "relevant objects": the only ``name_id`` pairs
its hallucination check accepts, and the objects its prompt lists.

Several of those lists come out of Python sets of strings, so their order follows the process's
string hashing (``PYTHONHASHSEED``). This module rebuilds the same strings and inserts them into
the same kinds of sets in the same order, so that under one hash seed the orders are EAI's own
(the prompt test checks this against eai-eval under a fixed seed). Relations and properties are
enum members there, hashed by their names: here they are the name strings, which hash the same.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["SceneView", "relevant_ids", "scene_view"]


@dataclass(frozen=True, slots=True)
class SceneView:
    """What EAI derives from a task's initial and final graphs."""

    objects: tuple[tuple[str, int, tuple[str, ...]], ...]
    """Relevant objects in EAI's listing order: (class name, id, properties as it prints them)."""
    changed_nodes: tuple[tuple[str, tuple[str, ...], tuple[str, ...]], ...]
    """Nodes that differ, initial side: (class name, states, properties) in EAI's order."""
    changed_edges: tuple[tuple[str, str, str], ...]
    """Initial-side edges that differ: (``<name> (id)``, relation, ``<name> (id)``)."""
    id_to_name: Mapping[int, str]
    """Class name by id: initial-state nodes, then final-only nodes (EAI's ``id_to_name``)."""

    @property
    def relevant_keys(self) -> frozenset[str]:
        """The ``name_id`` keys EAI's hallucination check accepts."""
        return frozenset(f"{n}_{i}" for n, i, _ in self.objects)


class _Node:
    """An initial-state node as EAI's ``GraphNode`` holds it (sets of names)."""

    __slots__ = ("bbox", "category", "class_name", "id", "prefab", "props", "states")

    def __init__(self, d: Mapping[str, Any]) -> None:
        self.id = d["id"]
        self.class_name = d["class_name"]
        self.category = d.get("category")
        self.props = {str(s).upper() for s in d["properties"]}
        self.states = {str(s).upper() for s in d["states"]}
        self.prefab = d.get("prefab_name")
        bb = d.get("bounding_box")
        self.bbox = None if bb is None else {"center": bb["center"], "size": bb["size"]}

    def to_dict(self) -> dict[str, Any]:
        return {"id": self.id, "class_name": self.class_name, "category": self.category,
                "properties": list(self.props), "states": list(self.states),
                "prefab_name": self.prefab, "bounding_box": self.bbox}

    def label(self) -> str:
        return f"<{self.class_name}> ({self.id})"


def _state_dict(graph: Mapping[str, Any]) -> tuple[dict[int, _Node], list[dict[str, Any]]]:
    """The initial state's nodes and ``to_dict()`` edges, in EAI's orders."""
    nodes: dict[int, _Node] = {}
    for raw in {n["id"]: n for n in graph["nodes"]}.values():
        nodes[raw["id"]] = _Node(raw)
    edge_map: dict[tuple[int, str], dict[int, None]] = {}
    unique = {f"{e['from_id']}.{e['relation_type']}.{e['to_id']}": e for e in graph["edges"]}
    for e in unique.values():
        edge_map.setdefault((e["from_id"], str(e["relation_type"]).upper()), {})[e["to_id"]] = None
    pairs: set[tuple[int, str]] = set()
    pairs.update(edge_map.keys())
    edges = []
    for frm, rel in pairs:
        to_ids: set[int] = set()
        to_ids.update(edge_map[(frm, rel)].keys())
        for to in to_ids:
            edges.append({"from_id": frm, "relation_type": rel, "to_id": to})
    return nodes, edges


def _sorted_node(d: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(d)
    out["properties"] = sorted(out["properties"])
    out["states"] = sorted(out["states"])
    return out


def _diff(a: list[dict[str, Any]], b: list[dict[str, Any]], nodes: bool
          ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """EAI's ``filter_unique_subdicts`` for one key: items whose string form is on one side only."""
    by_str: dict[str, dict[str, Any]] = {}
    sets: list[set[str]] = []
    for side in (a, b):
        s: set[str] = set()
        for d in side:
            dd = _sorted_node(d) if nodes else d
            k = str(dd)
            by_str.setdefault(k, dd)
            s.add(k)
        sets.append(s)
    return ([by_str[k] for k in sets[0] - sets[1]], [by_str[k] for k in sets[1] - sets[0]])


def scene_view(init_graph: Mapping[str, Any], final_graph: Mapping[str, Any]) -> SceneView:
    """EAI's relevant objects and described changes for one task (see the module docstring)."""
    nodes, init_edges = _state_dict(init_graph)
    init_nodes = [n.to_dict() for n in nodes.values()]
    na, nb = _diff(init_nodes, list(final_graph["nodes"]), nodes=True)
    ea, eb = _diff(init_edges, list(final_graph["edges"]), nodes=False)
    existing: set[int] = set()
    for side in (na, nb):
        for d in side:
            existing.add(d["id"])
    added: set[int] = set()
    for side_e in (ea, eb):
        for d in side_e:
            added.add(d["from_id"])
            added.add(d["to_id"])
    added = added - existing
    everything = existing.union(added)
    objects = tuple((nodes[i].class_name, i, tuple(nodes[i].to_dict()["properties"]))
                    for i in everything)
    changed = tuple((nodes[i].class_name, tuple(nodes[i].to_dict()["states"]),
                     tuple(nodes[i].to_dict()["properties"])) for i in existing)
    edges = tuple((nodes[int(d["from_id"])].label(), str(d["relation_type"]),
                   nodes[int(d["to_id"])].label()) for d in ea)
    id_to_name: dict[int, str] = {i: n.class_name for i, n in nodes.items()}
    for d in final_graph["nodes"]:
        id_to_name.setdefault(d["id"], d["class_name"])
    return SceneView(objects, changed, edges, id_to_name)


_EDGE_KEYS = ("from_id", "relation_type", "to_id")


def relevant_ids(init_graph: Mapping[str, Any], final_graph: Mapping[str, Any]) -> set[int]:
    """The ids of :func:`scene_view`'s objects, without its string forms and orders.

    Edges are compared as (from, relation, to) when every final-graph edge has EAI's key order
    and integer ids (then the string forms are equal exactly when these are); otherwise, and
    for the few hundred nodes always, the string forms themselves are compared.
    """
    nodes: dict[int, _Node] = {}
    for raw in {n["id"]: n for n in init_graph["nodes"]}.values():
        nodes[raw["id"]] = _Node(raw)
    na, nb = _diff([n.to_dict() for n in nodes.values()], list(final_graph["nodes"]), nodes=True)
    final_edges = final_graph["edges"]
    fast = all(tuple(e) == _EDGE_KEYS and type(e["from_id"]) is int and type(e["to_id"]) is int
               and type(e["relation_type"]) is str for e in final_edges)
    if fast and all(type(e["from_id"]) is int and type(e["to_id"]) is int
                    for e in init_graph["edges"]):
        a = {(e["from_id"], str(e["relation_type"]).upper(), e["to_id"])
             for e in init_graph["edges"]}
        b = {(e["from_id"], e["relation_type"], e["to_id"]) for e in final_edges}
        ends = {x for f, _, t in a ^ b for x in (f, t)}
    else:
        _, init_edges = _state_dict(init_graph)
        ea, eb = _diff(init_edges, list(final_edges), nodes=False)
        ends = {x for d in ea + eb for x in (d["from_id"], d["to_id"])}
    return {d["id"] for d in na + nb} | ends
