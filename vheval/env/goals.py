"""Goals: conditions on the final state (node states, edges) and ordered action keywords.

``success``: every condition holds. ``gcr`` (goal-condition recall): the fraction that hold.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vheval.env.graph import EnvGraph
from vheval.errors import DataError

__all__ = ["Goal"]

_IGNORED_DIFF_RELATIONS = frozenset({"CLOSE", "FACING", "BETWEEN"})


@dataclass(frozen=True, slots=True)
class Goal:
    """A conjunction of goal conditions."""

    node_states: tuple[tuple[int, str], ...] = ()
    """(node id, STATE) pairs that must hold."""
    edges: tuple[tuple[int, str, int], ...] = ()
    """(from, RELATION, to) edges that must exist."""
    actions: tuple[tuple[str, ...], ...] = ()
    """Ordered action keywords; each entry lists alternative verbs (``LOOKAT|WATCH``)."""

    @property
    def n_conditions(self) -> int:
        """Number of conditions (gcr's denominator)."""
        return len(self.node_states) + len(self.edges) + len(self.actions)

    @classmethod
    def from_eai(cls, vh_goal: Mapping[str, Any]) -> Goal:
        """From an EAI ``vh_goal`` (``{"actions": [...], "goal": [...]}``) or its parent entry."""
        if "vh_goal" in vh_goal and isinstance(vh_goal["vh_goal"], Mapping):
            vh_goal = vh_goal["vh_goal"]
        states: list[tuple[int, str]] = []
        edges: list[tuple[int, str, int]] = []
        for item in vh_goal.get("goal", ()) or ():
            try:
                if "state" in item:
                    states.append((int(item["id"]), str(item["state"]).upper()))
                else:
                    edges.append((int(item["from_id"]), str(item["relation_type"]).upper(),
                                  int(item["to_id"])))
            except (KeyError, TypeError, ValueError):
                raise DataError(f"malformed EAI goal condition {item!r}: expected "
                                "{id, class_name, state} or {from_id, relation_type, to_id}"
                                ) from None
        actions = tuple(tuple(a.strip().upper() for a in str(x).split("|") if a.strip())
                        for x in vh_goal.get("actions", ()) or ())
        return cls(tuple(states), tuple(edges), actions)

    @classmethod
    def from_graphs(cls, init: Mapping[str, Any] | EnvGraph, final: Mapping[str, Any] | EnvGraph
                    ) -> Goal:
        """ProgPrompt-style goal: what the final graph has that the initial one lacks.

        Conditions: (node, state) pairs new in ``final``; new edges except CLOSE, FACING and
        BETWEEN (proximity bookkeeping) and except a non-character node's INSIDE edge to a room
        (GRAB/DROP bookkeeping).
        """
        gi = init if isinstance(init, EnvGraph) else EnvGraph.from_dict(init,
                                                                      require_character=False)
        gf = final if isinstance(final, EnvGraph) else EnvGraph.from_dict(final,
                                                                       require_character=False)
        states = sorted(gf.state_set() - gi.state_set())
        chars = set(gf.characters)
        edges = []
        for f, r, t in sorted(gf.edge_set() - gi.edge_set()):
            if r in _IGNORED_DIFF_RELATIONS:
                continue
            if r == "INSIDE" and f not in chars and t in gf.nodes and gf.nodes[t].is_room:
                continue
            edges.append((f, r, t))
        return cls(tuple(states), tuple(edges), ())

    def evaluate(self, g: EnvGraph, actions: Sequence[str]
                 ) -> tuple[bool, float, tuple[tuple[str, bool], ...]]:
        """(success, gcr, per-condition detail) on a state and the executed verbs."""
        detail: list[tuple[str, bool]] = []
        for nid, st in self.node_states:
            ok = nid in g.nodes and st in g.states(nid)
            detail.append((f"{st}({nid})", ok))
        for f, r, t in self.edges:
            detail.append((f"{r}({f}, {t})", g.has_edge(f, r, t)))
        pos = 0
        for alts in self.actions:
            hit = False
            while pos < len(actions):
                pos += 1
                if actions[pos - 1] in alts:
                    hit = True
                    break
            detail.append(("then ".join(()) + "|".join(alts), hit))
        n = len(detail)
        n_ok = sum(1 for _, ok in detail if ok)
        return n_ok == n, (n_ok / n if n else 1.0), tuple(detail)
