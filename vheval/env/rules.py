"""The effect registry: the action table's ``effect`` names -> functions, by verb family.

Families (each its own module): :mod:`~vheval.env.movement` (WALK/RUN/FIND),
:mod:`~vheval.env.manipulation` (GRAB, PUT*, DROP, PUTON/PUTOFF, POUR),
:mod:`~vheval.env.posture` (state swaps, cleaning, SIT/LIE/STANDUP, TURNTO); the checks are
:mod:`~vheval.env.preconditions`; the step context :mod:`~vheval.env.context`; the reference's set order
:mod:`~vheval.env.refsets`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from vheval.env import manipulation, posture
from vheval.env.actions import ActionSpec
from vheval.env.context import Failure, StepContext
from vheval.env.movement import find_effect, only_find_case, walk_check, walk_effect
from vheval.env.preconditions import PREDICATES, run_checks

__all__ = ["EFFECTS", "PREDICATES", "Failure", "StepContext", "find_effect", "only_find_case",
           "run_checks", "walk_check", "walk_effect"]

Effect = Callable[[StepContext, ActionSpec], None]


def no_effect(ctx: StepContext, spec: ActionSpec) -> None:
    """Verbs that only check (LOOKAT, TOUCH, DRINK, ...): the state does not change."""


EFFECTS: Final[dict[str, Effect]] = {
    "none": no_effect,
    "grab": manipulation.grab,
    "put": manipulation.put,
    "drop": manipulation.drop,
    "puton": manipulation.puton,
    "putoff": manipulation.putoff,
    "pour": manipulation.pour,
    "swap_states": posture.swap_states,
    "clean": posture.clean,
    "sit": posture.sit,
    "lie": posture.lie,
    "standup": posture.standup,
    "turnto": posture.turnto,
}
"""Effect name (``ActionSpec.effect``) -> function."""
