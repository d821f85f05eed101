"""Grounding: bind a program's ``(script_id)`` references to graph nodes.

How a bare ``(N)`` is read is the id mode (:data:`vheval.env.semantics.IdMode`): ``node`` (the
reference's reading, the default of :func:`ground_program`) makes N the graph id, unchanged;
``class`` grounds it by class as described below. The rest of this docstring is class mode.

``(script_id.graph_id)`` keeps its graph id (as the reference does; a name that disagrees with
the node's class is only a warning). ``(script_id)`` alone is grounded consistently within the
program: the same (name, script id) always gets the same node (also when another of its references
carries a graph id), different script ids of one name
get different nodes while candidates last. Candidates are nodes whose class is the name, then
its class-name equivalents (``class_name_equivalence.json``, both directions), then the
dataset's room chain
(kitchen<->dining_room, living_room<->home_office, entrance_hall->living_room,
kids_bedroom->bedroom). A name with no candidate in the scene is a hallucinated object.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Final, Literal

from vheval._frozen import fast_init
from vheval.env.graph import EnvGraph
from vheval.env.semantics import IdMode, check_id_mode
from vheval.program.model import ObjectRef, Program, Step

__all__ = ["ROOM_EQUIVALENCE", "GroundingResult", "candidate_classes", "ground_node_form",
           "ground_program"]

ROOM_EQUIVALENCE: Final[Mapping[str, tuple[str, ...]]] = MappingProxyType({
    "kitchen": ("dining_room",),
    "dining_room": ("kitchen",),
    "living_room": ("home_office",),
    "home_office": ("living_room",),
    "entrance_hall": ("living_room", "home_office"),
    "kids_bedroom": ("bedroom",),
})
"""Room-name chain the dataset's grounding used (utils.graph_dict_helper)."""

Equivalence = Mapping[str, Sequence[str]]


@fast_init
@dataclass(frozen=True, slots=True)
class GroundingResult:
    """A program with graph ids filled in, and what grounding found."""

    program: Program
    """The program; every groundable reference carries a graph id."""
    bindings: Mapping[tuple[str, int | None], int]
    """(name, script_id) -> node id (including pairs that already carried a graph id)."""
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
    for cls, names in (equivalence or {}).items():  # reverse: "tv" is listed under television
        if name in names and cls not in out:
            out.append(cls)
    return out


def _name_matches(name: str, cls: str, equivalence: Equivalence | None) -> bool:
    if name == cls or cls in candidate_classes(name, equivalence):
        return True
    return name in (equivalence or {}).get(cls, ())


def _script_ids_as_node_ids(program: Program) -> Program:
    """Every bare ``(N)`` read as graph node N (the reference executors' reading)."""
    if all(r.graph_id is not None or r.script_id is None for s in program.steps for r in s.args):
        return program
    steps = tuple(
        Step(s.action, tuple(r if r.graph_id is not None or r.script_id is None
                             else ObjectRef(r.name, None, r.script_id) for r in s.args), s.line)
        for s in program.steps)
    return replace(program, steps=steps)


def ground_program(
    program: Program,
    graph: EnvGraph | Mapping[str, object],
    *,
    equivalence: Equivalence | None = None,
    keep_graph_ids: bool = True,
    strategy: Literal["first", "executable"] = "first",
    semantics: str = "vh-dataset",
    max_candidates: int = 24,
    id_mode: IdMode | str = "node",
) -> GroundingResult:
    """Ground a program's references in a graph.

    Args:
        program: the parsed program.
        graph: the scene (EnvGraph or graph JSON).
        equivalence: script name -> equivalent graph class names.
        keep_graph_ids: False drops every graph id first and re-grounds all references by
            (name, script id) - how scene-1 programs are moved into the other apartments.
        strategy: ``first``: each (name, script id) takes the first unused candidate in file
            order. ``executable``: for each reference in order of first use, try its candidates
            (up to ``max_candidates``) with the others at their ``first`` choice and keep the one
            that lets the program run furthest under ``semantics`` (the first that executes it
            wins) - the dataset's own grounding searched in the same spirit.
        semantics: executor profile for the ``executable`` strategy.
        max_candidates: candidates tried per reference by the ``executable`` strategy.
        id_mode: ``node`` (default): a bare ``(N)`` is graph node N, as the reference reads it
            (a name that disagrees with the node's class is a warning; an N that is no node
            fails the step that uses it); ``class``: ground it by class (this docstring's
            module doc). With ``keep_graph_ids=False`` every reference is grounded by class.
    """
    g = graph if isinstance(graph, EnvGraph) else EnvGraph.from_dict(graph)
    if check_id_mode(id_mode) == "node" and keep_graph_ids:
        program = _script_ids_as_node_ids(program)
    return _ground(program, g, equivalence, keep_graph_ids, strategy, semantics, max_candidates)


def ground_node_form(program: Program, g: EnvGraph,
                     equivalence: Equivalence | None = None) -> GroundingResult:
    """``ground_program(program, g, id_mode="node")`` for a program whose bare ids already
    are node ids (``vheval.program.parser.parse_node_ids``): the same result, without the
    rewrite pass."""
    return _ground(program, g, equivalence, True, "first", "vh-dataset", 24)


def _ground(program: Program, g: EnvGraph, equivalence: Equivalence | None,
            keep_graph_ids: bool, strategy: str, semantics: str, max_candidates: int
            ) -> GroundingResult:
    hallucinated: list[str] = []
    warnings: list[str] = []
    kept: set[int] = set()
    keys: list[tuple[str, int | None]] = []
    pre: dict[tuple[str, int | None], int] = {}  # (name, script id) already carrying a graph id
    unbound = False  # a reference without its node id (bound by class, or via ``pre``)
    for step in program.steps:
        for ref in step.args:
            if keep_graph_ids and ref.graph_id is not None:
                kept.add(ref.graph_id)
                if ref.script_id is not None:
                    pre.setdefault((ref.name, ref.script_id), ref.graph_id)
                node = g.nodes.get(ref.graph_id)
                if node is not None and ref.name != node.class_name and not _name_matches(
                        ref.name, node.class_name, equivalence):
                    msg = (f"<{ref.name}> ({ref.id_text().strip('()')}) is bound to node "
                           f"{ref.graph_id} of class {node.class_name!r}")
                    if msg not in warnings:
                        warnings.append(msg)
            else:
                unbound = True
                if (ref.name, ref.script_id) not in keys:
                    keys.append((ref.name, ref.script_id))
    if not unbound:  # every reference carries its node id: nothing to bind or rebuild
        return GroundingResult(program=program, bindings=MappingProxyType(dict(pre)),
                               hallucinated=(), warnings=tuple(warnings))
    keys = [k for k in keys if k not in pre]
    cands: dict[tuple[str, int | None], list[int]] = {}
    for key in keys:
        if key[0] == "character" and g.character >= 0:
            cands[key] = [g.character]
            continue
        cands[key] = [nid for cls in candidate_classes(key[0], equivalence)
                      for nid in g.ids_of_class(cls)]
        if not cands[key] and key[0] not in hallucinated:
            hallucinated.append(key[0])

    def assign(fixed: Mapping[tuple[str, int | None], int]) -> dict[tuple[str, int | None], int]:
        used = set(kept) | set(fixed.values())
        out: dict[tuple[str, int | None], int] = dict(pre)
        for key in keys:
            if key in fixed:
                out[key] = fixed[key]
                continue
            options = cands[key]
            if not options:
                continue
            choice = next((n for n in options if n not in used), options[0])
            used.add(choice)
            out[key] = choice
        return out

    def build(binding: Mapping[tuple[str, int | None], int]) -> Program:
        def bind(ref: ObjectRef) -> ObjectRef:
            if keep_graph_ids and ref.graph_id is not None:
                return ref
            return replace(ref, graph_id=binding.get((ref.name, ref.script_id)))

        steps = tuple(Step(s.action, tuple(bind(r) for r in s.args), s.line)
                      for s in program.steps)
        return replace(program, steps=steps)

    fixed: dict[tuple[str, int | None], int] = {}
    if strategy == "executable" and keys and not hallucinated:
        from vheval.env.executor import execute

        for key in keys:
            best: tuple[bool, int] | None = None
            best_node = None
            for cand in cands[key][:max_candidates]:
                trial = dict(fixed)
                trial[key] = cand
                res = execute(build(assign(trial)), g, semantics=semantics, id_mode="class")
                score = (res.executable, res.n_executed)
                if best is None or score > best:
                    best, best_node = score, cand
                if res.executable:
                    break
            if best_node is not None:
                fixed[key] = best_node
    binding = assign(fixed)
    seen: dict[int, tuple[str, int | None]] = {}
    for key, nid in binding.items():
        if key in pre:
            continue
        if nid in seen and cands[key] and len(cands[key]) > 0 and key[0] != "character":
            warnings.append(f"<{key[0]}> ({key[1]}) shares node {nid} with "
                            f"<{seen[nid][0]}> ({seen[nid][1]}) (no unused node of that class)")
        seen.setdefault(nid, key)
    return GroundingResult(
        program=build(binding),
        bindings=MappingProxyType(binding),
        hallucinated=tuple(hallucinated),
        warnings=tuple(warnings),
    )
