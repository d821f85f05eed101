"""The error taxonomy is closed: every category the executor can produce is defined."""

from __future__ import annotations

import re
from pathlib import Path

from vheval.env import ACTIONS, CATEGORIES, UNSUPPORTED
from vheval.program import ARITY


def test_action_table_covers_the_vocabulary() -> None:
    assert set(ACTIONS) | UNSUPPORTED == set(ARITY)
    assert UNSUPPORTED == {"LOOKAT_SHORT", "LOOKAT_LONG"}
    for spec in ACTIONS.values():
        assert spec.arity == ARITY[spec.verb]


def test_every_category_used_is_defined() -> None:
    used = {chk.category for spec in ACTIONS.values() for chk in spec.checks}
    src = Path(__file__).resolve().parents[2] / "vheval" / "env"
    for name in ("context.py", "preconditions.py", "movement.py", "manipulation.py",
                 "posture.py", "rules.py", "executor.py"):
        used |= set(re.findall(r'Failure\(\s*"([a-z_:]+)"', (src / name).read_text()))
    used |= {"parse_error", "unknown_action", "wrong_arity"}
    assert used - set(CATEGORIES) == set()
    assert {c for c in used if c.startswith("precondition:")} >= {
        "precondition:not_close", "precondition:not_holding", "precondition:hands_full",
        "precondition:inside_closed", "precondition:already_in_state",
        "precondition:not_sitting"}
