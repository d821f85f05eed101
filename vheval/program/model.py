"""The program model: object references, steps, programs and parse problems."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from vheval._frozen import fast_init

__all__ = ["ObjectRef", "ParseProblem", "ProblemCategory", "Program", "Step"]

ProblemCategory = Literal["parse_error", "unknown_action", "wrong_arity", "warning"]


@fast_init
@dataclass(frozen=True, slots=True)
class ObjectRef:
    """One ``<name> (script_id.graph_id)`` argument of a step."""

    name: str
    """Normalised script name: lower case, spaces as ``_`` (``coffee_table``)."""
    script_id: int | None
    """The number before the dot (or the only number); None when the id was missing."""
    graph_id: int | None = None
    """The graph node id after the dot; None when the program names script ids only."""

    def id_text(self) -> str:
        """The parenthesised id as the canonical formatter writes it: ``(1.23)``, ``(1)``,
        ``(.23)`` (graph id only) or ``""`` (no id)."""
        if self.graph_id is not None:
            return f"({'' if self.script_id is None else self.script_id}.{self.graph_id})"
        if self.script_id is not None:
            return f"({self.script_id})"
        return ""

    @property
    def number(self) -> int | None:
        """The id the executor uses: the graph id when present, else the script id."""
        return self.graph_id if self.graph_id is not None else self.script_id


@fast_init
@dataclass(frozen=True, slots=True)
class Step:
    """One program line: an upper-case canonical verb and its object arguments."""

    action: str
    """Upper-case verb (``"WALK"``); may be a verb the executor does not know (lenient parses)."""
    args: tuple[ObjectRef, ...] = ()
    """Object arguments in order (0, 1 or 2 for valid steps)."""
    line: int = field(default=0, compare=False)
    """1-based source line (0 when built in code); not part of equality."""


@fast_init
@dataclass(frozen=True, slots=True)
class ParseProblem:
    """A line the parser could not read as written (data, not an exception)."""

    line: int
    """1-based line number."""
    column: int
    """1-based column where the problem starts."""
    reason: str
    """Human-readable reason (the reference's message where one exists)."""
    text: str
    """The offending line, stripped (truncated to 200 characters)."""
    category: ProblemCategory = "parse_error"
    """``parse_error``/``unknown_action``/``wrong_arity``: the reference parser rejects this line;
    ``warning``: the reference accepts or skips it, but it looks wrong."""
    step_index: int | None = None
    """0-based position in the step sequence where the reference parser would stop (fatal
    problems only): the number of candidate step lines before this one."""

    @property
    def fatal(self) -> bool:
        """True when the reference parser rejects the whole program at this line."""
        return self.category != "warning"


@fast_init
@dataclass(frozen=True, slots=True)
class Program:
    """A parsed program: the readable steps plus every problem met while reading."""

    steps: tuple[Step, ...] = ()
    """Steps in order (lenient parses include recovered steps)."""
    problems: tuple[ParseProblem, ...] = ()
    """Problems in line order."""
    title: str = ""
    """First header line (before the first step), if any."""
    description: str = ""
    """Second header line, if any."""
    n_candidates: int | None = None
    """Number of lines the reference parser treats as steps (``n_steps`` of the verdicts);
    None for programs built in code (then ``len(steps)``)."""

    @property
    def n_steps(self) -> int:
        """Step count as the reference counts it (candidate step lines)."""
        return len(self.steps) if self.n_candidates is None else self.n_candidates

    @property
    def first_fatal(self) -> ParseProblem | None:
        """The first problem the reference parser stops at, or None when it parses."""
        for p in self.problems:
            if p.fatal:
                return p
        return None

    @property
    def ok(self) -> bool:
        """True when the reference parser would accept the program."""
        return self.first_fatal is None
