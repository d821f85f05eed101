"""The reference's own edge sets, replayed: where the reference takes "the first element of a
Python set", vheval iterates a real CPython set built by the same operations in the same order.

The reference state (``EnvironmentState``) keeps, per ``(node, relation)``, a stored set of
added targets (``_new_edges_from``) beside the base graph's targets (a dict, file order) and the
removed base targets. Its read, ``get_nodes_from``, mutates the stored set in place
(``update(base)``, then ``difference_update(removed)``) before iterating it; ``vh-current`` deep
copies every stored set (rebuilt from its iteration order) at each step's ``change_state``;
``vh-dataset`` shares the sets between states and its ``execute`` reads every edge
(``to_dict``) before each step. :class:`RefSets` keeps those stored sets as real sets, fed from
the graph's undo journal (every add and removal, in order) and from :meth:`RefSets.query`, which
the predicates and effects call where the reference calls ``get_nodes_from``. Iteration order is
then CPython's own, history (collisions, dummies, resizes) included. EXECUTOR_SEMANTICS.md
section 5; docs/design/interpreter.md, Determinism.
"""

from __future__ import annotations

from vheval.env.graph import EnvGraph

__all__ = ["RefSets"]

Key = tuple[int, str]


class RefSets:
    """The stored sets of one run, replayed from the graph's journal (see module doc)."""

    __slots__ = ("_graph", "_pos", "_sets", "deep_copy", "reads_all")

    def __init__(self, graph: EnvGraph, *, deep_copy: bool, reads_all: bool) -> None:
        self._graph = graph
        self._sets: dict[Key, set[int]] = {}
        self._pos = graph.journal_length()
        self.deep_copy = deep_copy
        """vh-current: every stored set is deep-copied at each step's ``change_state``."""
        self.reads_all = reads_all
        """vh-dataset: ``execute`` reads every edge (``to_dict``) before each step."""

    def sync(self) -> None:
        """Apply the graph changes journaled since the last call, in order.

        An added base edge only leaves the removed set, a removed base edge only enters it
        (neither touches the stored set); any other edge is added to / discarded from it."""
        g = self._graph
        changes = g.journal_entries(self._pos)
        if not changes:
            return
        self._pos += len(changes)
        sets = self._sets
        for op in changes:
            kind = op[0]
            if kind == "+":
                f, r, t = op[1], op[2], op[3]
                if t not in g.base_targets(f, r):
                    s = sets.get((f, r))
                    if s is None:
                        sets[f, r] = {t}
                    else:
                        s.add(t)
            elif kind == "-":
                f, r, t = op[1], op[2], op[3]
                if t not in g.base_targets(f, r):
                    s = sets.get((f, r))
                    if s is not None:
                        s.discard(t)

    def resync(self) -> None:
        """Follow a journal that was rolled back to a mark (no stored-set change happened)."""
        self._pos = min(self._pos, self._graph.journal_length())

    def query(self, f: int, rel: str) -> set[int]:
        """The reference's ``get_nodes_from(f, rel)``: the set it iterates (do not mutate).

        Mutates the stored set the way the reference does (a fresh set when none is stored)."""
        self.sync()
        g = self._graph
        base = g.base_targets(f, rel)
        s = self._sets.get((f, rel))
        if s is None:
            if not base:
                return set()
            s = set()
        s.update(base)
        if base:
            cur = g.out(f, rel)
            s.difference_update({b for b in base if b not in cur})
        else:
            s.difference_update(_EMPTY)
        return s

    def touch(self, f: int, rel: str) -> None:
        """A ``get_nodes_from`` whose order is not used (membership is read from the graph):
        only a stored set changes, so keys without one cost a lookup."""
        self.sync()
        if (f, rel) in self._sets:
            self.query(f, rel)

    def query_relation(self, rel: str) -> None:
        """Every node's ``get_nodes_from(n, rel)`` (``AnyNode`` enumerations): only the stored
        sets change."""
        self.sync()
        for (f, r) in list(self._sets):
            if r == rel:
                self.query(f, r)

    def query_all(self) -> None:
        """``to_dict``: every stored set is read."""
        self.sync()
        for (f, r) in list(self._sets):
            self.query(f, r)

    def change_state(self) -> None:
        """The step's ``change_state`` (``vh-current``: ``copy.deepcopy`` rebuilds each stored
        set from its iteration order, as ``set(list(s))`` does)."""
        self.sync()
        if self.deep_copy:
            sets = self._sets
            for k, s in sets.items():
                sets[k] = set(tuple(s))  # noqa: C414 - set(s) copies the table, deepcopy does not

    def step_start(self) -> None:
        """Before each step (``vh-dataset``: ``execute``'s ``to_dict`` snapshot)."""
        if self.reads_all:
            self.query_all()


_EMPTY: frozenset[int] = frozenset()
