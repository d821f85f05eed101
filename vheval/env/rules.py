"""Named predicates and effects that the action table refers to (reference semantics)."""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable
from functools import lru_cache
from typing import Any

from vheval.env.actions import ActionSpec, Check
from vheval.env.graph import EnvGraph
from vheval.env.semantics import Semantics

__all__ = ["EFFECTS", "PREDICATES", "Ctx", "Failure", "set_order"]


class Failure(Exception):
    """A step fails with a category and message (raised by movement rules)."""

    def __init__(self, category: str, message: str) -> None:
        super().__init__(message)
        self.category = category
        self.message = message


@lru_cache(maxsize=4096)
def _table_size(n: int) -> int:
    """CPython's set table size after inserting n distinct ints (fill*5 >= mask*3 resizes to
    the smallest power of two above used*4)."""
    size = 8
    for k in range(1, n + 1):
        if k * 5 >= (size - 1) * 3:
            new = 8
            while new <= k * 4:
                new <<= 1
            size = new
    return size


def set_order(ids: Iterable[int]) -> list[int]:
    """Order ids as iterating a CPython set of them does (the reference's tie-break).

    Sort by (id mod T, id), T the hash-table size for n elements: 8 for n <= 4, 32 for 5-18,
    128 for 19-76, 512 for 77-306 (EXECUTOR_SEMANTICS.md section 5).
    """
    ids = list(ids)
    if len(ids) < 2:
        return ids
    t = _table_size(len(ids))
    return sorted(ids, key=lambda i: (i % t, i))


class Ctx:
    """Execution context of one step: graph, character, profile, messages."""

    __slots__ = ("c", "d", "g", "messages", "o", "sem")

    def __init__(self, g: EnvGraph, sem: Semantics) -> None:
        self.g = g
        self.c = min(g.characters) if sem.character_lowest_id and g.characters else g.character
        self.sem = sem
        self.o = -1
        self.d = -1
        self.messages: list[str] = []

    # ---------------------------------------------------------------- predicates
    def label(self, nid: int | None) -> str:
        if nid is None:
            return "None"
        n = self.g.nodes.get(nid)
        return f"<{n.class_name}> ({nid})" if n is not None else f"<?> ({nid})"

    def is_room(self, nid: int) -> bool:
        return self.g.nodes[nid].is_room

    def room(self, nid: int) -> int | None:
        """room(N) as the profile defines it."""
        g = self.g
        if g.nodes[nid].is_room:
            return nid
        inside = set_order(g.out(nid, "INSIDE"))
        if not self.sem.room_climbs or len(inside) > 1:
            for r in inside:
                if g.nodes[r].is_room:
                    return r
            return None
        seen = {nid}
        while inside:
            n = inside[0]
            if g.nodes[n].is_room:
                return n
            if n in seen:
                return None
            seen.add(n)
            inside = set_order(g.out(n, "INSIDE"))
        return None

    def close(self, nid: int) -> bool:
        g, c = self.g, self.c
        cc = g.out(c, "CLOSE")
        if nid in cc:
            return True
        via = g.inc(nid, "CLOSE") | g.out(nid, "ON")
        return not cc.isdisjoint(via)

    def facing(self, nid: int) -> bool:
        g, c = self.g, self.c
        cf = g.out(c, "FACING")
        if nid in cf:
            return True
        return not cf.isdisjoint(g.inc(nid, "FACING"))

    def holding(self, nid: int) -> bool:
        g, c = self.g, self.c
        return nid in g.out(c, "HOLDS_RH") or nid in g.out(c, "HOLDS_LH")

    def free_hand(self) -> str | None:
        g, c = self.g, self.c
        if not g.out(c, "HOLDS_RH"):
            return "HOLDS_RH"
        if not g.out(c, "HOLDS_LH"):
            return "HOLDS_LH"
        return None

    def enclosed(self, nid: int) -> bool:
        g = self.g
        return any(not g.nodes[k].is_room and "CLOSED" in g.states(k)
                   for k in g.out(nid, "INSIDE"))

    def seated(self) -> bool:
        s = self.g.states(self.c)
        return "SITTING" in s or "LYING" in s

    def held(self) -> list[int]:
        g, c = self.g, self.c
        return list(g.out(c, "HOLDS_LH")) + list(g.out(c, "HOLDS_RH"))

    def props(self, nid: int) -> frozenset[str]:
        return self.g.nodes[nid].properties

    def cls(self, nid: int) -> str:
        return self.g.nodes[nid].class_name

    # ---------------------------------------------------------------- edge helpers
    def close_both(self, a: int, b: int) -> None:
        self.g.add_edge(a, "CLOSE", b)
        self.g.add_edge(b, "CLOSE", a)

    def delete_edges(self, nid: int, rels: tuple[str, ...]) -> None:
        """Delete nid's edges of these relations, both directions."""
        g = self.g
        for r in rels:
            for t in list(g.out(nid, r)):
                g.remove_edge(nid, r, t)
            for f in list(g.inc(nid, r)):
                g.remove_edge(f, r, nid)

    def delete_holds(self, nid: int) -> None:
        self.g.remove_edge(self.c, "HOLDS_LH", nid)
        self.g.remove_edge(self.c, "HOLDS_RH", nid)


# ------------------------------------------------------------------------ predicates
Pred = Callable[[Ctx, int, Any], "bool | str"]


def _eatable(x: Ctx, n: int, arg: Any) -> bool | str:
    if "EATABLE" in x.props(n):
        return True
    on = x.g.inc(n, "ON")
    if not on:
        return False
    if any("EATABLE" in x.props(k) for k in on):
        return True
    return "none of object on {O} is eatable"


_SIT_LIMITS = {"couch": 4, "bed": 4, "chair": 1, "loveseat": 2, "sofa": 4, "toilet": 1,
               "pianobench": 2, "bench": 2}
_LIE_LIMITS = {"couch": 2, "bathtub": 2, "bed": 3, "loveseat": 2, "sofa": 2, "bench": 1}


def _has_room_for(x: Ctx, n: int, arg: Any) -> bool:
    limits = _SIT_LIMITS if arg == "SIT" else _LIE_LIMITS
    return len(x.g.inc(n, "ON")) < limits.get(x.cls(n), 1)


def _same_room(x: Ctx, n: int, arg: Any) -> bool | str:
    cr, orr = x.room(x.c), x.room(n)
    if orr is None or cr is None:
        raise Failure("precondition:no_room", f"{x.label(n)} is not in any room")
    if orr == cr:
        return True
    return f"char room {x.label(cr)} is not node room {x.label(orr)}"


def _faces_while_seated(x: Ctx, n: int, arg: Any) -> bool:
    if x.cls(n) == "computer" or not x.seated():
        return True
    return n in x.g.out(x.c, "FACING")


PREDICATES: dict[str, Pred] = {
    "close": lambda x, n, a: x.close(n),
    "free_hand": lambda x, n, a: x.free_hand() is not None,
    "not_enclosed": lambda x, n, a: not x.enclosed(n),
    "holding": lambda x, n, a: x.holding(n),
    "facing": lambda x, n, a: x.facing(n),
    "seated": lambda x, n, a: x.seated(),
    "has_property": lambda x, n, a: a in x.props(n),
    "has_state": lambda x, n, a: a in x.g.states(n),
    "lacks_state": lambda x, n, a: a not in x.g.states(n),
    "lacks_char_state": lambda x, n, a: a not in x.g.states(x.c),
    "grabbable": lambda x, n, a: "GRABBABLE" in x.props(n) or x.cls(n) in ("water", "child"),
    "not_grabbed": lambda x, n, a: x.g.memory(("origin", n)) is None,
    "has_origin": lambda x, n, a: x.g.memory(("origin", n)) is not None,
    "open_or_not_openable": lambda x, n, a: "CAN_OPEN" not in x.props(n)
    or "OPEN" in x.g.states(n),
    "openable": lambda x, n, a: "CAN_OPEN" in x.props(n) or x.cls(n) in ("desk", "window"),
    "worn": lambda x, n, a: x.g.has_edge(n, "ON", x.c),
    "pourable": lambda x, n, a: bool({"POURABLE", "DRINKABLE"} & x.props(n)),
    "recipient": lambda x, n, a: "RECIPIENT" in x.props(n)
    or x.cls(n) in ("hands_both", "sponge", "face"),
    "drinkable": lambda x, n, a: bool({"DRINKABLE", "RECIPIENT"} & x.props(n)),
    "typeable": lambda x, n, a: x.cls(n) == "keyboard" or "HAS_SWITCH" in x.props(n),
    "eatable": _eatable,
    "property_or_class": lambda x, n, a: a[0] in x.props(n) or x.cls(n) in a[1],
    "holds_knife": lambda x, n, a: any("knife" in x.cls(h) for h in x.held()),
    "holds_anything": lambda x, n, a: bool(x.held()),
    "movable": lambda x, n, a: "MOVABLE" in x.props(n)
    or x.cls(n) in ("button", "chair", "curtain"),
    "has_room_for": _has_room_for,
    "same_room": _same_room,
    "faces_while_seated": _faces_while_seated,
}


# ------------------------------------------------------------------------ movement
def _walkable_graph(x: Ctx) -> dict[int, list[tuple[int, int]]]:
    g = x.g
    adj: dict[int, list[tuple[int, int]]] = {}
    for cls in ("door", "doorjamb"):
        for d in g.ids_of_class(cls):
            rooms = set_order(g.out(d, "BETWEEN"))
            if len(rooms) > 1:
                adj.setdefault(rooms[0], []).append((rooms[1], d))
                adj.setdefault(rooms[1], []).append((rooms[0], d))
    return adj


def _door_check(x: Ctx, n: int, nr: int | None, cr: int) -> None:
    """The 2019 door path check; raises Failure when the walk is blocked."""
    g = x.g
    if x.cls(n) in ("door", "doorjamb") and (
        g.has_edge(n, "BETWEEN", cr) or g.has_edge(cr, "BETWEEN", n)
    ):
        return
    if nr is None:
        raise Failure("precondition:no_room", f"{x.label(n)} is not in any room")
    adj = _walkable_graph(x)
    if cr not in adj:
        raise Failure("precondition:no_path",
                      f"no door connects {x.label(cr)} to another room")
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
                      f"No path between between {x.label(cr)} and {x.label(nr)}")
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
            f"Door(s) {', '.join(x.label(d) for d in closed)} between {x.label(cr)} and "
            f"{x.label(nr)} is (are) closed",
        )


def walk_check(x: Ctx, n: int) -> int:
    """All WALK checks; returns room(N) or raises Failure."""
    nr = x.room(n)
    if x.seated():
        raise Failure("precondition:seated", f"{x.label(x.c)} is sitting")
    cr = x.room(x.c)
    if cr is None:
        raise Failure("precondition:no_room", f"{x.label(x.c)} is not inside any room")
    if x.sem.doors:
        _door_check(x, n, nr, cr)
    if nr is None:
        raise Failure("precondition:no_room", f"{x.label(n)} is not in any room")
    return nr


def walk_effect(x: Ctx, n: int, nr: int) -> None:
    """WALK's effects in the reference's order."""
    g, c = x.g, x.c
    held = x.held()
    cr = x.room(c)
    x.delete_edges(c, ("INSIDE", "CLOSE", "FACING"))
    if x.sem.walk_current:
        g.add_edge(c, "INSIDE", nr)
        if nr != n:
            for k in list(g.out(n, "INSIDE")):
                if not g.nodes[k].is_room:
                    x.close_both(c, k)
            for b in _body_parts(g):
                x.close_both(c, b)
            x.close_both(c, n)
    else:
        for k in list(g.out(n, "INSIDE")):
            if not g.nodes[k].is_room:
                x.close_both(c, k)
        for b in _body_parts(g):
            x.close_both(c, b)
        g.add_edge(c, "INSIDE", nr)
        x.close_both(c, n)
    for h in held:
        x.delete_edges(h, ("INSIDE", "CLOSE", "FACING"))
    for h in held:
        x.close_both(c, h)
        if cr is not None:
            g.add_edge(h, "INSIDE", cr)
    if x.sem.walk_current:
        if "CAN_OPEN" in x.props(n):
            for k in list(g.inc(n, "INSIDE")):
                x.close_both(c, k)
        for s in list(g.out(n, "ON")):
            x.close_both(c, s)
    elif "SURFACES" in x.props(n):
        for k in list(g.inc(n, "ON")):
            x.close_both(c, k)


def _body_parts(g: EnvGraph) -> tuple[int, ...]:
    return g.body_parts()


def find_effect(x: Ctx, n: int) -> None:
    """The only-find effect: stop facing, become mutually CLOSE."""
    g, c = x.g, x.c
    for f in list(g.out(c, "FACING")):
        g.remove_edge(c, "FACING", f)
    x.close_both(c, n)


def only_find_case(x: Ctx, n: int) -> bool:
    """FIND does not walk: worn object, body part, already close, or seated."""
    return (x.g.has_edge(n, "ON", x.c) or "BODY_PART" in x.props(n) or x.close(n)
            or x.seated())


# ------------------------------------------------------------------------ effects
Effect = Callable[[Ctx, ActionSpec], None]


def _grab(x: Ctx, spec: ActionSpec) -> None:
    g, c, o = x.g, x.c, x.o
    hand = x.free_hand() or "HOLDS_RH"
    origin: tuple[int, str] | None = None
    for rel in ("ON", "INSIDE", "CLOSE"):
        for t in set_order(g.out(o, rel)):
            if not g.nodes[t].is_room:
                origin = (t, rel)
                break
        if origin is not None:
            break
    cr = x.room(c)
    rels: tuple[str, ...] = ("ON", "INSIDE", "CLOSE")
    if x.sem.regrab_refused:
        rels += ("HOLDS_LH", "HOLDS_RH")
    x.delete_edges(o, rels)
    x.close_both(c, o)
    g.add_edge(c, hand, o)
    if cr is not None:
        g.add_edge(o, "INSIDE", cr)
    if origin is not None:
        x.close_both(c, origin[0])
        g.set_memory(("origin", o), origin)


def _put_into(x: Ctx, o: int, d: int, rel: str) -> None:
    g, c = x.g, x.c
    x.delete_holds(o)
    x.close_both(c, d)
    x.close_both(o, d)
    g.add_edge(o, rel, d)
    g.set_memory(("origin", o), None)


def _put(x: Ctx, spec: ActionSpec) -> None:
    _put_into(x, x.o, x.d, spec.params["relation"])


def _drop(x: Ctx, spec: ActionSpec) -> None:
    cr = x.room(x.c)
    x.delete_holds(x.o)
    if cr is not None:
        x.g.add_edge(x.o, "INSIDE", cr)
    x.g.set_memory(("origin", x.o), None)


def _puton(x: Ctx, spec: ActionSpec) -> None:
    x.g.add_edge(x.o, "ON", x.c)
    x.delete_holds(x.o)


def _putoff(x: Ctx, spec: ActionSpec) -> None:
    x.g.remove_edge(x.o, "ON", x.c)


def _pour(x: Ctx, spec: ActionSpec) -> None:
    x.g.add_edge(x.o, "INSIDE", x.d)
    if x.cls(x.o) == "water":
        x.delete_holds(x.o)


def _swap_states(x: Ctx, spec: ActionSpec) -> None:
    s = set(x.g.states(x.o))
    s.discard(spec.params["remove"])
    s.add(spec.params["add"])
    x.g.set_states(x.o, s)


def _clean(x: Ctx, spec: ActionSpec) -> None:
    s = set(x.g.states(x.o))
    s.discard("DIRTY")
    s.add("CLEAN")
    x.g.set_states(x.o, s)


def _sit(x: Ctx, spec: ActionSpec) -> None:
    g, c, o = x.g, x.c, x.o
    faced = list(g.out(o, "FACING"))
    g.add_edge(c, "ON", o)
    for f in faced:
        g.add_edge(c, "FACING", f)
    s = set(g.states(c))
    s.discard("LYING")
    s.add("SITTING")
    g.set_states(c, s)


def _lie(x: Ctx, spec: ActionSpec) -> None:
    g, c = x.g, x.c
    g.add_edge(c, "ON", x.o)
    s = set(g.states(c))
    s.discard("SITTING")
    s.add("LYING")
    g.set_states(c, s)


def _standup(x: Ctx, spec: ActionSpec) -> None:
    x.g.set_states(x.c, x.g.states(x.c) - {"SITTING", "LYING"})


def _turnto(x: Ctx, spec: ActionSpec) -> None:
    g, c = x.g, x.c
    for f in list(g.out(c, "FACING")):
        g.remove_edge(c, "FACING", f)
    g.add_edge(c, "FACING", x.o)


EFFECTS: dict[str, Effect] = {
    "none": lambda x, spec: None,
    "grab": _grab,
    "put": _put,
    "drop": _drop,
    "puton": _puton,
    "putoff": _putoff,
    "pour": _pour,
    "swap_states": _swap_states,
    "clean": _clean,
    "sit": _sit,
    "lie": _lie,
    "standup": _standup,
    "turnto": _turnto,
}


def run_checks(x: Ctx, spec: ActionSpec, checks: tuple[Check, ...]) -> Failure | None:
    """Run checks in order; the first fatal failure is returned (non-fatal ones only log)."""
    for chk in checks:
        if chk.only is not None and not getattr(x.sem, chk.only):
            continue
        target = x.o if chk.target == "O" else x.d
        res = PREDICATES[chk.test](x, target, chk.arg)
        if res is True:
            continue
        template = res if isinstance(res, str) else chk.message
        msg = template.replace("{C}", x.label(x.c)).replace("{O}", x.label(x.o)).replace(
            "{D}", x.label(x.d) if x.d >= 0 else "")
        if not chk.fatal:
            x.messages.append(msg)
            continue
        return Failure(chk.category, msg)
    return None


def put_check(x: Ctx, o: int, d: int, rel: str) -> Failure | None:
    """The put checks for PUTOBJBACK's recorded relation."""
    if not x.holding(o):
        return Failure("precondition:not_holding", f"{x.label(x.c)} is not holding {x.label(o)}")
    if not x.close(d):
        return Failure("precondition:not_close", f"{x.label(x.c)} is not close to {x.label(d)}")
    if rel == "INSIDE" and "CAN_OPEN" in x.props(d) and "OPEN" not in x.g.states(d):
        return Failure("precondition:not_open", f"{x.label(d)} is not open or is not openable")
    return None
