"""Verdict for verdict with eai-eval: its files and log against vheval's compat evaluation.

eai-eval writes summary.json and error_info.json per model; per-plan goal results appear only in
its log (``Task is ..., file_id is ...`` then ``Predicted: node_match_num=...`` and ``Goals all
satisfied: all_pred_success=...``), which :func:`read_eai_log` reads back in order.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.eai.evaluate import PlanVerdict
from vheval.eai.summary import ModelResult

__all__ = ["Mismatch", "compare_model", "read_eai_log", "read_eai_results"]

_TASK = re.compile(r"Task is .*, file_id is (\S+)$")
_PRED = re.compile(r"Predicted: node_match_num=(\d+), edge_match_num=(\d+), "
                   r"action_match_num=(\d+)")
_OK = re.compile(r"Goals all satisfied: all_pred_success=(True|False)")
_MODEL = re.compile(r"Model name is (.*)$")


@dataclass(frozen=True, slots=True)
class Mismatch:
    model: str
    identifier: str
    field: str
    eai: Any
    vheval: Any


def read_eai_results(out: Path, model: str) -> tuple[dict[str, Any], dict[str, Any]] | None:
    """(summary, error_info) eai-eval wrote for a model, or None when it wrote none."""
    d = out / "virtualhome" / "evaluate_results" / "action_sequencing" / model
    if not (d / "summary.json").is_file():
        return None
    return (json.loads((d / "summary.json").read_text()),
            json.loads((d / "error_info.json").read_text()))


def read_eai_log(log: Path) -> dict[str, list[tuple[str, tuple[int, int, int], bool]]]:
    """model -> [(file id, (node, edge, action matches), all satisfied)] for scored plans."""
    out: dict[str, list[tuple[str, tuple[int, int, int], bool]]] = {}
    model, fid, pred = "", "", (0, 0, 0)
    for line in log.read_text(encoding="utf-8", errors="replace").splitlines():
        if m := _MODEL.search(line):
            model = m.group(1)
            out.setdefault(model, [])
        elif m := _TASK.search(line):
            fid = m.group(1)
        elif m := _PRED.search(line):
            pred = (int(m.group(1)), int(m.group(2)), int(m.group(3)))
        elif m := _OK.search(line):
            out.setdefault(model, []).append((fid, pred, m.group(1) == "True"))
    return out


def compare_model(model: str, mine: ModelResult, verdicts: tuple[PlanVerdict, ...],
                  eai: tuple[dict[str, Any], dict[str, Any]] | None,
                  log: Mapping[str, list[tuple[str, tuple[int, int, int], bool]]]
                  ) -> list[Mismatch]:
    """Every difference between eai-eval's outputs and vheval's compat result for one model."""
    diffs: list[Mismatch] = []
    if eai is None or mine.summary is None:
        if (eai is None) != (mine.summary is None):
            diffs.append(Mismatch(model, "*", "run", "aborted" if eai is None else "wrote",
                                  mine.crash or "wrote"))
        return diffs
    summary, info = eai
    if summary != mine.summary:
        diffs.append(Mismatch(model, "*", "summary", summary, mine.summary))
    for fid in sorted(set(info) | set(mine.error_info)):
        a, b = info.get(fid), mine.error_info.get(fid)
        if a is None or b is None:
            diffs.append(Mismatch(model, fid, "entry", a, b))
            continue
        for k in ("executable", "error_type", "error_action", "actions"):
            if a.get(k) != b.get(k):
                diffs.append(Mismatch(model, fid, k, a.get(k), b.get(k)))
    scored = [(v.identifier, (v.node_match, v.edge_match, v.action_match), v.success)
              for v in verdicts if v.counted and v.scored]
    theirs = log.get(model, [])
    if len(theirs) != len(scored):
        diffs.append(Mismatch(model, "*", "scored plans", len(theirs), len(scored)))
    for (fa, pa, sa), (fb, pb, sb) in zip(theirs, scored, strict=False):
        if (fa, pa, sa) != (fb, pb, sb):
            diffs.append(Mismatch(model, fb, "goals", (fa, pa, sa), (fb, pb, sb)))
    return diffs


def crosscheck(data: Path, inputs: Path, eai_out: Path, eai_logs: Path) -> list[Mismatch]:
    """Judge ``inputs`` in compat mode and list every difference from eai-eval's run.

    Run it under eai-eval's ``PYTHONHASHSEED`` (the action-goal order follows it)."""
    from vheval.eai.runner import evaluate_models, find_outputs, load_inputs
    from vheval.eai.tasks import load_task_set

    ts = load_task_set(data)
    ev = evaluate_models(ts, load_inputs(find_outputs(inputs), ts))
    log: dict[str, list[tuple[str, tuple[int, int, int], bool]]] = {}
    for f in sorted(eai_logs.glob("**/*.log")):
        log.update(read_eai_log(f))
    out: list[Mismatch] = []
    for m in ev.models:
        out += compare_model(m.model, ev.results["compat"][m.model],
                             ev.verdicts["compat"][m.model], read_eai_results(eai_out, m.model),
                             log)
    return out


if __name__ == "__main__":  # python -m vheval.eai.crosscheck DATA INPUTS EAI_OUT EAI_LOGS
    import sys

    found = crosscheck(*(Path(a) for a in sys.argv[1:5]))
    print(json.dumps([repr(x) for x in found]))
