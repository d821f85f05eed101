"""EAI's VirtualHome action-sequencing task set: the 342 tasks of ``id2task.json`` (scene 1).

Each task joins its goal (``task_state_LTL_formula_accurate.json``), its gold program and its
initial/final graphs (the program dataset's ``fileN_M.txt`` / ``init_and_final_graphs``). Graphs
are large (about 1 MB of JSON each), so :func:`iter_tasks` streams the dataset once and yields
one fully prepared :class:`EaiTask` at a time; callers evaluate it and drop it.
"""

from __future__ import annotations

import io
import json
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.data.layout import find_layout
from vheval.data.sources import open_source
from vheval.eai.scene import SceneView, relevant_ids, scene_view
from vheval.errors import DataError

__all__ = [
    "EaiTask",
    "TaskSet",
    "TaskSpec",
    "gold_filter",
    "iter_tasks",
    "load_task_set",
    "reformat_gold",
]

SCENE = "scene_1"
_MEMBER = re.compile(
    r"(?:^|/)(?P<kind>executable_programs|init_and_final_graphs)/TrimmedTestScene1_graph/"
    r"[^/]+/file(?P<id>\d+_\d+)\.(?P<ext>txt|json)$")


@dataclass(frozen=True, slots=True)
class TaskSpec:
    """A task's metadata (no graphs): title and goal, in the goal file's order."""

    file_id: str
    title: str
    vh_goal: Mapping[str, Any]

    def split_goals(self) -> tuple[list[dict[str, Any]], list[dict[str, Any]], list[str]]:
        """Node goals, edge goals and action goals as EAI separates them (raw, in order)."""
        nodes, edges = [], []
        for g in self.vh_goal["goal"]:
            if "id" in g and "class_name" in g and "state" in g:
                nodes.append(dict(g))
            elif "from_id" in g and "to_id" in g and "relation_type" in g:
                edges.append(dict(g))
            else:
                raise DataError(f"task {self.file_id}: a scene goal is neither a node nor an edge "
                                f"goal: {g!r:.120}")
        return nodes, edges, list(self.vh_goal["actions"])


@dataclass(frozen=True, slots=True)
class TaskSet:
    """The task ids (``id2task.json``) and their specs, with where the dataset lives."""

    specs: Mapping[str, TaskSpec]
    """By file id, in the goal file's order (EAI's prompt order)."""
    programs: Path
    """The program dataset (folder or archive)."""


@dataclass(frozen=True, slots=True)
class EaiTask:
    """One task, prepared for evaluation and prompting."""

    spec: TaskSpec
    program_title: str
    """Line 1 of the program file."""
    gold_actions: tuple[str, ...]
    """The gold program as EAI compares plans with it (``[WALK] <name> (id)``)."""
    relevant: frozenset[int]
    """Ids of EAI's relevant objects (what its hallucination check accepts, with their class)."""
    gold_passes: bool
    """EAI's gold filter (its edge-goal loop included): False drops the task from its rates."""
    init_graph: Mapping[str, Any]
    final_graph: Mapping[str, Any]

    def view(self) -> SceneView:
        """EAI's objects and changes in its own orders (for prompts; slower than ``relevant``)."""
        return scene_view(self.init_graph, self.final_graph)


def _load_json(path: Path) -> Any:
    try:
        return json.loads(path.read_bytes())
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror}", path=path) from None
    except ValueError as exc:
        raise DataError(f"invalid JSON: {exc}", path=path) from None


def load_task_set(root: str | Path) -> TaskSet:
    """Read ``eai/id2task.json`` and the goal file under a data root; locate the dataset.

    Raises:
        DataError: a file is missing, or a task of ``id2task.json`` has no goal.
    """
    layout = find_layout(root)
    if layout.goal_file is None or layout.programs is None:
        raise DataError(
            "EAI's task set needs eai/task_state_LTL_formula_accurate.json, eai/id2task.json and "
            "the program dataset (programs_processed_precond_nograb_morepreconds)",
            path=layout.root, hint="point --data at ../shared/virtualhome or a copy of it")
    id2task_path = layout.goal_file.parent / "id2task.json"
    id2task = _load_json(id2task_path)
    goals = _load_json(layout.goal_file)
    if not isinstance(id2task, dict) or not isinstance(goals, dict) or SCENE not in goals:
        raise DataError(f"expected id2task.json as an object and the goal file with {SCENE!r}",
                        path=layout.goal_file)
    specs: dict[str, TaskSpec] = {}
    for files in goals[SCENE].values():
        for fid, entry in files.items():
            if fid in id2task:
                specs[fid] = TaskSpec(fid, id2task[fid], entry["vh_goal"])
    missing = sorted(set(id2task) - set(specs))
    if missing:
        raise DataError(f"{len(missing)} task(s) of id2task.json have no goal in "
                        f"{layout.goal_file.name} (first: {missing[0]})", path=id2task_path)
    return TaskSet(specs, layout.programs)


def reformat_gold(text: str) -> tuple[str, tuple[str, ...]]:
    """(title, gold actions) from a program file, as EAI reads it: lines starting with ``[``,
    stripped, ``(script.graph)`` rewritten to ``(graph)``."""
    lines = io.StringIO(text, newline=None).readlines()
    title = lines[0] if lines else ""
    out = []
    for line in lines:
        if not line.startswith("["):
            continue
        parts = line.strip().split()
        cmd = parts[0]
        for part in parts[1:]:
            if "(" in part and ")" in part:
                num = part.split(".")[-1]
                cmd += f" ({num[:-1]})"
            else:
                cmd += f" {part}"
        out.append(cmd)
    return title, tuple(out)


def gold_filter(final_graph: Mapping[str, Any], nodes: list[dict[str, Any]],
                edges: list[dict[str, Any]]) -> bool:
    """EAI's gold test on the dataset's final graph, defect included: its edge-goal loop stops
    at the first goal that holds, so two or more edge goals can never all count."""
    by_id: dict[int, Mapping[str, Any]] = {}
    for n in final_graph["nodes"]:
        by_id.setdefault(n["id"], n)
    node_ok = sum(1 for g in nodes
                  if g["id"] in by_id and g["state"] in by_id[g["id"]]["states"])
    edge_ok = 0
    for g in edges:
        if g in final_graph["edges"]:
            edge_ok += 1
            break
    return node_ok == len(nodes) and edge_ok == len(edges)


def dedupe(items: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """EAI's ``remove_duplicate_dicts``: the last of equal items, at the first one's place."""
    def key(v: Any) -> Any:
        if isinstance(v, dict):
            return frozenset((k, key(x)) for k, x in v.items())
        if isinstance(v, list):
            return tuple(key(x) for x in v)
        return v
    return list({key(d): d for d in items}.values())


def _build(spec: TaskSpec, text: str, graphs: bytes, where: str) -> EaiTask:
    try:
        doc = json.loads(graphs)
        init, final = doc["init_graph"], doc["final_graph"]
    except (ValueError, KeyError, TypeError) as exc:
        raise DataError(f"not an init_and_final_graphs file ({exc})", path=where) from None
    title, gold = reformat_gold(text)
    nodes, edges, _ = spec.split_goals()
    return EaiTask(spec, title, gold, frozenset(relevant_ids(init, final)),
                   gold_filter(final, dedupe(nodes), dedupe(edges)), init, final)


def iter_tasks(tasks: TaskSet, ids: set[str] | None = None) -> Iterator[EaiTask]:
    """Stream the dataset once and yield each wanted task (all by default), in archive order.

    Raises:
        DataError: a wanted task has no program file or no graphs file.
    """
    want = set(tasks.specs) if ids is None else ids & set(tasks.specs)
    src = open_source(tasks.programs)
    texts: dict[str, str] = {}
    pending: dict[str, tuple[bytes, str]] = {}
    seen: set[str] = set()

    def wanted(name: str) -> bool:
        m = _MEMBER.search(name)
        return m is not None and m["id"] in want

    for name, data in src.iter_members(wanted):
        m = _MEMBER.search(name)
        assert m is not None
        fid = m["id"]
        if m["ext"] == "txt":
            texts[fid] = data.decode("utf-8", errors="replace")
            if fid in pending:
                raw, where = pending.pop(fid)
                seen.add(fid)
                yield _build(tasks.specs[fid], texts.pop(fid), raw, where)
        elif fid in texts:
            seen.add(fid)
            yield _build(tasks.specs[fid], texts.pop(fid), data, src.describe(name))
        else:
            pending[fid] = (data, src.describe(name))
    missing = sorted(want - seen)
    if missing:
        raise DataError(f"{len(missing)} task(s) have no program or graphs file in the dataset "
                        f"(first: file{missing[0]})", path=str(tasks.programs))
