"""State and posture effects: swapping a node's states (OPEN/CLOSE, SWITCHON/OFF, PLUGIN/OUT),
cleaning, SIT/LIE/STANDUP and TURNTO."""

from __future__ import annotations

from vheval.env.actions import ActionSpec
from vheval.env.context import StepContext

__all__ = ["clean", "lie", "sit", "standup", "swap_states", "turnto"]


def swap_states(ctx: StepContext, spec: ActionSpec) -> None:
    s = set(ctx.graph.states(ctx.obj))
    s.discard(spec.params["remove"])
    s.add(spec.params["add"])
    ctx.graph.set_states(ctx.obj, s)


def clean(ctx: StepContext, spec: ActionSpec) -> None:
    s = set(ctx.graph.states(ctx.obj))
    s.discard("DIRTY")
    s.add("CLEAN")
    ctx.graph.set_states(ctx.obj, s)


def sit(ctx: StepContext, spec: ActionSpec) -> None:
    g, c, o = ctx.graph, ctx.char, ctx.obj
    faced = list(ctx.ref.query(o, "FACING"))  # RelationFrom(O, FACING), in its set order
    g.add_edge(c, "ON", o)
    for f in faced:
        g.add_edge(c, "FACING", f)
    s = set(g.states(c))
    s.discard("LYING")
    s.add("SITTING")
    g.set_states(c, s)


def lie(ctx: StepContext, spec: ActionSpec) -> None:
    g, c = ctx.graph, ctx.char
    g.add_edge(c, "ON", ctx.obj)
    s = set(g.states(c))
    s.discard("SITTING")
    s.add("LYING")
    g.set_states(c, s)


def standup(ctx: StepContext, spec: ActionSpec) -> None:
    ctx.graph.set_states(ctx.char, ctx.graph.states(ctx.char) - {"SITTING", "LYING"})


def turnto(ctx: StepContext, spec: ActionSpec) -> None:
    g, c = ctx.graph, ctx.char
    for f in list(g.out(c, "FACING")):
        g.remove_edge(c, "FACING", f)
    g.add_edge(c, "FACING", ctx.obj)
