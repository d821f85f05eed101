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
then CPython's own, history (collisions, dummies, resizes) included. The removed set is the
base targets now absent, so it is derived, not stored. EXECUTOR_SEMANTICS.md section 5;
docs/design/interpreter.md, Determinism.
"""

from __future__ import annotations

from typing import Any, Final

from vheval.env.graph import EnvGraph

__all__ = ["RefSets"]

Key = tuple[int, str]
_EMPTY: Final[frozenset[int]] = frozenset()
_NONE: Final[set[int]] = set()  # the read of a key with no target (callers never mutate a read)


class RefSets:
    """The stored sets of one run, replayed from the graph's open journal (see module doc)."""

    __slots__ = ("_base", "_graph", "_journal", "_pos", "_sets", "_settled", "deep_copy",
                 "reads_all")

    def __init__(self, graph: EnvGraph, *, deep_copy: bool, reads_all: bool) -> None:
        self._graph = graph
        self._base = graph.base_lookup()
        self._journal: list[Any] = graph.open_journal()
        self._pos = len(self._journal)
        self._sets: dict[Key, set[int]] = {}
        self._settled: set[Key] = set()
        """Stored sets a read leaves unchanged: read since their last change, with no removed
        base target (re-inserting a removed target can grow the table), so a read is skipped."""
        self.deep_copy = deep_copy
        """vh-current: every stored set is deep-copied at each step's ``change_state``."""
        self.reads_all = reads_all
        """vh-dataset: ``execute`` reads every edge (``to_dict``) before each step."""

    def sync(self) -> None:
        """Apply the graph changes journaled since the last call, in order.

        An added base edge only leaves the removed set, a removed base edge only enters it
        (neither touches the stored set); any other edge is added to / discarded from it."""
        j = self._journal
        pos = self._pos
        if len(j) <= pos:
            return
        self._pos = len(j)
        base = self._base
        sets = self._sets
        settled = self._settled
        for kind, f, r, t in j[pos:]:
            if kind == "+":
                key = (f, r)
                settled.discard(key)
                if t in base[key]:
                    continue
                s = sets.get(key)
                if s is None:
                    sets[key] = {t}
                else:
                    s.add(t)
            elif kind == "-":
                key = (f, r)
                settled.discard(key)
                s = sets.get(key)
                if s is not None and t not in base[key]:
                    s.discard(t)

    def resync(self) -> None:
        """Follow a journal rolled back to a mark (a failed step changed no stored set)."""
        self._pos = min(self._pos, len(self._journal))

    def _read(self, s: set[int], f: int, rel: str) -> set[int]:
        """``update(base)``, ``difference_update(removed)`` on the stored (or a fresh) set."""
        key = (f, rel)
        if key in self._settled:
            return s
        base = self._base[key]
        removed: set[int] | frozenset[int] = _EMPTY
        if base:
            s.update(base)
            cur = self._graph.out(f, rel)
            removed = {b for b in base if b not in cur}
        s.difference_update(removed)  # even when empty: it resizes away too many dummies
        if not removed and key in self._sets:
            self._settled.add(key)
        return s

    def query(self, f: int, rel: str) -> set[int]:
        """The reference's ``get_nodes_from(f, rel)``: the set it iterates (do not mutate).

        Mutates the stored set the way the reference does (a fresh set when none is stored)."""
        if len(self._journal) > self._pos:
            self.sync()
        s = self._sets.get((f, rel))
        if s is not None:
            return self._read(s, f, rel)
        base = self._base[f, rel]
        if len(base) < 2:  # a fresh set of at most one member: its order is trivial
            if base and base[0] in self._graph.out(f, rel):
                return {base[0]}
            return _NONE
        return self._read(set(), f, rel)

    def touch(self, f: int, rel: str) -> None:
        """A ``get_nodes_from`` whose order is not used (membership is read from the graph):
        only a stored set changes, so keys without one cost a lookup."""
        if len(self._journal) > self._pos:
            self.sync()
        s = self._sets.get((f, rel))
        if s is not None:
            self._read(s, f, rel)

    def touch_synced(self, f: int, rel: str) -> None:
        """:meth:`touch` for a caller that synced and changed nothing since (hot loops)."""
        s = self._sets.get((f, rel))
        if s is not None:
            self._read(s, f, rel)

    def query_relation(self, rel: str) -> None:
        """Every node's ``get_nodes_from(n, rel)`` (``AnyNode`` enumerations): only the stored
        sets change."""
        self.sync()
        for (f, r), s in self._sets.items():
            if r == rel:
                self._read(s, f, r)

    def query_all(self) -> None:
        """``to_dict``: every stored set is read."""
        self.sync()
        for (f, r), s in self._sets.items():
            self._read(s, f, r)

    def change_state(self) -> None:
        """The step's ``change_state`` (``vh-current``: ``copy.deepcopy`` rebuilds each stored
        set from its iteration order, as ``set(list(s))`` does)."""
        if len(self._journal) > self._pos:
            self.sync()
        if self.deep_copy and self._sets:
            # set(s) would copy the table; deepcopy rebuilds it from the iteration order
            self._sets = {k: set(tuple(s)) for k, s in self._sets.items()}  # noqa: C414

    def step_start(self) -> None:
        """Before each step (``vh-dataset``: ``execute``'s ``to_dict`` snapshot)."""
        if self.reads_all:
            self.query_all()
