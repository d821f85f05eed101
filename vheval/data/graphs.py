"""Environment graphs: load one by reference (cached per process) and check its shape.

Why a cache: every episode of one apartment shares a graph, and reading a member of a compressed
archive costs a decompression pass. The cache holds the parsed JSON of the last
:data:`GRAPH_CACHE_SIZE` references; callers must treat the returned dict as read-only
(``vheval.env.EnvGraph.from_dict`` builds its own indexed state from it).
"""

from __future__ import annotations

from collections import OrderedDict
from functools import lru_cache
from pathlib import Path
from typing import Any

from vheval.data._io import parse_json
from vheval.data.episode import GraphRef
from vheval.data.sources import DataSource, open_source
from vheval.errors import DataError

__all__ = [
    "GRAPH_CACHE_SIZE",
    "check_graph_shape",
    "clear_graph_cache",
    "load_graph",
    "read_json",
    "source_for",
]

GRAPH_CACHE_SIZE = 16
_GRAPHS: OrderedDict[GraphRef, dict[str, Any]] = OrderedDict()


@lru_cache(maxsize=32)
def source_for(path: str) -> DataSource:
    """One :class:`DataSource` per path and process (keeps a tar's member index in memory)."""
    return open_source(path)


def read_json(source: str | Path, member: str = "") -> Any:
    """Parse a JSON file, or a member of a directory/archive; :class:`DataError` on failure."""
    src = str(source)
    if not member:
        p = Path(src)
        try:
            data = p.read_bytes()
        except FileNotFoundError:
            raise DataError("file not found", path=p,
                            hint="check --data, or run `vheval data fetch`") from None
        except OSError as exc:
            raise DataError(f"cannot read: {exc}", path=p) from None
        return parse_json(data, str(p))
    ds = source_for(src)
    return parse_json(ds.read_bytes(member), ds.describe(member))


def check_graph_shape(doc: Any, where: str) -> dict[str, Any]:
    """A graph is a JSON object with list-valued ``nodes`` and ``edges``; returns it."""
    if not isinstance(doc, dict) or not isinstance(doc.get("nodes"), list) or not isinstance(
        doc.get("edges"), list
    ):
        got = type(doc).__name__ if not isinstance(doc, dict) else f"keys {sorted(doc)[:6]}"
        raise DataError(
            f"expected an environment graph (a JSON object with 'nodes' and 'edges' lists), got "
            f"{got}",
            path=where,
            hint="pass a TrimmedTestScene*_graph.json or an init_and_final_graphs file",
        )
    return doc


def load_graph(ref: GraphRef) -> dict[str, Any]:
    """The graph a :class:`GraphRef` points to (``key`` selects e.g. ``init_graph``). Cached.

    Raises:
        DataError: missing file/member, malformed JSON, missing key, or not a graph.
    """
    hit = _GRAPHS.get(ref)
    if hit is not None:
        _GRAPHS.move_to_end(ref)
        return hit
    doc = read_json(ref.source, ref.member)
    where = f"{ref.source}!{ref.member}" if ref.member else ref.source
    if ref.key:
        if not isinstance(doc, dict) or ref.key not in doc:
            keys = sorted(doc)[:6] if isinstance(doc, dict) else type(doc).__name__
            raise DataError(
                f"expected a top-level key {ref.key!r}, found {keys}",
                path=where,
                hint="init_and_final_graphs files hold 'init_graph' and 'final_graph'",
            )
        doc = doc[ref.key]
        where += f"[{ref.key}]"
    graph = check_graph_shape(doc, where)
    _GRAPHS[ref] = graph
    while len(_GRAPHS) > GRAPH_CACHE_SIZE:
        _GRAPHS.popitem(last=False)
    return graph


def clear_graph_cache() -> None:
    """Forget cached graphs and sources (tests; after files change on disk)."""
    _GRAPHS.clear()
    source_for.cache_clear()
