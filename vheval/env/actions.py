"""The action table: per verb, how arguments resolve, the checks in order, and the effect.

Data, not control flow: :mod:`vheval.env.preconditions` and :mod:`vheval.env.rules` hold the named predicates
and effects, and
:mod:`vheval.env.executor` runs a verb by walking its row. Messages are the reference's
(``{C}`` the character, ``{O}`` the first object, ``{D}`` the second), categories are the
error taxonomy of docs/design/interpreter.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Final, Literal

from vheval.program.verbs import ARITY

__all__ = ["ACTIONS", "UNSUPPORTED", "ActionSpec", "Check"]

Resolve = Literal["none", "direct", "bound"]


@dataclass(frozen=True, slots=True)
class Check:
    """One precondition."""

    test: str
    """Name of a predicate in :data:`vheval.env.preconditions.PREDICATES`."""
    category: str
    """Error category when it fails."""
    message: str
    """Reference message template."""
    target: Literal["O", "D"] = "O"
    """Which argument the predicate looks at."""
    only: str | None = None
    """Name of the :class:`~vheval.env.semantics.Semantics` flag that enables the check
    (None: always on)."""
    fatal: bool = True
    """False: the message is recorded but the step still succeeds (reference quirk)."""
    arg: Any = None
    """Extra parameter for the predicate (a state name, a class list...)."""


@dataclass(frozen=True, slots=True)
class ActionSpec:
    """One verb's row of the table."""

    verb: str
    """Canonical verb."""
    arity: int
    """Number of object arguments."""
    resolve: Resolve
    """``direct``: WALK/RUN/FIND look the id up; ``bound``: other verbs (binding in 2019)."""
    checks: tuple[Check, ...]
    """Checks in the reference's order."""
    effect: str
    """Name of an effect in :data:`vheval.env.rules.EFFECTS`."""
    params: Mapping[str, Any] = field(default_factory=dict)
    """Effect parameters (relation, states to swap...)."""


def _c(test: str, category: str, message: str, **kw: Any) -> Check:
    return Check(test, category, message, **kw)


NOT_CLOSE: Final = _c("close", "precondition:not_close", "{C} is not close to {O}")
NOT_CLOSE_D: Final = _c("close", "precondition:not_close", "{C} is not close to {D}", target="D")
FREE_HAND: Final = _c("free_hand", "precondition:hands_full", "{C} does not have a free hand")
NOT_ENCLOSED: Final = _c("not_enclosed", "precondition:inside_closed", "{O} is inside other closed thing")
HOLDING: Final = _c("holding", "precondition:not_holding", "{C} is not holding {O}")

_SQUEEZABLE: Final = ("cleaning_solution", "tooth_paste", "shampoo", "food_peanut_butter", "dish_soap",
               "soap", "towel", "rag", "paper", "sponge", "food_lemon", "check")


def _spec(verb: str, resolve: Resolve, checks: tuple[Check, ...], effect: str = "none",
          **params: Any) -> ActionSpec:
    return ActionSpec(verb, ARITY[verb], resolve, checks, effect, MappingProxyType(params))


def _put(verb: str, relation: str) -> ActionSpec:
    checks: tuple[Check, ...] = (HOLDING, NOT_CLOSE_D)
    if relation == "INSIDE":
        checks += (_c("open_or_not_openable", "precondition:not_open",
                      "{D} is not open or is not openable", target="D"),)
    return _spec(verb, "bound", checks, "put", relation=relation)


def _open(verb: str, close: bool) -> ActionSpec:
    checks = [
        _c("openable", "affordance", "{O} can not be opened"),
        NOT_CLOSE,
    ]
    if not close:
        checks.append(FREE_HAND)
    need = "OPEN" if close else "CLOSED"
    checks.append(_c("has_state", "precondition:already_in_state", "{O} is not " + need.lower(),
                     arg=need))
    if not close:
        checks.append(_c("lacks_state", "precondition:still_on", "{O} is still on", arg="ON"))
    return _spec(verb, "bound", tuple(checks), "swap_states",
                 remove="OPEN" if close else "CLOSED", add="CLOSED" if close else "OPEN")


def _switch(verb: str, on: bool) -> ActionSpec:
    need = "OFF" if on else "ON"
    checks = [
        _c("has_property", "affordance", "{O} does not have a switch", arg="HAS_SWITCH"),
        NOT_CLOSE,
        _c("has_state", "precondition:already_in_state", "{O} is not " + need.lower(), arg=need),
    ]
    if on:
        checks.append(_c("lacks_state", "precondition:unplugged", "{O} is unplugged",
                         arg="PLUGGED_OUT"))
    return _spec(verb, "bound", tuple(checks), "swap_states",
                 remove=need, add="ON" if on else "OFF")


def _plug(verb: str, plug_in: bool) -> ActionSpec:
    need = "PLUGGED_OUT" if plug_in else "PLUGGED_IN"
    checks = [
        _c("has_property", "affordance", "{O} does not have a plug", arg="HAS_PLUG"),
        NOT_CLOSE,
        FREE_HAND,
        _c("has_state", "precondition:already_in_state", "{O} is not " + need.lower(), arg=need),
    ]
    if not plug_in:
        checks.append(_c("lacks_state", "precondition:still_on", "{O} is still on", arg="ON",
                         fatal=False))
    return _spec(verb, "bound", tuple(checks), "swap_states",
                 remove=need, add="PLUGGED_IN" if plug_in else "PLUGGED_OUT")


def _move(verb: str) -> ActionSpec:
    checks: tuple[Check, ...] = ()
    if verb != "PUSH":
        checks += (_c("movable", "affordance", "{O} is not movable"),)
    return _spec(verb, "bound", checks + (NOT_CLOSE, NOT_ENCLOSED, FREE_HAND))


_WASH: Final = (NOT_CLOSE,)
_LOOK: Final = (_c("facing", "precondition:not_facing", "{C} does not face {O}"),)

_ROWS: list[ActionSpec] = [
    _spec("WALK", "direct", (), "walk"),
    _spec("RUN", "direct", (), "walk"),
    _spec("FIND", "direct", (), "find"),
    _spec("GRAB", "bound", (
        _c("grabbable", "affordance", "{O} is not grabbable"),
        _c("not_grabbed", "precondition:already_grabbed", "{O} already grabbed",
           only="regrab_refused"),
        NOT_CLOSE, NOT_ENCLOSED, FREE_HAND,
    ), "grab"),
    _put("PUTBACK", "ON"),
    _put("PUTIN", "INSIDE"),
    _spec("PUTOBJBACK", "bound", (
        _c("has_origin", "precondition:not_grabbed", "{O} not grabbed"),
    ), "putobjback"),
    _spec("DROP", "bound", (HOLDING,), "drop"),
    _spec("RELEASE", "bound", (HOLDING,), "drop"),
    _spec("PUTON", "bound", (
        HOLDING, _c("has_property", "affordance", "{O} is not clothes", arg="CLOTHES"),
    ), "puton"),
    _spec("PUTOFF", "bound", (
        _c("worn", "precondition:not_worn", "{O} is not on {C}"),
        _c("has_property", "affordance", "{O} is not clothes", arg="CLOTHES"),
    ), "putoff"),
    _spec("POUR", "bound", (
        _c("pourable", "affordance", "{O} is not pourable or drinkable"),
        _c("recipient", "affordance", "{D} is not recipient", target="D"),
        HOLDING, NOT_CLOSE_D,
    ), "pour"),
    _open("OPEN", close=False),
    _open("CLOSE", close=True),
    _switch("SWITCHON", on=True),
    _switch("SWITCHOFF", on=False),
    _plug("PLUGIN", plug_in=True),
    _plug("PLUGOUT", plug_in=False),
    _spec("SIT", "bound", (
        NOT_CLOSE,
        _c("lacks_char_state", "precondition:seated", "{C} is sitting", arg="SITTING"),
        _c("has_property", "affordance", "{O} is not sittable", arg="SITTABLE"),
        _c("has_room_for", "precondition:occupied", "Too many things on {O}", arg="SIT"),
    ), "sit"),
    _spec("LIE", "bound", (
        NOT_CLOSE,
        _c("lacks_char_state", "precondition:lying", "{C} is lying", arg="LYING"),
        _c("has_property", "affordance", "{O} is not lieable", arg="LIEABLE"),
        _c("has_room_for", "precondition:occupied", "Too many things on {O}", arg="LIE"),
    ), "lie"),
    _spec("STANDUP", "none", (
        _c("seated", "precondition:not_sitting", "{C} is not sitting"),
    ), "standup"),
    _spec("SLEEP", "none", (
        _c("seated", "precondition:not_sitting", "{C} is not lying or sitting"),
    )),
    _spec("WAKEUP", "none", (
        _c("seated", "precondition:not_sitting", "{C} is not lying or sitting"),
    )),
    _spec("TURNTO", "bound", (), "turnto"),
    _spec("LOOKAT", "bound", _LOOK),
    _spec("POINTAT", "bound", _LOOK),
    _spec("WATCH", "bound", (
        _c("has_property", "affordance", "{O} not lookable", arg="LOOKABLE"),
        _c("same_room", "precondition:other_room", "char room {CR} is not node room {OR}"),
        _c("facing", "precondition:not_facing", "{C} does not face {O}"),
        _c("faces_while_seated", "precondition:not_facing", "{C} is not facing {O} while sitting"),
        _c("not_enclosed", "precondition:inside_closed", "{O} is inside other closed thing",
           fatal=False),
    )),
    _spec("DRINK", "bound", (
        _c("drinkable", "affordance", "{O} is not drinkable or not recipient"), HOLDING,
    )),
    _spec("READ", "bound", (
        _c("has_property", "affordance", "{O} is not readable", arg="READABLE"), HOLDING,
    )),
    _spec("TOUCH", "bound", (NOT_CLOSE, NOT_ENCLOSED)),
    _spec("TYPE", "bound", (
        NOT_CLOSE, _c("typeable", "affordance", "{O} does not have switch"),
    )),
    _spec("EAT", "bound", (NOT_CLOSE, _c("eatable", "affordance", "{O} is not eatable"))),
    _spec("GREET", "bound", (
        _c("has_property", "affordance", "{O} is not person", arg="PERSON"),
    )),
    _spec("SQUEEZE", "bound", (
        FREE_HAND, NOT_CLOSE,
        _c("property_or_class", "affordance", "{O} is not clothes", arg=("CLOTHES", _SQUEEZABLE)),
    )),
    _spec("CUT", "bound", (
        FREE_HAND, NOT_CLOSE,
        _c("has_property", "affordance", "{O} is not eatable", arg="EATABLE"),
        _c("has_property", "affordance", "{O} is not cuttable", arg="CUTTABLE"),
        _c("holds_knife", "precondition:no_knife", "{C} is not holding a knife"),
    )),
    _move("PUSH"),
    _move("PULL"),
    _move("MOVE"),
    _spec("WIPE", "bound", (
        NOT_CLOSE, _c("holds_anything", "precondition:empty_hands",
                      "{C} does not hold anything in hands"),
    ), "clean"),
    _spec("WASH", "bound", _WASH, "clean"),
    _spec("RINSE", "bound", _WASH, "clean"),
    _spec("SCRUB", "bound", _WASH, "clean"),
]

ACTIONS: Final[Mapping[str, ActionSpec]] = MappingProxyType({r.verb: r for r in _ROWS})
"""Verb -> its table row (every verb of the vocabulary except :data:`UNSUPPORTED`)."""

UNSUPPORTED: Final[frozenset[str]] = frozenset(set(ARITY) - set(ACTIONS))
"""Verbs the parser accepts but the reference cannot execute (LOOKAT_SHORT, LOOKAT_LONG)."""
