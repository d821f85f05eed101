"""Detailed results of the interpreter on the reference records and on generated programs, as
one digest: ``python -m tests.env.core_digest DATA`` prints it as JSON. The core test runs it
once in-process (the compiled core) and once with ``VHEVAL_PURE_PYTHON=1`` and compares."""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vheval._core import core_status
from vheval.bench.interpreter import iter_cases
from vheval.bench.peer import to_node_id_form
from vheval.env import EnvGraph, execute
from vheval.env.result import ExecutionResult

__all__ = ["digest"]


def _detail(res: ExecutionResult) -> list[Any]:
    steps = [(s.index, s.text, s.ok, s.error_category, s.message, s.changes, s.node_ids)
             for s in res.steps]
    final = res.final_env()
    return [res.executable, res.first_failed_step, res.error_category, res.error, res.n_steps,
            res.n_executed, res.warnings, steps, sorted(final.state_set()),
            sorted(final.edge_set())]


def digest(root: Path, n_per_kind: int = 40) -> dict[str, Any]:
    """``{"core", "n", "sha256"}`` over every verdict record (both profiles, both id modes) and
    ``n_per_kind`` generated programs of each kind on the 14 example graphs."""
    h = hashlib.sha256()
    n = 0
    for item in details(root, n_per_kind):
        h.update(item.encode())
        n += 1
    return {"core": core_status()["core"], "n": n, "sha256": h.hexdigest()}


def details(root: Path, n_per_kind: int) -> Iterator[str]:
    """Each result's details as text, in a fixed order."""
    from tests.env.peer_programs import generate, load_graphs

    texts = []
    for case in iter_cases(root):
        g = EnvGraph.from_dict(json.loads(case.raw)["init_graph"])
        for prof, recs in sorted(case.records.items()):
            for _, rec in recs:
                texts.append(rec["program_text"])
                for mode, text in (("node", to_node_id_form(rec["program_text"])),
                                   ("class", rec["program_text"])):
                    yield repr(_detail(execute(text, g, semantics=prof, id_mode=mode)))
    graphs = {k: EnvGraph.from_dict(v) for k, v in load_graphs(root / "example_graphs").items()}
    for _, name, text in generate(texts, graphs, None, n_per_kind=n_per_kind, seed=7):
        for prof in ("vh-current", "vh-dataset"):
            yield repr(_detail(execute(text, graphs[name], semantics=prof)))


if __name__ == "__main__":
    print(json.dumps(digest(Path(sys.argv[1]))))
