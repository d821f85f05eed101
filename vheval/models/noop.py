"""The ``noop`` APM: the do-nothing baseline (the empty program), the floor of every success table.

An episode whose goal already holds in its initial state is "solved" by doing nothing, so a
success rate means something only above what the empty program scores on the same episodes
(each record's ``goal_held_initially`` says which episodes those are). ``noop`` returns the
empty program in ``program`` mode and ``[END]`` at once in ``next_step`` mode; it reads no input,
so every call of a run shares one cached output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

from vheval.errors import AdapterError

from .types import END_TOKEN, ActionRequest, Decoding

if TYPE_CHECKING:
    from vheval.data.episode import Episode

__all__ = ["NoopPredictor", "build"]


@dataclass(slots=True)
class NoopPredictor:
    """ActionPredictor that never acts: the empty program / an immediate ``[END]``."""

    name: str = "noop"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: ClassVar[frozenset[str]] = frozenset({"mode"})
    """Only whether a whole program or the next step is asked for."""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {}, "checkpoint_digest": "noop-v1", "decoding": None}

    def fit(self, episodes: Sequence[Episode]) -> None:
        """Nothing to learn."""

    def predict(self, requests: Sequence[ActionRequest]) -> list[str]:
        return ["" if req.mode == "program" else END_TOKEN for req in requests]


def build(
    arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
    trust_remote_code: bool = False, decoding: Decoding | None = None,
) -> NoopPredictor:
    """``--apm noop`` (takes no argument)."""
    if arg is not None:
        raise AdapterError(f"the noop APM takes no argument, got noop={arg!r}",
                           hint="use --apm noop")
    return NoopPredictor()
