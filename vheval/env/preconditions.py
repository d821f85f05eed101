"""Preconditions: each check of the action table names one of these predicates.

A predicate gets the step context, the node it tests (O or D) and the row's argument; it returns
True when the check passes, False for the row's message, or a message of its own.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

from vheval.env.actions import ActionSpec, Check
from vheval.env.context import Failure, StepContext

__all__ = ["PREDICATES", "run_checks"]

Pred = Callable[[StepContext, int, Any], "bool | str"]


def close(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.close(n)


def free_hand(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.free_hand() is not None


def not_enclosed(ctx: StepContext, n: int, arg: Any) -> bool:
    return not ctx.enclosed(n)


def holding(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.holding(n)


def facing(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.facing(n)


def seated(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.seated()


def has_property(ctx: StepContext, n: int, arg: Any) -> bool:
    return arg in ctx.props(n)


def has_state(ctx: StepContext, n: int, arg: Any) -> bool:
    return arg in ctx.graph.states(n)


def lacks_state(ctx: StepContext, n: int, arg: Any) -> bool:
    return arg not in ctx.graph.states(n)


def lacks_char_state(ctx: StepContext, n: int, arg: Any) -> bool:
    return arg not in ctx.graph.states(ctx.char)


def grabbable(ctx: StepContext, n: int, arg: Any) -> bool:
    return "GRABBABLE" in ctx.props(n) or ctx.cls(n) in ("water", "child")


def not_grabbed(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.graph.memory(("origin", n)) is None


def has_origin(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.graph.memory(("origin", n)) is not None


def open_or_not_openable(ctx: StepContext, n: int, arg: Any) -> bool:
    return ("CAN_OPEN" not in ctx.props(n)
            or "OPEN" in ctx.graph.states(n))


def openable(ctx: StepContext, n: int, arg: Any) -> bool:
    return "CAN_OPEN" in ctx.props(n) or ctx.cls(n) in ("desk", "window")


def worn(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.graph.has_edge(n, "ON", ctx.char)


def pourable(ctx: StepContext, n: int, arg: Any) -> bool:
    return bool({"POURABLE", "DRINKABLE"} & ctx.props(n))


def recipient(ctx: StepContext, n: int, arg: Any) -> bool:
    return ("RECIPIENT" in ctx.props(n)
            or ctx.cls(n) in ("hands_both", "sponge", "face"))


def drinkable(ctx: StepContext, n: int, arg: Any) -> bool:
    return bool({"DRINKABLE", "RECIPIENT"} & ctx.props(n))


def typeable(ctx: StepContext, n: int, arg: Any) -> bool:
    return ctx.cls(n) == "keyboard" or "HAS_SWITCH" in ctx.props(n)


def property_or_class(ctx: StepContext, n: int, arg: Any) -> bool:
    return arg[0] in ctx.props(n) or ctx.cls(n) in arg[1]


def holds_knife(ctx: StepContext, n: int, arg: Any) -> bool:
    return any("knife" in ctx.cls(h) for h in ctx.held())


def holds_anything(ctx: StepContext, n: int, arg: Any) -> bool:
    return bool(ctx.held())


def movable(ctx: StepContext, n: int, arg: Any) -> bool:
    return ("MOVABLE" in ctx.props(n)
            or ctx.cls(n) in ("button", "chair", "curtain"))


def _eatable(ctx: StepContext, n: int, arg: Any) -> bool | str:
    if "EATABLE" in ctx.props(n):
        return True
    ctx.ref.query_relation("ON")  # _find_nodes_to reads every node's ON set
    on = ctx.graph.inc(n, "ON")
    if not on:
        return False
    if any("EATABLE" in ctx.props(k) for k in on):
        return True
    return "none of object on {O} is eatable"


_SIT_LIMITS: Final = {"couch": 4, "bed": 4, "chair": 1, "loveseat": 2, "sofa": 4, "toilet": 1,
               "pianobench": 2, "bench": 2}
_LIE_LIMITS: Final = {"couch": 2, "bathtub": 2, "bed": 3, "loveseat": 2, "sofa": 2, "bench": 1}


def _has_room_for(ctx: StepContext, n: int, arg: Any) -> bool:
    limits = _SIT_LIMITS if arg == "SIT" else _LIE_LIMITS
    ok = len(ctx.graph.inc(n, "ON")) < limits.get(ctx.cls(n), 1)
    if ok:  # CountRelations read every node's ON set (it stops early only when it fails)
        ctx.ref.query_relation("ON")
    return ok


def _same_room(ctx: StepContext, n: int, arg: Any) -> bool | str:
    cr, orr = ctx.room(ctx.char), ctx.room(n)
    if orr is None or cr is None:
        raise Failure("precondition:no_room", f"{ctx.label(n)} is not in any room")
    if orr == cr:
        return True
    return f"char room {ctx.label(cr)} is not node room {ctx.label(orr)}"


def _faces_while_seated(ctx: StepContext, n: int, arg: Any) -> bool:
    if ctx.cls(n) == "computer" or not ctx.seated():
        return True
    return n in ctx.graph.out(ctx.char, "FACING")


PREDICATES: Final[dict[str, Pred]] = {
    "close": close,
    "free_hand": free_hand,
    "not_enclosed": not_enclosed,
    "holding": holding,
    "facing": facing,
    "seated": seated,
    "has_property": has_property,
    "has_state": has_state,
    "lacks_state": lacks_state,
    "lacks_char_state": lacks_char_state,
    "grabbable": grabbable,
    "not_grabbed": not_grabbed,
    "has_origin": has_origin,
    "open_or_not_openable": open_or_not_openable,
    "openable": openable,
    "worn": worn,
    "pourable": pourable,
    "recipient": recipient,
    "drinkable": drinkable,
    "typeable": typeable,
    "property_or_class": property_or_class,
    "holds_knife": holds_knife,
    "holds_anything": holds_anything,
    "movable": movable,
    "eatable": _eatable,
    "has_room_for": _has_room_for,
    "same_room": _same_room,
    "faces_while_seated": _faces_while_seated,
}
"""Predicate name (``Check.test``) -> function."""


def run_checks(ctx: StepContext, spec: ActionSpec, checks: tuple[Check, ...]) -> Failure | None:
    """Run checks in order; the first fatal failure is returned (non-fatal ones only log)."""
    for chk in checks:
        if chk.only is not None and not getattr(ctx.sem, chk.only):
            continue
        target = ctx.obj if chk.target == "O" else ctx.dest
        res = PREDICATES[chk.test](ctx, target, chk.arg)
        if res is True:
            continue
        template = res if isinstance(res, str) else chk.message
        msg = template.replace("{C}", ctx.label(ctx.char)).replace("{O}", ctx.label(ctx.obj)).replace(
            "{D}", ctx.label(ctx.dest) if ctx.dest >= 0 else "")
        if not chk.fatal:
            ctx.messages.append(msg)
            continue
        return Failure(chk.category, msg)
    return None
