"""The VirtualHome verb vocabulary and arities (the reference ``Action`` enum).

Why here: the parser must know the verbs and their arity to reproduce the reference parser's
``Unknown action`` and ``Wrong number of parameters`` errors; the executor's table of
preconditions and effects lives in :mod:`vheval.env.actions`.
"""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Final

__all__ = ["ALIASES", "ARITY", "VERBS", "canonical_verb"]

_ZERO = ("STANDUP", "SLEEP", "WAKEUP")
_TWO = ("PUTBACK", "PUTIN", "POUR")
_ONE = (
    "WALK", "RUN", "FIND", "GRAB", "OPEN", "CLOSE", "PUTOBJBACK", "DROP", "RELEASE",
    "LOOKAT", "LOOKAT_SHORT", "LOOKAT_LONG", "SIT", "SWITCHON", "SWITCHOFF", "DRINK",
    "TURNTO", "WIPE", "PUTON", "PUTOFF", "GREET", "READ", "POINTAT", "TOUCH", "LIE",
    "TYPE", "WATCH", "PUSH", "PULL", "MOVE", "WASH", "RINSE", "SCRUB", "SQUEEZE",
    "PLUGIN", "PLUGOUT", "CUT", "EAT",
)

ARITY: Final[Mapping[str, int]] = MappingProxyType(
    {**{v: 0 for v in _ZERO}, **{v: 1 for v in _ONE}, **{v: 2 for v in _TWO}}
)
"""Verb -> number of object arguments (44 verbs)."""

ALIASES: Final[Mapping[str, str]] = MappingProxyType({"LOOKAT_MEDIUM": "LOOKAT"})
"""Accepted spellings that the reference maps onto another verb."""

VERBS: Final[frozenset[str]] = frozenset(ARITY)


def canonical_verb(word: str) -> str | None:
    """The canonical verb for an upper-cased word, or None when the reference rejects it."""
    if word in ARITY:
        return word
    return ALIASES.get(word)
