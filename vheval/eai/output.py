"""Writing an EAI evaluation: eai-eval's files where it writes them, vheval's beside them.

``OUT/virtualhome/evaluate_results/action_sequencing/<model>/``:

* ``summary.json``, ``error_info.json``: eai-eval 1.0.5's, reproduced (``compat``); absent when
  eai-eval would abort on that model (the reason is in ``vheval_eai.json``);
* ``vheval_corrected/summary.json``, ``vheval_corrected/error_info.json``: the corrected
  evaluation, same keys (every task counted, so its ``error_info`` has every plan);
* ``differences.jsonl``: one line per plan whose verdict differs, with why.

``OUT/virtualhome/evaluate_results/action_sequencing/vheval_eai.json``: the run's manifest
(versions, hash seed, policies, per-model crash reasons, figures of both policies).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.eai.evaluate import PlanVerdict
from vheval.eai.runner import Evaluation
from vheval.fileio import write_text_atomic

__all__ = ["Difference", "differences", "results_dir", "write_evaluation"]


def results_dir(output_dir: str | Path) -> Path:
    """eai-eval's folder for action-sequencing results."""
    return Path(output_dir) / "virtualhome" / "evaluate_results" / "action_sequencing"


@dataclass(frozen=True, slots=True)
class Difference:
    """Where and why one plan's two verdicts differ."""

    identifier: str
    index: int
    """0-based position of the record in the outputs file."""
    reason: str
    compat: dict[str, Any]
    corrected: dict[str, Any]


def _brief(v: PlanVerdict) -> dict[str, Any]:
    return {"counted": v.counted, "executable": v.executable, "error_type": v.error_type,
            "error_action": v.error_action, "success": v.success if v.scored else None,
            "goals": [v.node_match, v.edge_match, v.action_match] if v.scored else None,
            "crash": v.crash}


def _reason(a: PlanVerdict, b: PlanVerdict) -> str:
    if a.crash is not None:
        return f"eai-eval aborts the run here ({a.crash})"
    if not a.counted:
        return ("task outside EAI's task set: its gold filter stops the relation-goal loop at "
                "the first goal that holds, so tasks with two or more relation goals drop out")
    if a.cause == "gold shortcut":
        return "gold shortcut: EAI counts a plan equal to the gold program executable and never " \
               "scores its goals"
    if a.cause and a.cause.startswith("parse") or b.cause and b.cause.startswith("parse"):
        return f"reply reading: EAI's regex ({a.cause}) vs a JSON object ({b.cause})"
    if a.error_type != b.error_type:
        return f"grammar/execution: {a.error_type or 'executable'} vs " \
               f"{b.error_type or 'executable'} (verbs, objects or zero-argument steps)"
    if a.executed != b.executed:
        return "different steps ran (zero-argument steps or verbs read differently)"
    if a.edge_match != b.edge_match:
        return "relation goals: EAI's loop counts at most one"
    if a.action_match != b.action_match:
        return "action goals: EAI's order is list(set(...)) (hash seed) and matches substrings"
    return "goal scoring"


def differences(ev: Evaluation, model: str) -> Iterator[Difference]:
    """Plans whose compat and corrected verdicts differ (counted, executable, error, goals)."""
    pairs = zip(ev.verdicts["compat"][model], ev.verdicts["corrected"][model], strict=True)
    for k, (a, b) in enumerate(pairs):
        ba, bb = _brief(a), _brief(b)
        if ba != bb:
            yield Difference(a.identifier, k, _reason(a, b), ba, bb)


def _dump(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(obj, indent=4))


def write_evaluation(ev: Evaluation, output_dir: str | Path, *, meta: dict[str, Any]) -> Path:
    """Write every model's files and the manifest; returns the results folder."""
    root = results_dir(output_dir)
    manifest: dict[str, Any] = {**meta, "hash_seed": os.environ.get("PYTHONHASHSEED"),
                                "models": {}}
    for m in ev.models:
        d = root / m.model
        compat, corrected = ev.results["compat"][m.model], ev.results["corrected"][m.model]
        if compat.summary is not None:
            _dump(d / "summary.json", compat.summary)
            _dump(d / "error_info.json", compat.error_info)
        else:
            for name in ("summary.json", "error_info.json"):
                if (d / name).is_file():  # never leave an older run's figures beside this one
                    (d / name).unlink()
        if corrected.summary is not None:
            _dump(d / "vheval_corrected" / "summary.json", corrected.summary)
            _dump(d / "vheval_corrected" / "error_info.json", corrected.error_info)
        diffs = list(differences(ev, m.model))
        d.mkdir(parents=True, exist_ok=True)
        write_text_atomic(d / "differences.jsonl", "".join(
            json.dumps({"identifier": x.identifier, "index": x.index, "reason": x.reason,
                        "compat": x.compat, "corrected": x.corrected}) + "\n" for x in diffs))
        manifest["models"][m.model] = {
            "input": str(m.path), "plans": len(m.records),
            "compat": {"summary": compat.summary, "crash": compat.crash,
                       "counts": compat.counts},
            "corrected": {"summary": corrected.summary, "crash": corrected.crash,
                          "counts": corrected.counts},
            "differences": len(diffs),
        }
    _dump(root / "vheval_eai.json", manifest)
    return root
