"""EAI's runtime error codes, read off the interpreter's failure messages.

eai-eval runs each step with VirtualHome's executor in "eval mode", where every failing check
also tags the failure (``missing`` / ``afford`` / ``satisfied`` / ``unseen``) and, for a missing
step, records the precondition that was missing. The interpreter's messages are the executor's
own (``<character> (65) is not close to <fridge> (305)``), so the tag and the precondition follow
from the message: one row per message shape below (a registry, in the executor's check order).

A missing step becomes a *wrong temporal order* when its precondition held in an earlier state
(EAI's ``TemporalOrderChecker``); that check is :func:`held_before`.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Final

from vheval.env.graph import EnvGraph

__all__ = ["ADDITIONAL", "AFFORDANCE", "CODE_NAMES", "MISSING", "UNSEEN", "WRONG_ORDER",
           "Classified", "Precond", "classify", "held_before"]

WRONG_ORDER: Final = 0
MISSING: Final = 1
AFFORDANCE: Final = 2
UNSEEN: Final = 3
ADDITIONAL: Final = 4
CODE_NAMES: Final = {WRONG_ORDER: "wrong_temporal_order", MISSING: "missing_step",
                     AFFORDANCE: "affordance_error", UNSEEN: "unseen_object",
                     ADDITIONAL: "additional_step"}
"""EAI's ``error_code_to_type``, lower-cased as its error_info.json writes them."""

_RELATIONS: Final = ("ON", "INSIDE", "BETWEEN", "CLOSE", "FACING", "HOLDS_RH", "HOLDS_LH",
                     "SITTING")


@dataclass(frozen=True, slots=True)
class Precond:
    """A missing precondition: an edge ``relation(frm, to)`` (``to`` -1: any) or a node state."""

    negate: bool
    frm: int
    relation: str | None = None
    to: int = -1
    state: str | None = None

    def holds(self, g: EnvGraph) -> bool:
        """EAI's check: relation by substring (``HOLDS`` matches ``HOLDS_RH``), then negation."""
        if self.state is not None:
            found = self.frm in g.nodes and self.state in g.states(self.frm)
        else:
            assert self.relation is not None
            rels = [r for r in _RELATIONS if self.relation in r]
            if self.to == -1:
                found = any(g.out(self.frm, r) for r in rels)
            else:
                found = any(g.has_edge(self.frm, r, self.to) for r in rels)
        return not found if self.negate else found


@dataclass(frozen=True, slots=True)
class Classified:
    """EAI's tag for one failure: its code (None: eai-eval sets none and aborts), the missing
    preconditions and how they combine (``and`` / ``or`` / None: the first one decides)."""

    code: int | None
    preconds: tuple[Precond, ...] = ()
    connective: str | None = None


_ID = r"<[^>]*> \((\d+)\)"
Build = Callable[[re.Match[str], int], Classified]


def _const(code: int | None) -> Build:
    return lambda m, char: Classified(code)


def _close(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, char, "CLOSE", int(m.group(2))),))


def _holding(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, char, "HOLDS", int(m.group(2))),))


def _facing(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, char, "FACING", int(m.group(2))),))


def _open_self(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, int(m.group(1)), state="OPEN"),))


def _free_hand(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(True, char, "HOLDS"),), "or")


def _hands_empty(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, char, "HOLDS"),), "or")


def _worn(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, int(m.group(1)), "ON", char),))


def _seated_walk(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(True, char, state="SITTING"),
                                Precond(True, char, state="LYING")), "and")


def _not_resting(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, char, state="LYING"),
                                Precond(False, char, state="SITTING")))


def _door(m: re.Match[str], char: int) -> Classified:
    return Classified(MISSING, (Precond(False, int(m.group(1)), state="OPEN"),))


_SAT = _const(ADDITIONAL)
_AFF = _const(AFFORDANCE)

#: (message pattern, verbs it applies to (None: any), builder), first match wins
RULES: Final[tuple[tuple[re.Pattern[str], frozenset[str] | None, Build], ...]] = tuple(
    (re.compile(p), None if v is None else frozenset(v.split()), b) for p, v, b in (
        (rf"^{_ID} is not close to {_ID}$", None, _close),
        (rf"^{_ID} is not holding {_ID}$", None, _holding),
        (rf"^{_ID} does not face {_ID}$", None, _facing),
        (rf"^{_ID} is not facing {_ID} while sitting$", None, _facing),
        (rf"^{_ID} is inside other closed thing$", None, _open_self),
        (rf"^{_ID} does not have a free hand$", None, _free_hand),
        (rf"^{_ID} does not hold anything in hands$", None, _hands_empty),
        (rf"^{_ID} is not on {_ID}$", "PUTOFF", _worn),
        (rf"^{_ID} is sitting$", "SIT", _SAT),
        (rf"^{_ID} is sitting$", None, _seated_walk),
        (rf"^{_ID} is lying$", "LIE", _SAT),
        (rf"^{_ID} is not lying or sitting$", None, _not_resting),
        (rf"^{_ID} is not sitting$", None, _SAT),
        (rf"^{_ID} is not (open|closed|on|off|plugged_in|plugged_out)$", None, _SAT),
        (rf"^{_ID} is still on$", None, _SAT),
        (rf"^{_ID} is unplugged$", None, _SAT),
        (rf"^{_ID} already grabbed$", None, _SAT),
        (r"^Too many things on ", None, _const(MISSING)),
        (rf"^{_ID} is not holding a knife$", None, _const(MISSING)),
        (r"^Door\(s\) <[^>]*> \((\d+)\)", None, _door),
        (rf"^{_ID} not grabbed$", None, _const(None)),
        (r"(cannot be found|^Could not find object)", None, _const(UNSEEN)),
        (r"^Execution of .* is not supported", None, _const(UNSEEN)),
        ((r"( is not (grabbable|sittable|lieable|readable|movable|clothes|eatable|cuttable|"
         r"person|recipient)| can not be opened| does not have a (switch|plug)"
         r"| does not have switch| is not open or is not openable| not lookable"
         r"| is not drinkable or not recipient| is not pourable or drinkable"
         r"|^char room .* is not node room |^No path between |^none of object on )"),
         None, _AFF),
    ))

_SUFFIX = re.compile(r' when executing ".*"$', re.DOTALL)


def classify(verb: str, message: str, char: int) -> Classified | None:
    """EAI's tag for a failed step's message (None: no row matches, which is a vheval bug)."""
    text = _SUFFIX.sub("", message)
    for pattern, verbs, build in RULES:
        if verbs is not None and verb not in verbs:
            continue
        m = pattern.search(text)
        if m is not None:
            return build(m, char)
    return None


def held_before(c: Classified, states: Iterable[EnvGraph]) -> bool:
    """EAI's temporal-order check: the missing precondition(s) held in an earlier state.

    ``states`` may yield one graph object changed in place between items."""
    found = [False] * len(c.preconds)
    for g in states:
        for i, p in enumerate(c.preconds):
            if not found[i] and p.holds(g):
                found[i] = True
    if c.connective == "and":
        return all(found)
    if c.connective == "or":
        return any(found)
    return found[0] if found else False
