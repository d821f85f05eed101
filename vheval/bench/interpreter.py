"""The interpreter's fidelity harness and speed benchmark on the shared VirtualHome files.

One pass over the program archive (``vheval.data.open_source`` streaming, plain ``tarfile`` when
the data layer is absent, or an unpacked directory) yields each
program's init/final graphs with the reference verdict records that use them; nothing else is
kept in memory, so the 375 MB of graphs never sit in RAM at once.
"""

from __future__ import annotations

import gc
import json
import os
import statistics
import tarfile
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.env.executor import execute
from vheval.env.graph import EnvGraph
from vheval.errors import DataError

__all__ = [
    "ARCHIVE_NAME",
    "REFERENCE_MS_PER_PROGRAM",
    "REFERENCE_MS_PER_STEP",
    "VERDICT_FILES",
    "FidelityReport",
    "RecordOutcome",
    "ReferenceCase",
    "evaluate_fidelity",
    "find_data_root",
    "iter_cases",
    "load_verdicts",
    "run_benchmark",
]

ARCHIVE_NAME = "programs_processed_precond_nograb_morepreconds_scene1.tar.xz"
VERDICT_FILES = {
    "vh-dataset": "reference_verdicts_vh_dataset.jsonl",
    "vh-current": "reference_verdicts_vh_current.jsonl",
}
REFERENCE_MS_PER_PROGRAM = 14.0
"""The reference executor's median ms per program (graphs loaded; issue 3)."""
REFERENCE_MS_PER_PROGRAM_WITH_HISTORY = 70.0
"""The same with a state snapshot per step (``w_graph_list=True``)."""
REFERENCE_MS_PER_STEP = 0.63
"""The reference executor's ms per step."""
_ROOT_PREFIX = "programs_processed_precond_nograb_morepreconds/"


def find_data_root(data: Path | None = None) -> Path:
    """The folder holding the verdict files and the archive.

    Order: ``data``; ``$VHEVAL_DATA`` (or its ``virtualhome`` subfolder); ``../shared/virtualhome``
    next to the repository.
    """
    candidates: list[Path] = []
    if data is not None:
        candidates += [Path(data), Path(data) / "virtualhome"]
    env = os.environ.get("VHEVAL_DATA")
    if env:
        candidates += [Path(env), Path(env) / "virtualhome"]
    repo = Path(__file__).resolve().parents[2]
    candidates.append(repo / ".." / "shared" / "virtualhome")
    for c in candidates:
        if (c / VERDICT_FILES["vh-dataset"]).is_file():
            return c.resolve()
    raise DataError(
        "reference verdict files not found (looked in "
        + ", ".join(str(c) for c in candidates) + ")",
        hint="pass --data PATH (the folder holding reference_verdicts_vh_dataset.jsonl and "
             f"{ARCHIVE_NAME}) or set VHEVAL_DATA",
    )


def load_verdicts(root: Path, semantics: str) -> list[dict[str, Any]]:
    """The reference verdict records of one profile, in file order."""
    path = root / VERDICT_FILES[semantics]
    out = []
    with path.open(encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            if line.strip():
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError as exc:
                    raise DataError(f"invalid JSON: {exc}", path=path, line=lineno) from None
    return out


def graph_member(program_file: str) -> str:
    """The ``init_and_final_graphs`` twin of a program file (relative path)."""
    return program_file.replace("executable_programs/", "init_and_final_graphs/", 1)[:-4] + ".json"


@dataclass(slots=True)
class ReferenceCase:
    """One program's graphs and every verdict record (both profiles) that uses them."""

    graph_file: str
    """Relative path of the init_and_final_graphs file."""
    raw: bytes
    """The JSON bytes (parse with :meth:`graphs`)."""
    records: dict[str, list[tuple[int, dict[str, Any]]]]
    """Profile -> (record index, record) pairs."""

    def graphs(self) -> dict[str, Any]:
        """The parsed ``{"init_graph", "final_graph"}`` object."""
        data: dict[str, Any] = json.loads(self.raw)
        return data


def _iter_graph_bytes(root: Path, wanted: set[str]) -> Iterator[tuple[str, bytes]]:
    unpacked = root / "programs_processed_precond_nograb_morepreconds"
    if unpacked.is_dir():
        for rel in sorted(wanted):
            p = unpacked / rel
            if p.is_file():
                yield rel, p.read_bytes()
        return
    archive = root / ARCHIVE_NAME
    if not archive.is_file():
        raise DataError(f"program archive not found: {archive}")
    try:
        from vheval.data.sources import open_source
    except ImportError:  # the data layer is optional for this harness
        open_source = None  # type: ignore[assignment]
    if open_source is not None:
        prefix = len(_ROOT_PREFIX)
        src = open_source(archive)
        for name, data in src.iter_members(lambda n: n[prefix:] in wanted
                                           and n.startswith(_ROOT_PREFIX)):
            yield name[prefix:], data
        return
    with tarfile.open(archive, "r|xz") as tar:
        for member in tar:
            if not member.isfile() or not member.name.startswith(_ROOT_PREFIX):
                continue
            rel = member.name[len(_ROOT_PREFIX):]
            if rel in wanted:
                fh = tar.extractfile(member)
                if fh is not None:
                    yield rel, fh.read()


def iter_cases(root: Path, profiles: Sequence[str] = ("vh-dataset", "vh-current")
               ) -> Iterator[ReferenceCase]:
    """Stream every graph file the verdicts refer to, with its records (archive order)."""
    by_file: dict[str, dict[str, list[tuple[int, dict[str, Any]]]]] = {}
    for prof in profiles:
        for i, rec in enumerate(load_verdicts(root, prof)):
            by_file.setdefault(graph_member(rec["program_file"]), {}).setdefault(
                prof, []).append((i, rec))
    for rel, raw in _iter_graph_bytes(root, set(by_file)):
        yield ReferenceCase(rel, raw, by_file[rel])


@dataclass(frozen=True, slots=True)
class RecordOutcome:
    """Our verdict on one reference record, next to the reference's."""

    semantics: str
    index: int
    program_file: str
    mutation: str | None
    ref_executable: bool
    executable: bool
    ref_first_failed_step: int | None
    first_failed_step: int | None
    ref_n_steps: int
    n_steps: int
    ref_error: str | None
    error: str | None
    error_category: str | None
    ref_final_matches: bool | None
    final_matches: bool | None
    """Our final state equals the dataset's final_graph (None when not compared)."""

    @property
    def agrees(self) -> bool:
        """Executable, first failing step and step count all agree."""
        return (self.executable == self.ref_executable
                and self.first_failed_step == self.ref_first_failed_step
                and self.n_steps == self.ref_n_steps)


@dataclass(slots=True)
class FidelityReport:
    """Every record's outcome, with the summary numbers the tests and docs quote."""

    outcomes: list[RecordOutcome] = field(default_factory=list)
    goal_failures: list[tuple[str, str]] = field(default_factory=list)
    goals_checked: int = 0
    peer_outcomes: list[tuple[str, str | None, tuple[bool, int | None, int],
                              tuple[bool, int | None, int]]] = field(default_factory=list)
    """(program file, mutation, peer's (executable, first_failed_step, n_steps), vheval's)."""

    def select(self, semantics: str, *, originals: bool | None = None) -> list[RecordOutcome]:
        out = [o for o in self.outcomes if o.semantics == semantics]
        if originals is not None:
            out = [o for o in out if (o.mutation is None) == originals]
        return out

    def summary(self) -> dict[str, Any]:
        res: dict[str, Any] = {}
        for prof in sorted({o.semantics for o in self.outcomes}):
            allr = self.select(prof)
            orig = self.select(prof, originals=True)
            nonexec = [o for o in allr if not o.ref_executable]
            # reference crashes ("EXCEPTION ...") get readable messages here by design
            nonexec_msg = [o for o in nonexec if not (o.ref_error or "").startswith("EXCEPTION")]
            finals = [o for o in orig if o.final_matches is not None]
            res[prof] = {
                "records": len(allr),
                "executable_agree_all": sum(o.executable == o.ref_executable for o in allr)
                / max(1, len(allr)),
                "executable_agree_originals": sum(o.executable == o.ref_executable for o in orig)
                / max(1, len(orig)),
                "first_failed_step_agree_nonexec": sum(
                    o.first_failed_step == o.ref_first_failed_step for o in nonexec)
                / max(1, len(nonexec)),
                "error_message_agree_nonexec": sum(o.error == o.ref_error for o in nonexec)
                / max(1, len(nonexec)),
                "error_message_agree_nonexec_without_crashes": sum(
                    o.error == o.ref_error for o in nonexec_msg) / max(1, len(nonexec_msg)),
                "final_state_vs_dataset_agree": sum(
                    o.final_matches == o.ref_final_matches for o in finals) / max(1, len(finals)),
                "final_state_equal_dataset": sum(bool(o.final_matches) for o in finals),
            }
        res["goals"] = {"checked": self.goals_checked, "failed": len(self.goal_failures)}
        return res


def state_signature(g: EnvGraph) -> tuple[set[tuple[int, str]], set[tuple[int, str, int]]]:
    """What the reference compares: (id, state) pairs and edge triples."""
    return g.state_set(), g.edge_set()


def evaluate_fidelity(root: Path, *, goals: Mapping[str, Any] | None = None,
                      peer: Any = None) -> FidelityReport:
    """Run every reference record under its profile and compare (one archive pass).

    Args:
        root: data folder (see :func:`find_data_root`).
        goals: optional EAI goal file contents; each original with a goal spec is checked for
            success under ``vh-dataset``.
        peer: a :class:`vheval.bench.peer.Peer`: every ``vh-current`` record is also run in
            EAI's ``(node_id)`` form by the peer and by vheval (``id_mode="node"``), and the two
            verdicts are kept in :attr:`FidelityReport.peer_outcomes`.
    """
    from vheval.env.goals import Goal

    eai: dict[str, Any] = {}
    if goals is not None:
        for task in goals.get("scene_1", {}).values():
            eai.update(task)
    report = FidelityReport()
    for case in iter_cases(root):
        data = case.graphs()
        init = EnvGraph.from_dict(data["init_graph"])
        peer_graph = None if peer is None else peer.load_graph(data["init_graph"])
        final_sig: tuple[Any, Any] | None = None
        for prof, recs in case.records.items():
            for idx, rec in recs:
                goal = None
                key = Path(rec["program_file"]).stem.removeprefix("file")
                if prof == "vh-dataset" and rec["mutation"] is None and key in eai:
                    goal = Goal.from_eai(eai[key])
                res = execute(rec["program_text"], init, semantics=prof, goal=goal)
                final_matches: bool | None = None
                if rec["mutation"] is None and res.executable:
                    if final_sig is None:
                        final_sig = state_signature(
                            EnvGraph.from_dict(data["final_graph"]))
                    final_matches = state_signature(res.final_env()) == final_sig
                report.outcomes.append(RecordOutcome(
                    prof, idx, rec["program_file"], rec["mutation"], rec["executable"],
                    res.executable, rec["first_failed_step"], res.first_failed_step,
                    rec["n_steps"], res.n_steps, rec["error"], res.error, res.error_category,
                    rec.get("final_state_matches_dataset"), final_matches,
                ))
                if peer is not None and prof == "vh-current":
                    from vheval.bench.peer import to_node_id_form

                    text = to_node_id_form(rec["program_text"])
                    pv = peer.run(text, peer_graph)
                    ours = execute(text, init, semantics=prof, id_mode="node")
                    report.peer_outcomes.append((
                        rec["program_file"], rec["mutation"],
                        (pv.executable, pv.first_failed_step, pv.n_steps),
                        (ours.executable, ours.first_failed_step, ours.n_steps)))
                if goal is not None:
                    report.goals_checked += 1
                    if not res.success:
                        failed = [c for c, ok in res.goal_detail if not ok]
                        report.goal_failures.append((key, ", ".join(failed)))
    return report


def run_benchmark(root: Path, *, repeats: int = 3, limit: int | None = None) -> dict[str, Any]:
    """Time graph loading and execution on the originals and the mutated records.

    Programs are parsed and graphs loaded outside the timed execution (as the reference's
    14 ms/program was measured); every timed run also records its per-step state history
    (deltas). Graph loading is timed separately: ``median_graph_load_ms`` parses the
    init_and_final file (both graphs) and indexes ``init_graph``; ``median_graph_index_ms`` is
    :meth:`EnvGraph.from_dict` alone. ``median_ms_state_snapshot`` rebuilds one mid-program
    state from the deltas. Each program's best of ``repeats`` runs is kept.
    """
    from vheval.program.parser import parse_program

    load_ms: list[float] = []
    index_ms: list[float] = []
    per_prog: dict[str, list[float]] = {"original": [], "mutated": []}
    steps: dict[str, int] = {"original": 0, "mutated": 0}
    snapshot_ms: list[float] = []
    for n_case, case in enumerate(iter_cases(root, profiles=("vh-dataset",))):
        if limit is not None and n_case >= limit:
            break
        t0 = time.perf_counter()
        gc.disable()  # as vheval.env.batch.load_graph_file does
        try:
            data = json.loads(case.raw)
        finally:
            gc.enable()
        t1 = time.perf_counter()
        g = EnvGraph.from_dict(data["init_graph"])
        t2 = time.perf_counter()
        load_ms.append((t2 - t0) * 1000)
        index_ms.append((t2 - t1) * 1000)
        del data
        for _, rec in case.records["vh-dataset"]:
            prog = parse_program(rec["program_text"])
            kind = "original" if rec["mutation"] is None else "mutated"
            best = float("inf")
            res = None
            for _ in range(repeats):
                t = time.perf_counter()
                res = execute(prog, g)
                best = min(best, time.perf_counter() - t)
            if res is None:  # repeats < 1
                continue
            per_prog[kind].append(best * 1000)
            steps[kind] += max(1, len(res.steps))
            if kind == "original" and res.n_executed:
                t = time.perf_counter()
                res.state_at(res.n_executed // 2)
                snapshot_ms.append((time.perf_counter() - t) * 1000)
    allp = per_prog["original"] + per_prog["mutated"]
    total_ms = sum(allp)
    n_steps = steps["original"] + steps["mutated"]
    med = statistics.median(allp) if allp else 0.0
    out: dict[str, Any] = {
        "programs": len(allp),
        "programs_per_s": (len(allp) / (total_ms / 1000)) if total_ms else 0.0,
        "median_ms_per_program": med,
        "median_ms_per_program_original": statistics.median(per_prog["original"])
        if per_prog["original"] else 0.0,
        "median_ms_per_program_mutated": statistics.median(per_prog["mutated"])
        if per_prog["mutated"] else 0.0,
        "ms_per_step": (total_ms / n_steps) if n_steps else 0.0,
        "median_graph_load_ms": statistics.median(load_ms) if load_ms else 0.0,
        "median_graph_index_ms": statistics.median(index_ms) if index_ms else 0.0,
        "graphs": len(load_ms),
        "median_ms_state_snapshot": statistics.median(snapshot_ms) if snapshot_ms else 0.0,
        "reference_median_ms_per_program": REFERENCE_MS_PER_PROGRAM,
        "reference_median_ms_per_program_with_history": REFERENCE_MS_PER_PROGRAM_WITH_HISTORY,
        "reference_ms_per_step": REFERENCE_MS_PER_STEP,
    }
    out["speedup_per_program"] = (REFERENCE_MS_PER_PROGRAM / med) if med else None
    out["speedup_per_step"] = (REFERENCE_MS_PER_STEP / out["ms_per_step"]) if out[
        "ms_per_step"] else None
    return out
