"""Re-grounding a program's object references in another scene, by class name (pure).

Used by the ``retrieval`` APM: a program retrieved from a training episode names objects by
``<class> (script_id.graph_id)``; in the current scene the graph ids differ. Each distinct
``(class, script_id)`` is bound to one node of that class in the current graph:

1. the original graph id, if that node exists with the same class;
2. else a not-yet-bound node of that class INSIDE the room the program last walked to
   (initially the character's room);
3. else any not-yet-bound node of that class, then any node of that class (lowest id first).

Classes match after normalisation (case, spaces, hyphens), then through the class-name
equivalence table when given, then the dataset's room chain (kitchen <-> dining_room...), in the
order of :func:`vheval.env.grounding.candidate_classes` (the interpreter's own grounding). A
class absent from the scene keeps its reference unchanged, so the interpreter reports it as a
hallucinated object.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from vheval.env.grounding import candidate_classes

from ._scene import scene_facts

__all__ = ["REF", "normalise_class", "reground_program"]

#: ``<class> (script_id[.graph_id])`` as written by VirtualHome and by models
REF = re.compile(r"<\s*([^<>]+?)\s*>\s*\(\s*(\d+)(?:\s*\.\s*(\d+))?\s*\)")
_VERB = re.compile(r"^\s*\[\s*([A-Za-z_]+)\s*\]")


def normalise_class(name: str) -> str:
    """``"Kitchen Table"`` -> ``"kitchen_table"``."""
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


def reground_program(
    text: str,
    graph: Mapping[str, Any],
    *,
    equivalence: Mapping[str, Sequence[str]] | None = None,
) -> str:
    """Rewrite every ``<class> (s.g)`` in ``text`` to a node of ``graph`` (see module doc).

    Lines keep their verb and order; only the ``(script.graph)`` numbers change.
    """
    facts = scene_facts(graph)
    by_class: dict[str, list[int]] = {}
    for node_id in sorted(facts.nodes):
        cls = normalise_class(str(facts.nodes[node_id].get("class_name", "")))
        by_class.setdefault(cls, []).append(node_id)
    equiv = {normalise_class(k): [normalise_class(v) for v in vs]
             for k, vs in (equivalence or {}).items()}
    rooms = {i for i, n in facts.nodes.items() if n.get("category") == "Rooms"}
    bound: dict[tuple[str, int], int] = {}
    used: set[int] = set()
    current_room = facts.room

    def candidates(cls: str) -> list[int]:
        found: list[int] = []
        for alt in candidate_classes(cls, equiv):
            found += [i for i in by_class.get(alt, ()) if i not in found]
        return found

    def bind(cls: str, script_id: int, graph_id: int | None) -> int | None:
        key = (cls, script_id)
        if key in bound:
            return bound[key]
        cands = candidates(cls)
        if not cands:
            return None
        if graph_id is not None and graph_id in cands:
            choice = graph_id
        else:
            free = [i for i in cands if i not in used]
            in_room = [i for i in free if facts.room_of.get(i) == current_room]
            choice = (in_room or free or cands)[0]
        bound[key] = choice
        used.add(choice)
        return choice

    out_lines = []
    for line in text.splitlines():
        verb = _VERB.match(line)
        is_walk = verb is not None and verb.group(1).upper() == "WALK"
        pieces: list[str] = []
        last = 0
        for m in REF.finditer(line):
            name = m.group(1)
            gid = int(m.group(3)) if m.group(3) is not None else None
            node = bind(normalise_class(name), int(m.group(2)), gid)
            pieces.append(line[last:m.start()])
            if node is None:
                pieces.append(m.group(0))
            else:
                pieces.append(f"<{name}> ({m.group(2)}.{node})")
                if node in rooms and is_walk:
                    current_room = node
            last = m.end()
        out_lines.append("".join(pieces) + line[last:])
    return "\n".join(out_lines)
