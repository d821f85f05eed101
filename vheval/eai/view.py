"""The terminal table of ``vheval eai evaluate``: EAI's figures and vheval's, side by side."""

from __future__ import annotations

from typing import Any

from rich.table import Table
from rich.text import Text

from vheval.eai.runner import Evaluation

__all__ = ["side_by_side"]

_COLUMNS = (("task success", ("goal_evaluation", "task_success_rate")),
            ("executable", ("trajectory_evaluation", "execution_success_rate")),
            ("total goal", ("goal_evaluation", "total_goal")))


def _get(summary: dict[str, Any] | None, path: tuple[str, str]) -> str:
    if summary is None:
        return "aborts"
    value = summary[path[0]][path[1]]
    return "-" if value is None else f"{value:.1f}"


def side_by_side(ev: Evaluation) -> Table:
    """One row per model: tasks counted and the headline rates of both evaluations (%)."""
    t = Table(title="EAI action sequencing: eai-eval 1.0.5 (reproduced) | vheval corrected")
    t.add_column("model")
    for label in ("EAI tasks", *(f"EAI {c}" for c, _ in _COLUMNS), "vheval tasks",
                  *(f"vheval {c}" for c, _ in _COLUMNS), "plans differing"):
        t.add_column(label, justify="right")
    for m in ev.models:
        a, b = ev.results["compat"][m.model], ev.results["corrected"][m.model]
        n_diff = sum(1 for x, y in zip(ev.verdicts["compat"][m.model],
                                       ev.verdicts["corrected"][m.model], strict=True)
                     if (x.counted, x.executable, x.error_type, x.success)
                     != (y.counted, y.executable, y.error_type, y.success))
        t.add_row(Text(m.model),
                  str(a.counts.get("programs", "-")), *(_get(a.summary, p) for _, p in _COLUMNS),
                  str(b.counts.get("programs", "-")), *(_get(b.summary, p) for _, p in _COLUMNS),
                  str(n_diff))
    return t
