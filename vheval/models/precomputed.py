"""The ``precomputed`` SUM: summaries read from a JSONL file (``--sum precomputed=PATH``).

One object per line: ``{"episode_id": str, "step": int, "summary": str}``, optionally with
``"view"`` (then it only answers observations of that view; lines without ``view`` answer all).
The file is read and validated when the adapter is built, before any work. Its output depends on
the episode (id, step, view) only, never on the image, so the pipeline never shares one line
between episodes that start in the same state; an observation without a line fails that episode
with ``sum:missing_summary`` (:class:`~vheval.models.types.OutputUnavailable`).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from vheval.errors import AdapterError, DataError
from vheval.jsonl import iter_jsonl

from .types import Decoding, Observation, OutputUnavailable

__all__ = ["PrecomputedSummarizer", "build", "load_summaries"]

Key = tuple[str, int, str | None]


def load_summaries(path: Path) -> dict[Key, str]:
    """Read ``path`` into ``{(episode_id, step, view|None): summary}``.

    Raises:
        DataError: unreadable file, bad JSON, missing/ill-typed fields, duplicate keys (with line).
    """
    table: dict[Key, str] = {}
    for lineno, rec in iter_jsonl(path, what="precomputed summaries"):
        ep, step, summary, view = (rec.get(k) for k in ("episode_id", "step", "summary", "view"))
        if not isinstance(ep, str) or not isinstance(summary, str):
            raise DataError('need string fields "episode_id" and "summary"', path=path, line=lineno)
        if not isinstance(step, int) or isinstance(step, bool) or step < 0:
            raise DataError(f'"step" must be an integer >= 0, got {step!r}', path=path, line=lineno)
        if view is not None and not isinstance(view, str):
            raise DataError(f'"view" must be a string, got {view!r}', path=path, line=lineno)
        key = (ep, step, view)
        if key in table:
            raise DataError(f"duplicate summary for {key}", path=path, line=lineno)
        table[key] = summary
    return table


@dataclass(slots=True)
class PrecomputedSummarizer:
    """Looks summaries up by (episode, step[, view])."""

    path: Path
    table: dict[Key, str]
    digest: str
    name: str = "precomputed"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: ClassVar[frozenset[str]] = frozenset({"episode"})
    """A line answers one (episode, step, view): the image plays no part."""

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {"path": str(self.path)},
                "checkpoint_digest": self.digest, "decoding": None}

    def summarize(self, observations: Sequence[Observation]) -> list[str]:
        out = []
        for obs in observations:
            found = self.table.get((obs.episode_id, obs.step, obs.view))
            if found is None:
                found = self.table.get((obs.episode_id, obs.step, None))
            if found is None:
                raise OutputUnavailable(
                    "sum:missing_summary",
                    f"{self.path} has no summary for episode {obs.episode_id!r} step {obs.step} "
                    f"(view {obs.view!r}); add a line like {{\"episode_id\": "
                    f"{json.dumps(obs.episode_id)}, \"step\": {obs.step}, \"summary\": \"...\"}}",
                )
            out.append(found)
        return out


def build(
    arg: str | None, *, device: str = "cpu", allow_pickle: bool = False,
    trust_remote_code: bool = False, decoding: Decoding | None = None,
) -> PrecomputedSummarizer:
    """``--sum precomputed=PATH``."""
    if arg is None:
        raise AdapterError("the precomputed summarizer needs a file", hint="--sum precomputed=PATH.jsonl")
    path = Path(arg).expanduser()
    if not path.is_file():
        raise AdapterError(f"precomputed summaries file {str(path)!r} does not exist")
    table = load_summaries(path)
    digest = "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()
    return PrecomputedSummarizer(path, table, digest)
