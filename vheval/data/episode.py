"""The record every layer above ``data`` consumes: one task in one environment."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

__all__ = ["Episode", "GraphRef", "Split"]

Split = Literal["in-distribution", "novel"]


@dataclass(frozen=True, slots=True)
class GraphRef:
    """Where an episode's initial environment graph lives, without loading it.

    ``source`` is a directory, ``.zip`` or ``.tar.*`` archive (or a plain JSON file when
    ``member`` is empty); ``member`` is the path inside it; ``key`` selects a sub-object of the
    JSON (``"init_graph"`` for ``init_and_final_graphs`` files, ``""`` for a bare graph).
    """

    source: str
    """Directory or archive path (absolute)."""
    member: str = ""
    """Path of the JSON file inside ``source`` ("" when ``source`` is the JSON file itself)."""
    key: str = ""
    """Top-level key to take from the JSON ("init_graph"), or "" for the whole document."""


@dataclass(frozen=True, slots=True)
class Episode:
    """One task to perform in one environment, with its gold program and goal."""

    id: str
    """Unique within a benchmark, stable across runs (e.g. ``"env1/file1003_2"``)."""
    env_id: str
    """Environment id, e.g. ``"env1"`` .. ``"env7"`` for TrimmedTestScene1..7."""
    task_title: str
    """Task title (line 1 of a program file), e.g. ``"Write an email"``."""
    description: str
    """Free-text task description (line 2 of a program file)."""
    program_text: str
    """Gold program: the step lines only, one ``[ACTION] <obj> (id)`` per line."""
    graph: GraphRef
    """The initial environment graph."""
    goal: dict[str, Any] | None = None
    """Goal spec in the EAI ``vh_goal`` format (``{"actions": [...], "goal": [...]}``), if any."""
    final_graph: GraphRef | None = None
    """The dataset's final graph (for derived goals and state-equality checks), if any."""
    split: Split = "in-distribution"
    """In-distribution or novel task (whole task titles held out)."""
    source: str = ""
    """Human-readable origin (file path or archive member) for error messages."""
    meta: dict[str, Any] = field(default_factory=dict)
    """Free-form extras (scene number, program id, reference summaries...)."""
