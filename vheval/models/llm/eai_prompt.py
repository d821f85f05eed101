"""EAI's action-sequencing JSON reply format and prompt, from :mod:`vheval.eai` (EAI's own
output parser and prompt builder; this module only adapts their shapes to the LLM planner).

A reply ``{"WALK": ["fridge", 305], "OPEN": ["fridge", 305]}`` repeats keys, one per step, and
names objects by **graph node id**: it is read with :func:`vheval.eai.parse.parse_strict`
(vheval's corrected reading of EAI's format: the first complete JSON object as ordered pairs)
and written as ``[WALK] <fridge> (305)`` lines, which the run reads with ``--id-mode node``.

EAI's prompt is built per EAI task (objects, initial states, node/edge/action goals), which
needs the ``eai-vh`` benchmark's episodes; until that benchmark is part of this installation the
``eai-action-sequencing`` template is refused with a clear error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from vheval.errors import ConfigError

if TYPE_CHECKING:
    from .prompts import PromptTemplate
    from .replies import ParsedReply

__all__ = ["eai_schema", "eai_template", "parse_eai_reply"]


def eai_template() -> PromptTemplate:
    """EAI's action-sequencing prompt as a :class:`PromptTemplate`."""
    raise ConfigError("the eai-action-sequencing prompt is built from EAI's task of each episode, "
                      "which needs the eai-vh benchmark (not in this version)",
                      hint="use --prompt vh-program, vh-fewshot or vh-json, or a template file "
                           "with reply_format = \"eai-json\"")


def parse_eai_reply(text: str, mode: str) -> ParsedReply:
    """EAI's JSON action format -> ``[VERB] <name> (node id)`` lines (never raises)."""
    from .replies import END, ParsedReply

    try:
        from vheval.eai.parse import parse_strict, step_line
    except ImportError:
        return ParsedReply(None, "EAI's reply parser (vheval.eai) is not installed")
    plan = parse_strict(text)
    if plan.steps is None or plan.error is not None:
        if plan.error == "empty" and mode == "next_step":
            return ParsedReply(END)
        return ParsedReply(None, f"EAI reply format: {plan.error or 'no step'}")
    lines = []
    for step in plan.steps:
        pairs = list(zip(step.args[0::2], step.args[1::2], strict=True))
        if not all(isinstance(n, str) and isinstance(i, int) and not isinstance(i, bool)
                   for n, i in pairs):
            return ParsedReply(None, f"EAI reply format: step {step.verb!r} is not name/id pairs")
        verb = str(step.verb).upper()
        if verb == "END":
            break
        lines.append(step_line(verb, [(n.strip().lower().replace(" ", "_"), i)
                                      for n, i in pairs]))
    if mode == "next_step":
        return ParsedReply(lines[0] if lines else END)
    if not lines:
        return ParsedReply(None, "EAI reply format: no step")
    return ParsedReply("\n".join(lines))


def eai_schema() -> dict[str, Any]:
    """A JSON schema for EAI's reply (``--guided json-schema``): an object whose values are
    name/id lists. JSON schema cannot say "repeated keys in order", so it only constrains the
    values; EAI's format itself is outside what a schema describes."""
    return {"type": "object", "additionalProperties": {
        "type": "array", "items": {"type": ["string", "integer"]}}}
