"""The indexed environment graph: nodes by id and class, edges by relation, node states.

Mutations go through four methods (:meth:`EnvGraph.add_edge`, :meth:`EnvGraph.remove_edge`,
:meth:`EnvGraph.set_states`, :meth:`EnvGraph.set_memory`) that append to an undo journal while one
is open, so a rollout can run in place and be undone in time proportional to what it changed,
and each step's changes form a small delta (the per-step history) instead of a graph copy.
"""

from __future__ import annotations

import gc
from bisect import bisect_left, bisect_right
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from operator import itemgetter
from typing import Any, Final

from vheval._frozen import fast_init
from vheval.errors import GraphError

__all__ = [
    "PROPERTIES",
    "RELATIONS",
    "STATES",
    "Change",
    "EnvGraph",
    "Node",
]

RELATIONS: Final[frozenset[str]] = frozenset(
    {"ON", "INSIDE", "BETWEEN", "CLOSE", "FACING", "HOLDS_RH", "HOLDS_LH", "SITTING"}
)
"""Edge relations the loader accepts (SITTING: the current code's extra enum member)."""

PROPERTIES: Final[frozenset[str]] = frozenset(
    {
        "SURFACES", "GRABBABLE", "SITTABLE", "LIEABLE", "HANGABLE", "DRINKABLE", "EATABLE",
        "RECIPIENT", "CUTTABLE", "POURABLE", "CAN_OPEN", "HAS_SWITCH", "READABLE", "LOOKABLE",
        "CONTAINERS", "CLOTHES", "PERSON", "BODY_PART", "COVER_OBJECT", "HAS_PLUG", "HAS_PAPER",
        "MOVABLE", "CREAM",
    }
)
"""The 23 object properties of the reference enum."""

STATES: Final[frozenset[str]] = frozenset(
    {"CLOSED", "OPEN", "ON", "OFF", "SITTING", "DIRTY", "CLEAN", "LYING", "PLUGGED_IN",
     "PLUGGED_OUT"}
)
"""The 10 node states of the reference enum."""

Change = tuple[Any, ...]
"""One journal entry: ``("+", f, r, t)``, ``("-", f, r, t)``, ``("s", id, old, new)``,
``("m", key, old, new)`` (executor memory: bindings and grab origins)."""

_MISSING: Final = object()


@fast_init
@dataclass(frozen=True, slots=True)
class Node:
    """Static node data (never changed by execution)."""

    id: int
    """Graph node id."""
    class_name: str
    """Graph class (``kitchen``, ``cup``)."""
    category: str | None
    """Category (``Rooms`` marks a room)."""
    properties: frozenset[str]
    """Upper-case property names."""
    property_order: tuple[str, ...]
    """Properties as listed in the file (for faithful ``to_dict``)."""
    extra: tuple[tuple[str, Any], ...]
    """Other keys of the node JSON (``prefab_name``, ``bounding_box``...), kept for output."""

    @property
    def is_room(self) -> bool:
        """True for nodes of category ``Rooms``."""
        return self.category == "Rooms"

    def label(self) -> str:
        """The reference's printed form: ``<class_name> (id)``."""
        return f"<{self.class_name}> ({self.id})"


def _upper_names(values: Any, allowed: frozenset[str], what: str, where: str) -> list[str]:
    if values is None:
        return []
    if type(values) is list and allowed.issuperset(values):  # the common case: already valid
        return values
    if not isinstance(values, (list, tuple)):
        raise GraphError(f"{where}: {what} must be a list, got {type(values).__name__}")
    out = []
    for v in values:
        name = str(v).upper()
        if name not in allowed:
            raise GraphError(
                f"{where}: unknown {what.removesuffix('s')} {v!r}; "
                f"expected one of {', '.join(sorted(allowed))}"
            )
        out.append(name)
    return out


_CORE_KEYS: Final = frozenset({"id", "class_name", "category", "properties", "states"})
"""Node keys held in :class:`Node`'s own fields (the others go to ``extra``)."""
_EDGE_FIELDS: Final = itemgetter("from_id", "relation_type", "to_id")
_FROM: Final = itemgetter(0)
_REL: Final = itemgetter(1)
_TO: Final = itemgetter(2)


def _edge_triples(edges_json: list[Any], nodes: Mapping[int, Node]
                  ) -> dict[tuple[int, str, int], None]:
    """The edges as (from, relation, to) triples, deduplicated, in file order.

    The common case (every edge an object with integer ends that are nodes and a known
    relation) is checked with C-level passes over the whole list; anything else goes through
    :func:`_checked_triples`, which names the first bad edge.
    """
    try:
        edges = dict.fromkeys(map(_EDGE_FIELDS, edges_json))
    except (KeyError, TypeError):
        return _checked_triples(edges_json, nodes)
    froms = set(map(_FROM, edges))
    tos = set(map(_TO, edges))
    if (set(map(_REL, edges)) <= RELATIONS and set(map(type, froms)) <= _INT
            and set(map(type, tos)) <= _INT and froms.issubset(nodes) and tos.issubset(nodes)):
        return edges
    return _checked_triples(edges_json, nodes)


_INT: Final = frozenset({int})


def _checked_triples(edges_json: list[Any], nodes: Mapping[int, Node]
                     ) -> dict[tuple[int, str, int], None]:
    """:func:`_edge_triples` edge by edge: ids through ``int()``, relations upper-cased, and a
    :class:`GraphError` naming the first edge that is not valid."""
    edges: dict[tuple[int, str, int], None] = {}
    for pos, ej in enumerate(edges_json):
        try:
            f, rel, t = ej["from_id"], ej["relation_type"], ej["to_id"]
            if type(f) is not int or type(t) is not int:
                f, t = int(f), int(t)
            if rel not in RELATIONS:
                rel = str(rel).upper()
        except (KeyError, TypeError, ValueError):
            raise GraphError(
                f"edge #{pos} {ej!r}: needs integer 'from_id', 'to_id' and a 'relation_type'"
            ) from None
        if rel not in RELATIONS:
            raise GraphError(
                f"edge #{pos} {f} -{ej['relation_type']}-> {t}: unknown relation "
                f"{ej['relation_type']!r}; expected one of {', '.join(sorted(RELATIONS))}"
            )
        if t not in nodes:
            raise GraphError(f"edge #{pos} {f} -{rel}-> {t}: to_id {t} is not a node")
        if f not in nodes:
            raise GraphError(f"edge #{pos} {f} -{rel}-> {t}: from_id {f} is not a node")
        edges.setdefault((f, rel, t), None)
    return edges


class EnvGraph:
    """Indexed, journaled environment state.

    Build with :meth:`from_dict`; read with the query methods; mutate only through
    :meth:`add_edge`, :meth:`remove_edge`, :meth:`set_states`, :meth:`set_memory`.
    Not thread-safe while a rollout runs in place.
    """

    __slots__ = (
        "_base_edges",
        "_base_index",
        "_base_lazy",
        "_body_parts",
        "_by_from",
        "_by_to",
        "_edges",
        "_in",
        "_journal",
        "_memory",
        "_node_pos",
        "_out",
        "_states",
        "by_class",
        "character",
        "characters",
        "nodes",
    )

    def __init__(self) -> None:
        self.nodes: dict[int, Node] = {}
        self.by_class: dict[str, list[int]] = {}
        self.character: int = -1
        self.characters: tuple[int, ...] = ()
        self._states: dict[int, frozenset[str]] = {}
        self._out: dict[int, dict[str, set[int]]] = {}
        self._in: dict[int, dict[str, set[int]]] = {}
        self._edges: dict[tuple[int, str, int], None] = {}
        self._by_from: list[tuple[int, str, int]] = []
        self._by_to: list[tuple[int, str, int]] = []
        self._memory: dict[Any, Any] = {}
        self._journal: list[Change] | None = None
        self._body_parts: tuple[int, ...] | None = None
        self._node_pos: dict[int, int] | None = None
        self._base_edges: tuple[tuple[int, str, int], ...] | None = None
        self._base_index: dict[tuple[int, str], tuple[int, ...]] | None = None
        self._base_lazy: BaseTargets | None = None

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, graph: Mapping[str, Any], *, require_character: bool = True) -> EnvGraph:
        """Build from a graph JSON object (``nodes``, ``edges``).

        Edges are deduplicated by triple, as the reference does. Raises :class:`GraphError`
        naming the node or edge for an unknown relation, property or state, an edge whose end is
        not a node, a node id listed twice, no ``character`` node, or several (which node
        acts, and which state a goal is checked on, would be a guess).
        An ``init_and_final_graphs`` object is accepted too (its ``init_graph`` is used).
        """
        if not isinstance(graph, Mapping):
            raise GraphError(f"a graph must be a JSON object, got {type(graph).__name__}")
        was_enabled = gc.isenabled()
        gc.disable()  # thousands of small containers: collection passes would dominate
        try:
            return cls._build(graph, require_character)
        finally:
            if was_enabled:
                gc.enable()

    @classmethod
    def _build(cls, graph: Mapping[str, Any], require_character: bool) -> EnvGraph:
        if "nodes" not in graph and isinstance(graph.get("init_graph"), Mapping):
            graph = graph["init_graph"]
        nodes_json = graph.get("nodes")
        edges_json = graph.get("edges")
        if not isinstance(nodes_json, list) or not isinstance(edges_json, list):
            raise GraphError("a graph needs 'nodes' and 'edges' lists")
        g = cls()
        order: list[int] = []
        prop_sets: dict[tuple[str, ...], frozenset[str]] = {}
        state_sets: dict[tuple[str, ...], frozenset[str]] = {}
        nodes, node_states = g.nodes, g._states
        for pos, nj in enumerate(nodes_json):
            if type(nj) is not dict and not isinstance(nj, Mapping):
                raise GraphError(f"node #{pos}: expected an object, got {type(nj).__name__}")
            if "id" not in nj or "class_name" not in nj:
                raise GraphError(f"node #{pos}: missing 'id' or 'class_name'")
            nid = nj["id"]
            if type(nid) is not int:
                try:
                    nid = int(nid)
                except (TypeError, ValueError):
                    raise GraphError(f"node #{pos}: id {nj['id']!r} is not an integer") from None
            cname = nj["class_name"]
            props = nj.get("properties")
            if type(props) is not list or not PROPERTIES.issuperset(props):
                props = _upper_names(props, PROPERTIES, "properties", f"node {nid} ({cname})")
            states = nj.get("states")
            if type(states) is not list or not STATES.issuperset(states):
                states = _upper_names(states, STATES, "states", f"node {nid} ({cname})")
            extra = tuple(kv for kv in nj.items() if kv[0] not in _CORE_KEYS)
            if nid in nodes:
                first = nodes[nid]
                raise GraphError(
                    f"duplicate node id {nid}: node #{order.index(nid)} "
                    f"({first.class_name}) and node #{pos} ({cname})",
                    hint="every node id must appear once; remove or renumber one of them")
            order.append(nid)
            pkey, skey = tuple(props), tuple(states)
            pset = prop_sets.get(pkey)
            if pset is None:
                pset = prop_sets[pkey] = frozenset(pkey)
            sset = state_sets.get(skey)
            if sset is None:
                sset = state_sets[skey] = frozenset(skey)
            nodes[nid] = Node(nid, cname if type(cname) is str else str(cname),
                              nj.get("category"), pset, pkey, extra)
            node_states[nid] = sset
        for nid in order:
            g.by_class.setdefault(g.nodes[nid].class_name, []).append(nid)
        g._set_edges(_edge_triples(edges_json, g.nodes))
        chars = tuple(nid for nid in order if g.nodes[nid].class_name == "character")
        if not chars and require_character:
            raise GraphError("the graph has no node with class_name 'character'")
        if len(chars) > 1:
            raise GraphError(
                f"the graph has {len(chars)} character nodes (ids "
                f"{', '.join(str(c) for c in chars)}); vheval evaluates one agent",
                hint="keep one node with class_name 'character'")
        g.characters = chars
        g.character = chars[0] if chars else -1
        g._base_edges = tuple(g._edges)  # file order, deduplicated (before any mutation)
        return g

    def _set_edges(self, edges: dict[tuple[int, str, int], None]) -> None:
        """Install the file's deduplicated edges; the per-node adjacency is built lazily.

        Each node's sets are built on its first query or mutation from ``_by_from``/``_by_to``
        (the edges sorted by node id with a stable sort, so file order within a node): the
        same insertions in the same order as an eager build, hence the same sets, iteration
        order included. Graph files list ~5000 edges and a batch touches a fraction of nodes.
        """
        self._edges = edges
        self._by_from = sorted(edges, key=_FROM)
        self._by_to = sorted(edges, key=_TO)
        self._out = {}
        self._in = {}

    def _index(self, nid: int, index: dict[int, dict[str, set[int]]],
               by: list[tuple[int, str, int]], mine: itemgetter[Any], other: itemgetter[Any]
               ) -> dict[str, set[int]]:
        """Build one node's adjacency (relation -> set of the other ends) into ``index``."""
        if nid not in self.nodes:
            raise KeyError(nid)
        lo = bisect_left(by, nid, key=mine)
        hi = bisect_right(by, nid, lo=lo, key=mine)
        d: dict[str, set[int]] = {}
        for e in by[lo:hi]:
            rel = e[1]
            s = d.get(rel)
            if s is None:
                d[rel] = {other(e)}
            else:
                s.add(other(e))
        index[nid] = d
        return d

    def to_dict(self) -> dict[str, Any]:
        """The graph JSON (nodes in file order, edges in insertion order)."""
        nodes = []
        for nid, n in self.nodes.items():
            d: dict[str, Any] = {"id": nid, "class_name": n.class_name, "category": n.category,
                                 "properties": list(n.property_order),
                                 "states": sorted(self._states[nid])}
            d.update(n.extra)
            nodes.append(d)
        edges = [{"from_id": f, "relation_type": r, "to_id": t} for (f, r, t) in self._edges]
        return {"nodes": nodes, "edges": edges}

    def copy(self) -> EnvGraph:
        """An independent copy (static node data shared); the journal is not copied."""
        g = EnvGraph.__new__(EnvGraph)
        g.nodes = self.nodes
        g.by_class = self.by_class
        g.character = self.character
        g.characters = self.characters
        g._states = dict(self._states)
        g._out = {k: {r: set(s) for r, s in v.items()} for k, v in self._out.items()}
        g._in = {k: {r: set(s) for r, s in v.items()} for k, v in self._in.items()}
        g._edges = dict(self._edges)
        g._by_from = self._by_from  # the file's edges (static): a node not indexed yet is
        g._by_to = self._by_to      # unchanged since loading, in self and in the copy
        g._memory = dict(self._memory)
        g._journal = None
        g._body_parts = self._body_parts
        g._node_pos = self._node_pos
        g._base_edges = self._base_edges
        g._base_index = self._base_index
        g._base_lazy = self._base_lazy
        return g

    # ------------------------------------------------------------------ queries
    def body_parts(self) -> tuple[int, ...]:
        """Ids of BODY_PART nodes in file order (static node data: computed once)."""
        if self._body_parts is None:
            self._body_parts = tuple(nid for nid, n in self.nodes.items()
                                     if "BODY_PART" in n.properties)
        return self._body_parts

    def in_file_order(self, ids: Iterable[int]) -> list[int]:
        """``ids`` (nodes) in the graph's node order: ``[k for k in nodes if k in ids]`` without
        the pass over every node (positions are static node data: computed once)."""
        pos = self._node_pos
        if pos is None:
            pos = self._node_pos = {nid: i for i, nid in enumerate(self.nodes)}
        return sorted(ids, key=pos.__getitem__)

    def base_index(self) -> dict[tuple[int, str], tuple[int, ...]]:
        """``(from, relation) -> targets`` of the loaded graph in file order (the reference's
        base graph; static, built on first use; do not mutate)."""
        idx = self._base_index
        if idx is None:
            if self._base_edges is None:  # a constructor that skipped _build: set order unknown
                raise RuntimeError("EnvGraph has no file-order base edges (_base_edges); "
                                   "build it with EnvGraph.from_dict")
            lists: dict[tuple[int, str], list[int]] = {}
            for f, r, t in self._base_edges:
                got = lists.get((f, r))
                if got is None:
                    lists[f, r] = [t]
                else:
                    got.append(t)
            idx = self._base_index = {k: tuple(v) for k, v in lists.items()}
        return idx

    def base_targets(self, nid: int, rel: str) -> tuple[int, ...]:
        """Targets of ``nid -rel->`` in the loaded graph, in file order."""
        return self.base_lookup()[nid, rel]

    def base_lookup(self) -> BaseTargets:
        """:meth:`base_index` built per node on first use: ``lookup[nid, rel]`` is the file-order
        targets tuple (``()`` when there are none); index it, never ``.get`` it (static; shared by
        copies). A batch touches a few nodes of a graph's ~280, so this skips most of the work."""
        lazy = self._base_lazy
        if lazy is None:
            if self._base_edges is None:  # a constructor that skipped _build: set order unknown
                raise RuntimeError("EnvGraph has no file-order base edges (_base_edges); "
                                   "build it with EnvGraph.from_dict")
            lazy = self._base_lazy = BaseTargets(self._by_from)
        return lazy

    def has_node(self, nid: int) -> bool:
        """True when ``nid`` is a node."""
        return nid in self.nodes

    def states(self, nid: int) -> frozenset[str]:
        """Current states of a node."""
        return self._states[nid]

    def out(self, nid: int, rel: str) -> set[int]:
        """Targets of ``nid -rel->`` (a live set: do not mutate)."""
        d = self._out.get(nid)
        if d is None:
            d = self._index(nid, self._out, self._by_from, _FROM, _TO)
        return d.get(rel, _EMPTY)

    def inc(self, nid: int, rel: str) -> set[int]:
        """Sources of ``-rel-> nid`` (a live set: do not mutate)."""
        d = self._in.get(nid)
        if d is None:
            d = self._index(nid, self._in, self._by_to, _TO, _FROM)
        return d.get(rel, _EMPTY)

    def index_all(self) -> EnvGraph:
        """Build the adjacency of every node now (it is otherwise built per node on first use);
        returns self. Timings that must include indexing call it (``vheval bench``)."""
        for nid in self.nodes:
            if nid not in self._out:
                self._index(nid, self._out, self._by_from, _FROM, _TO)
            if nid not in self._in:
                self._index(nid, self._in, self._by_to, _TO, _FROM)
        return self

    def has_edge(self, f: int, rel: str, t: int) -> bool:
        """True when the directed edge exists."""
        return (f, rel, t) in self._edges

    def edges(self) -> Iterator[tuple[int, str, int]]:
        """All edges as (from, relation, to)."""
        return iter(self._edges)

    def edge_set(self) -> set[tuple[int, str, int]]:
        """All edges as a set of triples."""
        return set(self._edges)

    def state_set(self) -> set[tuple[int, str]]:
        """All (node id, state) pairs (the reference's state comparison)."""
        return {(nid, s) for nid, ss in self._states.items() for s in ss}

    def memory(self, key: Any, default: Any = None) -> Any:
        """Executor memory (bindings, grab origins)."""
        return self._memory.get(key, default)

    def ids_of_class(self, class_name: str) -> list[int]:
        """Node ids of one class, in file order."""
        return self.by_class.get(class_name, [])

    def rooms(self) -> list[int]:
        """Room node ids in file order."""
        return [nid for nid, n in self.nodes.items() if n.is_room]

    # ------------------------------------------------------------------ mutation
    def _add(self, f: int, rel: str, t: int) -> bool:
        key = (f, rel, t)
        if key in self._edges:
            return False
        out = self._out.get(f)
        if out is None:
            out = self._index(f, self._out, self._by_from, _FROM, _TO)
        inc = self._in.get(t)
        if inc is None:
            inc = self._index(t, self._in, self._by_to, _TO, _FROM)
        self._edges[key] = None
        s = out.get(rel)
        if s is None:
            out[rel] = {t}
        else:
            s.add(t)
        s = inc.get(rel)
        if s is None:
            inc[rel] = {f}
        else:
            s.add(f)
        return True

    def _remove(self, f: int, rel: str, t: int) -> bool:
        key = (f, rel, t)
        edges = self._edges
        if key not in edges:
            return False
        out = self._out.get(f)
        if out is None:
            out = self._index(f, self._out, self._by_from, _FROM, _TO)
        inc = self._in.get(t)
        if inc is None:
            inc = self._index(t, self._in, self._by_to, _TO, _FROM)
        del edges[key]
        out[rel].discard(t)  # the edge existed, so both sets do
        inc[rel].discard(f)
        return True

    def add_edge(self, f: int, rel: str, t: int) -> None:
        """Add a directed edge (no-op when present)."""
        key = (f, rel, t)
        edges = self._edges
        if key in edges:
            return
        out = self._out.get(f)  # :meth:`_add`, inlined (the executor's hottest call)
        if out is None:
            out = self._index(f, self._out, self._by_from, _FROM, _TO)
        inc = self._in.get(t)
        if inc is None:
            inc = self._index(t, self._in, self._by_to, _TO, _FROM)
        edges[key] = None
        s = out.get(rel)
        if s is None:
            out[rel] = {t}
        else:
            s.add(t)
        s = inc.get(rel)
        if s is None:
            inc[rel] = {f}
        else:
            s.add(f)
        j = self._journal
        if j is not None:
            j.append(("+", f, rel, t))

    def remove_edge(self, f: int, rel: str, t: int) -> None:
        """Remove a directed edge (no-op when absent)."""
        key = (f, rel, t)
        edges = self._edges
        if key not in edges:
            return
        out = self._out.get(f)  # :meth:`_remove`, inlined
        if out is None:
            out = self._index(f, self._out, self._by_from, _FROM, _TO)
        inc = self._in.get(t)
        if inc is None:
            inc = self._index(t, self._in, self._by_to, _TO, _FROM)
        del edges[key]
        out[rel].discard(t)  # the edge existed, so both sets do
        inc[rel].discard(f)
        j = self._journal
        if j is not None:
            j.append(("-", f, rel, t))

    def set_states(self, nid: int, new: Iterable[str]) -> None:
        """Replace a node's state set."""
        new_f = frozenset(new)
        old = self._states[nid]
        if new_f != old:
            self._states[nid] = new_f
            if self._journal is not None:
                self._journal.append(("s", nid, old, new_f))

    def set_memory(self, key: Any, value: Any) -> None:
        """Set (or, with ``value=None``, clear) an executor memory entry."""
        old = self._memory.get(key, _MISSING)
        if value is None:
            if old is _MISSING:
                return
            del self._memory[key]
        else:
            if old is not _MISSING and old == value:
                return
            self._memory[key] = value
        if self._journal is not None:
            self._journal.append(("m", key, None if old is _MISSING else old, value))

    # ------------------------------------------------------------------ journal
    def begin(self) -> int:
        """Start (or continue) journaling; returns a mark for :meth:`rollback`."""
        if self._journal is None:
            self._journal = []
        return len(self._journal)

    def open_journal(self) -> list[Change]:
        """The open journal itself (read only; it stays the same list until :meth:`end`)."""
        if self._journal is None:
            raise RuntimeError("no journal is open (call begin() first)")
        return self._journal

    def journal_since(self, mark: int) -> tuple[Change, ...]:
        """The changes recorded after ``mark``."""
        return tuple(self._journal[mark:]) if self._journal is not None else ()

    def rollback(self, mark: int = 0) -> None:
        """Undo every change recorded after ``mark``."""
        j = self._journal
        if j is None:
            return
        if len(j) <= mark:
            return
        states, memory = self._states, self._memory
        for kind, a, b, c in reversed(j[mark:]):  # newest first
            if kind == "+":
                self._remove(a, b, c)
            elif kind == "-":
                self._add(a, b, c)
            elif kind == "s":
                states[a] = b
            elif b is None:
                memory.pop(a, None)
            else:
                memory[a] = b
        del j[mark:]

    def end(self) -> None:
        """Stop journaling (keeps the current state)."""
        self._journal = None

    def apply(self, changes: Iterable[Change]) -> None:
        """Replay forward changes (from :meth:`journal_since`) on this graph."""
        for op in changes:
            kind = op[0]
            if kind == "+":
                self.add_edge(op[1], op[2], op[3])
            elif kind == "-":
                self.remove_edge(op[1], op[2], op[3])
            elif kind == "s":
                self.set_states(op[1], op[3])
            else:
                self.set_memory(op[1], op[3])


_EMPTY: Final[set[int]] = set()


class BaseTargets(dict[tuple[int, str], tuple[int, ...]]):
    """``(from, relation) -> targets`` of the loaded graph in file order, filled one node at a
    time on the first lookup of any of its keys (:meth:`EnvGraph.base_lookup`).

    A node's entries come from the edges sorted by ``from`` with a stable sort (the file's
    deduplicated edges), so within a node they keep file order: the same tuples as
    :meth:`EnvGraph.base_index`. Keys with no target read as ``()``."""

    __slots__ = ("_by_from", "_filled")

    def __init__(self, by_from: list[tuple[int, str, int]]) -> None:
        super().__init__()
        self._by_from = by_from
        self._filled: set[int] = set()

    def __missing__(self, key: tuple[int, str]) -> tuple[int, ...]:
        nid = key[0]
        if nid not in self._filled:
            self._filled.add(nid)
            by = self._by_from
            lo = bisect_left(by, nid, key=_FROM)
            hi = bisect_right(by, nid, lo=lo, key=_FROM)
            lists: dict[str, list[int]] = {}
            for _, r, t in by[lo:hi]:
                got = lists.get(r)
                if got is None:
                    lists[r] = [t]
                else:
                    got.append(t)
            for r, ts in lists.items():
                self[nid, r] = tuple(ts)
            if key in self:
                return dict.__getitem__(self, key)
        self[key] = ()
        return ()
