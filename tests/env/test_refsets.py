"""The replayed edge sets iterate exactly as the reference's bookkeeping does.

The oracle below keeps the reference's three structures literally (the base graph's targets as
a dict in file order, the stored added-target sets, the removed-target sets), mutates them the
way ``EnvironmentState.add_edge`` / ``delete_edge`` / ``get_node_ids_from`` do and deep-copies
them with ``copy.deepcopy``; :class:`RefSets` only sees the graph's journal and the reads.
"""

from __future__ import annotations

import copy
import random
from typing import Any

import pytest

from vheval.env.graph import EnvGraph
from vheval.env.refsets import RefSets

Key = tuple[int, str]


class Oracle:
    """The reference's ``EnvironmentState`` edge bookkeeping, kept literally."""

    def __init__(self, edges: list[tuple[int, str, int]]) -> None:
        self.base: dict[Key, dict[int, None]] = {}
        for f, r, t in edges:
            self.base.setdefault((f, r), {})[t] = None
        self.new: dict[Key, set[int]] = {}
        self.removed: dict[Key, set[int]] = {}

    def add(self, f: int, r: str, t: int) -> None:
        if (f, r) in self.removed and t in self.removed[f, r]:
            self.removed[f, r].remove(t)
            return
        if t not in self.base.get((f, r), {}):
            self.new.setdefault((f, r), set()).add(t)

    def delete(self, f: int, r: str, t: int) -> None:
        if t in self.base.get((f, r), {}):
            self.removed.setdefault((f, r), set()).add(t)
        elif (f, r) in self.new:
            self.new[f, r].discard(t)

    def read(self, f: int, r: str) -> list[int]:
        s = self.new.get((f, r), set())
        s.update(self.base.get((f, r), {}).keys())
        s.difference_update(self.removed.get((f, r), set()))
        return list(s)

    def deepcopy(self) -> None:
        self.new = copy.deepcopy(self.new)
        self.removed = copy.deepcopy(self.removed)


def _graph(rng: random.Random, n_nodes: int) -> tuple[dict[str, Any], list[tuple[int, str, int]]]:
    nodes = [{"id": 1, "class_name": "character", "category": "Characters"}]
    nodes += [{"id": i, "class_name": f"thing{i}", "category": "Props"}
              for i in range(2, n_nodes + 2)]
    ids = [n["id"] for n in nodes]
    edges = []
    seen = set()
    for _ in range(n_nodes * 3):
        e = (rng.choice(ids[:6]), rng.choice(("INSIDE", "CLOSE")), rng.choice(ids))
        if e not in seen:
            seen.add(e)
            edges.append(e)
    return ({"nodes": nodes, "edges": [{"from_id": f, "relation_type": r, "to_id": t}
                                       for f, r, t in edges]}, edges)


@pytest.mark.parametrize("deep_copy", [True, False])
@pytest.mark.parametrize("seed", range(6))
def test_reads_iterate_as_the_reference_sets_do(seed: int, deep_copy: bool) -> None:
    rng = random.Random(seed)
    raw, edges = _graph(rng, rng.choice((40, 150, 400)))
    g = EnvGraph.from_dict(raw)
    g.begin()
    ref = RefSets(g, deep_copy=deep_copy, reads_all=False)
    oracle = Oracle(edges)
    ids = list(g.nodes)
    froms = ids[:6]
    reads = 0
    for _ in range(3000):
        f, r, t = rng.choice(froms), rng.choice(("INSIDE", "CLOSE")), rng.choice(ids)
        x = rng.random()
        if x < 0.4:  # the graph changes only when the edge is absent / present, like vheval
            if not g.has_edge(f, r, t):
                g.add_edge(f, r, t)
                oracle.add(f, r, t)
        elif x < 0.75:
            if g.has_edge(f, r, t):
                g.remove_edge(f, r, t)
                oracle.delete(f, r, t)
        elif x < 0.97:
            assert list(ref.query(f, r)) == oracle.read(f, r)
            reads += 1
        else:
            ref.change_state()
            if deep_copy:
                oracle.deepcopy()
    assert reads > 500


def test_order_depends_on_history_not_only_on_members() -> None:
    """The same two members iterate differently after a history of removed base targets: what
    the former (id mod T, id) model could not see (issue 11's case had 18 ids in 128 slots)."""
    nodes = [{"id": 1, "class_name": "character", "category": "Characters"}]
    nodes += [{"id": i, "class_name": "room", "category": "Rooms"} for i in (2, 8)]
    nodes += [{"id": i, "class_name": "box", "category": "Props"} for i in range(40, 60)]
    edges = [{"from_id": 40, "relation_type": "INSIDE", "to_id": i} for i in range(41, 60)]
    g = EnvGraph.from_dict({"nodes": nodes, "edges": edges})
    g.begin()
    ref = RefSets(g, deep_copy=True, reads_all=False)
    for i in range(41, 60):
        g.remove_edge(40, "INSIDE", i)
    g.add_edge(40, "INSIDE", 2)
    g.add_edge(40, "INSIDE", 8)
    got = list(ref.query(40, "INSIDE"))
    oracle = Oracle([(40, "INSIDE", i) for i in range(41, 60)])
    for i in range(41, 60):
        oracle.delete(40, "INSIDE", i)
    oracle.add(40, "INSIDE", 2)
    oracle.add(40, "INSIDE", 8)
    assert got == oracle.read(40, "INSIDE")
    assert sorted(got) == [2, 8]
    fresh: set[int] = set()
    fresh.add(2)
    fresh.add(8)
    assert got != list(fresh)  # the members alone (an 8-slot table) iterate the other way


@pytest.mark.parametrize("drawing", [118, 296])
def test_simulator_undo_keeps_the_reference_set_order(scene_graphs: dict[int, dict[str, Any]],
                                                      drawing: int) -> None:
    """Issue 11's case step by step, with a detour undone on the way: the verdicts are those
    of the whole program (the undo replays the kept steps, so the sets are theirs)."""
    from vheval.env import Simulator, execute

    lines = ["[WALK] <phone> (47)", "[GRAB] <phone> (47)", "[WALK] <floor> (272)",
             "[DROP] <phone> (47)", "[WALK] <phone> (47)", f"[TURNTO] <drawing> ({drawing})",
             f"[WATCH] <drawing> ({drawing})"]
    whole = execute("\n".join(lines), scene_graphs[3], semantics="vh-current")
    sim = Simulator(scene_graphs[3], semantics="vh-current")
    oks = []
    for k, line in enumerate(lines):
        if k == 4:
            assert sim.step("[WALK] <bathroom> (265)").ok
            assert sim.undo()
        oks.append(sim.step(line).ok)
    assert oks == [s.ok for s in whole.steps] + [False] * (len(lines) - len(whole.steps))
    assert oks[-1] is whole.executable


@pytest.mark.parametrize("seed", range(4))
def test_lazy_base_lookup_equals_the_eager_base_index(seed: int) -> None:
    """``EnvGraph.base_lookup`` (filled per node on first lookup, what RefSets reads) gives the
    same file-order tuples as ``base_index`` (built from every edge at once), in any lookup
    order, for absent keys (``()``) and for a copy sharing it."""
    rng = random.Random(seed)
    raw, _ = _graph(rng, rng.choice((40, 150)))
    g = EnvGraph.from_dict(raw)
    eager = g.base_index()
    keys = [(n, r) for n in g.nodes for r in ("INSIDE", "CLOSE", "ON", "FACING")]
    keys += [(10**6, "CLOSE")]  # not a node
    rng.shuffle(keys)
    lazy = g.base_lookup()
    assert g.copy().base_lookup() is lazy
    for key in keys:
        assert lazy[key] == eager.get(key, ())
        assert g.base_targets(*key) == eager.get(key, ())
    assert {k: v for k, v in lazy.items() if v} == eager
