"""The ``oracle`` SUM: a deterministic text summary computed from the state graph itself.

It reads what a perfect captioner could see (the agent's room, what it is close to and facing,
what it holds, notable object states) and is therefore an upper bound for a SUM. Sentence form::

    I am in the kitchen. I am holding the cup. Near me: the fridge (closed), 2 chairs, the stove
    (off). I am facing the tv (on). In the kitchen the light is on.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

from vheval.errors import AdapterError

from ._scene import STRUCTURAL, pretty, scene_facts
from .types import Decoding, Observation

__all__ = ["ORACLE_VERSION", "OracleSummarizer", "build", "oracle_summary"]

#: part of describe(): bump when the wording changes so caches invalidate
ORACLE_VERSION = 1
_STATE_ORDER = ("OPEN", "CLOSED", "ON", "OFF")
_NOTABLE = ("OPEN", "ON")  # non-default states worth mentioning anywhere in the room


def _states(node: Mapping[str, Any]) -> list[str]:
    have = {str(s).upper() for s in node.get("states", ()) or ()}
    return [s.lower() for s in _STATE_ORDER if s in have]


def _group(nodes: Sequence[Mapping[str, Any]], limit: int) -> list[str]:
    """``["the fridge (closed)", "2 chairs"]``: same names merged, states kept when shared."""
    by_name: dict[str, list[Mapping[str, Any]]] = {}
    for node in nodes:
        by_name.setdefault(pretty(node), []).append(node)
    phrases = []
    for name in sorted(by_name)[:limit]:
        members = by_name[name]
        shared = set(_states(members[0]))
        for other in members[1:]:
            shared &= set(_states(other))
        tag = [s for s in _states(members[0]) if s in shared]
        head = f"the {name}" if len(members) == 1 else f"{len(members)} {name}s"
        phrases.append(head + (f" ({', '.join(tag)})" if tag else ""))
    if len(by_name) > limit:
        phrases.append(f"{len(by_name) - limit} more")
    return phrases


def _and(items: Sequence[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def oracle_summary(graph: Mapping[str, Any], *, max_items: int = 8) -> str:
    """The oracle summary of ``graph`` (pure, deterministic; never raises on odd graphs)."""
    facts = scene_facts(graph)
    nodes = facts.nodes
    if facts.character is None:
        return "I cannot see myself in this house."

    def objects(ids: Sequence[int]) -> list[Mapping[str, Any]]:
        return [nodes[i] for i in ids if nodes[i].get("category") not in STRUCTURAL]

    room = pretty(nodes[facts.room]) if facts.room is not None else None
    parts = [f"I am in the {room}." if room else "I do not know which room I am in."]
    held = objects(facts.held)
    if held:
        parts.append(f"I am holding {_and([f'the {pretty(n)}' for n in held])}.")
    near = objects([i for i in facts.close if i not in facts.held])
    if near:
        parts.append(f"Near me: {', '.join(_group(near, max_items))}.")
    facing = objects(facts.facing)
    if facing:
        parts.append(f"I am facing {_and(_group(facing, 3))}.")
    if facts.room is not None:
        mentioned = set(facts.close) | set(facts.facing) | set(facts.held)
        notable = [
            n for i, n in sorted(nodes.items())
            if facts.room_of.get(i) == facts.room and i not in mentioned
            and n.get("category") not in STRUCTURAL
            and any(s in _NOTABLE for s in (str(x).upper() for x in n.get("states", ()) or ()))
        ]
        if notable:
            said = [
                f"the {pretty(n)} is {' and '.join(s for s in _states(n) if s.upper() in _NOTABLE)}"
                for n in notable[:max_items]
            ]
            parts.append(f"In the {room} {_and(said)}.")
    return " ".join(parts)


@dataclass(slots=True)
class OracleSummarizer:
    """SceneSummarizer over ``Observation.graph`` (images are ignored)."""

    max_items: int = 8
    name: str = "oracle"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: ClassVar[frozenset[str]] = frozenset({"state"})
    """The text is a function of the state graph alone."""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {"max_items": self.max_items},
                "checkpoint_digest": f"oracle-v{ORACLE_VERSION}", "decoding": None}

    def summarize(self, observations: Sequence[Observation]) -> list[str]:
        out = []
        for obs in observations:
            if obs.graph is None:
                raise AdapterError(
                    f"the oracle summarizer needs the state graph (episode {obs.episode_id!r}, "
                    f"step {obs.step}) and got none"
                )
            out.append(oracle_summary(obs.graph, max_items=self.max_items))
        return out


def build(
    arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
    trust_remote_code: bool = False, decoding: Decoding | None = None,
) -> OracleSummarizer:
    """``--sum oracle`` or ``--sum oracle=N`` (at most N named objects per list)."""
    if arg is None:
        return OracleSummarizer()
    if not arg.isdigit() or int(arg) < 1:
        raise AdapterError(f"oracle takes a positive item limit (oracle=8), got {arg!r}")
    return OracleSummarizer(max_items=int(arg))
