"""Small hand-made graphs for the models tests."""

from __future__ import annotations

from typing import Any

import pytest


def make_graph(*, fridge_open: bool = False, holding_cup: bool = False) -> dict[str, Any]:
    """A kitchen + bedroom house: the character stands by the fridge in the kitchen."""
    nodes = [
        {"id": 1, "class_name": "kitchen", "category": "Rooms", "states": []},
        {"id": 2, "class_name": "bedroom", "category": "Rooms", "states": []},
        {"id": 10, "class_name": "character", "category": "Characters", "states": []},
        {"id": 11, "class_name": "fridge", "category": "Appliances",
         "states": ["OPEN" if fridge_open else "CLOSED"]},
        {"id": 12, "class_name": "chair", "category": "Furniture", "states": []},
        {"id": 13, "class_name": "chair", "category": "Furniture", "states": []},
        {"id": 14, "class_name": "tv", "category": "Electronics", "states": ["ON"]},
        {"id": 15, "class_name": "cup", "category": "Props", "states": []},
        {"id": 16, "class_name": "wall", "category": "Walls", "states": []},
        {"id": 20, "class_name": "cup", "category": "Props", "states": []},
        {"id": 21, "class_name": "bed", "category": "Furniture", "states": []},
    ]
    edges = [
        {"from_id": 10, "to_id": 1, "relation_type": "INSIDE"},
        {"from_id": 10, "to_id": 11, "relation_type": "CLOSE"},
        {"from_id": 10, "to_id": 12, "relation_type": "CLOSE"},
        {"from_id": 10, "to_id": 13, "relation_type": "CLOSE"},
        {"from_id": 10, "to_id": 16, "relation_type": "CLOSE"},
        {"from_id": 10, "to_id": 11, "relation_type": "FACING"},
    ] + [{"from_id": i, "to_id": 1, "relation_type": "INSIDE"} for i in (11, 12, 13, 14, 15, 16)] + [
        {"from_id": i, "to_id": 2, "relation_type": "INSIDE"} for i in (20, 21)
    ]
    if holding_cup:
        edges.append({"from_id": 10, "to_id": 15, "relation_type": "HOLDS_RH"})
    return {"nodes": nodes, "edges": edges}


@pytest.fixture
def kitchen_graph() -> dict[str, Any]:
    return make_graph()


@pytest.fixture
def graph_factory() -> Any:
    """``make_graph`` itself, for tests that vary the state."""
    return make_graph
