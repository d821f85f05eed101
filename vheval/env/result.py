"""Execution results: per-step verdicts, program verdict, the final state on demand."""

from __future__ import annotations

from dataclasses import FrozenInstanceError, dataclass, field
from typing import Any

from vheval._frozen import fast_init
from vheval.env.graph import Change, EnvGraph
from vheval.program.model import Step

__all__ = ["ExecutionResult", "StepResult", "step_text"]


def step_text(step: Step, index: int) -> str:
    """The reference's line form, ``[VERB] <name> (id) ... [k]`` (k 1-based)."""
    parts = [f"[{step.action}]"]
    for ref in step.args:
        num = ref.graph_id if ref.graph_id is not None else ref.script_id
        parts.append(f"<{ref.name}> ({'' if num is None else num})")
    parts.append(f"[{index + 1}]")
    return " ".join(parts)


_FIELDS = ("index", "text", "ok", "error_category", "message", "changes", "node_ids")


class StepResult:
    """The verdict of one attempted step (immutable; compared, hashed and printed by its
    fields, as a frozen dataclass is).

    ``text`` may be given, or built from ``step`` on first read (the executor makes one result
    per step and most are never printed)."""

    __slots__ = ("_step", "_text", "changes", "error_category", "index", "message", "node_ids",
                 "ok")

    index: int
    """0-based step index."""
    ok: bool
    """True when the step produced a state."""
    error_category: str | None
    """Taxonomy category when it failed."""
    message: str | None
    """Why it failed, or a non-fatal note the reference records (``... is still on``)."""
    changes: tuple[Change, ...]
    """The step's state delta (journal entries): the per-step history without graph copies."""
    node_ids: tuple[int | None, ...]
    """Graph node each argument resolved to (None when unresolved)."""
    _text: str | None
    _step: Step | None

    def __init__(self, index: int, text: str | None, ok: bool,
                 error_category: str | None = None, message: str | None = None,
                 changes: tuple[Change, ...] = (), node_ids: tuple[int | None, ...] = (),
                 step: Step | None = None) -> None:
        if text is None and step is None:
            raise TypeError("StepResult needs its text or its step")
        _set_index(self, index)
        _set_text(self, text)
        _set_ok(self, ok)
        _set_category(self, error_category)
        _set_message(self, message)
        _set_changes(self, changes)
        _set_node_ids(self, node_ids)
        _set_step(self, step)

    @property
    def text(self) -> str:
        """The step as the reference prints it (``[GRAB] <cup> (12) [3]``)."""
        t = self._text
        if t is None:
            assert self._step is not None
            t = step_text(self._step, self.index)
            _set_text(self, t)
        return t

    def _key(self) -> tuple[Any, ...]:
        return tuple(getattr(self, k) for k in _FIELDS)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, StepResult) or other.__class__ is not self.__class__:
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        return f"StepResult({', '.join(f'{k}={getattr(self, k)!r}' for k in _FIELDS)})"

    def __setattr__(self, name: str, value: Any) -> None:
        raise FrozenInstanceError(f"cannot assign to field {name!r}")

    def __delattr__(self, name: str) -> None:
        raise FrozenInstanceError(f"cannot delete field {name!r}")

    def __reduce__(self) -> tuple[Any, ...]:
        return (StepResult, self._key())

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (records.jsonl ``steps`` entries)."""
        return {"index": self.index, "text": self.text, "ok": self.ok,
                "error_category": self.error_category, "error": self.message}


_set_index = StepResult.__dict__["index"].__set__
_set_text = StepResult.__dict__["_text"].__set__
_set_ok = StepResult.__dict__["ok"].__set__
_set_category = StepResult.__dict__["error_category"].__set__
_set_message = StepResult.__dict__["message"].__set__
_set_changes = StepResult.__dict__["changes"].__set__
_set_node_ids = StepResult.__dict__["node_ids"].__set__
_set_step = StepResult.__dict__["_step"].__set__


@fast_init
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
