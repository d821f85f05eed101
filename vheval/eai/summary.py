"""EAI's ``summary.json`` and ``error_info.json`` from plan verdicts (its keys, its rounding).

Rates are percentages over the plans the policy counts (``program_num``); goal rates over the
goals of those plans. eai-eval rounds every figure to 4 decimals except the execution success
rate (1 decimal); a zero denominator is a ``ZeroDivisionError`` there, reported here as why the
run aborts.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from vheval.eai.errors import ADDITIONAL, AFFORDANCE, MISSING, WRONG_ORDER
from vheval.eai.evaluate import HALLUCINATION, PARAMETER, PlanVerdict

__all__ = ["ModelResult", "summarise"]


@dataclass(frozen=True, slots=True)
class ModelResult:
    """One model's evaluation under one policy."""

    model: str
    summary: dict[str, Any] | None
    """EAI's summary.json (None when the run aborts)."""
    error_info: dict[str, Any]
    crash: str | None
    """Why eai-eval aborts on this model (the plan and the exception), else None."""
    counts: dict[str, int]
    """The raw tallies behind the rates."""


def _pct(n: int, d: int, digits: int = 4) -> float | None:
    return None if d == 0 else round(100.0 * n / d, digits)


def summarise(model: str, verdicts: Sequence[PlanVerdict], *, zero_rates: bool = False
              ) -> ModelResult:
    """Fold a model's verdicts (in file order) into EAI's two files.

    ``zero_rates``: a rate over nothing is ``null`` (vheval's corrected files) instead of
    eai-eval's ZeroDivisionError (reported as the run's crash)."""
    for v in verdicts:
        if v.crash is not None:
            return ModelResult(model, None, {}, f"plan {v.identifier}: {v.crash}", {})
    counted = [v for v in verdicts if v.counted]
    codes = [c for v in counted for c in v.runtime]
    c = {
        "programs": len(counted),
        "parsing": sum(v.parse_count for v in counted),
        "hallucination": sum(v.error_type == HALLUCINATION for v in counted),
        "parameter": sum(v.error_type == PARAMETER for v in counted),
        "executable": sum(v.executable for v in counted),
        "success": sum(v.success for v in counted),
        "node_match": sum(v.node_match for v in counted),
        "edge_match": sum(v.edge_match for v in counted),
        "action_match": sum(v.action_match for v in counted),
        "node_goals": sum(v.n_node for v in counted),
        "edge_goals": sum(v.n_edge for v in counted),
        "action_goals": sum(v.n_action for v in counted),
        "wrong_order": codes.count(WRONG_ORDER),
        "missing_step": codes.count(MISSING),
        "affordance": codes.count(AFFORDANCE),
        "additional_step": codes.count(ADDITIONAL),
    }
    error_info = {v.identifier: v.error_info() for v in counted if v.in_error_info}
    n = c["programs"]
    goals = c["node_goals"] + c["edge_goals"] + c["action_goals"]
    for what, d in (("plans", n), ("state goals", c["node_goals"]),
                    ("relation goals", c["edge_goals"]), ("action goals", c["action_goals"])):
        if d == 0 and not zero_rates:
            return ModelResult(model, None, error_info,
                               f"ZeroDivisionError: no {what} in the counted tasks", c)
    matched = c["node_match"] + c["edge_match"] + c["action_match"]
    summary = {
        "goal_evaluation": {
            "task_success_rate": _pct(c["success"], n),
            "state_goal": _pct(c["node_match"], c["node_goals"]),
            "relation_goal": _pct(c["edge_match"], c["edge_goals"]),
            "action_goal": _pct(c["action_match"], c["action_goals"]),
            "total_goal": _pct(matched, goals),
        },
        "trajectory_evaluation": {
            "execution_success_rate": _pct(c["executable"], n, 1),
            "grammar_error": {
                "parsing": _pct(c["parsing"], n),
                "hallucination": _pct(c["hallucination"], n),
                "predicate_argument_number": _pct(c["parameter"], n),
            },
            "runtime_error": {
                "wrong_order": _pct(c["wrong_order"], n),
                "missing_step": _pct(c["missing_step"], n),
                "affordance_error": _pct(c["affordance"], n),
                "additional_step": _pct(c["additional_step"], n),
            },
        },
    }
    return ModelResult(model, summary, error_info, None, c)
