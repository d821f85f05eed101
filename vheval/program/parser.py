"""Program parsing: a strict reference-parity mode and a lenient mode for untrusted model text.

Strict rules (VirtualHome ``read_script``, see docs/design/interpreter.md):

* a line without ``[`` is skipped; a stripped line starting with ``#`` is skipped;
* every other line is a *candidate step*: ``[VERB]`` at the start (word characters only),
  then ``<name> (number)`` arguments found by the reference's shortest-match rule, with the
  number read by Python ``int()``; the argument count must equal the verb's arity;
* the dataset's ``(script_id.graph_id)`` form is read as the reference harness does
  (the number after the dot is the graph id).

The lenient mode applies the same rules, records every rejected line as a :class:`ParseProblem`
and still recovers what it can (a known verb and its ``<name> (id)`` arguments).
"""

from __future__ import annotations

import re
from typing import Final

from vheval.errors import ProgramParseError
from vheval.program.model import ObjectRef, ParseProblem, Program, Step
from vheval.program.verbs import ARITY, canonical_verb

__all__ = ["clear_line_memo", "parse_node_ids", "parse_program", "parse_step_line"]

_LINE_SPLIT: Final = re.compile(r"\r\n|\r|\n")
_VERB: Final = re.compile(r"\[(\w+)\]")
_DOTTED: Final = re.compile(r"(\d+)\.(\d+)")
_DOTTED_IN_PARENS: Final = re.compile(r"\((\d+)\.(\d+)\)")
_LENIENT_VERB: Final = re.compile(r"\[\s*([A-Za-z_][A-Za-z0-9_]*)\s*(?:\]|(?=\s|<|$))")
_LENIENT_ARG: Final = re.compile(r"<\s*([^<>]*?)\s*>(?:\s*\(+\s*([^()]*?)\s*\)+)?")
_LENIENT_ID: Final = re.compile(r"(\d*)\.(\d+)|([+-]?\d+)")
_MAX_TEXT: Final = 200
_ARG: Final = r"[ \t]*<([^<>()]+)>[ \t]*\(([0-9]{1,18})(?:\.([0-9]{1,18}))?\)"
_PLAIN_LINE: Final = re.compile(rf"\[(\w+)\](?:{_ARG})?(?:{_ARG})?[ \t]*")
"""A line in the plain form ``[VERB] <name> (N)`` (or ``(N.M)``), up to two arguments, nothing
else: the reference's shortest matches are exactly these groups, so :func:`_strict_step` reads
it in one match (a speed path; any other line takes the general scan)."""


class _Reject(Exception):
    """Internal: a candidate line the reference parser rejects."""

    category: str
    reason: str
    column: int

    def __init__(self, category: str, reason: str, column: int) -> None:
        super().__init__(reason)
        self.category = category
        self.reason = reason
        self.column = column


def _normalise_name(name: str) -> str:
    return name.lower().replace(" ", "_")


def _scan_args(s: str, start: int) -> list[tuple[str, str, int]]:
    """The reference's ``<(.+?)>\\s*\\((.+?)\\)`` matches from ``start``, in linear time.

    Returns (name, number_text, column_of_lt) triples. The leftmost ``<`` always yields the
    regex's match when any exists, so no backtracking over start positions is needed.
    """
    out: list[tuple[str, str, int]] = []
    n = len(s)
    p = start
    while True:
        i = s.find("<", p)
        if i < 0:
            return out
        j = s.find(">", i + 2)
        k = -1
        while j >= 0:
            k = j + 1
            while k < n and s[k].isspace():
                k += 1
            if k < n and s[k] == "(":
                break
            j = s.find(">", j + 1)
        if j < 0:
            return out
        close = s.find(")", k + 2)
        if close < 0:
            return out
        out.append((s[i + 1 : j], s[k + 1 : close], i))
        p = close + 1


def _read_number(text: str) -> tuple[int, int | None]:
    """(script_id, graph_id) from ``a.b`` (the harness rewrite) or a Python ``int()``."""
    if "." not in text:  # the common ``(N)``: no dotted form possible
        return int(text), None
    m = _DOTTED.fullmatch(text)
    if m:
        return int(m.group(1)), int(m.group(2))
    return int(text), None


def _ref(name: str, script_id: int | None, graph_id: int | None, node_ids: bool) -> ObjectRef:
    """An argument; with ``node_ids`` a bare ``(N)`` is graph node N (``ObjectRef(name, None,
    N)``), what ``ground_program`` makes of it in id mode ``node``."""
    if node_ids and graph_id is None and script_id is not None:
        return ObjectRef(name, None, script_id)
    return ObjectRef(name, script_id, graph_id)


_PLAIN_MEMO: Final[tuple[dict[str, tuple[str, tuple[ObjectRef, ...]]], ...]] = ({}, {})
"""Plain lines already read, per ``node_ids`` (False, True): line -> (verb, arguments). The
reading of a line is a pure function of its text and ObjectRefs are immutable, so a repeated
line (most of a batch: ``[WALK] <kitchen> (11)`` recurs across programs) skips the regex and
the ObjectRef construction; each Step is still built with its own line number."""
_PLAIN_MEMO_MAX: Final = 4096
"""Each memo is emptied when it reaches this many lines (bounded memory on any input)."""
_PLAIN_MEMO_LINE: Final = 256
"""Only lines up to this many characters are kept (a hostile batch of long distinct lines
must not pin 4096 of them in memory)."""


def clear_line_memo() -> None:
    """Forget every line read so far (benchmarks time parsing from a cold memo)."""
    for memo in _PLAIN_MEMO:
        memo.clear()


def _strict_step(stripped: str, lineno: int = 0, node_ids: bool = False) -> Step:
    """Parse one stripped candidate line exactly as the reference does, or raise _Reject
    (its column counted from the start of ``stripped``)."""
    memo = _PLAIN_MEMO[node_ids]
    hit = memo.get(stripped)
    if hit is not None:
        return Step(hit[0], hit[1], lineno)
    fm = _PLAIN_LINE.fullmatch(stripped)
    if fm is not None:
        verb = canonical_verb(fm.group(1).upper())
        if verb is not None:
            _, n1, s1, g1, n2, s2, g2 = fm.groups()
            if n1 is None:  # (then n2 is None too: the two groups are the same pattern)
                refs: tuple[ObjectRef, ...] = () if n2 is None else (
                    _ref(n2.lower().replace(" ", "_"), int(s2), None if g2 is None else int(g2),
                         node_ids),)
            else:
                if g1 is not None:
                    r1 = ObjectRef(n1.lower().replace(" ", "_"), int(s1), int(g1))
                elif node_ids:
                    r1 = ObjectRef(n1.lower().replace(" ", "_"), None, int(s1))
                else:
                    r1 = ObjectRef(n1.lower().replace(" ", "_"), int(s1), None)
                if n2 is None:
                    refs = (r1,)
                else:
                    refs = (r1, _ref(n2.lower().replace(" ", "_"), int(s2),
                                     None if g2 is None else int(g2), node_ids))
            if len(refs) == ARITY[verb]:
                if len(stripped) <= _PLAIN_MEMO_LINE:
                    if len(memo) >= _PLAIN_MEMO_MAX:
                        memo.clear()
                    memo[stripped] = (verb, refs)
                return Step(verb, refs, lineno)
    m = _VERB.match(stripped)
    if m is None:
        raise _Reject("parse_error", "Cannot parse action", 1)
    word = m.group(1).upper()
    verb = canonical_verb(word)
    if verb is None:
        raise _Reject("unknown_action", f'Unknown action "{word}"', 2)
    args: list[ObjectRef] = []
    for name, number, col in _scan_args(stripped, m.end() - 1):
        try:
            script_id, graph_id = _read_number(number)
        except ValueError:
            shown = _DOTTED_IN_PARENS.sub(r"(\2)", number + ")")[:-1]
            raise _Reject(
                "parse_error",
                f"ValueError: invalid literal for int() with base 10: {shown!r}",
                col + 1,
            ) from None
        args.append(_ref(name.lower().replace(" ", "_"), script_id, graph_id, node_ids))
    expected = ARITY[verb]
    if len(args) != expected:
        raise _Reject(
            "wrong_arity",
            f'Wrong number of parameters for "{verb}". Got {len(args)}, expected {expected}',
            len(m.group(0)) + 1,
        )
    return Step(verb, tuple(args), lineno)


def _lenient_id(text: str | None) -> tuple[int | None, int | None]:
    if not text:
        return None, None
    m = _LENIENT_ID.match(text)
    if m is None:
        return None, None
    try:
        if m.group(2) is not None:
            return (int(m.group(1)) if m.group(1) else None), int(m.group(2))
        return int(m.group(3)), None
    except ValueError:  # more than 4300 digits
        return None, None


def _recover_step(stripped: str, node_ids: bool = False) -> Step | None:
    """Best-effort reading of a line the reference rejects: a known verb plus its arguments."""
    m = _LENIENT_VERB.search(stripped)
    if m is None:
        return None
    verb = canonical_verb(m.group(1).upper())
    if verb is None:
        return None
    args = []
    for am in _LENIENT_ARG.finditer(stripped, m.end()):
        name = _normalise_name(am.group(1))
        if not name:
            continue
        sid, gid = _lenient_id(am.group(2))
        args.append(_ref(name, sid, gid, node_ids))
    return Step(verb, tuple(args))


def _clip(s: str) -> str:
    return s if len(s) <= _MAX_TEXT else s[:_MAX_TEXT] + "..."


def parse_step_line(line: str) -> Step | ParseProblem:
    """Parse one line strictly: a :class:`Step`, or the :class:`ParseProblem` the reference raises."""
    program = _parse(line, lenient=False)
    if program.problems:
        return program.problems[0]
    if not program.steps:
        return ParseProblem(1, 1, "not a step line (no '[')", _clip(line.strip()), "parse_error", 0)
    return program.steps[0]


def _parse(text: str, *, lenient: bool, node_ids: bool = False) -> Program:
    steps: list[Step] = []
    problems: list[ParseProblem] = []
    header: list[str] = []
    n_candidates = 0
    stopped = False
    for lineno, raw in enumerate(_LINE_SPLIT.split(text), start=1):
        if "[" not in raw:
            stripped = raw.strip()
            if not stripped or stripped.startswith("#"):
                continue
            if n_candidates == 0 and len(header) < 2 and "<" not in stripped:
                header.append(stripped)
            elif lenient:
                problems.append(
                    ParseProblem(lineno, 1, "no '[' on this line: skipped, as the reference "
                                 "parser does", _clip(stripped), "warning")
                )
            continue
        stripped = raw.strip()
        if stripped.startswith("#"):
            continue
        index = n_candidates
        n_candidates += 1
        if stopped and not lenient:
            continue
        try:
            step = _strict_step(stripped, lineno, node_ids)
        except _Reject as rej:
            column = rej.column + len(raw) - len(raw.lstrip())  # count the indentation too
            problems.append(
                ParseProblem(lineno, column, rej.reason, _clip(stripped), rej.category,  # type: ignore[arg-type]
                             None if stopped else index)
            )
            stopped = True
            if lenient:
                rec = _recover_step(stripped, node_ids)
                if rec is not None:
                    steps.append(Step(rec.action, rec.args, lineno))
            continue
        if stopped and not lenient:
            continue
        steps.append(step)
    return Program(
        steps=tuple(steps),
        problems=tuple(problems),
        title=header[0] if header else "",
        description=header[1] if len(header) > 1 else "",
        n_candidates=n_candidates,
    )


def parse_program(text: str, *, strict: bool = False) -> Program:
    """Parse a VirtualHome program.

    Args:
        text: program text (any string; model output is untrusted).
        strict: reproduce the reference parser: the first rejected candidate line raises
            :class:`~vheval.errors.ProgramParseError` (no partial script).

    Returns:
        The steps and, in lenient mode, every problem (fatal ones carry ``step_index``: where
        the reference parser would have stopped).

    Raises:
        ProgramParseError: strict mode only, on the first rejected line.

    Example:
        >>> parse_program("[WALK] <kitchen> (1.11)").steps[0].args[0].graph_id
        11
    """
    if not isinstance(text, str):
        text = "" if text is None else str(text)
    program = _parse(text, lenient=not strict)
    if strict and program.problems:
        p = program.problems[0]
        raise ProgramParseError(f"{p.reason}: {p.text!r}", line=p.line, column=p.column)
    return program


def parse_node_ids(text: str) -> Program:
    """:func:`parse_program` (lenient) with every bare ``(N)`` read as graph node N
    (``ObjectRef(name, None, N)``): the program ``ground_program(parse_program(text),
    id_mode="node")`` returns, built once instead of twice (the executor's id mode ``node``)."""
    if not isinstance(text, str):
        text = "" if text is None else str(text)
    return _parse(text, lenient=True, node_ids=True)


def parse_reference(text: str) -> Program:
    """Parse as the reference does, without raising: steps before the first rejected line and
    that line's problem (used by the executor for verdict parity)."""
    return _parse(text, lenient=False)
