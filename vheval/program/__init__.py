"""The program layer: model, parser (strict and lenient), canonical formatting.

Design notes: docs/design/interpreter.md.
"""

from vheval.program.format import format_program, format_step, program_to_words
from vheval.program.model import ObjectRef, ParseProblem, Program, Step
from vheval.program.parser import parse_program, parse_reference, parse_step_line
from vheval.program.verbs import ALIASES, ARITY, VERBS, canonical_verb

__all__ = [
    "ALIASES",
    "ARITY",
    "VERBS",
    "ObjectRef",
    "ParseProblem",
    "Program",
    "Step",
    "canonical_verb",
    "format_program",
    "format_step",
    "parse_program",
    "parse_reference",
    "parse_step_line",
    "program_to_words",
]
