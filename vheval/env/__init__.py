"""The environment layer: indexed graph, action table, grounding, executor, goals, taxonomy.

Design notes: docs/design/interpreter.md. ``vheval.env.render`` (the schematic renderer) is a
separate module imported on demand.
"""

from vheval.env.actions import ACTIONS, UNSUPPORTED, ActionSpec, Check
from vheval.env.executor import Simulator, execute, step_text
from vheval.env.goals import Goal
from vheval.env.graph import EnvGraph, Node
from vheval.env.grounding import GroundingResult, candidate_classes, ground_program
from vheval.env.result import ExecutionResult, StepResult
from vheval.env.semantics import PROFILES, Semantics, get_semantics
from vheval.env.taxonomy import CATEGORIES, GOLD_CATEGORIES, gold_relative_category

__all__ = [
    "ACTIONS",
    "CATEGORIES",
    "GOLD_CATEGORIES",
    "PROFILES",
    "UNSUPPORTED",
    "ActionSpec",
    "Check",
    "EnvGraph",
    "ExecutionResult",
    "Goal",
    "GroundingResult",
    "Node",
    "Semantics",
    "Simulator",
    "StepResult",
    "candidate_classes",
    "execute",
    "get_semantics",
    "gold_relative_category",
    "ground_program",
    "step_text",
]
