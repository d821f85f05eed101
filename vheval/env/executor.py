"""The executor: runs a program step by step on an :class:`EnvGraph` under one profile.

One implementation serves both profiles (:mod:`vheval.env.semantics`); each verb is a row of
:data:`vheval.env.actions.ACTIONS`. A run mutates the graph in place under the undo journal and
rolls it back at the end, so nothing is copied per program or per step; each step's delta is kept
in its :class:`StepResult`. Semantics: docs/design/interpreter.md.
"""

from __future__ import annotations

import os
import traceback
from collections.abc import Mapping
from typing import Any, Final

from vheval.env.actions import ACTIONS, UNSUPPORTED
from vheval.env.context import Failure, StepContext
from vheval.env.goals import Goal
from vheval.env.graph import EnvGraph
from vheval.env.grounding import Equivalence, ground_node_form, ground_program
from vheval.env.manipulation import put_check, put_into
from vheval.env.movement import find_effect, only_find_case, walk_check, walk_effect
from vheval.env.preconditions import run_checks
from vheval.env.result import ExecutionResult, StepResult, step_text
from vheval.env.rules import EFFECTS
from vheval.env.semantics import IdMode, Semantics, check_id_mode, get_semantics
from vheval.program.model import ObjectRef, Program, Step
from vheval.program.parser import parse_node_ids, parse_program
from vheval.program.verbs import ARITY

__all__ = ["Simulator", "execute", "prepare", "step_text", "strict_mode"]


def strict_mode() -> bool:
    """True when ``$VHEVAL_STRICT`` is set (tests/conftest.py sets it): an internal error raises
    instead of becoming an ``internal_error`` verdict (whose record keeps the traceback)."""
    return os.environ.get("VHEVAL_STRICT", "") not in ("", "0")


def _resolve(ctx: StepContext, step: Step, spec_resolve: str) -> list[int]:
    """Argument node ids, or raise Failure (hallucinated / not found)."""
    ids: list[int] = []
    g = ctx.graph
    nodes = g.nodes
    bound = spec_resolve == "bound" and ctx.sem.binding
    for ref in step.args:
        nid = ref.graph_id
        if nid is None:
            raise Failure("hallucinated_object", f"{_shown(ref)} is not in the scene "
                          f"(no node of class {ref.name!r})")
        if bound:
            if g.memory(("bind", ref.name, nid)) is None:
                cat = "precondition:not_found" if nid in nodes else "hallucinated_object"
                raise Failure(cat, f"{_shown(ref)} cannot be found")
        elif nid not in nodes:
            if spec_resolve == "direct":
                raise Failure("hallucinated_object", f"{_shown(ref)} is not in the scene "
                              "(no graph node with that id)")
            raise Failure("hallucinated_object", f"{_shown(ref)} cannot be found")
        ids.append(nid)
    return ids


def _shown(ref: ObjectRef) -> str:
    """A reference as messages print it: ``<name> (id)``."""
    num = ref.graph_id if ref.graph_id is not None else ref.script_id
    return f"<{ref.name}> ({'' if num is None else num})"


def _walk(ctx: StepContext, step: Step) -> None:
    nr = walk_check(ctx, ctx.obj)
    walk_effect(ctx, ctx.obj, nr)
    _bind(ctx, step)


def _bind(ctx: StepContext, step: Step) -> None:
    if ctx.sem.binding:
        ref = step.args[0]
        ctx.graph.set_memory(("bind", ref.name, ref.graph_id), ctx.obj)


def _only_find(ctx: StepContext, step: Step) -> None:
    if not ctx.close(ctx.obj):
        raise Failure("precondition:not_close", f"{ctx.label(ctx.char)} is not close to {ctx.label(ctx.obj)}")
    find_effect(ctx, ctx.obj)
    _bind(ctx, step)


def _find(ctx: StepContext, step: Step) -> None:
    if only_find_case(ctx, ctx.obj):
        _only_find(ctx, step)
        return
    try:
        _walk(ctx, step)
    except Failure as walk_failure:
        ctx.messages.append(walk_failure.message)
        try:
            _only_find(ctx, step)
        except Failure as find_failure:
            raise Failure(walk_failure.category, find_failure.message) from None


def _putobjback(ctx: StepContext) -> None:
    origin = ctx.graph.memory(("origin", ctx.obj))
    dest, rel = origin
    ctx.dest = dest
    fail = put_check(ctx, ctx.obj, dest, rel)
    if fail is not None:
        if ctx.sem.putobjback_lenient:
            ctx.messages.append(fail.message)
            return
        raise fail
    ctx.ref.change_state()
    put_into(ctx, ctx.obj, dest, rel)


_CHECKED_TWICE: Final = frozenset({"OPEN", "CLOSE"})

_OWN_CHANGE_STATE: Final = frozenset({"grab", "drop"})
"""Effects that read the state before the step's ``change_state`` (they call it themselves)."""


def run_step(ctx: StepContext, step: Step, index: int) -> tuple[list[int], str | None]:
    """Run one step in place; returns (node ids, non-fatal note) or raises Failure.

    Partial effects never happen: every check runs before the first mutation.
    """
    verb = step.action
    ctx.obj = ctx.dest = -1
    n_before = len(ctx.messages)
    try:
        if verb in UNSUPPORTED:
            raise Failure("unknown_action", f"Execution of Action.{verb} is not supported")
        spec = ACTIONS.get(verb)
        if spec is None:
            raise Failure("unknown_action", f'Unknown action "{verb}"')
        if len(step.args) != spec.arity:
            raise Failure("wrong_arity", f'Wrong number of parameters for "{verb}". '
                          f"Got {len(step.args)}, expected {ARITY[verb]}")
        ids = _resolve(ctx, step, spec.resolve)
        if ids:
            ctx.obj = ids[0]
        if len(ids) > 1:
            ctx.dest = ids[1]
        if spec.effect == "walk":
            _walk(ctx, step)
        elif spec.effect == "find":
            _find(ctx, step)
        else:
            fail = run_checks(ctx, spec, spec.checks)
            if fail is not None:
                raise fail
            if ctx.sem.open_checked_twice and verb in _CHECKED_TWICE:
                run_checks(ctx, spec, spec.checks)  # the same reads again (same outcome)
            if spec.effect == "putobjback":
                _putobjback(ctx)
            else:
                if spec.effect not in _OWN_CHANGE_STATE:
                    ctx.ref.change_state()
                EFFECTS[spec.effect](ctx, spec)
    except Failure as f:
        ctx.messages.append(f.message)
        line = step_text(step, index)
        for i in range(n_before, len(ctx.messages)):
            ctx.messages[i] = f"{ctx.messages[i]} when executing \"{line}\""
        raise
    note = None
    if len(ctx.messages) > n_before:
        line = step_text(step, index)
        for i in range(n_before, len(ctx.messages)):
            ctx.messages[i] = f"{ctx.messages[i]} when executing \"{line}\""
        note = ",".join(ctx.messages[n_before:])
    return ids, note


def prepare(program: Program | str, g: EnvGraph, equivalence: Equivalence | None,
            id_mode: IdMode | str = "node") -> tuple[Program, tuple[str, ...]]:
    """Parse (leniently) and ground a program for execution; returns it and grounding warnings."""
    if not isinstance(program, Program):
        if id_mode == "node":  # read bare ids as node ids while parsing (same program)
            gr = ground_node_form(parse_node_ids(program), g, equivalence)
            return gr.program, gr.warnings
        program = parse_program(program)
    gr = ground_program(program, g, equivalence=equivalence, id_mode=id_mode)
    return gr.program, gr.warnings


def _parse_error_text(category: str, reason: str) -> str:
    if reason.startswith("ValueError:"):
        return reason
    return f"ScriptParseException: {reason}"


def execute(
    program: Program | str,
    graph: EnvGraph | Mapping[str, Any],
    *,
    semantics: str | Semantics = "vh-dataset",
    goal: Goal | None = None,
    gold: Program | str | None = None,
    equivalence: Equivalence | None = None,
    id_mode: IdMode | str = "node",
) -> ExecutionResult:
    """Execute a program from a graph's state, as VirtualHome's executor does.

    Args:
        program: a :class:`Program` or text (parsed leniently; a line the reference parser
            rejects fails the program at that line, as the reference does).
        graph: initial state (EnvGraph or graph JSON; never modified).
        semantics: ``vh-dataset`` (default) or ``vh-current``.
        goal: when given, ``success`` and ``gcr`` are computed on the final state.
        gold: when given, a failing program is also classified against it
            (``missing_step`` / ``wrong_order`` / ``additional_step``).
        equivalence: class-name equivalence for grounding ``(script_id)``-only references.
        id_mode: how a bare ``(N)`` is read: ``node`` (default, the reference's reading: graph
            node N) or ``class`` (the N-th ``<name>`` grounded by class; model outputs).

    Returns:
        The :class:`ExecutionResult`. Never raises for any program text. Its state history
        (``state_at``, ``final_graph``) replays deltas on ``graph``: pass an EnvGraph you do not
        mutate afterwards (a dict is indexed privately). An EnvGraph is modified and restored
        during the call, so do not share one between threads while executing.

    Raises:
        GraphError: when ``graph`` is JSON that is not a valid graph.
        ConfigError: for an unknown semantics name.
    """
    sem = get_semantics(semantics)
    mode = check_id_mode(id_mode)
    g = graph if isinstance(graph, EnvGraph) else EnvGraph.from_dict(graph)
    prog, warnings = prepare(program, g, equivalence, mode)
    n_steps = prog.n_steps
    fatal = prog.first_fatal
    records: list[StepResult] = []
    executable = True
    first_failed: int | None = None
    category: str | None = None
    error: str | None = None
    changes: tuple[Any, ...] = ()
    n_executed = 0
    trace: str | None = None
    if fatal is not None:
        executable = False
        first_failed = fatal.step_index if fatal.step_index is not None else 0
        category = fatal.category
        error = _parse_error_text(fatal.category, fatal.reason)
        records.append(StepResult(first_failed, fatal.text, False, category, error))
    else:
        own_journal = g._journal is None
        mark = g.begin()
        ctx = StepContext(g, sem)
        before = mark
        try:
            for i, step in enumerate(prog.steps):
                before = len(g._journal or ())
                ctx.ref.step_start()
                try:
                    ids, note = run_step(ctx, step, i)
                except Failure as f:
                    executable = False
                    first_failed = i
                    category = f.category
                    error = ",".join(ctx.messages)
                    records.append(StepResult(i, step_text(step, i), False, f.category,
                                              ctx.messages[-1] if ctx.messages else f.message))
                    g.rollback(before)
                    break
                records.append(StepResult(i, None, True, None, note, g.journal_since(before),
                                          tuple(ids), step))
                n_executed += 1
        except Exception as exc:
            if strict_mode():  # the test suite: a bug fails the test, never scores a model
                raise
            executable = False
            first_failed = len(records)
            category = "internal_error"
            error = f"internal error {type(exc).__name__}: {exc}"
            trace = traceback.format_exc()
            g.rollback(before)
        finally:
            changes = g.journal_since(mark)
            final_goal = None
            if goal is not None:
                final_goal = goal.evaluate(g, [s.action for s, r in zip(prog.steps, records)
                                               if r.ok])
            g.rollback(mark)
            if own_journal:
                g.end()
    success = gcr = None
    detail: tuple[tuple[str, bool], ...] = ()
    if goal is not None:
        if fatal is not None:
            final_goal = goal.evaluate(g, [])
        assert final_goal is not None
        success, gcr, detail = final_goal
    gold_cat = None
    if gold is not None and not executable:
        from vheval.env.taxonomy import gold_relative_category

        gold_cat = gold_relative_category(prog, gold, first_failed)
    return ExecutionResult(
        executable=executable,
        first_failed_step=first_failed,
        error_category=category,
        error=error,
        n_steps=n_steps,
        n_executed=n_executed,
        exec_rate=(n_executed / n_steps) if n_steps else 0.0,
        success=success,
        gcr=gcr,
        steps=tuple(records),
        semantics=sem.name,
        id_mode=mode,
        traceback=trace,
        warnings=warnings,
        gold_category=gold_cat,
        goal_detail=detail,
        _base=g,
        _changes=changes,
    )


class Simulator:
    """Closed-loop execution: one step at a time on a private copy of the initial state.

    Example:
        >>> sim = Simulator(graph)                          # doctest: +SKIP
        >>> sim.step(parse_program("[WALK] <kitchen> (1.205)").steps[0]).ok  # doctest: +SKIP
        True
    """

    def __init__(self, graph: EnvGraph | Mapping[str, Any], *,
                 semantics: str | Semantics = "vh-dataset",
                 equivalence: Equivalence | None = None,
                 id_mode: IdMode | str = "node") -> None:
        base = graph if isinstance(graph, EnvGraph) else EnvGraph.from_dict(graph)
        self.graph = base.copy()
        self.graph.begin()
        self.semantics = get_semantics(semantics)
        self.equivalence = equivalence
        self.id_mode = check_id_mode(id_mode)
        self._ctx = StepContext(self.graph, self.semantics)
        self._marks: list[int] = []
        self._done: list[tuple[int, Step]] = []
        self._grounding: dict[tuple[str, int | None], int] = {}
        self.history: list[StepResult] = []
        self.actions: list[str] = []

    def _ground(self, step: Step) -> Step:
        """Ground ``(script)`` refs consistently with the episode's earlier steps."""
        if all(r.graph_id is not None for r in step.args):
            return step
        if self.id_mode == "node":
            return ground_program(Program(steps=(step,)), self.graph,
                                  id_mode="node").program.steps[0]
        known = [ObjectRef(n, s, gid) for (n, s), gid in self._grounding.items()]
        prog = Program(steps=(Step("WALK", tuple(known)), step))
        gr = ground_program(prog, self.graph, equivalence=self.equivalence, id_mode="class")
        grounded = gr.program.steps[1]
        for ref, new in zip(step.args, grounded.args, strict=True):
            if ref.graph_id is None and new.graph_id is not None:
                self._grounding.setdefault((ref.name, ref.script_id), new.graph_id)
        return Step(step.action, grounded.args, step.line)

    def step(self, step: Step | str) -> StepResult:
        """Execute one step (a Step or one line of text); a failed step changes nothing."""
        if isinstance(step, str):
            prog = parse_program(step)
            if prog.first_fatal is not None or not prog.steps:
                p = prog.first_fatal
                res = StepResult(len(self.history), step.strip()[:200], False,
                                 p.category if p else "parse_error",
                                 p.reason if p else "no step on this line")
                self.history.append(res)
                return res
            step = prog.steps[0]
        step = self._ground(step)
        i = len(self.history)
        mark = self.graph.begin()
        self._ctx.messages = []
        self._ctx.ref.step_start()
        try:
            ids, note = run_step(self._ctx, step, i)
        except Failure as f:
            self.graph.rollback(mark)
            self._ctx.ref.resync()
            res = StepResult(i, step_text(step, i), False, f.category,
                             self._ctx.messages[-1] if self._ctx.messages else f.message)
        else:
            res = StepResult(i, step_text(step, i), True, None, note,
                             self.graph.journal_since(mark), tuple(ids))
            self._marks.append(mark)
            self._done.append((i, step))
            self.actions.append(step.action)
        self.history.append(res)
        return res

    def undo(self) -> bool:
        """Undo the last successful step; False when there is none."""
        if not self._marks:
            return False
        self.graph.rollback(self._marks.pop())
        self._done.pop()
        self.actions.pop()
        self._replay()
        return True

    def _replay(self) -> None:
        """Rebuild the reference's edge sets after an undo (the reference cannot undo: its sets
        are those of a run of the kept steps), by running the kept steps again."""
        g = self.graph
        g.rollback(0)
        self._marks = []
        self._ctx = StepContext(g, self.semantics)
        for i, step in self._done:
            self._marks.append(g.begin())
            self._ctx.messages = []
            self._ctx.ref.step_start()
            run_step(self._ctx, step, i)

    def graph_dict(self) -> dict[str, Any]:
        """The current state as graph JSON."""
        return self.graph.to_dict()

    def goal_status(self, goal: Goal) -> tuple[bool, float]:
        """(success, gcr) of a goal on the current state and the actions so far."""
        success, gcr, _ = goal.evaluate(self.graph, self.actions)
        return success, gcr

    def character_room(self) -> str | None:
        """Class name of the character's room, or None."""
        r = self._ctx.room(self._ctx.char)
        return None if r is None else self.graph.nodes[r].class_name
