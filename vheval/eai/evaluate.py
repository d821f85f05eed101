"""Plan verdicts: eai-eval 1.0.5's evaluation (``compat``) and vheval's corrected one, per plan.

Both run the same pipeline: parse the reply, check verbs and objects (grammar), check argument
counts, execute step by step in the interpreter (``vh-current``, the executor EAI forks), tag a
failure with EAI's error code, score the goals on the state reached. A :class:`Policy` says how
each stage reads; the two registered policies differ exactly where EAI has a defect:

================================  ===========================  ==============================
stage                             ``compat`` (eai-eval 1.0.5)  ``corrected`` (vheval)
================================  ===========================  ==============================
parse                             regex salvage, ``"V": []``   first JSON object, zero-arg
                                  dropped, JSON error x2       steps kept, errors counted once
task set                          gold filter (drops tasks     every task
                                  with 2+ relation goals)
plan equal to the gold            executable, never scored     executed and scored
verbs                             EAI's 42 (no PLUGIN/OUT),    every executable verb, any case
                                  case as written (lower:
                                  eai-eval crashes)
objects                           ``name_id`` in the relevant  a node of the scene whose class
                                  objects EAI listed           is the name
relation goals                    the loop stops at the first  every one checked
                                  that holds (at most 1)
action goals                      ``list(set())`` order        the goal file's order
untagged failures (PUTOBJBACK,    eai-eval aborts the run      missing step / hallucination
unsupported verbs)
================================  ===========================  ==============================

What both keep (EAI's definitions, not defects): a step that fails because its effect already
holds is an *additional step*, skipped, and the plan goes on; a missing precondition that held
in an earlier state is a *wrong temporal order*.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Final, TypedDict

from vheval.eai.errors import (
    ADDITIONAL,
    CODE_NAMES,
    MISSING,
    UNSEEN,
    WRONG_ORDER,
    classify,
    held_before,
)
from vheval.eai.parse import ParsedPlan, parse_eai, parse_strict, step_line
from vheval.eai.tasks import EaiTask, dedupe
from vheval.env import EnvGraph, Goal, Simulator
from vheval.program.verbs import ALIASES, ARITY

__all__ = ["EAI_ARITY", "POLICIES", "PlanVerdict", "Policy", "PreparedTask", "evaluate_plan",
           "prepare_task"]

EAI_ARITY: Final[Mapping[str, int]] = {
    **{v: 1 for v in ["DRINK", "EAT", "CUT", "TOUCH", "LOOKAT", "LOOKAT_SHORT", "LOOKAT_MEDIUM", "LOOKAT_LONG", "WATCH", "READ", "TYPE", "PUSH", "PULL", "MOVE", "SQUEEZE", "RINSE", "SCRUB", "WASH", "GRAB", "SWITCHOFF", "SWITCHON", "CLOSE", "FIND", "WALK", "OPEN", "POINTAT", "PUTOBJBACK", "RUN", "SIT", "TURNTO", "WIPE", "PUTON", "PUTOFF", "GREET", "DROP", "LIE"]},
    "SLEEP": 0, "WAKEUP": 0, "STANDUP": 0, "PUTBACK": 2, "PUTIN": 2, "POUR": 2,
}
"""EAI's ``valid_actions`` (eval_utils.py): verb -> number of objects."""

_UNEXECUTABLE: Final = frozenset({"LOOKAT_SHORT", "LOOKAT_LONG"})
VHEVAL_ARITY: Final[Mapping[str, int]] = {
    **{v: n for v, n in ARITY.items() if v not in _UNEXECUTABLE}, **{a: 1 for a in ALIASES}}
"""Verbs the interpreter executes (LOOKAT_SHORT/LONG have no executor in VirtualHome)."""

PARSING: Final = "parsing error"
HALLUCINATION: Final = "hallucination error"
PARAMETER: Final = "parameter error"


@dataclass(frozen=True, slots=True)
class Policy:
    """How one evaluation reads each stage (see the module docstring)."""

    name: str
    parse: Callable[[str], ParsedPlan]
    gold_filter: bool
    gold_shortcut: bool
    arity: Mapping[str, int]
    upper_verbs: bool
    objects_by_scene: bool
    all_edge_goals: bool
    action_goal_set_order: bool
    aborts: bool
    """True: a failure eai-eval cannot tag aborts (recorded as ``crash``)."""


POLICIES: Final[Mapping[str, Policy]] = {
    "compat": Policy("compat", parse_eai, gold_filter=True, gold_shortcut=True,
                     arity=EAI_ARITY, upper_verbs=False, objects_by_scene=False,
                     all_edge_goals=False, action_goal_set_order=True, aborts=True),
    "corrected": Policy("corrected", parse_strict, gold_filter=False, gold_shortcut=False,
                        arity=VHEVAL_ARITY, upper_verbs=True, objects_by_scene=True,
                        all_edge_goals=True, action_goal_set_order=False, aborts=False),
}


@dataclass(frozen=True, slots=True)
class PreparedTask:
    """What evaluating a plan needs, built once per task (no final graph)."""

    file_id: str
    gold_passes: bool
    gold_actions: tuple[str, ...]
    node_goals: tuple[dict[str, Any], ...]
    edge_goals: tuple[dict[str, Any], ...]
    action_goals_eai: tuple[str, ...]
    """In ``list(set(...))`` order: this process's hash seed decides, as in eai-eval."""
    action_goals: tuple[str, ...]
    relevant: Mapping[str, int]
    """EAI's ``relevant_name_to_id``: ``name_id`` -> id."""
    classes: Mapping[int, str]
    """Class name of every initial-state node."""
    graph: EnvGraph
    char: int


def prepare_task(task: EaiTask, char: int = 65) -> PreparedTask:
    """Index a task for evaluation (EAI's character in scene 1 is node 65)."""
    nodes, edges, actions = task.spec.split_goals()
    graph = EnvGraph.from_dict(task.init_graph)
    classes = {n["id"]: n["class_name"] for n in task.init_graph["nodes"]}
    return PreparedTask(
        task.spec.file_id, task.gold_passes, task.gold_actions, tuple(dedupe(nodes)),
        tuple(dedupe(edges)), tuple(set(actions)), tuple(dict.fromkeys(actions)),
        {f"{classes[i]}_{i}": i for i in task.relevant}, classes, graph, char)


@dataclass(frozen=True, slots=True)
class PlanVerdict:
    """One plan's verdict under one policy (EAI's error_info fields plus the tallies)."""

    identifier: str
    counted: bool
    """False: the task is outside the policy's task set (EAI's gold filter)."""
    executable: bool = False
    error_type: str | None = None
    error_action: str | None = None
    actions: Any = None
    """What EAI's error_info stores as ``actions``."""
    in_error_info: bool = True
    """False for EAI's gold shortcut (no error_info entry)."""
    parse_count: int = 0
    runtime: tuple[int, ...] = ()
    """Error codes tallied, in order: every additional step, then the fatal one."""
    scored: bool = False
    """Goals were evaluated (EAI skips them for grammar errors and gold-equal plans)."""
    node_match: int = 0
    edge_match: int = 0
    action_match: int = 0
    success: bool = False
    n_node: int = 0
    n_edge: int = 0
    n_action: int = 0
    crash: str | None = None
    """Why eai-eval would abort the whole run at this plan (compat only)."""
    cause: str | None = None
    """A short note on why the verdict is what it is (for the difference report)."""
    executed: tuple[str, ...] = field(default=())
    """The steps that ran (EAI's ``history_actions``)."""

    def error_info(self) -> dict[str, Any]:
        """The entry eai-eval writes for this plan in error_info.json."""
        return {"executable": self.executable, "actions": self.actions,
                "error_type": self.error_type, "error_action": self.error_action}


class _Totals(TypedDict):
    n_node: int
    n_edge: int
    n_action: int


def _steps_as_dicts(plan: ParsedPlan) -> list[dict[str, list[Any]]]:
    return [{s.verb: list(s.args)} for s in plan.steps or ()]


def _grammar(p: PreparedTask, policy: Policy, steps: list[dict[str, list[Any]]]
             ) -> tuple[str | None, str | None]:
    """(error, crash): hallucination or parameter error, in EAI's order of checks."""
    for d in steps:
        for verb in d:
            v = verb.upper()
            if v not in policy.arity:
                return HALLUCINATION, None
    for d in steps:
        for verb, objs in d.items():
            for i in range(0, len(objs), 2):
                name, ident = objs[i], objs[i + 1]
                if policy.objects_by_scene:
                    nid = _as_id(ident)
                    if nid is None or p.classes.get(nid) != name:
                        return HALLUCINATION, None
                elif f"{name}_{ident}" not in p.relevant:
                    return HALLUCINATION, None
    for d in steps:
        for verb, objs in d.items():
            if "" in objs:
                objs.remove("")
            key = verb.upper() if policy.upper_verbs else verb
            if key not in policy.arity:
                return None, f"KeyError: {verb!r} (a verb that is not upper case)"
            if len(objs) // 2 != policy.arity[key]:
                return PARAMETER, None
    return None, None


def _as_id(value: Any) -> int | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.strip().isdigit():
        return int(value)
    return None


def _lines(p: PreparedTask, policy: Policy, steps: list[dict[str, list[Any]]]) -> list[str]:
    """EAI's ``json_to_action``: ``[VERB] <name> (id)``; a step with 1 or 3+ objects vanishes."""
    out = []
    for d in steps:
        for verb, objs in d.items():
            v = verb.upper() if policy.upper_verbs else verb
            v = ALIASES.get(v, v) if policy.upper_verbs else v
            if len(objs) == 0:
                out.append(f"[{v}]")
            elif len(objs) in (2, 4):
                refs = []
                for i in range(0, len(objs), 2):
                    nid = (_as_id(objs[i + 1]) if policy.objects_by_scene
                           else p.relevant[f"{objs[i]}_{objs[i + 1]}"])
                    assert nid is not None
                    refs.append((str(objs[i]), nid))
                out.append(step_line(v, refs))
    return out


def _score(p: PreparedTask, policy: Policy, g: EnvGraph, executed: Sequence[str]
           ) -> tuple[int, int, int, bool]:
    """(node, edge, action matches, all satisfied) on the reached state."""
    node = sum(1 for x in p.node_goals if x["id"] in g.nodes and x["state"] in g.states(x["id"]))
    edge = 0
    for x in p.edge_goals:
        if g.has_edge(x["from_id"], x["relation_type"], x["to_id"]):
            edge += 1
            if not policy.all_edge_goals:
                break
    if policy.action_goal_set_order:
        action = _eai_action_score(p.action_goals_eai, " ".join(executed))
        n_action = len(p.action_goals_eai)
    else:
        n_action = len(p.action_goals)
        action = 0
        if n_action:  # a Goal with no condition cannot be evaluated: no action goal, no match
            goal = Goal(actions=tuple(tuple(a.upper() for a in x.split("|"))
                                      for x in p.action_goals))
            verbs = [line[1:line.index("]")] for line in executed]
            action = sum(1 for _, ok in goal.evaluate(g, verbs)[2] if ok)
    ok = node == len(p.node_goals) and edge == len(p.edge_goals) and action == n_action
    return node, edge, action, ok


def _eai_action_score(goals: Sequence[str], text: str) -> int:
    """EAI's ``check_order_with_or_score``: goals found in order as substrings, up to the first
    one missing."""
    count, start = 0, 0
    for group in goals:
        for option in group.split("|"):
            option = option.upper().replace(" ", "")
            at = text.find(option, start)
            if at != -1:
                start = at + len(option)
                count += 1
                break
        else:
            break
    return count


def evaluate_plan(p: PreparedTask, text: str, policy: Policy) -> PlanVerdict:
    """One plan's verdict under ``policy`` (never raises for any reply text)."""
    if policy.gold_filter and not p.gold_passes:
        return PlanVerdict(p.file_id, counted=False, in_error_info=False,
                           cause="task dropped by EAI's gold filter")
    n_action = len(p.action_goals_eai if policy.action_goal_set_order else p.action_goals)
    totals: _Totals = {"n_node": len(p.node_goals), "n_edge": len(p.edge_goals),
                       "n_action": n_action}
    parsed = policy.parse(text)
    steps = _steps_as_dicts(parsed)
    if not parsed.ok:
        actions = None if parsed.error == "json" else steps
        return PlanVerdict(p.file_id, True, error_type=PARSING, actions=actions,
                           parse_count=parsed.parse_count, cause=f"parse:{parsed.error}",
                           **totals)
    error, crash = _grammar(p, policy, steps)
    if crash is not None:
        return PlanVerdict(p.file_id, True, crash=crash, cause="crash", **totals)
    if error is not None:
        return PlanVerdict(p.file_id, True, error_type=error, actions=steps,
                           cause=error, **totals)
    lines = _lines(p, policy, steps)
    if policy.gold_shortcut and lines == list(p.gold_actions):
        return PlanVerdict(p.file_id, True, executable=True, actions=lines, in_error_info=False,
                           cause="gold shortcut", **totals)
    return _execute(p, policy, lines, totals)


def _execute(p: PreparedTask, policy: Policy, lines: list[str], totals: _Totals
             ) -> PlanVerdict:
    if not lines:
        return PlanVerdict(p.file_id, True, crash="NameError: no step to run (failed_error_code)",
                           cause="crash", **totals)
    sim = Simulator(p.graph, semantics="vh-current")
    executed: list[str] = []
    changes: list[Any] = []
    runtime: list[int] = []
    fatal: int | None = None
    error_action = None
    for line in lines:
        res = sim.step(line)
        if res.ok:
            executed.append(line)
            changes.append(res.changes)
            continue
        verb = line[1:line.index("]")].upper()
        c = classify(verb, res.message or "", p.char)
        if c is None:
            return PlanVerdict(p.file_id, True, crash=f"vheval: no EAI code for {res.message!r}",
                               cause="crash", **totals)
        code = c.code
        if code == MISSING and held_before(c, _history(p, changes)):
            code = WRONG_ORDER
        if code is None or code == UNSEEN:
            if policy.aborts:
                what = "None" if code is None else str(code)
                return PlanVerdict(p.file_id, True, crash=f"AssertionError: Unknown error code "
                                   f"{what} ({res.message})", cause="crash", **totals)
            code = MISSING if code is None else code
        runtime.append(code)
        if code == ADDITIONAL:
            continue
        fatal, error_action = code, line
        break
    node, edge, action, ok = _score(p, policy, sim.graph, executed)
    if fatal is None:
        return PlanVerdict(p.file_id, True, executable=True, actions=lines,
                           runtime=tuple(runtime), scored=True, node_match=node, edge_match=edge,
                           action_match=action, success=ok, executed=tuple(executed),
                           cause="executed", **totals)
    name = CODE_NAMES[fatal] if fatal != UNSEEN else "hallucination error"
    return PlanVerdict(p.file_id, True, executable=False, error_type=name,
                       error_action=error_action, actions=lines, runtime=tuple(runtime),
                       scored=True, node_match=node, edge_match=edge, action_match=action,
                       success=ok, executed=tuple(executed), cause=name, **totals)


def _history(p: PreparedTask, changes: list[Any]) -> Iterator[EnvGraph]:
    """The initial state, then the state after each step that ran (EAI's history of states),
    as one graph replayed in place."""
    g = p.graph.copy()
    yield g
    for ch in changes:
        g.apply(ch)
        yield g
