"""Goals: conditions on the final state (node states, edges) and ordered action keywords.

``success``: every condition holds. ``gcr`` (goal-condition recall): the fraction that hold.

A goal with no conditions is not a goal (it would hold in every state, so an empty program
would "succeed"): :meth:`Goal.from_eai` and :meth:`Goal.from_graphs` refuse it with a
:class:`DataError`, and every caller treats it as it treats any invalid goal: ``vheval execute``
makes it an input error of its line, ``vheval run`` scores the episode without a goal
(``success``/``gcr`` null, with a warning). It never counts as success.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vheval.env.graph import RELATIONS, STATES, EnvGraph
from vheval.errors import DataError

__all__ = ["Goal", "has_conditions"]

_IGNORED_DIFF_RELATIONS = frozenset({"CLOSE", "FACING", "BETWEEN"})
_PARENT_KEYS = frozenset({"vh_goal", "tl_goal"})
_VH_GOAL_KEYS = frozenset({"goal", "actions"})
_STATE_KEYS = frozenset({"id", "class_name", "state"})
_EDGE_KEYS = frozenset({"from_id", "relation_type", "to_id"})


def _only_keys(obj: Mapping[str, Any], allowed: frozenset[str], where: str) -> None:
    unknown = [k for k in obj if k not in allowed]
    if unknown:
        raise DataError(f"{where}: unknown key {unknown[0]!r}; expected only "
                        f"{', '.join(sorted(allowed))}")


def _int(item: Mapping[str, Any], key: str, where: str) -> int:
    value = item.get(key)
    if type(value) is not int:
        raise DataError(f"{where}: {key!r} must be an integer node id, got {value!r:.40}")
    return value


def _name(item: Mapping[str, Any], key: str, allowed: frozenset[str], where: str) -> str:
    value = item.get(key)
    name = value.upper() if isinstance(value, str) else None
    if name is None or name not in allowed:
        raise DataError(f"{where}: {key!r} must be one of {', '.join(sorted(allowed))}, "
                        f"got {value!r:.40}")
    return name


def has_conditions(vh_goal: Mapping[str, Any]) -> bool:
    """Whether an EAI ``vh_goal`` (or its parent entry) names any condition: one that names none
    is no goal (:meth:`Goal.from_eai` refuses it), so a caller that may meet EAI's 4 empty
    entries asks first instead of catching every validation error."""
    inner = vh_goal.get("vh_goal", vh_goal)
    if not isinstance(inner, Mapping):
        return True  # malformed: let from_eai say what is wrong
    return bool(inner.get("goal") or inner.get("actions"))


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
        """From an EAI ``vh_goal`` (``{"actions": [...], "goal": [...]}``) or its parent entry
        (``{"vh_goal": ..., "tl_goal": ...}``).

        Validated strictly, because a goal that silently reads as empty scores ``success``:
        an unknown key, a ``goal``/``actions`` that is not a list, a condition that is neither
        ``{id, state}`` nor ``{from_id, relation_type, to_id}``, a non-integer id, or an unknown
        state or relation raises :class:`DataError` naming it.
        """
        if not isinstance(vh_goal, Mapping):
            raise DataError(f"an EAI goal must be an object, got {type(vh_goal).__name__}")
        if "vh_goal" in vh_goal:
            _only_keys(vh_goal, _PARENT_KEYS, "goal entry")
            vh_goal = vh_goal["vh_goal"]
            if not isinstance(vh_goal, Mapping):
                raise DataError(f"'vh_goal' must be an object, got {type(vh_goal).__name__}")
        _only_keys(vh_goal, _VH_GOAL_KEYS, "vh_goal")
        conds = vh_goal.get("goal", [])
        acts = vh_goal.get("actions", [])
        for key, value in (("goal", conds), ("actions", acts)):
            if not isinstance(value, list):
                raise DataError(f"goal key {key!r} must be a list, got "
                                f"{type(value).__name__} {value!r:.60}")
        states: list[tuple[int, str]] = []
        edges: list[tuple[int, str, int]] = []
        for pos, item in enumerate(conds):
            where = f"goal condition #{pos} {item!r:.120}"
            if not isinstance(item, Mapping):
                raise DataError(f"{where}: expected an object")
            if "state" in item:
                _only_keys(item, _STATE_KEYS, where)
                state = _name(item, "state", STATES, where)
                states.append((_int(item, "id", where), state))
            else:
                _only_keys(item, _EDGE_KEYS, where)
                rel = _name(item, "relation_type", RELATIONS, where)
                edges.append((_int(item, "from_id", where), rel, _int(item, "to_id", where)))
        actions: list[tuple[str, ...]] = []
        for pos, x in enumerate(acts):
            if not isinstance(x, str) or not x.strip():
                raise DataError(f"goal action #{pos} {x!r:.60}: expected a verb such as "
                                "'WATCH' or 'LOOKAT|WATCH'")
            actions.append(tuple(a.strip().upper() for a in x.split("|") if a.strip()))
        return cls._nonempty(tuple(states), tuple(edges), tuple(actions),
                             "the goal has no conditions (empty 'goal' and 'actions')")

    @classmethod
    def _nonempty(cls, states: tuple[tuple[int, str], ...], edges: tuple[tuple[int, str, int], ...],
                  actions: tuple[tuple[str, ...], ...], why: str) -> Goal:
        if not (states or edges or actions):
            raise DataError(f"{why}: a goal without conditions would count as success for any "
                            "program, so it is refused; give at least one condition, or no goal")
        return cls(states, edges, actions)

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
        return cls._nonempty(tuple(states), tuple(edges), (),
                             "the final graph adds no goal condition to the initial graph")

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
        if not n:  # only a hand-built Goal() gets here: the constructors refuse it
            raise DataError("a goal with no conditions cannot be evaluated (it would count as "
                            "success for any program)")
        n_ok = sum(1 for _, ok in detail if ok)
        return n_ok == n, n_ok / n, tuple(detail)
