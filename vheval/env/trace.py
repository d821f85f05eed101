"""The step-by-step trace ``vheval check`` prints: one row per candidate step line, in order.

Every line the reference counts as a step (it holds ``[`` and does not start with ``#``) gets
exactly one row: ``ok`` / ``FAILED`` for the steps that ran, ``not run`` after the failure. A
program the reference parser rejects runs no step at all, so its rows are ``not run`` except the
rejected line, which is ``FAILED`` with the parse reason at its own line number.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

from vheval.env.result import ExecutionResult
from vheval.program.model import Program

__all__ = ["TraceRow", "candidate_lines", "trace_rows"]

Verdict = Literal["ok", "FAILED", "not run"]
_LINE_SPLIT = re.compile(r"\r\n|\r|\n")  # as vheval.program.parser splits lines


@dataclass(frozen=True, slots=True)
class TraceRow:
    """One candidate step line of a checked program."""

    index: int
    """0-based step index (the reference's ``first_failed_step`` numbering)."""
    line: int
    """1-based line of the program text."""
    text: str
    """The step as executed (``[VERB] <name> (id) [k]``) or, when not run, the line itself."""
    verdict: Verdict
    """``ok``, ``FAILED`` or ``not run``."""
    why: str
    """Category and reason of a failure, or a non-fatal note."""


def candidate_lines(text: str) -> list[tuple[int, str]]:
    """(1-based line number, stripped text) of each line the reference counts as a step."""
    out = []
    for no, raw in enumerate(_LINE_SPLIT.split(text), start=1):
        if "[" not in raw:
            continue
        s = raw.strip()
        if s and not s.startswith("#"):
            out.append((no, s))
    return out


def trace_rows(text: str, program: Program, result: ExecutionResult) -> list[TraceRow]:
    """The trace of ``result`` (from executing ``text``, parsed as ``program``)."""
    cands = candidate_lines(text)
    fatal = program.first_fatal
    rows: list[TraceRow] = []
    if fatal is not None:
        stop = fatal.step_index if fatal.step_index is not None else 0
        for i, (no, s) in enumerate(cands):
            if i == stop:
                rows.append(TraceRow(i, fatal.line, fatal.text, "FAILED",
                                     f"{fatal.category}: {fatal.reason} (line {fatal.line}; "
                                     "the reference runs no step of a program it cannot parse)"))
            else:
                rows.append(TraceRow(i, no, s, "not run", ""))
        return rows
    by_index = {s.index: s for s in result.steps}
    for i, (no, s) in enumerate(cands):
        rec = by_index.get(i)
        if rec is None:
            rows.append(TraceRow(i, no, s, "not run", ""))
        elif rec.ok:
            rows.append(TraceRow(i, no, rec.text, "ok", rec.message or ""))
        else:
            rows.append(TraceRow(i, no, rec.text, "FAILED",
                                 f"{rec.error_category}: {rec.message}"))
    return rows
