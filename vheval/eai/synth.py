"""LLM-style plans generated from the gold programs, for verdict tests and ``vheval bench eai``.

Each kind perturbs a task's gold plan the way LLM replies go wrong (seeded per task and kind),
and writes it in EAI's reply format (a JSON object with one repeated key per step). The first
nine are the kinds of the side-by-side study (FINDINGS.md); the rest add LLM noise, long plans,
ids as strings, unicode and zero-argument steps. ``lower_verb`` makes eai-eval crash (kept out of
:data:`BENCH_KINDS`).
"""

from __future__ import annotations

import json
import random
import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Final

__all__ = ["BENCH_KINDS", "KINDS", "Step", "gold_steps", "plan_text", "synthesize",
           "write_outputs"]

Step = tuple[str, list[Any]]
_LINE = re.compile(r"<([^>]*)> \((\d+)\)")
_SAFE_VERBS: Final = ("WALK", "FIND", "GRAB", "OPEN", "CLOSE", "SWITCHON", "SWITCHOFF",
                      "TURNTO", "LOOKAT", "TOUCH", "PUSH", "PULL", "DRINK", "READ", "WASH",
                      "WIPE", "SIT", "LIE", "WATCH", "TYPE", "RUN", "POINTAT", "DROP")


def gold_steps(gold_actions: Sequence[str]) -> list[Step]:
    """``[VERB] <name> (id) ...`` lines as (verb, [name, id, ...]) steps."""
    out: list[Step] = []
    for line in gold_actions:
        verb = line[1:line.index("]")]
        args: list[Any] = []
        for name, num in _LINE.findall(line):
            args += [name, int(num)]
        out.append((verb, args))
    return out


def plan_text(steps: Sequence[Step]) -> str:
    """The reply: ``{"WALK": ["kitchen", 205], "WALK": [...], ...}`` (keys repeat)."""
    body = ", ".join(f"{json.dumps(v, ensure_ascii=False)}: {json.dumps(a, ensure_ascii=False)}"
                     for v, a in steps)
    return "{" + body + "}"


Kind = Callable[[list[Step], random.Random, Mapping[str, Any]], str]


def _gold(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    return plan_text(s)


def _drop(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    if len(s) > 1:
        del s[r.randrange(len(s))]
    return plan_text(s)


def _swap(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    if len(s) > 1:
        i = r.randrange(len(s) - 1)
        s[i], s[i + 1] = s[i + 1], s[i]
    return plan_text(s)


def _extra(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    # a repeated PUTOBJBACK fails with no EAI error type, which aborts eai-eval's whole run
    i = r.choice([k for k, (v, _) in enumerate(s) if v != "PUTOBJBACK"] or [0])
    s.insert(r.randrange(i, len(s)) + 1, (s[i][0], list(s[i][1])))
    return plan_text(s)


def _unseen(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    others = ctx["others"]
    with_obj = [k for k, (_, a) in enumerate(s) if a]
    if with_obj and others:
        k = r.choice(with_obj)
        name, nid = r.choice(others)
        s[k] = (s[k][0], [name, nid, *s[k][1][2:]])
    return plan_text(s)


def _wrong_id(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    with_obj = [k for k, (_, a) in enumerate(s) if a]
    if with_obj:
        k = r.choice(with_obj)
        s[k] = (s[k][0], [s[k][1][0], s[k][1][1] + r.choice((1, 7, 1000)), *s[k][1][2:]])
    return plan_text(s)


def _wrong_verb(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    ones = [k for k, (_, a) in enumerate(s) if len(a) == 2]
    if ones:
        k = r.choice(ones)
        s[k] = (r.choice([v for v in _SAFE_VERBS if v != s[k][0]]), s[k][1])
    return plan_text(s)


def _malformed(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    text = plan_text(s)
    return text[: r.randrange(1, max(2, len(text) - 1))]


def _empty(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    return r.choice(("", "{}", "I am sorry, I cannot produce a plan."))


def _noise(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    text = plan_text(s).replace(", \"", ",\n  \"")
    return r.choice((f"```json\n{text}\n```", f"Here is the plan:\n{text}\nDone.",
                     text.replace('"', "'"), f"```\n{text}\n```", f"  {text}  "))


def _long(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    body = list(s)
    for _ in range(r.randint(2, 4)):
        body += [(v, list(a)) for v, a in s]
    return plan_text(body)


def _string_ids(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    return plan_text([(v, [str(x) if isinstance(x, int) else x for x in a]) for v, a in s])


def _unicode(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    k = r.randrange(len(s) + 1)
    s.insert(k, (r.choice(("ПРОЙТИ", "走る", "WALK")), ["café_é", 1]))
    return "Voilà — le plan ✓\n" + plan_text(s)


def _zero_arg(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    s.insert(r.randrange(len(s) + 1), (r.choice(("STANDUP", "SLEEP", "WAKEUP")), []))
    return plan_text(s)


def _lower_verb(s: list[Step], r: random.Random, ctx: Mapping[str, Any]) -> str:
    k = r.randrange(len(s))
    s[k] = (s[k][0].lower(), s[k][1])
    return plan_text(s)


KINDS: Final[Mapping[str, Kind]] = {
    "gold": _gold, "drop": _drop, "swap": _swap, "extra": _extra, "unseen": _unseen,
    "wrong_id": _wrong_id, "wrong_verb": _wrong_verb, "malformed": _malformed, "empty": _empty,
    "noise": _noise, "long": _long, "string_ids": _string_ids, "unicode": _unicode,
    "zero_arg": _zero_arg, "lower_verb": _lower_verb,
}
BENCH_KINDS: Final = ("gold", "drop", "swap", "extra", "unseen", "wrong_id", "wrong_verb",
                      "malformed", "empty")


def synthesize(kind: str, file_id: str, gold_actions: Sequence[str],
               others: Sequence[tuple[str, int]], seed: int = 0) -> str:
    """One reply of ``kind`` for a task (deterministic in kind, task and seed)."""
    r = random.Random(f"{seed}:{kind}:{file_id}")
    steps = gold_steps(gold_actions)
    if not steps:
        return ""
    return KINDS[kind](steps, r, {"others": list(others)})


def write_outputs(root: Path, kind: str, records: Sequence[dict[str, str]]) -> Path:
    """``root/virtualhome/action_sequencing/<kind>_outputs.json`` (EAI's input layout)."""
    d = root / "virtualhome" / "action_sequencing"
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{kind}_outputs.json"
    path.write_text(json.dumps(list(records), indent=2, ensure_ascii=False), encoding="utf-8")
    return path


def suite(tasks: Any, kinds: Sequence[str], seed: int = 0) -> dict[str, list[dict[str, str]]]:
    """Replies of every kind for every task of an :func:`~vheval.eai.tasks.iter_tasks` stream,
    in the goal file's order of the stream."""
    out: dict[str, list[dict[str, str]]] = {k: [] for k in kinds}
    for t in tasks:
        relevant = t.relevant
        others = [(n["class_name"], n["id"]) for n in t.init_graph["nodes"]
                  if n["id"] not in relevant]
        for k in kinds:
            out[k].append({"identifier": t.spec.file_id,
                           "llm_output": synthesize(k, t.spec.file_id, t.gold_actions, others,
                                                    seed)})
    return out
