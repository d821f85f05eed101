"""The step context (the spec's C, O and D on one graph) and the reference's set order."""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache

from vheval.env.graph import EnvGraph
from vheval.env.semantics import Semantics

__all__ = ["Failure", "StepContext", "set_order"]


class Failure(Exception):
    """A step fails with a category and message (raised by movement rules)."""

    def __init__(self, category: str, message: str) -> None:
        super().__init__(message)
        self.category = category
        self.message = message


@lru_cache(maxsize=4096)
def _table_size(n: int) -> int:
    """CPython's set table size after inserting n distinct ints (fill*5 >= mask*3 resizes to
    the smallest power of two above used*4)."""
    size = 8
    for k in range(1, n + 1):
        if k * 5 >= (size - 1) * 3:
            new = 8
            while new <= k * 4:
                new <<= 1
            size = new
    return size


def set_order(ids: Iterable[int]) -> list[int]:
    """Order ids as iterating a CPython set of them does (the reference's tie-break).

    Sort by (id mod T, id), T the hash-table size for n elements: 8 for n <= 4, 32 for 5-18,
    128 for 19-76, 512 for 77-306 (EXECUTOR_SEMANTICS.md section 5).
    """
    ids = list(ids)
    if len(ids) < 2:
        return ids
    t = _table_size(len(ids))
    return sorted(ids, key=lambda i: (i % t, i))


class StepContext:
    """Execution context of a step, named as the spec names things: the ``graph``, the acting
    character ``char`` (C), the step's first object ``obj`` (O) and second object ``dest``
    (D, -1 for one-object verbs), the profile ``sem`` and the run's reference ``messages``."""

    __slots__ = ("char", "dest", "graph", "messages", "obj", "sem")

    def __init__(self, g: EnvGraph, sem: Semantics) -> None:
        self.graph = g
        self.char = min(g.characters) if sem.character_lowest_id and g.characters else g.character
        self.sem = sem
        self.obj = -1
        self.dest = -1
        self.messages: list[str] = []

    # ---------------------------------------------------------------- predicates
    def label(self, nid: int | None) -> str:
        if nid is None:
            return "None"
        n = self.graph.nodes.get(nid)
        return f"<{n.class_name}> ({nid})" if n is not None else f"<?> ({nid})"

    def is_room(self, nid: int) -> bool:
        return self.graph.nodes[nid].is_room

    def room(self, nid: int) -> int | None:
        """room(N) as the profile defines it."""
        g = self.graph
        if g.nodes[nid].is_room:
            return nid
        inside = set_order(g.out(nid, "INSIDE"))
        if not self.sem.room_climbs or len(inside) > 1:
            for r in inside:
                if g.nodes[r].is_room:
                    return r
            return None
        seen = {nid}
        while inside:
            n = inside[0]
            if g.nodes[n].is_room:
                return n
            if n in seen:
                return None
            seen.add(n)
            inside = set_order(g.out(n, "INSIDE"))
        return None

    def close(self, nid: int) -> bool:
        g, c = self.graph, self.char
        cc = g.out(c, "CLOSE")
        if nid in cc:
            return True
        via = g.inc(nid, "CLOSE") | g.out(nid, "ON")
        return not cc.isdisjoint(via)

    def facing(self, nid: int) -> bool:
        g, c = self.graph, self.char
        cf = g.out(c, "FACING")
        if nid in cf:
            return True
        return not cf.isdisjoint(g.inc(nid, "FACING"))

    def holding(self, nid: int) -> bool:
        g, c = self.graph, self.char
        return nid in g.out(c, "HOLDS_RH") or nid in g.out(c, "HOLDS_LH")

    def free_hand(self) -> str | None:
        g, c = self.graph, self.char
        if not g.out(c, "HOLDS_RH"):
            return "HOLDS_RH"
        if not g.out(c, "HOLDS_LH"):
            return "HOLDS_LH"
        return None

    def enclosed(self, nid: int) -> bool:
        g = self.graph
        return any(not g.nodes[k].is_room and "CLOSED" in g.states(k)
                   for k in g.out(nid, "INSIDE"))

    def seated(self) -> bool:
        s = self.graph.states(self.char)
        return "SITTING" in s or "LYING" in s

    def held(self) -> list[int]:
        g, c = self.graph, self.char
        return list(g.out(c, "HOLDS_LH")) + list(g.out(c, "HOLDS_RH"))

    def props(self, nid: int) -> frozenset[str]:
        return self.graph.nodes[nid].properties

    def cls(self, nid: int) -> str:
        return self.graph.nodes[nid].class_name

    # ---------------------------------------------------------------- edge helpers
    def close_both(self, a: int, b: int) -> None:
        self.graph.add_edge(a, "CLOSE", b)
        self.graph.add_edge(b, "CLOSE", a)

    def delete_edges(self, nid: int, rels: tuple[str, ...]) -> None:
        """Delete nid's edges of these relations, both directions."""
        g = self.graph
        for r in rels:
            for t in list(g.out(nid, r)):
                g.remove_edge(nid, r, t)
            for f in list(g.inc(nid, r)):
                g.remove_edge(f, r, nid)

    def delete_holds(self, nid: int) -> None:
        self.graph.remove_edge(self.char, "HOLDS_LH", nid)
        self.graph.remove_edge(self.char, "HOLDS_RH", nid)
