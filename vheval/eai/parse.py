"""EAI's LLM output format: ``<model>_outputs.json`` files and the ``llm_output`` JSON strings.

An EAI action-sequencing reply is a JSON *string* whose object repeats keys, one per step::

    {"WALK": ["dining_room", 201], "WALK": ["fridge", 305], "OPEN": ["fridge", 305]}

The repeated keys are the ordered steps (the one place where a repeated JSON key is data, not an
error), so a reply is read as ordered ``(verb, [name, id, ...])`` pairs, never as a dict.

Two readings live here:

* :func:`parse_eai` is eai-eval 1.0.5's own reading, rule for rule (``compat``): strip a leading
  ```` ```json ````, strip, drop newlines, turn ``'`` into ``"``, collapse white space, then take
  every ``"word": [non-empty list]`` pair by regular expression anywhere in the text (so prose
  and fences around the object are ignored and truncated JSON is salvaged). A list that is not
  valid JSON makes the whole reply a parsing error that EAI counts *twice*; no pair, or a list of
  odd length (not name/id pairs), is a parsing error counted once. Zero-argument steps
  (``"STANDUP": []``) never match the pattern and vanish.
* :func:`parse_strict` is vheval's corrected reading: the same normalisation, then the first
  complete JSON object in the text, read as ordered pairs (zero-argument steps kept, truncated or
  malformed JSON a parsing error counted once).

:func:`read_outputs` reads an outputs file with every record's line, so a bad record is reported
by file and line.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from vheval.errors import DataError

__all__ = [
    "OutputRecord",
    "ParsedPlan",
    "PlanStep",
    "model_name",
    "normalise",
    "parse_eai",
    "parse_strict",
    "read_outputs",
    "step_line",
]

OUTPUTS_SUFFIX: Final = "_outputs.json"
_PAIR = re.compile(r'"(\w+)"\s*:\s*(\[[^\]]+\])')
_SPACE = re.compile(r"\s+")


@dataclass(frozen=True, slots=True)
class PlanStep:
    """One step as the reply wrote it: the key and its list of alternating names and ids."""

    verb: str
    """The key, case as written (EAI upper-cases it only for its valid-action check)."""
    args: tuple[Any, ...]
    """The JSON list: ``(name, id)`` or ``(name1, id1, name2, id2)``; values as decoded."""


@dataclass(frozen=True, slots=True)
class ParsedPlan:
    """A reply read as ordered steps, or why it could not be."""

    steps: tuple[PlanStep, ...] | None
    """The steps (None when the reply is a parsing error)."""
    error: str | None
    """``None``, or why it is a parsing error: ``json`` (a list that is not JSON), ``empty``
    (no step found), ``name_id_format`` (a list of odd length)."""
    parse_count: int = 0
    """How many times EAI's parsing tally counts this reply (0, 1, or 2 for ``json``)."""

    @property
    def ok(self) -> bool:
        """True when the reply parsed into at least one step."""
        return self.error is None


@dataclass(frozen=True, slots=True)
class OutputRecord:
    """One element of an outputs file."""

    identifier: str
    """The task's file id (``"27_2"``)."""
    llm_output: str
    """The reply text."""
    line: int
    """1-based line of the element in the file (for error messages)."""


def normalise(text: str) -> str:
    """EAI's pre-processing: leading ```` ```json ```` cut, strip, newlines dropped, ``'`` -> ``"``,
    white-space runs collapsed to one space."""
    text = text.removeprefix("```json")
    text = text.strip().replace("\n", "").replace("'", '"')
    return _SPACE.sub(" ", text.strip())


def _odd(steps: tuple[PlanStep, ...]) -> bool:
    return any(len(s.args) % 2 != 0 for s in steps)


def _verdict(steps: list[PlanStep]) -> ParsedPlan:
    """The verdict both readings share once their steps are read: none is EAI's empty plan, an
    odd name/id list its format error."""
    if not steps:
        return ParsedPlan(None, "empty", 1)
    got = tuple(steps)
    if _odd(got):
        return ParsedPlan(got, "name_id_format", 1)
    return ParsedPlan(got, None, 0)


def parse_eai(text: str) -> ParsedPlan:
    """eai-eval 1.0.5's reading of one reply (see the module docstring)."""
    steps: list[PlanStep] = []
    for key, value in _PAIR.findall(normalise(text)):
        try:
            decoded = json.loads(value)
        except (ValueError, RecursionError):  # EAI counts the exception, then the missing plan: twice
            return ParsedPlan(None, "json", 2)
        steps.append(PlanStep(key, tuple(decoded)))
    return _verdict(steps)


def parse_strict(text: str) -> ParsedPlan:
    """vheval's corrected reading: the first complete JSON object, as ordered pairs."""
    norm = normalise(text)
    decoder = json.JSONDecoder(object_pairs_hook=list)
    start = norm.find("{")
    obj: Any = None
    while start != -1:
        try:
            obj, _ = decoder.raw_decode(norm, start)
            break
        except (ValueError, RecursionError):
            start = norm.find("{", start + 1)
    if not isinstance(obj, list):
        return ParsedPlan(None, "json", 1)
    steps: list[PlanStep] = []
    for key, value in obj:
        if not isinstance(value, list):
            return ParsedPlan(None, "name_id_format", 1)
        steps.append(PlanStep(key, tuple(value)))
    return _verdict(steps)


def step_line(verb: str, refs: list[tuple[str, int]] | tuple[tuple[str, int], ...]) -> str:
    """The VirtualHome line EAI executes for a step: ``[VERB] <name> (id) ...``."""
    return " ".join([f"[{verb}]", *(f"<{n}> ({i})" for n, i in refs)])


def model_name(path: Path) -> str:
    """``gpt-4o`` for ``gpt-4o_outputs.json``."""
    return path.name[: -len(OUTPUTS_SUFFIX)]


def _line_of(text: str, pos: int) -> int:
    return text.count("\n", 0, pos) + 1


def _bad(path: Path, line: int, what: str) -> DataError:
    return DataError(
        what,
        path=str(path),
        line=line,
        hint='each element must be {"identifier": "<file id>", "llm_output": "<reply text>"}, '
        "as eai-eval's `<model>_outputs.json` holds",
    )


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"repeated key {k!r}")
        out[k] = v
    return out


def read_outputs(path: str | Path) -> list[OutputRecord]:
    """Read ``<model>_outputs.json``: a JSON list of ``{"identifier", "llm_output"}`` objects.

    Raises:
        DataError: not UTF-8 JSON, not a list, or an element without a string ``identifier`` and
            a string ``llm_output`` (named by file and line). A repeated key in an element
            (outside the reply string) is an error too: only the reply's keys are data.
    """
    p = Path(path)
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _bad(p, 1, f"not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise DataError(f"cannot read the file: {exc.strerror}", path=str(p)) from None
    decoder = json.JSONDecoder(object_pairs_hook=_no_duplicates)
    ws = re.compile(r"\s*")
    pos = ws.match(text, 0).end()  # type: ignore[union-attr]
    if not text.startswith("[", pos):
        raise _bad(p, _line_of(text, pos), "expected a JSON list of outputs")
    pos = ws.match(text, pos + 1).end()  # type: ignore[union-attr]
    records: list[OutputRecord] = []
    if text.startswith("]", pos):
        pos += 1
    else:
        while True:
            line = _line_of(text, pos)
            try:
                item, pos = decoder.raw_decode(text, pos)
            except json.JSONDecodeError as exc:
                raise _bad(p, exc.lineno, f"invalid JSON ({exc.msg}, column {exc.colno})") from None
            except ValueError as exc:
                raise _bad(p, line, str(exc)) from None
            records.append(_record(p, line, item))
            pos = ws.match(text, pos).end()  # type: ignore[union-attr]
            if text.startswith(",", pos):
                pos = ws.match(text, pos + 1).end()  # type: ignore[union-attr]
                continue
            if text.startswith("]", pos):
                pos += 1
                break
            raise _bad(p, _line_of(text, pos), "expected ',' or ']' after an output")
    if text[pos:].strip():
        raise _bad(p, _line_of(text, pos), "extra data after the list")
    return records


def _record(p: Path, line: int, item: Any) -> OutputRecord:
    if not isinstance(item, dict):
        raise _bad(p, line, f"expected an object, got {type(item).__name__}")
    ident, out = item.get("identifier"), item.get("llm_output")
    if not isinstance(ident, str):
        raise _bad(p, line, f'"identifier" must be a string, got {ident!r:.60}')
    if not isinstance(out, str):
        raise _bad(p, line, f'"llm_output" must be a string, got {type(out).__name__}')
    return OutputRecord(ident, out, line)
