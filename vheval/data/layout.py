"""Find the parts of a data root: the shared/official folder layout.

A data root is a folder holding any of::

    example_graphs/TrimmedTestScene{1..7}_graph.json   execution graphs
    example_graphs/TestScene{1..7}_graph.json          geometry (bounding boxes)
    resources/*.json                                   class equivalence, properties...
    eai/task_state_LTL_formula_accurate.json           goal specs
    programs_processed_precond_nograb_morepreconds/    the program dataset, as a folder,
    programs_processed_precond_nograb_morepreconds*.zip|.tar.*   or as an archive

or the program dataset itself (a folder or archive).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from vheval.data.goals import GOAL_FILE
from vheval.data.programs import DATASET_DIR
from vheval.data.sources import is_archive
from vheval.errors import DataError

__all__ = ["DataLayout", "find_layout"]

_TRIMMED = re.compile(r"^TrimmedTestScene(\d+)_graph\.json$")


@dataclass(frozen=True, slots=True)
class DataLayout:
    """Where each part of a data root lives (``None`` = absent)."""

    root: Path
    graphs_dir: Path | None
    resources_dir: Path | None
    goal_file: Path | None
    programs: Path | None
    """The program dataset: a folder or an archive."""

    def scenes(self) -> list[int]:
        """Scene numbers with a ``TrimmedTestScene{k}_graph.json``, ascending."""
        if self.graphs_dir is None:
            return []
        nums = [int(m.group(1)) for p in self.graphs_dir.iterdir() if (m := _TRIMMED.match(p.name))]
        return sorted(nums)

    def scene_graph(self, k: int) -> Path | None:
        """The execution graph of apartment ``k``."""
        p = None if self.graphs_dir is None else self.graphs_dir / f"TrimmedTestScene{k}_graph.json"
        return p if p is not None and p.is_file() else None

    def geometry_graph(self, k: int) -> Path | None:
        """The Unity export of apartment ``k`` (bounding boxes), when present."""
        p = None if self.graphs_dir is None else self.graphs_dir / f"TestScene{k}_graph.json"
        return p if p is not None and p.is_file() else None


def _find_programs(root: Path) -> Path | None:
    if (root / DATASET_DIR).is_dir():
        return root / DATASET_DIR
    archives = sorted(p for p in root.glob(f"{DATASET_DIR}*") if p.is_file() and is_archive(p))
    if archives:
        return archives[0]
    if (root / "executable_programs").is_dir():
        return root
    return None


def find_layout(root: str | Path) -> DataLayout:
    """Locate graphs, resources, goal specs and the program dataset under ``root``.

    Raises:
        DataError: ``root`` is missing or holds none of the known parts.
    """
    r = Path(root).expanduser()
    if not r.exists():
        raise DataError(
            "data root not found",
            path=r,
            hint="pass --data PATH (a folder like ../shared/virtualhome), set $VHEVAL_DATA, or run "
            "`vheval data fetch`",
        )
    if r.is_file():
        if not is_archive(r):
            raise DataError("expected a data folder, or a .zip/.tar.* program dataset archive",
                            path=r)
        return DataLayout(r, None, None, None, r)
    graphs = r / "example_graphs" if (r / "example_graphs").is_dir() else None
    if graphs is None and any(_TRIMMED.match(p.name) for p in r.iterdir()):
        graphs = r
    resources = r / "resources" if (r / "resources").is_dir() else None
    goal = next((p for p in (r / "eai" / GOAL_FILE, r / GOAL_FILE) if p.is_file()), None)
    layout = DataLayout(r, graphs, resources, goal, _find_programs(r))
    if graphs is None and resources is None and goal is None and layout.programs is None:
        raise DataError(
            "not a VirtualHome data root: expected example_graphs/, resources/, eai/ or the "
            f"program dataset ({DATASET_DIR}/ or its .zip/.tar.*)",
            path=r,
            hint="run `vheval data fetch --data PATH`, or point --data at ../shared/virtualhome",
        )
    return layout
