"""Canonical text for programs, and the word rendering that program-level text metrics score."""

from __future__ import annotations

from vheval.program.model import Program, Step
from vheval.program.parser import parse_program

__all__ = ["format_program", "format_step", "program_to_words"]


def format_step(step: Step) -> str:
    """``[VERB] <name> (script.graph) ...``; an argument without ids is written ``<name>``."""
    parts = [f"[{step.action}]"]
    for ref in step.args:
        ids = ref.id_text()
        parts.append(f"<{ref.name}> {ids}" if ids else f"<{ref.name}>")
    return " ".join(parts)


def format_program(program: Program, *, header: bool = False) -> str:
    """One canonical line per step (``parse_program(format_program(p)).steps == p.steps``).

    Args:
        program: the program.
        header: also write the title and description lines first (the dataset's layout).
    """
    lines = [format_step(s) for s in program.steps]
    if header:
        lines = [program.title, program.description, ""] + lines
    return "\n".join(lines) + ("\n" if lines else "")


def program_to_words(program: Program | str) -> str:
    """The text that program-level text metrics (BLEU, ROUGE-L, ...) score.

    The same function renders gold and predicted programs: per step the verb and each object
    name, lower case, underscores turned into spaces, ids dropped, steps joined by a space
    (``[PUTBACK] <coffee_table> (1.5)`` -> ``"putback coffee table"``). Text is parsed
    leniently first, so garbage lines contribute nothing and never raise.
    """
    if isinstance(program, str):
        program = parse_program(program)
    words: list[str] = []
    for step in program.steps:
        words.append(step.action.lower().replace("_", " "))
        for ref in step.args:
            name = " ".join(ref.name.replace("_", " ").split())
            if name:
                words.append(name)
    return " ".join(words)
