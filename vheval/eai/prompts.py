"""EAI's action-sequencing prompts (eai-eval's ``generate_prompts`` mode), built the same way.

The template is EAI's one-shot prompt (``templates/action_sequencing.json``); per task it is
filled with the relevant objects, the initial side of what changes, and the node, edge and action
goals, each block written as EAI writes it (its action-goal block repeats every goal line once
more, as EAI's does). Lists that EAI takes from Python sets follow the process's string hashing
(see :mod:`vheval.eai.scene`): fix ``PYTHONHASHSEED`` to get the same prompts twice.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from vheval.eai.scene import SceneView
from vheval.eai.tasks import EaiTask, TaskSet, iter_tasks

__all__ = ["PromptTemplate", "action_goal_block", "build_prompt", "default_template",
           "edge_goal_block", "generate_prompts", "node_goal_block", "prompts_path",
           "write_prompts"]

_TEMPLATE_FILE = Path(__file__).resolve().parent / "templates" / "action_sequencing.json"
_RULE = "-----------------\n"


@dataclass(frozen=True, slots=True)
class PromptTemplate:
    """A named prompt template with EAI's placeholders."""

    name: str
    text: str

    @property
    def digest(self) -> str:
        """sha256 of the template text (recorded with a run's prompts)."""
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()


@cache
def default_template() -> PromptTemplate:
    """EAI's one-shot action-sequencing template."""
    doc = json.loads(_TEMPLATE_FILE.read_text(encoding="utf-8"))
    return PromptTemplate(doc["name"], doc["template"])


def objects_block(view: SceneView) -> str:
    """``Objects in the scene:`` with one ``name, id: N, properties: [...]`` line per object."""
    lines = "".join(f"{n}, id: {i}, properties: {list(p)}\n" for n, i, p in view.objects)
    return "Objects in the scene:\n" + lines + _RULE


def change_block(view: SceneView) -> str:
    """The initial side of what the task changes: nodes, then edges (``CLOSE`` read ``NEAR``)."""
    out = "Nodes:\n"
    for name, states, props in view.changed_nodes:
        out += f"{name}, states: {list(states)}, properties:{list(props)}\n"
    out += "\nEdges:\n"
    for frm, rel, to in view.changed_edges:
        out += f"{frm} is {'NEAR' if rel == 'CLOSE' else rel} to {to}\n"
    return out + _RULE


def node_goal_block(nodes: Iterable[Mapping[str, Any]]) -> str:
    return "".join(f"{g['class_name']} is {g['state']}\n" for g in nodes) + _RULE


def edge_goal_block(edges: Iterable[Mapping[str, Any]], id_to_name: Mapping[int, str]) -> str:
    return "".join(f"{id_to_name[g['from_id']]} is {g['relation_type']} to "
                   f"{id_to_name[g['to_id']]}\n" for g in edges) + _RULE


def action_goal_block(actions: list[str]) -> str:
    """EAI's action-goal text: ``A or B`` per goal, then the goal line again (EAI's repetition)."""
    if not actions:
        return "There is no action requirement.\n"
    out = "The following action(s) should be included:\n"
    for goal in actions:
        if "|" in goal:
            options = goal.split("|")
            for opt in options:
                out += opt + (" or " if opt != options[-1] else "\n")
        else:
            out += goal + "\n"
        out += goal + "\n"
    return out + _RULE


def build_prompt(task: EaiTask, template: PromptTemplate | None = None) -> str:
    """The prompt EAI's ``generate_prompts`` writes for one task."""
    t = (template or default_template()).text
    nodes, edges, actions = task.spec.split_goals()
    view = task.view()
    for key, value in (
        ("<object_in_scene>", objects_block(view)),
        ("<cur_change>", change_block(view)),
        ("<node_goals>", node_goal_block(nodes)),
        ("<edge_goals>", edge_goal_block(edges, view.id_to_name)),
        ("<action_goals>", action_goal_block(actions)),
    ):
        t = t.replace(key, value)
    return t


def generate_prompts(tasks: TaskSet, template: PromptTemplate | None = None
                     ) -> list[dict[str, str]]:
    """``[{"identifier", "llm_prompt"}]`` for every task, in the goal file's order."""
    by_id = {t.spec.file_id: build_prompt(t, template) for t in iter_tasks(tasks)}
    return [{"identifier": fid, "llm_prompt": by_id[fid]} for fid in tasks.specs]


def prompts_path(output_dir: str | Path) -> Path:
    """Where eai-eval writes them: ``OUT/virtualhome/generate_prompts/action_sequencing/``."""
    return (Path(output_dir) / "virtualhome" / "generate_prompts" / "action_sequencing"
            / "helm_prompt.json")


def write_prompts(prompts: list[dict[str, str]], output_dir: str | Path) -> Path:
    """Write ``helm_prompt.json`` as eai-eval does (JSON, indent 4); returns its path."""
    from vheval.fileio import write_text_atomic

    path = prompts_path(output_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(prompts, indent=4))
    return path
