"""Object handling effects: GRAB (with its recorded origin), the PUT family, DROP/RELEASE,
PUTON/PUTOFF (clothes) and POUR, plus the put checks PUTOBJBACK reuses."""

from __future__ import annotations

from vheval.env.actions import ActionSpec
from vheval.env.context import Failure, StepContext

__all__ = ["drop", "grab", "pour", "put", "put_check", "put_into", "putoff", "puton"]


def grab(ctx: StepContext, spec: ActionSpec) -> None:
    """GRAB: the origin is the first non-room target of O's ON, INSIDE, then CLOSE set, in the
    order the reference's own set iterates (``_find_first_node_from``)."""
    g, c, o = ctx.graph, ctx.char, ctx.obj
    hand = "HOLDS_RH" if not g.out(c, "HOLDS_RH") else "HOLDS_LH"
    cr = ctx.room(c)
    origin: tuple[int, str] | None = None
    for rel in ("ON", "INSIDE", "CLOSE"):
        for t in ctx.ref.query(o, rel):
            if not g.nodes[t].is_room:
                origin = (t, rel)
                break
        if origin is not None:
            break
    ctx.ref.change_state()
    rels: tuple[str, ...] = ("ON", "INSIDE", "CLOSE")
    if ctx.sem.regrab_refused:
        rels += ("HOLDS_LH", "HOLDS_RH")
    ctx.delete_edges(o, rels)
    ctx.close_both(c, o)
    g.add_edge(c, hand, o)
    if cr is not None:
        g.add_edge(o, "INSIDE", cr)
    if origin is not None:
        ctx.close_both(c, origin[0])
        g.set_memory(("origin", o), origin)


def put_into(ctx: StepContext, o: int, d: int, rel: str) -> None:
    g, c = ctx.graph, ctx.char
    ctx.delete_holds(o)
    ctx.close_both(c, d)
    ctx.close_both(o, d)
    g.add_edge(o, rel, d)
    g.set_memory(("origin", o), None)


def put(ctx: StepContext, spec: ActionSpec) -> None:
    put_into(ctx, ctx.obj, ctx.dest, spec.params["relation"])


def drop(ctx: StepContext, spec: ActionSpec) -> None:
    cr = ctx.room(ctx.char)
    ctx.ref.change_state()
    ctx.delete_holds(ctx.obj)
    if cr is not None:
        ctx.graph.add_edge(ctx.obj, "INSIDE", cr)
    ctx.graph.set_memory(("origin", ctx.obj), None)


def puton(ctx: StepContext, spec: ActionSpec) -> None:
    ctx.graph.add_edge(ctx.obj, "ON", ctx.char)
    ctx.delete_holds(ctx.obj)


def putoff(ctx: StepContext, spec: ActionSpec) -> None:
    ctx.graph.remove_edge(ctx.obj, "ON", ctx.char)


def pour(ctx: StepContext, spec: ActionSpec) -> None:
    ctx.graph.add_edge(ctx.obj, "INSIDE", ctx.dest)
    if ctx.cls(ctx.obj) == "water":
        ctx.delete_holds(ctx.obj)


def put_check(ctx: StepContext, o: int, d: int, rel: str) -> Failure | None:
    """The put checks for PUTOBJBACK's recorded relation."""
    if not ctx.holding(o):
        return Failure("precondition:not_holding", f"{ctx.label(ctx.char)} is not holding {ctx.label(o)}")
    if not ctx.close(d):
        return Failure("precondition:not_close", f"{ctx.label(ctx.char)} is not close to {ctx.label(d)}")
    if rel == "INSIDE" and "CAN_OPEN" in ctx.props(d) and "OPEN" not in ctx.graph.states(d):
        return Failure("precondition:not_open", f"{ctx.label(d)} is not open or is not openable")
    return None
