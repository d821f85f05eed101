"""Graph loading for ``vheval execute``: init_graph-only parsing and the content-keyed cache."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import orjson
import pytest

from vheval.env.batch import _GraphCache, _init_graph_only, load_graph_file, parse_graph_bytes
from vheval.errors import DataError

_G: dict[str, Any] = {
    "nodes": [{"id": 1, "class_name": "kitchen", "category": "Rooms", "properties": [],
               "states": []},
              {"id": 2, "class_name": "character", "properties": [], "states": []}],
    "edges": [{"from_id": 2, "relation_type": "INSIDE", "to_id": 1}],
}
_F: dict[str, Any] = dict(_G, nodes=[*_G["nodes"], {"id": 5, "class_name": "final_graph"}])


def _dump(obj: Any) -> bytes:
    return orjson.dumps(obj)


@pytest.mark.parametrize(
    ("raw", "expected"),
    [
        (_dump({"init_graph": _G, "final_graph": _G}), _G),
        (_dump({"init_graph": _G, "final_graph": _G}) + b"\n  \n", _G),
        (b'{"init_graph" : ' + _dump(_G) + b' ,\n "final_graph": {"nodes": []}}', _G),
        (_dump({"init_graph": _F, "final_graph": _G}), _F),  # the name inside init_graph
    ],
)
def test_the_cut_before_final_graph_reads_init_graph(raw: bytes, expected: Any) -> None:
    assert _init_graph_only(raw) == expected
    assert parse_graph_bytes(raw, Path("g.json")).to_dict() == \
        parse_graph_bytes(_dump(expected), Path("g.json")).to_dict()


@pytest.mark.parametrize(
    "raw",
    [
        _dump({"init_graph": _G, "final_graph": _F}),  # last "final_graph" is not the key
        _dump({"final_graph": _G, "init_graph": _G}),  # init_graph after the cut
        _dump({"init_graph": _G}),
        _dump(_G),
        _dump({"init_graph": _G, "final_graph": _G})[:-2],  # truncated: no closing brace
        b'{"init_graph": {"a": ["final_graph", 1]}}',
        b'{"x": "final_graph"}',
    ],
)
def test_anything_else_is_parsed_whole(raw: bytes) -> None:
    assert _init_graph_only(raw) is None


@pytest.mark.parametrize("cut", [2, 60])
def test_a_truncated_file_is_still_a_data_error(tmp_path: Path, cut: int) -> None:
    p = tmp_path / "g.json"
    p.write_bytes(_dump({"init_graph": _G, "final_graph": _G})[:-cut])
    with pytest.raises(DataError, match="not JSON"):
        load_graph_file(p)


def test_cache_matches_content_not_names(tmp_path: Path) -> None:
    a, b, c = tmp_path / "a.json", tmp_path / "b.json", tmp_path / "c.json"
    a.write_bytes(_dump({"init_graph": _G, "final_graph": _G}))
    b.write_bytes(a.read_bytes())
    other = dict(_G, nodes=[*_G["nodes"], {"id": 3, "class_name": "cup"}])
    c.write_bytes(_dump(other))
    cache = _GraphCache()
    ga = cache.get(str(a))
    assert cache.get(str(b)) is ga and cache.loads == 1  # same bytes under another name
    assert 3 in cache.get(str(c)).nodes and cache.loads == 2
    a.write_bytes(_dump(dict(other, edges=[])))  # the same path, new content: parsed again
    assert not cache.get(str(a)).has_edge(2, "INSIDE", 1) and cache.loads == 3
