"""The official program dataset layout (``programs_processed_precond_nograb_morepreconds/``).

Layout, inside a directory, ``.zip`` or ``.tar.*`` (an optional top folder is allowed)::

    executable_programs/<Scene>_graph/<batch>/fileN_M.txt     title, description, step lines
    init_and_final_graphs/<Scene>_graph/<batch>/fileN_M.json  {"init_graph", "final_graph"}
    initstate/<Scene>_graph/<batch>/fileN_M.json               (optional) preconditions
    withoutconds/<Scene>_graph/<batch>/fileN_M.txt             (optional) program before grounding
    state_list/<Scene>_graph/<batch>/fileN_M.json              (optional) graph after every step

Only names are listed here; program text is read on demand and graphs are referenced
(:class:`~vheval.data.episode.GraphRef`), never loaded.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

from vheval.data._io import decode_text
from vheval.data.episode import GraphRef
from vheval.data.sources import DataSource
from vheval.errors import DataError

__all__ = [
    "ProgramFile",
    "ProgramIndex",
    "ProgramRecord",
    "index_programs",
    "iter_program_records",
    "parse_program_file",
    "scene_number",
]

DATASET_DIR = "programs_processed_precond_nograb_morepreconds"
PROGRAM_RE = re.compile(
    r"^(?P<prefix>(?:.*/)?)executable_programs/(?P<scene>[^/]+)/(?P<batch>[^/]+)/"
    r"(?P<file>file\d+_\d+)\.txt$"
)
_SCENE_RE = re.compile(r"(\d+)")
_EXTRAS = {"initstate": ".json", "withoutconds": ".txt", "state_list": ".json"}


@dataclass(frozen=True, slots=True)
class ProgramFile:
    """The parsed content of one ``executable_programs`` file."""

    title: str
    """Line 1: the task title (e.g. ``"Watch TV"``)."""
    description: str
    """Line 2: free-text description (may be empty)."""
    steps: tuple[str, ...]
    """Non-blank step lines after the header, stripped, in order."""

    @property
    def program_text(self) -> str:
        """The step lines joined by newlines (what :class:`Episode` stores)."""
        return "\n".join(self.steps)


@dataclass(frozen=True, slots=True)
class ProgramRecord:
    """One program of the dataset: where its files are, without reading them."""

    program_id: str
    """``"N_M"`` as in the EAI goal specs (from ``fileN_M.txt``)."""
    scene: str
    """Scene folder name, e.g. ``"TrimmedTestScene1_graph"``."""
    batch: str
    """Collection batch folder, e.g. ``"results_intentions_march-13-18"``."""
    source: str
    """The directory or archive holding the dataset (absolute path)."""
    member: str
    """The program text file inside ``source``."""
    graphs_member: str | None
    """The ``init_and_final_graphs`` JSON, when present."""
    initstate_member: str | None = None
    withoutconds_member: str | None = None
    state_list_member: str | None = None

    @property
    def scene_number(self) -> int:
        """1..7 for ``TrimmedTestScene{k}_graph``."""
        return scene_number(self.scene)

    @property
    def init_graph(self) -> GraphRef | None:
        """Reference to the program's ``init_graph`` (None when the graphs file is absent)."""
        if self.graphs_member is None:
            return None
        return GraphRef(self.source, self.graphs_member, "init_graph")

    @property
    def final_graph(self) -> GraphRef | None:
        """Reference to the program's ``final_graph``."""
        if self.graphs_member is None:
            return None
        return GraphRef(self.source, self.graphs_member, "final_graph")


def scene_number(scene: str) -> int:
    """The apartment number in a scene folder or file name (``TrimmedTestScene3_graph`` -> 3)."""
    m = _SCENE_RE.search(scene)
    if m is None:
        raise DataError(
            f"cannot read a scene number from {scene!r}; expected a name like "
            "'TrimmedTestScene1_graph'"
        )
    return int(m.group(1))


def parse_program_file(data: bytes, where: str) -> ProgramFile:
    """Parse one program file: line 1 title, line 2 description, then ``[ACTION] ...`` lines.

    Raises:
        DataError: not UTF-8, empty, or a step line that does not start with ``[``.
    """
    text = decode_text(data, where)
    lines = text.splitlines()
    if not lines or not lines[0].strip():
        raise DataError(
            "empty title; expected line 1 = task title, line 2 = description, then step lines "
            "such as '[WALK] <kitchen> (1.11)'",
            path=where,
            line=1,
        )
    title = lines[0].strip()
    description = lines[1].strip() if len(lines) > 1 else ""
    steps: list[str] = []
    for i, raw in enumerate(lines[2:], start=3):
        line = raw.strip()
        if not line:
            continue
        if not line.startswith("["):
            raise DataError(
                f"expected a step line like '[WALK] <kitchen> (1.11)', got {line[:60]!r}",
                path=where,
                line=i,
                hint="program files hold the title and description on lines 1-2 only",
            )
        steps.append(line)
    return ProgramFile(title, description, tuple(steps))


@dataclass(frozen=True, slots=True)
class ProgramIndex:
    """Every program record found in a source, in archive order, plus layout problems."""

    records: tuple[ProgramRecord, ...]
    problems: tuple[str, ...]
    """Per-file layout problems (e.g. a program without its graphs file)."""


def index_programs(source: DataSource, *, names: list[str] | None = None) -> ProgramIndex:
    """List the program records of a dataset source from member names alone (no reads).

    Raises:
        DataError: no ``executable_programs/<Scene>/<batch>/fileN_M.txt`` member at all.
    """
    all_names = source.names() if names is None else names
    present = set(all_names)
    records: list[ProgramRecord] = []
    problems: list[str] = []
    for name in all_names:
        m = PROGRAM_RE.match(name)
        if m is None:
            continue
        prefix, scene, batch, stem = m["prefix"], m["scene"], m["batch"], m["file"]
        rel = f"{scene}/{batch}/{stem}"
        graphs: str | None = f"{prefix}init_and_final_graphs/{rel}.json"
        if graphs not in present:
            problems.append(f"{source.describe(name)}: no init_and_final_graphs/{rel}.json")
            graphs = None
        extras = {
            k: (f"{prefix}{k}/{rel}{ext}" if f"{prefix}{k}/{rel}{ext}" in present else None)
            for k, ext in _EXTRAS.items()
        }
        records.append(
            ProgramRecord(
                program_id=stem.removeprefix("file"),
                scene=scene,
                batch=batch,
                source=str(source.path.resolve()),
                member=name,
                graphs_member=graphs,
                initstate_member=extras["initstate"],
                withoutconds_member=extras["withoutconds"],
                state_list_member=extras["state_list"],
            )
        )
    if not records:
        raise DataError(
            "no program files found; expected the VirtualHome program dataset layout "
            f"'[{DATASET_DIR}/]executable_programs/<Scene>_graph/<batch>/fileN_M.txt'",
            path=source.describe(),
            hint="point --data at the folder or archive from `vheval data fetch`",
        )
    return ProgramIndex(tuple(records), tuple(problems))


def iter_program_records(
    source: DataSource, index: ProgramIndex | None = None
) -> Iterator[tuple[ProgramRecord, ProgramFile]]:
    """Stream (record, parsed file) pairs in archive order: one pass, program texts only."""
    idx = index or index_programs(source)
    by_member = {r.member: r for r in idx.records}
    for name, data in source.iter_members(lambda n: n in by_member):
        yield by_member[name], parse_program_file(data, source.describe(name))
