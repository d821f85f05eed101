"""Batch execution of JSONL requests (the library side of ``vheval execute``).

Input line: ``{"id", "program_text", "graph": "/path/graph.json", "goal"?: {EAI vh_goal}}``; the
graph file is a bare graph or an ``init_and_final_graphs`` file (its ``init_graph``).

Output: **one line per input line, in input order**: output line k answers input line k and
carries ``"line": k`` (1-based; the file is split on ``\\n`` only, a final ``\\n`` ends the last
line). Each output line is ``{"line", "id", "executable", "first_failed_step", "error_category",
"error", "n_steps", "exec_rate", "success", "gcr", "semantics", "id_mode"}``. A line that cannot
be run (blank, not JSON, not UTF-8, a bad field or goal, an unreadable graph) gets
``error_category: "input_error"`` with the reason, and never stops the batch.

Speed: requests are scheduled by graph file within windows of :data:`WINDOW` lines (each graph
is parsed once per window and cached by file content), results are written back in input order;
JSON is read and written with orjson. Measured gains: docs/design/interpreter.md.
"""

from __future__ import annotations

import gc
import traceback
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import orjson

from vheval.env.executor import execute, strict_mode
from vheval.env.goals import Goal
from vheval.env.graph import EnvGraph
from vheval.env.grounding import Equivalence
from vheval.env.semantics import check_id_mode, get_semantics
from vheval.errors import ConfigError, DataError, VhevalError
from vheval.fileio import atomic_output, check_output_path, file_identity, is_stdout
from vheval.jsonstrict import check_unique_keys
from vheval.limits import LINE_BYTES, PROGRAM_STEPS

__all__ = ["WINDOW", "BatchSummary", "execute_jsonl", "execute_request", "load_equivalence",
           "load_graph_file", "parse_graph_bytes", "read_program_file"]

_OUTPUT_KEYS: Final = ("executable", "first_failed_step", "error_category", "error", "n_steps",
                "exec_rate", "success", "gcr")
_REQUEST_KEYS: Final = frozenset({"id", "program_text", "graph", "goal"})
WINDOW: Final = 4096
"""Input lines scheduled together (graph grouping happens inside a window; bounds memory)."""
_CACHE_SIZE: Final = 1
"""Parsed graphs kept (requests are grouped by graph within a window, so one suffices; peak
RSS grows by a parsed graph and its file bytes, ~7 MiB, per extra entry:
docs/design/interpreter.md)."""


@dataclass(frozen=True, slots=True)
class BatchSummary:
    """Counts of one batch."""

    n: int
    """Output lines written (= input lines)."""
    n_executable: int
    """Programs judged executable."""
    n_input_errors: int
    """Input lines that could not be run (blank lines included)."""


def _last_token(raw: bytes, end: int) -> int:
    """Index of the last byte before ``end`` that is not JSON whitespace (0 when none)."""
    j = end - 1
    while j > 0 and raw[j] in b" \t\r\n":
        j -= 1
    return max(j, 0)


def _init_graph_only(raw: bytes) -> Any:
    """The parsed JSON of an ``init_and_final_graphs`` file without its ``final_graph``, or None.

    Such a file is ``{"init_graph": {...}, "final_graph": {...}}``; the executor reads only
    ``init_graph``, and parsing the second half costs as much as the first. The text before
    the last ``"final_graph"``, closed with ``}``, is valid JSON only when that occurrence is a
    key of the top-level object (a cut inside a string or a nested object leaves it
    unbalanced), so a parse that succeeds holds the same ``init_graph`` as the whole file.
    None (the caller parses the whole file) when the file has no such key, a later
    ``"init_graph"``, no closing ``}``, or the cut does not parse.
    """
    k = raw.rfind(b'"final_graph"')  # rfind: the key sits mid-file, and rfind is ~7x faster
    if k < 0 or raw.rfind(b'"init_graph"', k) >= 0 or raw[_last_token(raw, len(raw))] != 0x7D:
        return None  # no final_graph key, a later init_graph, or no closing "}"
    j = _last_token(raw, k)
    if raw[j] != 0x2C:  # ","
        return None
    head = bytearray(memoryview(raw)[: j + 1])  # one copy, its final "," turned into "}"
    head[j] = 0x7D
    try:
        data = orjson.loads(head)
    except orjson.JSONDecodeError:
        return None
    if isinstance(data, dict) and "nodes" not in data and "init_graph" in data:
        return data["init_graph"]
    return None


def parse_graph_bytes(raw: bytes, where: Path) -> EnvGraph:
    """The EnvGraph of a graph file's bytes (an init_and_final file: its ``init_graph``);
    DataError naming ``where`` when it is not JSON or not a graph."""
    was_enabled = gc.isenabled()
    gc.disable()  # tens of thousands of small containers: collection passes would dominate
    try:
        data = _init_graph_only(raw)
        if data is None:
            data = orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        raise DataError(f"graph file is not JSON: {exc}", path=where) from None
    finally:
        if was_enabled:
            gc.enable()
    if isinstance(data, dict) and "nodes" not in data and "init_graph" in data:
        data = data["init_graph"]
    try:
        return EnvGraph.from_dict(data)
    except DataError as exc:
        raise type(exc)(f"{where}: {exc.message}") from None


def _read_graph_bytes(p: Path) -> bytes:
    """The bytes of graph file ``p`` (DataError naming it when it is a folder or unreadable)."""
    if p.is_dir():
        raise DataError("graph path is a directory, not a JSON file", path=p)
    try:
        return p.read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read graph file: {exc.strerror}", path=p) from None


def load_graph_file(path: str | Path) -> EnvGraph:
    """Load a bare graph or an init_and_final_graphs file (``init_graph``) as an EnvGraph."""
    p = Path(path)
    return parse_graph_bytes(_read_graph_bytes(p), p)


class _GraphCache:
    """Parsed graphs keyed by file content (a copy under another name is parsed once).

    An entry matches when its file's bytes equal the new file's bytes (a length check, then a
    memcmp that stops at the first difference): exact, and cheaper than hashing the ~750 KB of
    a graph file (blake2b cost ~10% of a load: docs/design/interpreter.md)."""

    def __init__(self) -> None:
        self._entries: list[tuple[bytes, EnvGraph]] = []
        self.loads = 0

    def get(self, path: str) -> EnvGraph:
        p = Path(path)
        raw = _read_graph_bytes(p)
        for pos, (content, g) in enumerate(self._entries):
            if len(content) == len(raw) and content == raw:
                self._entries.append(self._entries.pop(pos))  # most recently used last
                return g
        g = parse_graph_bytes(raw, p)
        self.loads += 1
        self._entries.append((raw, g))
        if len(self._entries) > _CACHE_SIZE:
            del self._entries[0]
        return g


def _input_error(line: int, rid: Any, message: str, semantics: str, id_mode: str
                 ) -> dict[str, Any]:
    return {"line": line, "id": rid, "executable": None, "first_failed_step": None,
            "error_category": "input_error", "error": message, "n_steps": None,
            "exec_rate": None, "success": None, "gcr": None, "semantics": semantics,
            "id_mode": id_mode}


@dataclass(frozen=True, slots=True)
class _Request:
    line: int
    rid: Any
    text: str
    graph: str
    goal: Goal | None


def _read_request(line: int, raw: bytes, base_dir: Path | None
                  ) -> _Request | tuple[Any, str]:
    """The request of one input line, or (id, reason) when it cannot be run."""
    if not raw.strip():
        return None, "blank line: no request (output lines stay aligned with input lines)"
    too_big = LINE_BYTES.exceeded(len(raw), f"input line {line}")
    if too_big:
        return None, too_big
    try:
        req = orjson.loads(raw)
    except orjson.JSONDecodeError as exc:
        return None, f"input line {line} is not JSON: {exc.msg} at column {exc.colno}"
    if not isinstance(req, dict):
        return None, f"input line {line} must be a JSON object, got {type(req).__name__}"
    try:
        check_unique_keys(raw, req, path="input", line=line, what="request")
    except DataError as exc:
        return None, exc.message.removeprefix(f"input:{line}: ")
    rid = req.get("id")
    if rid is not None and (type(rid) is not str and type(rid) is not int):
        # an object or list id would be echoed into the output line as data: refuse it
        return None, (f"'id' must be a string or an integer, got {type(rid).__name__} "
                      f"{orjson.dumps(rid).decode()[:60]}")
    unknown = sorted(k for k in req if k not in _REQUEST_KEYS)
    if unknown:
        return rid, (f"unknown key {unknown[0]!r} in input line {line}; expected "
                     "id, program_text, graph, goal")
    text = req.get("program_text")
    graph = req.get("graph")
    if not isinstance(text, str):
        return rid, "'program_text' must be a string"
    if not isinstance(graph, str) or not graph:
        return rid, "'graph' must be the path of a graph JSON file"
    too_long = PROGRAM_STEPS.exceeded(text.count("\n") + 1, "'program_text'")
    if too_long:
        return rid, too_long
    goal = None
    if req.get("goal") is not None:
        try:
            goal = Goal.from_eai(req["goal"])
        except DataError as exc:
            return rid, f"'goal': {exc.message}"
    path = Path(graph)
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    return _Request(line, rid, text, str(path), goal)


def _run(req: _Request, cache: _GraphCache, semantics: str, id_mode: str,
         equivalence: Equivalence | None, graph: EnvGraph | None = None) -> dict[str, Any]:
    if graph is None:
        try:
            graph = cache.get(req.graph)
        except VhevalError as exc:
            return _input_error(req.line, req.rid, exc.message, semantics, id_mode)
    try:
        res = execute(req.text, graph, semantics=semantics, goal=req.goal,
                      equivalence=equivalence, id_mode=id_mode)
    except VhevalError as exc:
        return _input_error(req.line, req.rid, exc.message, semantics, id_mode)
    except Exception as exc:
        if strict_mode():
            raise
        bad = _input_error(req.line, req.rid, f"internal error {type(exc).__name__}: {exc}",
                           semantics, id_mode)
        bad["error_category"] = "internal_error"
        bad["traceback"] = traceback.format_exc()
        return bad
    out: dict[str, Any] = {"line": req.line, "id": req.rid}
    js = res.to_json()
    for k in _OUTPUT_KEYS:
        out[k] = js[k]
    out["semantics"] = res.semantics
    out["id_mode"] = res.id_mode
    if res.traceback is not None:
        out["traceback"] = res.traceback
    return out


def execute_request(line: str, *, semantics: str = "vh-dataset", id_mode: str = "node",
                    cache: _GraphCache | None = None, base_dir: Path | None = None,
                    equivalence: Equivalence | None = None, line_no: int = 1) -> dict[str, Any]:
    """Run one input line; always returns an output record."""
    got = _read_request(line_no, line.encode("utf-8", "surrogatepass"), base_dir)
    if not isinstance(got, _Request):
        return _input_error(line_no, got[0], got[1], semantics, id_mode)
    return _run(got, cache or _GraphCache(), semantics, id_mode, equivalence)


class OutputIsInput(Exception):
    """A graph named in the input is the output file (raised in a worker, picklable)."""


def _line(out: dict[str, Any]) -> tuple[bytes, int]:
    """An output line and what the summary counts it as (1 executable, 2 input error, 0 other).

    Counted from the record, not by searching the serialized bytes: an id or an error text
    may contain any bytes."""
    status = (1 if out["executable"] is True else
              2 if out["error_category"] == "input_error" else 0)
    return orjson.dumps(out), status


def _run_window(args: tuple[list[tuple[int, bytes]], str, str, str | None,
                            Equivalence | None, tuple[int, int] | None]
                ) -> list[tuple[bytes, int]]:
    """Run one window of lines grouped by graph; returns output lines (and their summary
    status) in input order.

    Raises:
        OutputIsInput: a graph file is the output (``guard``: its device and inode).
    """
    lines, semantics, id_mode, base, equivalence, guard = args
    cache = _worker_cache()
    base_dir = Path(base) if base else None
    out: list[tuple[bytes, int]] = [(b"", 0)] * len(lines)
    groups: dict[str, list[tuple[int, _Request]]] = {}
    for pos, (lineno, raw) in enumerate(lines):
        got = _read_request(lineno, raw, base_dir)
        if isinstance(got, _Request):
            groups.setdefault(got.graph, []).append((pos, got))
        else:
            out[pos] = _line(_input_error(lineno, got[0], got[1], semantics, id_mode))
    for path, items in groups.items():  # each graph file is read and parsed once per window
        if guard is not None and file_identity(path) == guard:
            raise OutputIsInput(f"{path} (input line {items[0][1].line})")
        try:
            graph = cache.get(path)
        except VhevalError as exc:
            for pos, req in items:
                out[pos] = _line(_input_error(req.line, req.rid, exc.message, semantics,
                                              id_mode))
            continue
        for pos, req in items:
            out[pos] = _line(_run(req, cache, semantics, id_mode, equivalence, graph))
    return out


_CACHE: _GraphCache | None = None


def _worker_cache() -> _GraphCache:
    global _CACHE
    if _CACHE is None:
        _CACHE = _GraphCache()
    return _CACHE


def read_program_file(path: Path) -> str:
    """A program text file (UTF-8, BOM dropped); DataError for a missing file, a folder, or
    more lines than the cap of steps per program (``vheval.limits.PROGRAM_STEPS``)."""
    if path.is_dir():
        raise DataError("program path is a directory, not a text file", path=path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read program file: {exc.strerror}", path=path) from None
    too_long = PROGRAM_STEPS.exceeded(raw.count(b"\n") + 1, "the program file")
    if too_long:
        raise DataError(too_long, path=path)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataError(f"program file is not UTF-8 text (byte {exc.start})", path=path) from None


def load_equivalence(path: Path) -> dict[str, list[str]]:
    """Read ``class_name_equivalence.json`` (script name -> equivalent graph class names)."""
    try:
        raw = path.read_bytes()
        data = orjson.loads(raw)
    except IsADirectoryError:
        raise DataError("equivalence path is a directory, not a JSON file", path=path) from None
    except OSError as exc:
        raise DataError(f"cannot read equivalence file: {exc.strerror}", path=path) from None
    except orjson.JSONDecodeError as exc:
        raise DataError(f"equivalence file is not JSON: {exc}", path=path) from None
    check_unique_keys(raw, data, path=path, what="equivalence file")
    if not isinstance(data, dict) or not all(isinstance(v, list) for v in data.values()):
        raise DataError("expected a JSON object {name: [class, ...]}", path=path)
    return {str(k): [str(x) for x in v] for k, v in data.items()}


def _split_lines(data: bytes) -> Iterator[tuple[int, bytes]]:
    """(1-based line number, bytes) for every line; only ``\\n`` separates lines."""
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    parts = data.split(b"\n")
    if parts and parts[-1] == b"":
        parts.pop()
    for i, part in enumerate(parts, start=1):
        yield i, part.removesuffix(b"\r")


def _windows(lines: Iterable[tuple[int, bytes]], size: int
             ) -> Iterator[list[tuple[int, bytes]]]:
    chunk: list[tuple[int, bytes]] = []
    for item in lines:
        chunk.append(item)
        if len(chunk) >= size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def execute_jsonl(input_path: Path, output_path: Path, *, semantics: str = "vh-dataset",
                  id_mode: str = "node", jobs: int = 1, window: int = WINDOW,
                  equivalence: Equivalence | None = None,
                  reads: Sequence[Path] = ()) -> BatchSummary:
    """Execute every request of a JSONL file into an output JSONL file, line for line.

    ``reads``: other files the command read (``--equivalence``); neither they, the input nor a
    graph named in it may be the output (same path or inode: exit 2, the output untouched).

    Relative graph paths are resolved against the input file's folder. ``jobs > 1`` runs
    windows in worker processes (each caches its graphs). The output is written to a temporary
    file and renamed into place when complete; an output that is also the input is refused.

    Raises:
        ConfigError: unknown semantics or id mode; an output path that is the input, a
            directory, or in a missing or read-only folder.
        DataError: the input file is missing or is a directory.
    """
    get_semantics(semantics)
    check_id_mode(id_mode)
    if input_path.is_dir():
        raise DataError("input is a directory, not a JSONL file", path=input_path)
    if not input_path.is_file():
        raise DataError("input file not found", path=input_path)
    out = check_output_path(output_path, inputs=[input_path, *reads])
    guard = file_identity(out) if not is_stdout(out) else None  # no graph may be the output
    base = str(input_path.resolve().parent)
    try:
        data = input_path.read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read input file: {exc.strerror}", path=input_path) from None
    tasks = ((w, semantics, id_mode, base, equivalence, guard)
             for w in _windows(_split_lines(data), window))
    try:
        with atomic_output(out, "wb", encoding=None) as fout:
            if jobs > 1:
                import multiprocessing as mp

                with mp.get_context("spawn").Pool(jobs) as pool:
                    return _write(pool.imap(_run_window, tasks), fout)
            return _write(map(_run_window, tasks), fout)
    except OutputIsInput as exc:
        raise ConfigError(f"--output {out} is also an input: the graph named in {exc}; writing "
                          "it would destroy the graph", hint="choose another --output path") from None


def _write(results: Iterable[Sequence[tuple[bytes, int]]], fout: Any) -> BatchSummary:
    counts = [0, 0, 0]
    for chunk in results:
        for line, status in chunk:
            fout.write(line + b"\n")
            counts[status] += 1
    return BatchSummary(sum(counts), counts[1], counts[2])
