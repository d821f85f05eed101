"""Grounding: bind a program's ``(script_id)`` references to graph nodes.

``(script_id.graph_id)`` keeps its graph id (as the reference does; a name that disagrees with
the node's class is only a warning). ``(script_id)`` alone is grounded consistently within the
program: the same (name, script id) always gets the same node, different script ids of one name
get different nodes while candidates last. Candidates are nodes whose class is the name, then
its class-name equivalents (``class_name_equivalence.json``), then the dataset's room chain
(kitchen<->dining_room, living_room<->home_office, entrance_hall->living_room,
kids_bedroom->bedroom). A name with no candidate in the scene is a hallucinated object.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType

from vheval.env.graph import EnvGraph
from vheval.program.model import ObjectRef, Program, Step

__all__ = ["ROOM_EQUIVALENCE", "GroundingResult", "candidate_classes", "ground_program"]

ROOM_EQUIVALENCE: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "kitchen": ("dining_room",),
    "dining_room": ("kitchen",),
    "living_room": ("home_office",),
    "home_office": ("living_room",),
    "entrance_hall": ("living_room", "home_office"),
    "kids_bedroom": ("bedroom",),
})
"""Room-name chain the dataset's grounding used (utils.graph_dict_helper)."""

Equivalence = Mapping[str, Sequence[str]]


@dataclass(frozen=True, slots=True)
class GroundingResult:
    """A program with graph ids filled in, and what grounding found."""

    program: Program
    """The program; every groundable reference carries a graph id."""
    bindings: Mapping[tuple[str, int | None], int]
    """(name, script_id) -> node id for references grounded here."""
    hallucinated: tuple[str, ...]
    """Names with no candidate node in the scene (their refs keep graph_id None)."""
    warnings: tuple[str, ...]
    """Graph ids whose class disagrees with the name, reused nodes, ..."""

    @property
    def ok(self) -> bool:
        """True when no object is hallucinated."""
        return not self.hallucinated


def candidate_classes(name: str, equivalence: Equivalence | None) -> list[str]:
    """Graph classes a script name may denote, best first."""
    out = [name]
    for c in (equivalence or {}).get(name, ()):
        if c not in out:
            out.append(c)
    for c in ROOM_EQUIVALENCE.get(name, ()):
        if c not in out:
            out.append(c)
    return out


def _name_matches(name: str, cls: str, equivalence: Equivalence | None) -> bool:
    if name == cls or cls in candidate_classes(name, equivalence):
        return True
    return name in (equivalence or {}).get(cls, ())


def ground_program(
    program: Program,
    graph: EnvGraph | Mapping[str, object],
    *,
    equivalence: Equivalence | None = None,
    keep_graph_ids: bool = True,
) -> GroundingResult:
    """Ground a program's references in a graph.

    Args:
        program: the parsed program.
        graph: the scene (EnvGraph or graph JSON).
        equivalence: script name -> equivalent graph class names.
        keep_graph_ids: False drops every graph id first and re-grounds all references by
            (name, script id) - how scene-1 programs are moved into the other apartments.
    """
    g = graph if isinstance(graph, EnvGraph) else EnvGraph.from_dict(graph)
    bindings: dict[tuple[str, int | None], int] = {}
    used: set[int] = set()
    hallucinated: list[str] = []
    warnings: list[str] = []
    if keep_graph_ids:
        for step in program.steps:
            for ref in step.args:
                if ref.graph_id is not None:
                    used.add(ref.graph_id)

    def bind(ref: ObjectRef) -> ObjectRef:
        if keep_graph_ids and ref.graph_id is not None:
            node = g.nodes.get(ref.graph_id)
            if node is not None and not _name_matches(ref.name, node.class_name, equivalence):
                msg = (f"<{ref.name}> ({ref.id_text().strip('()')}) is bound to node "
                       f"{ref.graph_id} of class {node.class_name!r}")
                if msg not in warnings:
                    warnings.append(msg)
            return ref
        key = (ref.name, ref.script_id)
        if key in bindings:
            return replace(ref, graph_id=bindings[key])
        if ref.name == "character" and g.character >= 0:
            bindings[key] = g.character
            return replace(ref, graph_id=g.character)
        first: int | None = None
        chosen: int | None = None
        for cls in candidate_classes(ref.name, equivalence):
            for nid in g.ids_of_class(cls):
                if first is None:
                    first = nid
                if nid not in used:
                    chosen = nid
                    break
            if chosen is not None:
                break
        if chosen is None and first is not None:
            chosen = first
            warnings.append(f"<{ref.name}> ({ref.script_id}) shares node {first} "
                            "(no unused node of that class)")
        if chosen is None:
            if ref.name not in hallucinated:
                hallucinated.append(ref.name)
            return replace(ref, graph_id=None)
        bindings[key] = chosen
        used.add(chosen)
        return replace(ref, graph_id=chosen)

    steps = tuple(Step(s.action, tuple(bind(r) for r in s.args), s.line) for s in program.steps)
    return GroundingResult(
        program=replace(program, steps=steps),
        bindings=MappingProxyType(bindings),
        hallucinated=tuple(hallucinated),
        warnings=tuple(warnings),
    )
