"""Open- and closed-loop rollouts of a batch of episodes, producing ``records.jsonl`` lines.

Both modes share one shape: observe -> summarise (SUM) -> predict (APM) -> execute. Model calls go
through :mod:`vheval.pipeline.calls` (cached, guarded, capped), so one bad model output or adapter
exception fails only its episode, with ``failure_stage`` saying where:

- ``summary``: no summary (observation missing/corrupt, SUM raised or returned non-text, the
  adapter's own ``sum:*`` reason such as ``sum:missing_summary``);
- ``action``: no usable action (APM raised, empty or unparsable output, unknown verb, arity,
  the adapter's own ``apm:*`` reason, a step repeated past ``REPEAT_LIMIT``);
- ``execution``: a well-formed step failed in the environment (hallucinated object, affordance,
  precondition...);
- ``None``: every step executed.

See docs/design/pipeline.md for the record schema.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from vheval.errors import VhevalError
from vheval.models.types import ActionRequest, Observation
from vheval.pipeline.cache import cache_key, stable_hash
from vheval.pipeline.calls import Outcome, cached_batch
from vheval.pipeline.inputs import EpisodeInput, Models, episode_fingerprint
from vheval.pipeline.rundir import SCHEMA_VERSION

#: ``(episode_id, env_id, step, graph, state_hash) -> saved path or None``
SaveObservation = Callable[[str, str, int, dict[str, Any], str], "str | None"]

__all__ = [
    "ACTION_ERRORS", "REPEAT_LIMIT", "EpisodeInput", "Models", "SaveObservation",
    "episode_fingerprint",
    "failure_stage", "goal_held_initially",
    "rollout_closed", "rollout_open",
]

#: error categories meaning "the APM gave no usable action" (vs the environment rejecting it)
ACTION_ERRORS = frozenset(
    {"parse_error", "unknown_action", "wrong_arity", "empty_output", "adapter_error:action"}
)
_END = re.compile(r"^\s*\[\s*end\s*\]", re.IGNORECASE)

#: Closed loop: the most times one step may be executed in a row. The next identical prediction
#: is not executed and stops the episode with ``apm:repeated_step`` (stage ``action``): an APM
#: that repeats ``[WALK] <bedroom>`` until ``max_steps`` would otherwise score 100% executed.
#: 3 is the longest run of one step in the official dataset's 518 programs (510 never repeat a
#: step, 7 repeat one twice, 1 three times).
REPEAT_LIMIT = 3


# -- model calls -------------------------------------------------------------------------------


GraphFn = Callable[[], dict[str, Any]]
"""The current state, built only when a model input needs it (cache misses)."""


def _once(build: GraphFn) -> GraphFn:
    memo: list[dict[str, Any]] = []

    def get() -> dict[str, Any]:
        if not memo:
            memo.append(build())
        return memo[0]

    return get


def _summaries(models: Models, items: Sequence[tuple[EpisodeInput, int, GraphFn, str]]
               ) -> list[Outcome]:
    """SUM outputs for ``(input, step, state graph, state hash)`` items."""
    keys = [cache_key(kind="sum", adapter=models.sum_id["describe"],
                      decoding=models.sum_id["decoding"],
                      input_hash=models.sum_input(inp, step, shash))
            for inp, step, _graph, shash in items]

    def make(i: int) -> Observation:
        inp, step, graph_fn, _ = items[i]
        graph = graph_fn()
        if "image" not in models.sum_deps:
            # an input the SUM does not read is not produced (nor can it fail the episode):
            # otherwise a cached or deduplicated output would hide what a fresh call reports
            return Observation(inp.episode.id, step, models.view, None, None, graph)
        image, path = models.source.image(inp.episode.id, step, models.view, graph,
                                          inp.episode.env_id)
        return Observation(inp.episode.id, step, models.view, image, path, graph)

    out = cached_batch(models.summarizer.summarize, keys, make, models.cache,
                       cap=models.cap, adapter=models.summarizer.name)
    return [o if o.text is not None or _own_category(o.category, "sum")
            else Outcome(None, o.error, o.truncated, "adapter_error:summary") for o in out]


def _own_category(category: str | None, kind: str) -> bool:
    """True for a category the stage keeps as is: an input failure (``observation:*``) or the
    adapter's own reason (``sum:*`` for the SUM, ``apm:*`` for the APM)."""
    if category is None:
        return False
    return category.startswith(f"{kind}:") or (kind == "sum" and category.startswith("observation:"))


@dataclass(frozen=True, slots=True)
class _Ask:
    """One APM query before its ``ActionRequest`` (and state graph) is built."""

    inp: EpisodeInput
    summary: str
    history: tuple[str, ...]
    mode: str
    graph: GraphFn
    state_hash: str
    step: int = 0
    """Observation step (the latent coupling re-observes it on a cache miss)."""

    def request(self) -> ActionRequest:
        ep = self.inp.episode
        return ActionRequest(ep.id, ep.env_id, ep.task_title, ep.description, self.summary,
                             self.history, self.mode, self.graph())  # type: ignore[arg-type]


def _actions(models: Models, asks: Sequence[_Ask]) -> list[Outcome]:
    """APM outputs for each query (the request and its graph are built on cache misses only)."""
    if models.latent is not None:
        return _latent_actions(models, asks)
    keys = [cache_key(kind="apm", adapter=models.apm_id["describe"],
                      decoding=models.apm_id["decoding"], input_hash=models.apm_input(ask))
            for ask in asks]
    out = cached_batch(models.predictor.predict, keys, lambda i: asks[i].request(), models.cache,
                       cap=models.cap, adapter=models.predictor.name)
    return [o if o.text is not None or _own_category(o.category, "apm")
            else Outcome(None, o.error, o.truncated, "adapter_error:action") for o in out]


def _latent_actions(models: Models, asks: Sequence[_Ask]) -> list[Outcome]:
    """``--coupling latent``: the APM reads the SUM's projected hidden states, so the output
    depends on the SUM (digest, decoding), the projection and the observation, not only on
    the caption text: the key holds all three (``kind="apm-latent"``)."""
    keys = []
    identity = {"apm": models.apm_id, "sum": models.sum_id, "latent": models.latent.describe()}
    for ask in asks:
        ep = ask.inp.episode
        obs_key = models.source.key(ep.id, ask.step, models.view, ask.state_hash, ep.env_id)
        payload = {
            "episode_id": ep.id, "env_id": ep.env_id, "task_title": ep.task_title,
            "description": ep.description, "summary": ask.summary, "history": list(ask.history),
            "mode": ask.mode, "state": ask.state_hash, "observation": obs_key,
        }
        keys.append(cache_key(kind="apm-latent", adapter=identity,
                              decoding=models.apm_id["decoding"], input_hash=stable_hash(payload)))

    def make(i: int) -> tuple[ActionRequest, Observation]:
        ask = asks[i]
        request = ask.request()
        image, path = models.source.image(ask.inp.episode.id, ask.step, models.view,
                                          request.graph or ask.graph(), ask.inp.episode.env_id)
        return request, Observation(ask.inp.episode.id, ask.step, models.view, image, path,
                                    request.graph)

    out = cached_batch(models.latent.predict, keys, make, models.cache, cap=models.cap,
                       adapter=models.predictor.name)
    return [o if o.text is not None
            else Outcome(None, o.error, o.truncated, "adapter_error:action") for o in out]


def _const(graph: dict[str, Any]) -> GraphFn:
    return lambda: graph


# -- records -----------------------------------------------------------------------------------


def failure_stage(category: str | None, executable: bool) -> str | None:
    """Which stage an episode failed at, from its error category (see the module docstring)."""
    if executable and category is None:
        return None
    if category is None:
        return "execution"
    if category.startswith(("observation:", "sum:")) or category == "adapter_error:summary":
        return "summary"
    if category in ACTION_ERRORS or category.startswith("apm:"):
        return "action"
    return "execution"


def goal_held_initially(inp: EpisodeInput) -> bool | None:
    """Whether the episode's goal already holds in its initial state, before any step (None when
    the goal is unknown). Such an episode is a success for any APM whose program stops at once,
    the empty one included (``noop``): the tables' success floor."""
    if inp.goal is None:
        return None
    from vheval.env.graph import EnvGraph

    held, _gcr, _detail = inp.goal.evaluate(EnvGraph.from_dict(inp.graph,
                                                               require_character=False), [])
    return bool(held)


def _base_record(inp: EpisodeInput, mode: str) -> dict[str, Any]:
    from vheval.program import format_program

    ep = inp.episode
    return {
        "schema_version": SCHEMA_VERSION,
        "episode_id": ep.id,
        "env_id": ep.env_id,
        "seed": inp.seed,
        "split": ep.split,
        "seen_in_training": inp.seen_in_training,
        "task_title": ep.task_title,
        "mode": mode,
        "summary": None,
        "reference_summary": inp.reference_summaries[0] if inp.reference_summaries else "",
        "reference_summaries": list(inp.reference_summaries),
        "reference_source": inp.reference_source,
        "predicted_program": "",
        "gold_program": format_program(inp.gold).rstrip("\n"),
        "steps": [],
        "executable": False,
        "first_failed_step": None,
        "exec_rate": 0.0,
        "success": None if inp.goal is None else False,
        "gcr": None if inp.goal is None else 0.0,
        "goal_held_initially": goal_held_initially(inp),
        "error_category": None,
        "error": None,
        "gold_error_category": None,
        "failure_stage": None,
        "observation": None,
        "output_truncated": False,
    }


def _fail(rec: dict[str, Any], outcome: Outcome) -> dict[str, Any]:
    rec["error_category"] = outcome.category or "adapter_error"
    rec["error"] = outcome.error
    rec["failure_stage"] = failure_stage(rec["error_category"], False)
    return rec


def _step_json(sr: Any, index: int | None = None) -> dict[str, Any]:
    """A ``StepResult`` as a records.jsonl ``steps`` entry."""
    entry = dict(sr.to_json())
    if index is not None:
        entry["index"] = index
    entry["failure_stage"] = None if entry.get("ok") else failure_stage(
        entry.get("error_category"), False)
    return entry


# -- open loop ---------------------------------------------------------------------------------


def rollout_open(
    models: Models,
    batch: Sequence[EpisodeInput],
    *,
    semantics: str,
    equivalence: Any = None,
    save_observation: SaveObservation | None = None,
    id_mode: str = "class",
) -> list[dict[str, Any]]:
    """One observation of the initial state -> one summary -> a whole program -> execute."""
    from vheval.env import execute
    from vheval.program import parse_program

    records = [_base_record(inp, "open") for inp in batch]
    if save_observation is not None:
        for inp, rec in zip(batch, records, strict=True):
            rec["observation"] = save_observation(inp.episode.id, inp.episode.env_id, 0,
                                                  inp.graph, inp.state_hash)
    sums = _summaries(models, [(inp, 0, _const(inp.graph), inp.state_hash) for inp in batch])
    todo: list[int] = []
    for i, outcome in enumerate(sums):
        if outcome.text is None:
            _fail(records[i], outcome)
        else:
            records[i]["summary"] = outcome.text
            records[i]["output_truncated"] |= outcome.truncated
            todo.append(i)
    asks = [_Ask(batch[i], sums[i].text or "", (), "program", _const(batch[i].graph),
                 batch[i].state_hash) for i in todo]
    acts = _actions(models, asks)
    for i, outcome in zip(todo, acts, strict=True):
        rec, inp = records[i], batch[i]
        if outcome.text is None:
            _fail(rec, outcome)
            continue
        rec["predicted_program"] = outcome.text
        rec["output_truncated"] |= outcome.truncated
        program = parse_program(outcome.text)
        try:
            result = execute(program, inp.graph, semantics=semantics, goal=inp.goal,
                             gold=inp.gold, equivalence=equivalence, id_mode=id_mode)
        except VhevalError as exc:  # a graph the interpreter rejects: this episode only
            _fail(rec, Outcome(None, str(exc), category="graph_error"))
            continue
        rec["steps"] = [_step_json(sr) for sr in result.steps]
        if result.traceback is not None:  # internal_error: never scored without its trace
            rec["traceback"] = result.traceback
        executable, category = bool(result.executable), result.error_category
        if program.n_steps == 0:
            # VirtualHome calls an empty program executable; an APM that produced no step has
            # failed at the action stage, so it must not score as executable here
            executable = False
            category = "empty_output" if not outcome.text.strip() else "parse_error"
        rec.update({
            "executable": executable,
            "first_failed_step": result.first_failed_step if program.n_steps else 0,
            "exec_rate": float(result.exec_rate),
            "success": result.success,
            "gcr": result.gcr,
            "error_category": None if executable else category,
            "gold_error_category": getattr(result, "gold_category", None),
            "error": None if executable and program.n_steps else (
                result.error or "the APM output holds no program step"),
        })
        rec["failure_stage"] = failure_stage(rec["error_category"], rec["executable"])
    return records


# -- closed loop -------------------------------------------------------------------------------


@dataclass(slots=True)
class _Live:
    inp: EpisodeInput
    record: dict[str, Any]
    sim: Any
    history: list[str] = field(default_factory=list)
    """Canonical lines of the steps executed so far (the APM's history)."""
    attempted: list[str] = field(default_factory=list)
    """Canonical lines of every step given to the simulator (the predicted program)."""
    done: bool = False


def rollout_closed(
    models: Models,
    batch: Sequence[EpisodeInput],
    *,
    semantics: str,
    max_steps: int,
    equivalence: Any = None,
    save_observation: SaveObservation | None = None,
    id_mode: str = "class",
) -> list[dict[str, Any]]:
    """Step by step: observe the current state, summarise, predict the next action, execute it.

    An episode stops at its first failure, at ``[END]`` (or an empty output), after
    ``max_steps`` actions, as soon as its goal holds, or (``apm:repeated_step``) when the APM
    predicts a step it has just executed :data:`REPEAT_LIMIT` times in a row. All live episodes
    advance in lockstep so every model call is batched.
    """
    from vheval.env import Simulator
    from vheval.program import format_step, parse_program

    eq_hash = None if equivalence is None else stable_hash(
        {k: list(v) for k, v in sorted(dict(equivalence).items())})
    live: list[_Live] = []
    for inp in batch:
        rec = _base_record(inp, "closed")
        try:
            sim = Simulator(inp.graph, semantics=semantics, equivalence=equivalence,
                            id_mode=id_mode)
        except VhevalError as exc:  # a graph the interpreter rejects: this episode only
            _fail(rec, Outcome(None, str(exc), category="graph_error"))
            live.append(_Live(inp, rec, None, done=True))
            continue
        live.append(_Live(inp, rec, sim))
    for lv in live:
        if lv.sim is None:
            continue
        lv.record["executable"] = True
        if save_observation is not None:
            lv.record["observation"] = save_observation(
                lv.inp.episode.id, lv.inp.episode.env_id, 0, lv.inp.graph, lv.inp.state_hash)
    for t in range(max_steps):
        active = [lv for lv in live if not lv.done]
        if not active:
            break
        states: list[tuple[EpisodeInput, int, GraphFn, str]] = []
        for lv in active:
            if t == 0:
                states.append((lv.inp, t, _const(lv.inp.graph), lv.inp.state_hash))
            else:
                # the simulator is deterministic: the state after the executed steps is named
                # by them, so a cached step needs neither the graph copy nor its hash
                key = {"init": lv.inp.state_hash, "semantics": semantics,
                       "equivalence": eq_hash, "executed": lv.history}
                if id_mode != "class":  # the default keeps earlier cache keys
                    key["id_mode"] = id_mode
                shash = stable_hash(key)
                states.append((lv.inp, t, _once(lv.sim.graph_dict), shash))
        sums = _summaries(models, states)
        asking: list[tuple[_Live, str, GraphFn, str]] = []
        for lv, (_, _, graph, shash), outcome in zip(active, states, sums, strict=True):
            if outcome.text is None:
                _stop_failed(lv, outcome.category or "adapter_error:summary", outcome.error, t,
                             summary=None)
                continue
            if t == 0:
                lv.record["summary"] = outcome.text
            lv.record["output_truncated"] |= outcome.truncated
            asking.append((lv, outcome.text, graph, shash))
        asks = [_Ask(lv.inp, summary, tuple(lv.history), "next_step", graph, shash, t)
                for lv, summary, graph, shash in asking]
        acts = _actions(models, asks)
        for (lv, summary, _graph, _), outcome in zip(asking, acts, strict=True):
            if outcome.text is None:
                _stop_failed(lv, outcome.category or "adapter_error:action", outcome.error, t,
                             summary=summary)
                continue
            lv.record["output_truncated"] |= outcome.truncated
            text = outcome.text
            if not text.strip() or _END.match(text):
                lv.done = True
                continue
            program = parse_program(text)
            if not program.steps:
                problem = program.first_fatal
                category = problem.category if problem is not None else "parse_error"
                reason = problem.reason if problem is not None else "no step in the output"
                _stop_failed(lv, category, reason, t, summary=summary, text=text[:200])
                continue
            step = program.steps[0]
            line = format_step(step)
            if lv.history[-REPEAT_LIMIT:] == [line] * REPEAT_LIMIT:
                lv.attempted.append(line)
                _stop_failed(lv, "apm:repeated_step",
                             f"the APM predicted {line!r} after executing it {REPEAT_LIMIT} times "
                             f"in a row (the limit, REPEAT_LIMIT = {REPEAT_LIMIT})", t,
                             summary=summary, text=line)
                continue
            sr = lv.sim.step(step)
            lv.attempted.append(line)
            entry = _step_json(sr, t)
            entry["text"] = line
            entry["summary"] = summary
            lv.record["steps"].append(entry)
            if not sr.ok:
                _stop_failed(lv, sr.error_category or "execution_error", sr.message, t,
                             summary=summary, logged=True)
                continue
            lv.history.append(line)
            if lv.inp.goal is not None:
                success, _gcr = lv.sim.goal_status(lv.inp.goal)
                if success:
                    lv.done = True
    records = []
    for lv in live:
        rec = lv.record
        if lv.sim is None:
            records.append(rec)
            continue
        n_steps = len(rec["steps"])
        n_ok = sum(1 for s in rec["steps"] if s["ok"])
        rec["predicted_program"] = "\n".join(lv.attempted)
        rec["exec_rate"] = n_ok / n_steps if n_steps else 0.0
        if rec["error_category"] is None and n_steps == 0:
            rec["executable"] = False
            rec["error_category"] = "empty_output"
            rec["error"] = "the APM ended the episode before any step"
        if lv.inp.goal is not None:
            success, gcr = lv.sim.goal_status(lv.inp.goal)
            rec["success"], rec["gcr"] = bool(success), gcr
        rec["failure_stage"] = failure_stage(rec["error_category"], rec["executable"])
        records.append(rec)
    return records


def _stop_failed(lv: _Live, category: str, error: str | None, t: int, *, summary: str | None,
                 text: str = "", logged: bool = False) -> None:
    rec = lv.record
    if not logged:
        rec["steps"].append({"index": t, "text": text, "ok": False, "error_category": category,
                             "error": error, "failure_stage": failure_stage(category, False),
                             "summary": summary})
    rec["executable"] = False
    rec["first_failed_step"] = t
    rec["error_category"] = category
    rec["error"] = error
    lv.done = True
