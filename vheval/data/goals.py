"""Goal specifications in the Embodied Agent Interface format.

``task_state_LTL_formula_accurate.json``: ``scene_K -> task title -> "N_M" -> {"vh_goal":
{"actions": [...], "goal": [node-state and edge goals]}, "tl_goal": "..."}``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.data.graphs import read_json
from vheval.errors import DataError

__all__ = ["GOAL_FILE", "GoalSpec", "load_goal_specs"]

GOAL_FILE = "task_state_LTL_formula_accurate.json"


@dataclass(frozen=True, slots=True)
class GoalSpec:
    """One program's goal."""

    scene: int
    """Scene number (``scene_1`` -> 1)."""
    title: str
    program_id: str
    """``"N_M"``."""
    vh_goal: dict[str, Any]
    """``{"actions": [...], "goal": [...]}`` (what ``vheval.env.Goal.from_eai`` takes)."""
    tl_goal: str


def load_goal_specs(path: str | Path) -> dict[tuple[int, str], GoalSpec]:
    """All goal specs, keyed by ``(scene number, "N_M")``; an entry with no conditions (empty
    ``goal`` and ``actions``, 4 of the 342 in EAI's file) is left out: it is not a goal.

    Raises:
        DataError: missing file, malformed JSON, or an entry without ``vh_goal.goal``.
    """
    p = Path(path)
    doc = read_json(p)
    if not isinstance(doc, dict):
        raise DataError("expected a JSON object keyed by 'scene_1', 'scene_2'...", path=p)
    out: dict[tuple[int, str], GoalSpec] = {}
    for scene_key, tasks in doc.items():
        if not str(scene_key).startswith("scene_") or not isinstance(tasks, dict):
            raise DataError(f"expected keys 'scene_<k>' mapping titles to programs, got "
                            f"{scene_key!r}", path=p)
        scene = int(str(scene_key).removeprefix("scene_"))
        for title, programs in tasks.items():
            if not isinstance(programs, dict):
                raise DataError(f"{scene_key} / {title!r}: expected an object keyed by 'N_M'",
                                path=p)
            for pid, spec in programs.items():
                vh = spec.get("vh_goal") if isinstance(spec, dict) else None
                if not isinstance(vh, dict) or not isinstance(vh.get("goal"), list):
                    raise DataError(
                        f"{scene_key} / {title!r} / {pid}: expected {{'vh_goal': {{'actions': "
                        "[...], 'goal': [...]}}, 'tl_goal': '...'}}",
                        path=p,
                    )
                vh.setdefault("actions", [])
                if not vh["goal"] and not vh["actions"]:
                    continue  # no conditions: not a goal (vheval.env.goals), the episode has none
                out[(scene, str(pid))] = GoalSpec(scene, str(title), str(pid), vh,
                                                  str(spec.get("tl_goal") or ""))
    return out
