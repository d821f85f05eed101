"""The step context (the spec's C, O and D on one graph); its reads go through the
reference's own edge sets (:mod:`vheval.env.refsets`) where the reference reads them."""

from __future__ import annotations

from vheval.env.graph import EnvGraph
from vheval.env.refsets import RefSets
from vheval.env.semantics import Semantics

__all__ = ["Failure", "StepContext"]


class Failure(Exception):
    """A step fails with a category and message (raised by movement rules)."""

    def __init__(self, category: str, message: str) -> None:
        super().__init__(message)
        self.category = category
        self.message = message


class StepContext:
    """Execution context of a step, named as the spec names things: the ``graph``, the acting
    character ``char`` (C), the step's first object ``obj`` (O) and second object ``dest``
    (D, -1 for one-object verbs), the profile ``sem`` and the run's reference ``messages``."""

    __slots__ = ("char", "dest", "graph", "messages", "obj", "ref", "sem")

    def __init__(self, g: EnvGraph, sem: Semantics) -> None:
        self.graph = g
        self.ref = RefSets(g, deep_copy=sem.sets_deep_copied, reads_all=sem.sets_read_each_step)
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
        """room(N) as the profile defines it (the reference's ``_get_room_node``, reading the
        INSIDE sets in their CPython order)."""
        g = self.graph
        nodes = g.nodes
        if nodes[nid].is_room:
            return nid
        ref = self.ref  # called as methods (the compiled core calls them natively)
        inside = ref.query(nid, "INSIDE")
        if not self.sem.room_climbs:
            for r in inside:
                if nodes[r].is_room:
                    return r
            return None
        if len(inside) > 1:
            for r in ref.query(nid, "INSIDE"):
                if nodes[r].is_room:
                    return r
            return None
        seen = {nid}
        while inside:
            n = next(iter(inside))
            if nodes[n].is_room:
                return n
            if n in seen:  # the reference loops forever on an INSIDE cycle
                return None
            seen.add(n)
            inside = ref.query(n, "INSIDE")
        return None

    def close(self, nid: int) -> bool:
        """``_is_character_close_to``: C CLOSE N, or (the loose rule, in the order of C's CLOSE
        set) some K with C CLOSE K and K CLOSE N or N ON K."""
        g, c, ref = self.graph, self.char, self.ref
        ref.touch(c, "CLOSE")
        if nid in g.out(c, "CLOSE"):
            return True
        order = list(ref.query(c, "CLOSE"))
        on = g.out(nid, "ON")
        for k in order:
            ref.touch_synced(k, "CLOSE")  # reads only from here on
            if nid in g.out(k, "CLOSE"):
                return True
            ref.touch_synced(nid, "ON")
            if k in on:
                return True
        return False

    def facing(self, nid: int) -> bool:
        """``_is_character_face_to``."""
        g, c, ref = self.graph, self.char, self.ref
        ref.touch(c, "FACING")
        if nid in g.out(c, "FACING"):
            return True
        for k in list(ref.query(c, "FACING")):
            ref.touch_synced(k, "FACING")
            if nid in g.out(k, "FACING"):
                return True
        return False

    def holding(self, nid: int) -> bool:
        """``_find_holding_hand`` is not None."""
        g, c, ref = self.graph, self.char, self.ref
        ref.touch(c, "HOLDS_RH")
        if nid in g.out(c, "HOLDS_RH"):
            return True
        ref.touch(c, "HOLDS_LH")
        return nid in g.out(c, "HOLDS_LH")

    def free_hand(self) -> str | None:
        """``_find_free_hand``."""
        g, c, ref = self.graph, self.char, self.ref
        ref.touch(c, "HOLDS_RH")
        if not g.out(c, "HOLDS_RH"):
            return "HOLDS_RH"
        ref.touch(c, "HOLDS_LH")
        if not g.out(c, "HOLDS_LH"):
            return "HOLDS_LH"
        return None

    def enclosed(self, nid: int) -> bool:
        """``_is_inside``: N is INSIDE a CLOSED non-room."""
        g = self.graph
        self.ref.touch(nid, "INSIDE")
        return any(not g.nodes[k].is_room and "CLOSED" in g.states(k)
                   for k in g.out(nid, "INSIDE"))

    def seated(self) -> bool:
        s = self.graph.states(self.char)
        return "SITTING" in s or "LYING" in s

    def held(self) -> list[int]:
        """``_find_nodes_from(C, [HOLDS_LH, HOLDS_RH])``, in set order."""
        ref, c = self.ref, self.char
        return list(ref.query(c, "HOLDS_LH")) + list(ref.query(c, "HOLDS_RH"))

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
