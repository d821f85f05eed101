"""Error taxonomy: the categories, and gold-relative classification of a failing program.

Gold-relative categories compare the failing program with the gold program by step *keys*
(verb plus object names, ids ignored) up to the first failing step f:

* ``additional_step``: step f's key does not occur in the gold program;
* ``missing_step``: step f matches gold step j, and some gold step before j occurs neither
  before f nor anywhere later in the program (it was left out);
* ``wrong_order``: step f matches gold step j, and a gold step before j is absent before f but
  occurs later in the program, or the prefix's matched gold steps are out of gold order;
* None: the prefix contains gold's earlier steps in gold order (the failure is not explained by
  the program's steps relative to gold, e.g. a different scene state).
"""

from __future__ import annotations

from typing import Final

from vheval.program.model import Program, Step
from vheval.program.parser import parse_program

__all__ = ["CATEGORIES", "GOLD_CATEGORIES", "gold_relative_category", "step_key"]

GOLD_CATEGORIES: Final = ("missing_step", "wrong_order", "additional_step")

CATEGORIES: Final[dict[str, str]] = {
    "parse_error": "the line is not a step the reference parser accepts",
    "unknown_action": "the verb is not in the action set (or has no executor: LOOKAT_SHORT/LONG)",
    "wrong_arity": "wrong number of object arguments for the verb",
    "hallucinated_object": "the object is not in the scene (no node of that class, or an id "
                           "that is not a graph node)",
    "affordance": "the object lacks the property the verb needs (grabbable, has a switch...)",
    "precondition:not_close": "the character is not close to the object",
    "precondition:not_found": "2019 binding: the object was not walked to/found under this name",
    "precondition:not_holding": "the character does not hold the object",
    "precondition:hands_full": "no free hand",
    "precondition:inside_closed": "the object is inside a closed container",
    "precondition:not_open": "PUTIN into a closed container",
    "precondition:already_in_state": "the object is already in the target state "
                                     "(opening something open, switching on something on...)",
    "precondition:still_on": "opening an appliance that is switched on",
    "precondition:unplugged": "switching on something unplugged",
    "precondition:seated": "walking or sitting while sitting",
    "precondition:lying": "lying down while lying",
    "precondition:not_sitting": "STANDUP/SLEEP/WAKEUP while neither sitting nor lying",
    "precondition:occupied": "too many things on the seat",
    "precondition:not_facing": "LOOKAT/POINTAT/WATCH without facing the object",
    "precondition:other_room": "WATCH from another room",
    "precondition:not_grabbed": "PUTOBJBACK of something never grabbed",
    "precondition:already_grabbed": "vh-current: GRAB of something with a recorded grab",
    "precondition:not_worn": "PUTOFF of clothes not worn",
    "precondition:no_knife": "CUT without holding a knife",
    "precondition:empty_hands": "WIPE without holding anything",
    "precondition:door_closed": "a closed door blocks the walk (vh-dataset)",
    "precondition:no_path": "no door path between the rooms (vh-dataset)",
    "precondition:no_room": "the target or the character is not inside a room",
    "internal_error": "a bug in vheval (never expected; reported, not raised)",
}
"""Every error category with its one-line definition."""


def step_key(step: Step) -> tuple[str, tuple[str, ...]]:
    """Verb and object names: how steps are matched against gold."""
    return step.action, tuple(r.name for r in step.args)


def gold_relative_category(program: Program, gold: Program | str,
                           first_failed: int | None) -> str | None:
    """Classify a failing program against its gold program (definitions in the module doc)."""
    if first_failed is None:
        return None
    if isinstance(gold, str):
        gold = parse_program(gold)
    keys = [step_key(s) for s in program.steps]
    gkeys = [step_key(s) for s in gold.steps]
    if first_failed >= len(keys):
        return "missing_step" if len(keys) < len(gkeys) else None
    failing = keys[first_failed]
    if failing not in gkeys:
        return "additional_step"
    prefix = keys[:first_failed]
    later = keys[first_failed + 1 :]
    remaining = list(prefix)
    j = None
    # gold position of the failing step: the first occurrence not consumed by the prefix
    consumed = list(prefix)
    for idx, k in enumerate(gkeys):
        if k == failing:
            if k in consumed:
                consumed.remove(k)
                continue
            j = idx
            break
    if j is None:
        return "additional_step"
    for k in gkeys[:j]:
        if k in remaining:
            remaining.remove(k)
        elif k in later:
            return "wrong_order"
        else:
            return "missing_step"
    positions = []
    used: list[int] = []
    for k in prefix:
        for idx, gk in enumerate(gkeys[:j]):
            if gk == k and idx not in used:
                used.append(idx)
                positions.append(idx)
                break
    if positions != sorted(positions):
        return "wrong_order"
    return None
