"""Pure reads of a VirtualHome state graph (plain dict) that the baselines need.

Kept independent of ``vheval.env`` so the baselines work on any graph dict, malformed ones too
(missing keys degrade to "unknown", never raise).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["STRUCTURAL", "SceneFacts", "pretty", "scene_facts"]

#: categories that are part of the building, not objects worth naming
STRUCTURAL = frozenset({"Walls", "Ceiling", "Floor", "Floors", "Rooms", "Characters"})
_HOLDS = ("HOLDS_RH", "HOLDS_LH")


@dataclass(frozen=True, slots=True)
class SceneFacts:
    """What the character's node and its edges say, by node id."""

    nodes: Mapping[int, Mapping[str, Any]]
    """All nodes by id."""
    character: int | None
    """The character node's id (the first ``character`` node), if any."""
    room: int | None
    """The room the character is INSIDE, if any."""
    close: tuple[int, ...]
    """Ids the character is CLOSE to, sorted."""
    facing: tuple[int, ...]
    """Ids the character is FACING, sorted."""
    held: tuple[int, ...]
    """Ids held (right hand first)."""
    room_of: Mapping[int, int]
    """Node id -> the room it is INSIDE (direct edge to a ``Rooms`` node)."""


def pretty(node: Mapping[str, Any]) -> str:
    """Human name of a node: ``kitchen_table`` -> ``kitchen table``."""
    return str(node.get("class_name", "object")).replace("_", " ")


def scene_facts(graph: Mapping[str, Any]) -> SceneFacts:
    """Index ``graph`` and read the character's situation from its edges."""
    nodes: dict[int, Mapping[str, Any]] = {}
    for node in graph.get("nodes", ()) or ():
        if isinstance(node, Mapping) and isinstance(node.get("id"), int):
            nodes[node["id"]] = node
    rooms = {i for i, n in nodes.items() if n.get("category") == "Rooms"}
    character = next(
        (i for i in sorted(nodes) if nodes[i].get("class_name") == "character"), None
    )
    room_of: dict[int, int] = {}
    close: set[int] = set()
    facing: set[int] = set()
    held: list[tuple[int, int]] = []
    room: int | None = None
    for edge in graph.get("edges", ()) or ():
        if not isinstance(edge, Mapping):
            continue
        src, dst, rel = edge.get("from_id"), edge.get("to_id"), edge.get("relation_type")
        if not isinstance(src, int) or not isinstance(dst, int) or dst not in nodes:
            continue
        if rel == "INSIDE" and dst in rooms:
            room_of.setdefault(src, dst)
        if src != character:
            continue
        if rel == "INSIDE" and dst in rooms and room is None:
            room = dst
        elif rel == "CLOSE":
            close.add(dst)
        elif rel == "FACING":
            facing.add(dst)
        elif rel in _HOLDS:
            held.append((_HOLDS.index(rel), dst))
    return SceneFacts(
        nodes=nodes,
        character=character,
        room=room,
        close=tuple(sorted(close)),
        facing=tuple(sorted(facing)),
        held=tuple(dict.fromkeys(i for _, i in sorted(held))),
        room_of=room_of,
    )
