"""Execution results: per-step verdicts, program verdict, the final state on demand."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from vheval.env.graph import Change, EnvGraph

__all__ = ["ExecutionResult", "StepResult"]


@dataclass(frozen=True, slots=True)
class StepResult:
    """The verdict of one attempted step."""

    index: int
    """0-based step index."""
    text: str
    """The step as the reference prints it (``[GRAB] <cup> (12) [3]``)."""
    ok: bool
    """True when the step produced a state."""
    error_category: str | None = None
    """Taxonomy category when it failed."""
    message: str | None = None
    """Why it failed, or a non-fatal note the reference records (``... is still on``)."""
    changes: tuple[Change, ...] = ()
    """The step's state delta (journal entries): the per-step history without graph copies."""
    node_ids: tuple[int | None, ...] = ()
    """Graph node each argument resolved to (None when unresolved)."""

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (records.jsonl ``steps`` entries)."""
        return {"index": self.index, "text": self.text, "ok": self.ok,
                "error_category": self.error_category, "error": self.message}


@dataclass(frozen=True, slots=True)
class ExecutionResult:
    """The verdict of one program run from one initial state."""

    executable: bool
    """True when every step ran (an empty program is executable)."""
    first_failed_step: int | None
    """0-based index over parsed (candidate) steps of the first failure; None if executable."""
    error_category: str | None
    """Category of the first failure."""
    error: str | None
    """The reference-style error string (messages of the run joined by ``,``)."""
    n_steps: int
    """Number of steps (candidate step lines for parsed text)."""
    n_executed: int
    """Steps that ran before the first failure (0 when the program does not parse)."""
    exec_rate: float
    """n_executed / n_steps (0.0 for an empty program)."""
    success: bool | None
    """Every goal condition holds at the end (None without a goal)."""
    gcr: float | None
    """Fraction of goal conditions that hold (None without a goal)."""
    steps: tuple[StepResult, ...]
    """Per attempted step, in order (the failing one last)."""
    semantics: str = "vh-dataset"
    """Profile used."""
    id_mode: str = "node"
    """How bare ``(N)`` ids were read (``node`` / ``class``, see ``vheval.env.semantics``)."""
    traceback: str | None = None
    """For ``internal_error`` only: the traceback, so a bug is never scored without trace."""
    warnings: tuple[str, ...] = ()
    """Grounding warnings (name/class disagreements...)."""
    gold_category: str | None = None
    """Gold-relative category (missing_step/wrong_order/additional_step) when a gold was given."""
    goal_detail: tuple[tuple[str, bool], ...] = ()
    """Each goal condition and whether it holds."""
    _base: EnvGraph | None = field(default=None, repr=False, compare=False)
    _changes: tuple[Change, ...] = field(default=(), repr=False, compare=False)

    def state_at(self, k: int) -> EnvGraph:
        """The state before step ``k`` (``k = n_executed``: the final state), rebuilt by replay."""
        if self._base is None:
            raise ValueError("this result carries no initial state")
        g = self._base.copy()
        for s in self.steps[: max(0, k)]:
            if s.ok:
                g.apply(s.changes)
        return g

    def final_env(self) -> EnvGraph:
        """The final state as an :class:`EnvGraph` (the state before the failing step)."""
        if self._base is None:
            raise ValueError("this result carries no initial state")
        g = self._base.copy()
        g.apply(self._changes)
        return g

    def final_graph(self) -> dict[str, Any]:
        """The final state as graph JSON."""
        return self.final_env().to_dict()

    def to_json(self) -> dict[str, Any]:
        """The ``vheval execute`` output fields (without ``id``)."""
        return {
            "executable": self.executable,
            "first_failed_step": self.first_failed_step,
            "error_category": self.error_category,
            "error": self.error,
            "n_steps": self.n_steps,
            "exec_rate": self.exec_rate,
            "success": self.success,
            "gcr": self.gcr,
        }
