"""The interpreter's fidelity harness on the shared VirtualHome files.

One pass over the program archive (``vheval.data.open_source`` streaming, or an unpacked
directory) yields each program's init/final graphs with the reference verdict records that use
them; nothing else is kept in memory, so the 375 MB of graphs never sit in RAM at once. The
speed benchmark (vheval against the peer, measured in the same run) is
:mod:`vheval.bench.interpreter_speed`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vheval.bench.interpreter_speed import run_benchmark
from vheval.data.sources import open_source
from vheval.env.executor import execute
from vheval.env.graph import EnvGraph
from vheval.errors import DataError
from vheval.paths import data_root

__all__ = [
    "ARCHIVE_NAME",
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
_ROOT_PREFIX = "programs_processed_precond_nograb_morepreconds/"


def find_data_root(data: Path | None = None) -> Path:
    """The folder holding the verdict files and the archive, by vheval's one data-root rule
    (:func:`vheval.paths.data_root`: ``--data``, else ``$VHEVAL_DATA``, else the user data dir),
    or its ``virtualhome`` subfolder."""
    root = data_root(data)
    for c in (root, root / "virtualhome"):
        if (c / VERDICT_FILES["vh-dataset"]).is_file():
            return c.resolve()
    raise DataError(
        f"reference verdict files not found in data root {root} (nor in {root / 'virtualhome'})",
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
    prefix = len(_ROOT_PREFIX)
    src = open_source(archive)
    for name, data in src.iter_members(lambda n: n[prefix:] in wanted
                                       and n.startswith(_ROOT_PREFIX)):
        yield name[prefix:], data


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
    from vheval.env.goals import Goal, has_conditions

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
                if (prof == "vh-dataset" and rec["mutation"] is None and key in eai
                        and has_conditions(eai[key])):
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
