"""Batch execution of JSONL requests (the library side of ``vheval execute``).

Input line: ``{"id", "program_text", "graph": "/path/graph.json", "goal"?: {EAI vh_goal}}``; the
graph file is a bare graph or an ``init_and_final_graphs`` file (its ``init_graph``).
Output line: ``{"id", "executable", "first_failed_step", "error_category", "error", "n_steps",
"exec_rate", "success", "gcr"}``. A bad input line yields an output line with
``error_category: "input_error"`` and never stops the batch.
"""

from __future__ import annotations

import gc
import json
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.env.executor import execute
from vheval.env.goals import Goal
from vheval.env.graph import EnvGraph
from vheval.env.grounding import Equivalence
from vheval.env.semantics import get_semantics
from vheval.errors import DataError, VhevalError

__all__ = ["BatchSummary", "execute_jsonl", "execute_request", "load_equivalence",
           "load_graph_file"]

_OUTPUT_KEYS = ("executable", "first_failed_step", "error_category", "error", "n_steps",
                "exec_rate", "success", "gcr")
_CACHE_SIZE = 16


@dataclass(frozen=True, slots=True)
class BatchSummary:
    """Counts of one batch."""

    n: int
    """Output lines written."""
    n_executable: int
    """Programs judged executable."""
    n_input_errors: int
    """Input lines that could not be run."""


def load_graph_file(path: str | Path) -> EnvGraph:
    """Load a bare graph or an init_and_final_graphs file (``init_graph``) as an EnvGraph."""
    p = Path(path)
    try:
        raw = p.read_bytes()
        was_enabled = gc.isenabled()
        gc.disable()  # json.loads of a multi-MB graph: collection passes would dominate
        try:
            data = json.loads(raw)
        finally:
            if was_enabled:
                gc.enable()
    except OSError as exc:
        raise DataError(f"cannot read graph file: {exc.strerror}", path=p) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"graph file is not JSON: {exc}", path=p) from None
    if isinstance(data, dict) and "nodes" not in data and "init_graph" in data:
        data = data["init_graph"]
    try:
        return EnvGraph.from_dict(data)
    except DataError as exc:
        raise type(exc)(f"{p}: {exc.message}") from None


class _GraphCache:
    def __init__(self) -> None:
        self._items: OrderedDict[str, EnvGraph] = OrderedDict()

    def get(self, path: str) -> EnvGraph:
        g = self._items.get(path)
        if g is None:
            g = load_graph_file(path)
            self._items[path] = g
            if len(self._items) > _CACHE_SIZE:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(path)
        return g


def _input_error(rid: Any, message: str) -> dict[str, Any]:
    return {"id": rid, "executable": None, "first_failed_step": None,
            "error_category": "input_error", "error": message, "n_steps": None,
            "exec_rate": None, "success": None, "gcr": None}


def execute_request(line: str, *, semantics: str = "vh-dataset",
                    cache: _GraphCache | None = None, base_dir: Path | None = None,
                    equivalence: Equivalence | None = None) -> dict[str, Any]:
    """Run one input line; always returns an output record."""
    try:
        req = json.loads(line)
    except json.JSONDecodeError as exc:
        return _input_error(None, f"input line is not JSON: {exc}")
    if not isinstance(req, dict):
        return _input_error(None, f"input line must be a JSON object, got {type(req).__name__}")
    rid = req.get("id")
    text = req.get("program_text")
    graph = req.get("graph")
    if not isinstance(text, str):
        return _input_error(rid, "'program_text' must be a string")
    if not isinstance(graph, str) or not graph:
        return _input_error(rid, "'graph' must be the path of a graph JSON file")
    path = Path(graph)
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    try:
        g = (cache or _GraphCache()).get(str(path))
        goal = None
        if req.get("goal") is not None:
            if not isinstance(req["goal"], dict):
                return _input_error(rid, "'goal' must be an EAI vh_goal object")
            goal = Goal.from_eai(req["goal"])
        res = execute(text, g, semantics=semantics, goal=goal, equivalence=equivalence)
    except VhevalError as exc:
        return _input_error(rid, exc.message)
    out = {"id": rid}
    out.update({k: v for k, v in res.to_json().items() if k in _OUTPUT_KEYS})
    return out


def _worker(args: tuple[list[str], str, str | None, Equivalence | None]) -> list[str]:
    lines, semantics, base, equivalence = args
    cache = _GraphCache()
    base_dir = Path(base) if base else None
    return [json.dumps(execute_request(ln, semantics=semantics, cache=cache, base_dir=base_dir,
                                       equivalence=equivalence))
            for ln in lines]


def load_equivalence(path: Path) -> dict[str, list[str]]:
    """Read ``class_name_equivalence.json`` (script name -> equivalent graph class names)."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise DataError(f"cannot read equivalence file: {exc.strerror}", path=path) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"equivalence file is not JSON: {exc}", path=path) from None
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise DataError("expected a JSON object {name: [class, ...]}", path=path)
    return {str(k): [str(x) for x in v] for k, v in data.items()}


def _chunks(lines: Iterable[str], size: int) -> Iterator[list[str]]:
    chunk: list[str] = []
    for ln in lines:
        if not ln.strip():
            continue
        chunk.append(ln)
        if len(chunk) >= size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def execute_jsonl(input_path: Path, output_path: Path, *, semantics: str = "vh-dataset",
                  jobs: int = 1, chunk_size: int = 64,
                  equivalence: Equivalence | None = None) -> BatchSummary:
    """Execute every request of a JSONL file into an output JSONL file, in input order.

    Relative graph paths are resolved against the input file's folder. ``jobs > 1`` runs chunks
    in worker processes (each caches its graphs).
    """
    get_semantics(semantics)  # fail fast on a bad name
    if not input_path.is_file():
        raise DataError("input file not found", path=input_path)
    base = str(input_path.resolve().parent)
    n = n_exec = n_err = 0
    with input_path.open(encoding="utf-8", errors="replace") as fin, \
            output_path.open("w", encoding="utf-8") as fout:
        tasks = ((chunk, semantics, base, equivalence) for chunk in _chunks(fin, chunk_size))
        if jobs > 1:
            import multiprocessing as mp

            with mp.get_context("spawn").Pool(jobs) as pool:
                results: Iterable[list[str]] = pool.imap(_worker, tasks)
                n, n_exec, n_err = _write(results, fout)
        else:
            n, n_exec, n_err = _write(map(_worker, tasks), fout)
    return BatchSummary(n, n_exec, n_err)


def _write(results: Iterable[list[str]], fout: Any) -> tuple[int, int, int]:
    n = n_exec = n_err = 0
    for chunk in results:
        for out in chunk:
            fout.write(out + "\n")
            n += 1
            if '"executable": true' in out:
                n_exec += 1
            elif '"error_category": "input_error"' in out:
                n_err += 1
    return n, n_exec, n_err
