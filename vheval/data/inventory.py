"""``vheval data info``: what a data root holds, and which files fail to parse (per file).

One streaming pass over the program dataset (program texts parsed, graph files parsed one at a
time and dropped), so memory stays at one member; nothing stops at the first bad file.
"""

from __future__ import annotations

import re
import time
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from vheval.data._io import parse_json
from vheval.data.goals import load_goal_specs
from vheval.data.graphs import check_graph_shape, read_json
from vheval.data.layout import find_layout
from vheval.data.programs import PROGRAM_RE, index_programs, parse_program_file, scene_number
from vheval.data.resources import RESOURCE_FILES
from vheval.data.sources import open_source
from vheval.errors import DataError

__all__ = ["Inventory", "Problem", "SceneInfo", "inventory"]


@dataclass(frozen=True, slots=True)
class SceneInfo:
    """One apartment's execution graph (and whether its geometry graph is present)."""

    scene: int
    env_id: str
    nodes: int
    edges: int
    rooms: tuple[str, ...]
    geometry_nodes: int | None
    """Nodes in ``TestScene{k}_graph.json``; None when absent."""


@dataclass(frozen=True, slots=True)
class Problem:
    """A file (or archive member) that failed to load, and why."""

    path: str
    reason: str
    line: int | None = None

    @classmethod
    def of(cls, exc: DataError, default_path: str | Path) -> Problem:
        """From a :class:`DataError`: its file, line and message without the location prefix."""
        path = exc.path or str(default_path)
        prefix = f"{path}:{exc.line}: " if exc.line is not None else f"{path}: "
        return cls(path, exc.message.removeprefix(prefix), exc.line)


@dataclass(slots=True)
class Inventory:
    """Everything ``vheval data info`` reports."""

    root: str
    scenes: list[SceneInfo] = field(default_factory=list)
    programs: int = 0
    programs_per_scene: dict[str, int] = field(default_factory=dict)
    titles: int = 0
    goal_specs: int = 0
    goal_specs_matched: int = 0
    """Goal specs whose (scene, N_M) names a program in the dataset."""
    goal_titles: int = 0
    """Distinct task titles that have goal specs."""
    graph_files: int = 0
    resources: dict[str, int] = field(default_factory=dict)
    """Resource file -> number of classes in it."""
    program_source: str | None = None
    problems: list[Problem] = field(default_factory=list)
    seconds: float = 0.0

    def to_json(self) -> dict[str, Any]:
        """JSON view: ``scenes`` is the list of scene ids, ``programs`` the program count."""
        return {
            "root": self.root,
            "scenes": [s.scene for s in self.scenes],
            "envs": [s.env_id for s in self.scenes],
            "scene_details": [asdict(s) for s in self.scenes],
            "programs": self.programs,
            "programs_per_scene": self.programs_per_scene,
            "titles": self.titles,
            "goal_specs": self.goal_specs,
            "goal_specs_matched": self.goal_specs_matched,
            "goal_titles": self.goal_titles,
            "graph_files": self.graph_files,
            "resources": self.resources,
            "program_source": self.program_source,
            "problems": [asdict(p) for p in self.problems],
            "seconds": round(self.seconds, 3),
        }


def _scenes(inv: Inventory, root: Path) -> None:
    layout = find_layout(root)
    for k in layout.scenes():
        path = layout.scene_graph(k)
        if path is None:
            continue
        try:
            g = check_graph_shape(read_json(path), str(path))
        except DataError as exc:
            inv.problems.append(Problem.of(exc, path))
            continue
        by_id = {n.get("id"): n for n in g["nodes"] if isinstance(n, dict)}
        rooms = tuple(str(n.get("class_name")) for n in by_id.values()
                      if n.get("category") == "Rooms")
        geo_nodes: int | None = None
        geo = layout.geometry_graph(k)
        if geo is not None:
            try:
                geo_nodes = len(check_graph_shape(read_json(geo), str(geo))["nodes"])
            except DataError as exc:
                inv.problems.append(Problem.of(exc, geo))
        inv.scenes.append(SceneInfo(k, f"env{k}", len(g["nodes"]), len(g["edges"]), rooms,
                                    geo_nodes))


_GRAPH_RE = re.compile(r"^(?:.*/)?init_and_final_graphs/[^/]+/[^/]+/file\d+_\d+\.json$")


def _programs(inv: Inventory, source_path: Path) -> set[tuple[int, str]]:
    """One pass: parse every program text and graph file; return the (scene, N_M) ids seen."""
    present: set[tuple[int, str]] = set()
    source = open_source(source_path)
    inv.program_source = str(source_path)
    per_scene: Counter[str] = Counter()
    titles: set[str] = set()
    names: list[str] = []
    wanted = lambda n: bool(PROGRAM_RE.match(n) or _GRAPH_RE.match(n))
    try:
        for name, data in source.iter_members(wanted):
            names.append(name)
            where = source.describe(name)
            try:
                m = PROGRAM_RE.match(name)
                if m is not None:
                    pf = parse_program_file(data, where)
                    per_scene[m["scene"]] += 1
                    titles.add(pf.title)
                    present.add((scene_number(m["scene"]), m["file"].removeprefix("file")))
                else:
                    doc = parse_json(data, where)
                    for key in ("init_graph", "final_graph"):
                        if not isinstance(doc, dict) or key not in doc:
                            raise DataError(f"expected keys 'init_graph' and 'final_graph', "
                                            f"missing {key!r}", path=where)
                        check_graph_shape(doc[key], f"{where}[{key}]")
                    inv.graph_files += 1
            except DataError as exc:
                inv.problems.append(Problem.of(exc, where))
    except DataError as exc:  # truncated/corrupt archive: report and keep what was read
        inv.problems.append(Problem.of(exc, source_path))
    try:
        index = index_programs(source, names=names)
        inv.problems.extend(Problem(p.split(": ", 1)[0], p.split(": ", 1)[-1])
                            for p in index.problems)
    except DataError as exc:
        inv.problems.append(Problem.of(exc, source_path))
    inv.programs = sum(per_scene.values())
    inv.programs_per_scene = dict(sorted(per_scene.items()))
    inv.titles = len(titles)
    return present


def inventory(root: str | Path) -> Inventory:
    """Inventory a data root (folder, or a program dataset archive).

    Raises:
        DataError: only when ``root`` itself is missing or not a data root; every other problem
            is listed in :attr:`Inventory.problems`.
    """
    t0 = time.perf_counter()
    layout = find_layout(root)
    inv = Inventory(root=str(layout.root))
    if layout.graphs_dir is not None:
        _scenes(inv, layout.root)
    if layout.resources_dir is not None:
        for name in RESOURCE_FILES:
            p = layout.resources_dir / name
            if not p.is_file():
                continue
            try:
                doc = read_json(p)
                inv.resources[name] = len(doc) if isinstance(doc, dict) else 0
            except DataError as exc:
                inv.problems.append(Problem.of(exc, p))
    present: set[tuple[int, str]] = set()
    if layout.programs is not None:
        present = _programs(inv, layout.programs)
    if layout.goal_file is not None:
        try:
            specs = load_goal_specs(layout.goal_file)
            inv.goal_specs = len(specs)
            inv.goal_specs_matched = sum(1 for k in specs if k in present)
            inv.goal_titles = len({s.title for s in specs.values()})
        except DataError as exc:
            inv.problems.append(Problem.of(exc, layout.goal_file))
    inv.seconds = time.perf_counter() - t0
    return inv
