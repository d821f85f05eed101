"""The ``gold`` APM: returns each episode's gold program (a sanity check: must be 100% executable).

``fit`` remembers every episode it is given (calls accumulate), so the pipeline passes it the
episodes it evaluates. In ``next_step`` mode it returns gold line ``len(history)``, then ``[END]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from vheval.errors import AdapterError

from .types import END_TOKEN, ActionRequest, Decoding

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["GoldPredictor", "build", "program_lines"]


def program_lines(text: str) -> list[str]:
    """The non-empty, stripped lines of a program text."""
    return [line.strip() for line in text.splitlines() if line.strip()]


def next_step(lines: Sequence[str], history: Sequence[str]) -> str:
    """Closed loop: the step after the ``len(history)`` already taken, or ``[END]``."""
    k = len(history)
    return lines[k] if k < len(lines) else END_TOKEN


@dataclass(slots=True)
class GoldPredictor:
    """ActionPredictor that looks the gold program up by episode id."""

    fit_on: ClassVar[str] = "eval"
    """Tells the runner to fit it on the evaluated episodes, not the training split."""
    programs: dict[str, str] = field(default_factory=dict)
    name: str = "gold"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: ClassVar[frozenset[str]] = frozenset({"episode", "history", "mode"})
    """The episode's gold program (its id and content), cut by history and mode."""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {}, "checkpoint_digest": "gold-v1", "decoding": None}

    def fit(self, episodes: Sequence[Episode]) -> None:
        for ep in episodes:
            self.programs[ep.id] = ep.program_text

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        out = []
        for req in requests:
            text = self.programs.get(req.episode_id)
            if text is None:
                raise AdapterError(
                    f"the gold APM has no program for episode {req.episode_id!r}",
                    hint="call fit() with the episodes being evaluated before predict()",
                )
            lines = program_lines(text)
            out.append("\n".join(lines) if req.mode == "program" else next_step(lines, req.history))
        return out


def build(
    arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
    trust_remote_code: bool = False, decoding: Decoding | None = None,
) -> GoldPredictor:
    """``--apm gold`` (takes no argument)."""
    if arg is not None:
        raise AdapterError(f"the gold APM takes no argument, got gold={arg!r}")
    return GoldPredictor()
