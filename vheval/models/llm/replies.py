"""Untrusted LLM replies -> VirtualHome program text, or a reason why not.

A reply is whatever the endpoint sent back: program lines, JSON, either wrapped in Markdown
code fences and prose, or garbage. Each reply format (the template's ``reply_format``) is one
pure function ``(text, mode) -> ParsedReply`` in :data:`REPLY_FORMATS`; none raises on any
input. The adapter hands the pipeline the canonical program lines; a reply with no step becomes
:func:`unparsable_text` (the reply commented out line by line), which the pipeline's parser
reads as no step at all: the episode's verdict is ``parse_error`` and the record still shows
what the model said. See docs/design/models.md, "LLM planners".
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from vheval.registry import Registry

__all__ = [
    "END",
    "REPLY_FORMATS",
    "ParsedReply",
    "extract_json",
    "parse_reply",
    "unparsable_text",
    "vh_json_schema",
]

END = "[END]"
#: replies are cut to this many characters before parsing (the pipeline caps outputs too)
MAX_REPLY_CHARS = 65536
#: at most this many ``{`` positions are tried as the start of a JSON object
_MAX_JSON_STARTS = 64
_FENCE = re.compile(r"```[ \t]*([A-Za-z0-9_+-]*)[^\n]*\n(.*?)(?:```|\Z)", re.DOTALL)
_END_LINE = re.compile(r"^\W*\[\s*end\s*\]", re.IGNORECASE)
_STEP_PATTERN = r"^\s*\[[A-Za-z_]+\](\s*<[^<>]+>\s*\(\d+(\.\d+)?\)){0,2}\s*$"


@dataclass(frozen=True, slots=True)
class ParsedReply:
    """What a reply holds: program text, or why there is none."""

    program: str | None
    """Canonical lines (``[VERB] <name> (N)``, one per step; ``[END]`` in next-step mode when
    the model says it is done), or None when the reply holds no step."""
    problem: str | None = None
    """Why ``program`` is None (shown in the record's error)."""


ReplyParser = Callable[[str, str], ParsedReply]
REPLY_FORMATS: Registry[ReplyParser] = Registry("reply format", None)


def parse_reply(reply_format: str, text: str, mode: str) -> ParsedReply:
    """Parse ``text`` as ``reply_format`` for ``mode`` (``program`` | ``next_step``); never
    raises on the text (an unknown format is a programming error: ConfigError)."""
    parser = REPLY_FORMATS.get(reply_format)
    if not isinstance(text, str):
        return ParsedReply(None, f"the reply is {type(text).__name__}, not text")
    return parser(text[:MAX_REPLY_CHARS], mode)


def unparsable_text(reply: str, problem: str) -> str:
    """The reply commented out (``# `` before every line) under a ``# parse_error:`` header:
    no line of it is a program step for the pipeline's parser, the record keeps the text."""
    lines = [f"# parse_error: {problem}"] + [f"# {line}" for line in reply.splitlines()]
    return "\n".join(lines)


def _blocks(text: str) -> list[tuple[str, str]]:
    """Fenced code blocks as (language, body), in order (an unclosed last fence runs to the end)."""
    return [(m.group(1).lower(), m.group(2)) for m in _FENCE.finditer(text)]


def _steps(text: str) -> list[str]:
    from vheval.program import format_step, parse_program

    return [format_step(s) for s in parse_program(text).steps]


def _program(lines: list[str], mode: str, *, done: bool) -> ParsedReply:
    if mode == "next_step":
        if done and not lines:
            return ParsedReply(END)
        if lines:
            return ParsedReply(lines[0])
        return ParsedReply(None, "the reply holds no step and no [END]")
    if lines:
        return ParsedReply("\n".join(lines))
    return ParsedReply(None, "the reply holds no program step")


def vh_lines(text: str, mode: str) -> ParsedReply:
    """Program lines, possibly fenced and surrounded by prose or list markers: the first fenced
    block holding a step, else the whole text, read by the lenient program parser. Next-step
    mode takes the first step, or ``[END]`` when the reply starts with it."""
    candidate = next((body for _, body in _blocks(text) if _steps(body)), text)
    first = next((ln for ln in candidate.splitlines() if ln.strip() and not
                  ln.strip().startswith("```")), "")
    done = bool(_END_LINE.match(first))
    return _program([] if done else _steps(candidate), mode, done=done)


def extract_json(text: str) -> Any:
    """The first JSON value in ``text`` that is an object: a fenced ``json`` block, else any
    fenced block, else the first ``{...}`` that decodes (at most 64 starts tried). None when
    there is none. NaN/Infinity are refused (not JSON)."""
    def strict(value: str) -> Any:
        raise ValueError(f"{value} is not JSON")

    decoder = json.JSONDecoder(parse_constant=strict)
    blocks = _blocks(text)
    ordered = [b for lang, b in blocks if lang == "json"] + [b for lang, b in blocks if lang != "json"]
    for body in [*ordered, text]:
        starts = [m.start() for m in re.finditer(r"\{", body)][:_MAX_JSON_STARTS]
        for start in starts:
            try:
                value, _ = decoder.raw_decode(body, start)
            except (ValueError, RecursionError):
                continue
            if isinstance(value, dict):
                return value
    return None


def vh_json(text: str, mode: str) -> ParsedReply:
    """``{"steps": ["[WALK] <kitchen> (1)", ...]}`` (fenced or not); each string is read by the
    lenient program parser; ``{"steps": []}`` (or ``["[END]"]``) in next-step mode is done."""
    doc = extract_json(text)
    if doc is None:
        return ParsedReply(None, "the reply holds no JSON object")
    steps = doc.get("steps")
    if not isinstance(steps, list) or not all(isinstance(s, str) for s in steps):
        return ParsedReply(None, 'the JSON has no "steps" list of strings')
    done = not steps or bool(_END_LINE.match(steps[0]))
    lines = [] if done else [line for s in steps for line in _steps(s)]
    return _program(lines, mode, done=done)


def vh_json_schema() -> dict[str, Any]:
    """The JSON schema of the ``vh-json`` reply (sent as ``response_format`` with
    ``--guided json-schema``)."""
    return {"type": "object", "additionalProperties": False, "required": ["steps"],
            "properties": {"steps": {"type": "array",
                                     "items": {"type": "string", "pattern": _STEP_PATTERN}}}}


def eai_json(text: str, mode: str) -> ParsedReply:
    """EAI's action-sequencing JSON (parsed by :mod:`vheval.eai.parse`)."""
    from .eai_prompt import parse_eai_reply

    return parse_eai_reply(text, mode)


REPLY_FORMATS.add("vh-lines", vh_lines, help="VirtualHome program lines (fences and prose around)")
REPLY_FORMATS.add("vh-json", vh_json, help='{"steps": ["[WALK] <kitchen> (1)", ...]}')
REPLY_FORMATS.add("eai-json", eai_json, help="EAI's action-sequencing JSON")
