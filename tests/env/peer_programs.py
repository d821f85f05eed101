"""Generated programs for the side-by-side check against the peer executor (seeded, no data
beyond the shared files): retargeted to the seven scenes (trimmed and full graphs), splices,
random verbs and objects, long programs (100-300 steps) and the text noise language models emit.
Every program is written the way EAI writes ids, ``<name> (node_id)``."""

from __future__ import annotations

import random
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

from vheval.env import EnvGraph, ground_program
from vheval.program import parse_program
from vheval.program.verbs import ARITY

__all__ = ["KINDS", "generate"]

KINDS = ("retargeted", "splice", "random", "long", "noise", "grab_drop")


def _line(verb: str, refs: Sequence[tuple[str, int]]) -> str:
    return " ".join([f"[{verb}]"] + [f"<{n}> ({i})" for n, i in refs])


def retarget(text: str, g: EnvGraph, equivalence: Mapping[str, Sequence[str]] | None
             ) -> list[str] | None:
    """A scene-1 program grounded by class into ``g``, in node-id form (None: hallucinated)."""
    gr = ground_program(parse_program(text), g, equivalence=equivalence, keep_graph_ids=False)
    if not gr.ok:
        return None
    return [_line(s.action, [(r.name, r.graph_id if r.graph_id is not None else -1)
                             for r in s.args]) for s in gr.program.steps]


def _random_program(rng: random.Random, g: EnvGraph, n: int) -> list[str]:
    verbs = sorted(ARITY)
    nodes = [(node.class_name, nid) for nid, node in g.nodes.items()]
    rooms = [(g.nodes[r].class_name, r) for r in g.rooms()]
    out = []
    for _ in range(n):
        verb = rng.choice(verbs)
        if rng.random() < 0.3:
            verb = rng.choice(("WALK", "FIND", "GRAB", "OPEN", "SWITCHON", "PUTBACK", "SIT"))
        arity = ARITY[verb]
        if rng.random() < 0.05:
            arity = rng.choice((0, 1, 2))
        if verb == "WALK" and rng.random() < 0.4:
            refs = [rng.choice(rooms)]
        else:
            refs = [rng.choice(nodes) for _ in range(arity)]
        out.append(_line(verb, refs))
    return out


def _grab_drop(rng: random.Random, g: EnvGraph) -> list[str]:
    """Carry grabbable objects between rooms, drop them, walk back and look: exercises grab
    origins, objects inside two rooms and room lookups (the set-order places)."""
    grabbable = [(n.class_name, i) for i, n in g.nodes.items() if "GRABBABLE" in n.properties]
    lookable = [(n.class_name, i) for i, n in g.nodes.items() if "LOOKABLE" in n.properties]
    rooms = [(g.nodes[r].class_name, r) for r in g.rooms()]
    floors = [(n.class_name, i) for i, n in g.nodes.items() if n.class_name == "floor"]
    out: list[str] = []
    for _ in range(rng.randint(1, 3)):
        obj = rng.choice(grabbable)
        out += [_line("WALK", [obj]), _line("GRAB", [obj])]
        out.append(_line("WALK", [rng.choice(floors or rooms)]))
        out += [_line("DROP", [obj]), _line("WALK", [obj])]
    if lookable:
        look = rng.choice(lookable)
        out += [_line("TURNTO", [look]), _line("WATCH", [look])]
    return out


_NOISE = (
    lambda rng, s: s.lower(),
    lambda rng, s: s.replace("[", "[ ", 1).replace("]", " ]", 1),
    lambda rng, s: f"{rng.randint(1, 30)}. {s}",
    lambda rng, s: f"- {s}",
    lambda rng, s: s + ".",
    lambda rng, s: s.replace("_", " "),
    lambda rng, s: s.replace(")", "", 1),
    lambda rng, s: s.replace("(", "(0", 1),
    lambda rng, s: s.replace("(", "( ", 1).replace(")", " )", 1),
    lambda rng, s: s.replace("(", "(-", 1),
    lambda rng, s: s.replace(")", "9999999)", 1),
    lambda rng, s: f"Step {rng.randint(1, 9)}: {s}",
    lambda rng, s: f"# {s}",
    lambda rng, s: s + "\n" + s,
    lambda rng, s: s.replace("<", "<é", 1),
    lambda rng, s: s.replace("]", "]", 1).replace("[", "[[", 1),
    lambda rng, s: s.upper(),
    lambda rng, s: s + " <extra> (1)",
    lambda rng, s: s.split("<")[0],
    lambda rng, s: "\t" + s + "  ",
)


def _noisy(rng: random.Random, lines: list[str]) -> list[str]:
    out = []
    for s in lines:
        if rng.random() < 0.25:
            s = rng.choice(_NOISE)(rng, s)
        out.append(s)
        if rng.random() < 0.05:
            out.append(rng.choice(("", "Sure! Here is the plan:", "```", "[END]", "WALK kitchen")))
    return out


def generate(texts: Sequence[str], graphs: Mapping[str, EnvGraph],
             equivalence: Mapping[str, Sequence[str]] | None, *, n_per_kind: int,
             seed: int = 0, kinds: Sequence[str] = KINDS) -> Iterator[tuple[str, str, str]]:
    """``(kind, graph name, program text)`` for ``n_per_kind`` programs of each of ``kinds``."""
    rng = random.Random(seed)
    names = sorted(graphs)
    pool: dict[str, list[list[str]]] = {}

    def grounded(name: str) -> list[list[str]]:
        if name not in pool:
            got = (retarget(t, graphs[name], equivalence) for t in texts)
            pool[name] = [p for p in got if p]
        return pool[name]

    for kind in kinds:
        made = 0
        while made < n_per_kind:
            name = rng.choice(names)
            progs = grounded(name)
            if kind == "random":
                lines = _random_program(rng, graphs[name], rng.randint(1, 25))
            elif kind == "grab_drop":
                lines = _grab_drop(rng, graphs[name])
            elif not progs:
                continue
            elif kind == "retargeted":
                lines = list(rng.choice(progs))
            elif kind == "splice":
                a, b = rng.choice(progs), rng.choice(progs)
                lines = a[: rng.randint(0, len(a))] + b[rng.randint(0, len(b)):]
            elif kind == "long":
                lines = []
                target = rng.randint(100, 300)
                while len(lines) < target:
                    part = rng.choice(progs)
                    lines += part
                    if any(x.startswith(("[SIT]", "[LIE]")) for x in part):
                        lines.append("[STANDUP]")  # so the next part can walk again
                lines = lines[:target]
            else:
                lines = _noisy(rng, list(rng.choice(progs)))
            made += 1
            yield kind, name, "\n".join(lines)


def load_graphs(example_graphs: Any) -> dict[str, EnvGraph]:
    """The 14 example graphs (TrimmedTestScene1-7, TestScene1-7) by file stem."""
    import json

    out = {}
    for path in sorted(example_graphs.glob("*TestScene*_graph.json")):
        out[path.stem] = json.loads(path.read_text())
    return out
