"""WALK/RUN and FIND: the door path check (2019), walking's closeness effects, the two-stage
FIND (EXECUTOR_SEMANTICS.md sections 3-4)."""

from __future__ import annotations

from collections import deque
from typing import Any

from vheval.env.context import Failure, StepContext
from vheval.env.graph import EnvGraph

__all__ = ["find_effect", "only_find_case", "walk_check", "walk_effect"]


def _walkable_graph(ctx: StepContext) -> dict[int, list[tuple[int, int]]]:
    g = ctx.graph
    adj: dict[int, list[tuple[int, int]]] = {}
    for cls in ("door", "doorjamb"):
        for d in g.ids_of_class(cls):
            rooms = list(ctx.ref.query(d, "BETWEEN"))
            if len(rooms) > 1:
                adj.setdefault(rooms[0], []).append((rooms[1], d))
                adj.setdefault(rooms[1], []).append((rooms[0], d))
    return adj


def _door_check(ctx: StepContext, n: int, nr: int | None, cr: int) -> None:
    """The 2019 door path check; raises Failure when the walk is blocked."""
    g = ctx.graph
    if ctx.cls(n) in ("door", "doorjamb") and (
        g.has_edge(n, "BETWEEN", cr) or g.has_edge(cr, "BETWEEN", n)
    ):
        return
    if nr is None:
        raise Failure("precondition:no_room", f"{ctx.label(n)} is not in any room")
    adj = _walkable_graph(ctx)
    if cr not in adj:
        raise Failure("precondition:no_path",
                      f"no door connects {ctx.label(cr)} to another room")
    prev: dict[int, Any] = {cr: None}
    q = deque([cr])
    while q:
        v = q.popleft()
        for u, d in adj[v]:
            if "CLOSED" not in g.states(d) and u not in prev:
                prev[u] = v
                q.append(u)
    if nr in prev:
        return
    prev2: dict[int, tuple[int | None, int | None]] = {cr: (None, None)}
    q = deque([cr])
    while q:
        v = q.popleft()
        for u, d in adj[v]:
            if u not in prev2:
                prev2[u] = (v, d)
                q.append(u)
    if nr not in prev2:
        raise Failure("precondition:no_path",
                      f"No path between between {ctx.label(cr)} and {ctx.label(nr)}")
    closed: list[int] = []
    cur: int | None = nr
    while cur != cr and cur is not None:
        nxt, door = prev2[cur]
        if nxt is None or door is None:
            break
        if "CLOSED" in g.states(door):
            closed.append(door)
        cur = nxt
    if closed and n != closed[-1]:
        raise Failure(
            "precondition:door_closed",
            f"Door(s) {', '.join(ctx.label(d) for d in closed)} between {ctx.label(cr)} and "
            f"{ctx.label(nr)} is (are) closed",
        )


def walk_check(ctx: StepContext, n: int) -> int:
    """All WALK checks; returns room(N) or raises Failure."""
    nr = ctx.room(n)
    if ctx.seated():
        raise Failure("precondition:seated", f"{ctx.label(ctx.char)} is sitting")
    cr = ctx.room(ctx.char)
    if cr is None:
        raise Failure("precondition:no_room", f"{ctx.label(ctx.char)} is not inside any room")
    ctx.room(n)  # check_walk reads room(N) again
    if ctx.cls(n) in ("door", "doorjamb"):
        ctx.ref.touch(n, "BETWEEN")
        ctx.ref.touch(cr, "BETWEEN")
    if ctx.sem.doors:
        _door_check(ctx, n, nr, cr)
    if nr is None:
        raise Failure("precondition:no_room", f"{ctx.label(n)} is not in any room")
    return nr


def walk_effect(ctx: StepContext, n: int, nr: int) -> None:
    """WALK's effects in the reference's order (its reads included: they shape the sets)."""
    g, c, ref = ctx.graph, ctx.char, ctx.ref
    cr = ctx.room(c)
    held = ctx.held()
    ref.change_state()
    ctx.delete_edges(c, ("INSIDE", "CLOSE", "FACING"))
    if ctx.sem.walk_current:
        g.add_edge(c, "INSIDE", nr)
        if nr != n:
            for k in list(ref.query(n, "INSIDE")):
                if not g.nodes[k].is_room:
                    ctx.close_both(c, k)
            for b in _body_parts(g):
                ctx.close_both(c, b)
            ctx.close_both(c, n)
    else:
        for k in list(ref.query(n, "INSIDE")):
            if not g.nodes[k].is_room:
                ctx.close_both(c, k)
        for b in _body_parts(g):
            ctx.close_both(c, b)
        g.add_edge(c, "INSIDE", nr)
        ctx.close_both(c, n)
    for h in held:
        ctx.delete_edges(h, ("INSIDE", "CLOSE", "FACING"))
    for h in held:
        ctx.close_both(c, h)
        if cr is not None:
            g.add_edge(h, "INSIDE", cr)
    if ctx.sem.walk_current:
        if "CAN_OPEN" in ctx.props(n):
            ref.query_relation("INSIDE")  # ObjectInsideNode reads every node's INSIDE set
            inside = g.inc(n, "INSIDE")
            for k in g.in_file_order(inside):
                ctx.close_both(c, k)
        for s in list(ref.query(n, "ON")):
            ctx.close_both(c, s)
    elif "SURFACES" in ctx.props(n):
        ref.query_relation("ON")  # ObjectOnNode reads every node's ON set
        on = g.inc(n, "ON")
        for k in g.in_file_order(on):
            ctx.close_both(c, k)


def _body_parts(g: EnvGraph) -> tuple[int, ...]:
    return g.body_parts()


def find_effect(ctx: StepContext, n: int) -> None:
    """The only-find effect: stop facing, become mutually CLOSE."""
    g, c = ctx.graph, ctx.char
    ctx.ref.change_state()
    for f in list(g.out(c, "FACING")):
        g.remove_edge(c, "FACING", f)
    ctx.close_both(c, n)


def only_find_case(ctx: StepContext, n: int) -> bool:
    """FIND does not walk: worn object, body part, already close, or seated."""
    ctx.ref.touch(n, "ON")
    return (ctx.graph.has_edge(n, "ON", ctx.char) or "BODY_PART" in ctx.props(n) or ctx.close(n)
            or ctx.seated())
