"""``vheval eai evaluate``: every ``<model>_outputs.json`` of a folder, both policies, one pass.

The task set is streamed once (graphs are large); for each task every model's plans are judged
under ``compat`` and ``corrected``. ``jobs`` > 1 splits the tasks across processes (each streams
the dataset and takes its share), so the result does not depend on ``jobs``: the hash-seed
dependent action-goal order comes from the worker's hash seed, which a forked worker shares
with its parent.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from vheval.eai.evaluate import POLICIES, PlanVerdict, evaluate_plan, prepare_task
from vheval.eai.parse import OUTPUTS_SUFFIX, OutputRecord, model_name, read_outputs
from vheval.eai.summary import ModelResult, summarise
from vheval.eai.tasks import TaskSet, iter_tasks
from vheval.errors import DataError

__all__ = ["Evaluation", "ModelInput", "evaluate_models", "find_outputs", "load_inputs"]


@dataclass(frozen=True, slots=True)
class ModelInput:
    """One outputs file."""

    model: str
    path: Path
    records: tuple[OutputRecord, ...]


@dataclass(frozen=True, slots=True)
class Evaluation:
    """Both policies' verdicts and results for every model."""

    models: tuple[ModelInput, ...]
    verdicts: Mapping[str, Mapping[str, tuple[PlanVerdict, ...]]]
    """policy -> model -> verdicts in file order."""
    results: Mapping[str, Mapping[str, ModelResult]]
    """policy -> model -> result."""


def find_outputs(llm_response_path: str | Path) -> list[Path]:
    """The ``*_outputs.json`` files: under ``DIR/virtualhome/action_sequencing/`` (EAI's layout)
    or directly in ``DIR``, sorted by name.

    Raises:
        DataError: the folder is missing or holds no outputs file.
    """
    root = Path(llm_response_path)
    if not root.is_dir():
        raise DataError("--llm-response-path must be a folder", path=root,
                        hint="pass the folder holding virtualhome/action_sequencing/"
                        "<model>_outputs.json, as for eai-eval")
    eai = root / "virtualhome" / "action_sequencing"
    base = eai if eai.is_dir() else root
    files = sorted(p for p in base.iterdir() if p.name.endswith(OUTPUTS_SUFFIX) and p.is_file())
    if not files:
        raise DataError(f"no *{OUTPUTS_SUFFIX} file in {base}", path=root,
                        hint="eai-eval's layout is DIR/virtualhome/action_sequencing/"
                        "<model>_outputs.json")
    return files


def load_inputs(paths: Sequence[Path], tasks: TaskSet) -> tuple[ModelInput, ...]:
    """Read every file; an identifier outside the task set is an error naming file and line."""
    out = []
    for p in paths:
        recs = read_outputs(p)
        for r in recs:
            if r.identifier not in tasks.specs:
                raise DataError(
                    f"identifier {r.identifier!r} is not one of EAI's {len(tasks.specs)} "
                    "VirtualHome action-sequencing tasks (id2task.json)", path=p, line=r.line,
                    hint="identifiers are program ids such as \"27_2\"; eai-eval stops with a "
                    "KeyError on this record")
        out.append(ModelInput(model_name(p), p, tuple(recs)))
    return tuple(out)


_Share = dict[str, dict[str, dict[int, PlanVerdict]]]


def _judge(tasks: TaskSet, models: tuple[ModelInput, ...], ids: set[str]) -> _Share:
    """Verdicts for the plans of ``ids``: policy -> model -> record index -> verdict."""
    by_task: dict[str, list[tuple[str, int, str]]] = {}
    for m in models:
        for k, r in enumerate(m.records):
            if r.identifier in ids:
                by_task.setdefault(r.identifier, []).append((m.model, k, r.llm_output))
    out: _Share = {p: {m.model: {} for m in models} for p in POLICIES}
    for task in iter_tasks(tasks, set(by_task)):
        prepared = prepare_task(task)
        for model, k, text in by_task[task.spec.file_id]:
            for pname, policy in POLICIES.items():
                out[pname][model][k] = evaluate_plan(prepared, text, policy)
    return out


_STATE: dict[str, object] = {}


def _worker(ids: list[str]) -> _Share:
    tasks = _STATE["tasks"]
    models = _STATE["models"]
    assert isinstance(tasks, TaskSet) and isinstance(models, tuple)
    return _judge(tasks, models, set(ids))


def evaluate_models(tasks: TaskSet, models: tuple[ModelInput, ...], jobs: int = 1
                    ) -> Evaluation:
    """Judge every plan of every model under both policies (``jobs`` processes)."""
    wanted = sorted({r.identifier for m in models for r in m.records})
    if jobs <= 1 or len(wanted) < 2:
        share = _judge(tasks, models, set(wanted))
    else:
        import multiprocessing as mp

        _STATE.update(tasks=tasks, models=models)
        n = min(jobs, len(wanted))
        parts = [wanted[i::n] for i in range(n)]
        share = {p: {m.model: {} for m in models} for p in POLICIES}
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
        with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as ex:
            for part in ex.map(_worker, parts):
                for p, by_model in part.items():
                    for model, vs in by_model.items():
                        share[p][model].update(vs)
        _STATE.clear()
    verdicts = {p: {m.model: tuple(share[p][m.model][k] for k in range(len(m.records)))
                    for m in models} for p in POLICIES}
    results = {p: {m: summarise(m, vs, zero_rates=not POLICIES[p].aborts)
                   for m, vs in by_model.items()} for p, by_model in verdicts.items()}
    return Evaluation(models, verdicts, results)


def default_jobs() -> int:
    """One process per available core."""
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1)
