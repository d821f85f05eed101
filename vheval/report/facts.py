"""What the tables' notes and the hyper-parameter table need beyond scores.json, read once.

From each run directory: ``records.jsonl`` (collapsed configurations, unknown goals, goals that
already held) and ``manifest.json`` (the models' training summaries that ``vheval run`` records,
decoding grammar). Everything here comes from the run directories alone, so committed runs
rebuild the same tables without the checkpoints. I/O lives here; layouts stay pure.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from vheval.report.collapse import Collapse, detect_collapse
from vheval.report.frame import CONFIG_FIELDS, iter_records

__all__ = ["GoalCounts", "ReportFacts", "TrainedModel", "gather_facts"]


@dataclass(frozen=True, slots=True)
class TrainedModel:
    """One checkpoint a run used, as its manifest's ``models.<role>.training`` records it."""

    role: str
    """``sum`` or ``apm``."""
    spec: str
    """The configuration's model spec (trials pooled: ``.../seed-*``)."""
    summary: Mapping[str, Any]


@dataclass(frozen=True, slots=True)
class GoalCounts:
    """Per split: episodes, those whose goal is unknown, those whose goal held initially."""

    episodes: int
    unknown: int
    held_initially: int | None
    """None when the records do not say (``goal_held_initially`` absent)."""


@dataclass(frozen=True, slots=True)
class ReportFacts:
    """Everything the layouts read besides the tidy frame (empty: nothing known)."""

    collapsed: Mapping[tuple[str, ...], Collapse] = field(default_factory=dict)
    """Flagged configurations, keyed by the :data:`CONFIG_FIELDS` values."""
    unchecked_runs: int = 0
    """Runs without records.jsonl: not checked for collapse."""
    trained: tuple[TrainedModel, ...] = ()
    goals: Mapping[str, GoalCounts] = field(default_factory=dict)
    """Split -> counts, from one run's records (every run evaluates the same episodes)."""
    grammar: str | None = None
    """How the APMs decode (``grammar restricted to the scene's objects``), None if unknown."""

    def collapse_of(self, values: Mapping[str, str]) -> Collapse | None:
        """The flag of a configuration (None: not collapsed or not fully known)."""
        if not all(f in values for f in CONFIG_FIELDS):
            return None
        return self.collapsed.get(tuple(values[f] for f in CONFIG_FIELDS))


def _manifest(run: Path) -> dict[str, Any]:
    try:
        obj = json.loads((run / "manifest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return obj if isinstance(obj, dict) else {}


def _goals(records: Path) -> dict[str, GoalCounts]:
    counts: dict[str, list[int]] = {}
    seen: set[str] = set()
    has_held = True
    for rec in iter_records(records):
        ep = str(rec["episode_id"])
        if ep in seen:
            continue
        seen.add(ep)
        held = rec.get("goal_held_initially")
        has_held = has_held and "goal_held_initially" in rec
        for split in ("all", str(rec.get("split") or "all")):
            c = counts.setdefault(split, [0, 0, 0])
            c[0] += 1
            c[1] += rec.get("success") is None
            c[2] += held is True
    return {s: GoalCounts(c[0], c[1], c[2] if has_held else None) for s, c in counts.items()}


def _grammar(manifest: Mapping[str, Any]) -> str | None:
    models = manifest.get("models")
    apm = models.get("apm") if isinstance(models, dict) else None
    decoding = apm.get("decoding") if isinstance(apm, dict) else None
    grammar = decoding.get("grammar") if isinstance(decoding, dict) else None
    if not isinstance(grammar, dict):
        return None
    scope = grammar.get("scene_objects")
    return ("a grammar restricted to the scene's objects" if scope == "graph"
            else f"a grammar (objects: {scope})")


def gather_facts(frame: pd.DataFrame) -> ReportFacts:
    """Read the facts of every run in ``frame`` (its ``run`` column names the run dirs)."""
    collapsed, unchecked = detect_collapse(frame)
    runs = frame[[*CONFIG_FIELDS, "run"]].drop_duplicates()
    trained: dict[tuple[str, str], TrainedModel] = {}
    goals: dict[str, GoalCounts] = {}
    grammars: set[str] = set()
    for row in runs.itertuples(index=False):
        run = Path(str(row.run))
        manifest = _manifest(run)
        raw = manifest.get("models")
        models: dict[str, Any] = raw if isinstance(raw, dict) else {}
        for role in ("sum", "apm"):
            desc = models.get(role)
            training = desc.get("training") if isinstance(desc, dict) else None
            spec = str(getattr(row, role))
            if isinstance(training, dict) and (role, spec) not in trained:
                trained[(role, spec)] = TrainedModel(role, spec, training)
        grammar = _grammar(manifest)
        apm = models.get("apm")
        name = apm.get("name") if isinstance(apm, dict) else None
        if grammar and name not in ("gold", "retrieval", "noop"):
            grammars.add(grammar)
        if not goals and (run / "records.jsonl").is_file():
            goals = _goals(run / "records.jsonl")
    grammar_text = grammars.pop() if len(grammars) == 1 else None
    return ReportFacts(collapsed, unchecked, tuple(trained.values()), goals, grammar_text)
