"""The schematic renderer: deterministic, views differ, states and holdings are visible."""

from __future__ import annotations

import copy
import hashlib
import io
import json
from pathlib import Path
from typing import Any

import pytest
from PIL import Image
from typer.testing import CliRunner

from vheval.env.render import CATEGORY_COLOURS, VIEWS, render
from vheval.errors import ConfigError, GraphError


def _bb(x: float, y: float, z: float, sx: float, sy: float, sz: float) -> dict[str, list[float]]:
    return {"center": [x, y, z], "size": [sx, sy, sz]}


def house(*, fridge: str = "CLOSED", tv: str = "OFF", holding: bool = False,
          near_tv: bool = False) -> dict[str, Any]:
    """A 6 x 6 m kitchen (x, z in 0..6) with its own boxes, like the demo fixtures."""
    nodes = [
        {"id": 1, "class_name": "kitchen", "category": "Rooms", "states": [],
         "bounding_box": _bb(3, 1.25, 3, 6, 2.5, 6)},
        {"id": 2, "class_name": "character", "category": "Characters", "states": []},
        {"id": 3, "class_name": "fridge", "category": "Appliances", "states": [fridge],
         "bounding_box": _bb(1.0, 0.9, 1.0, 1.6, 1.8, 1.6)},
        {"id": 4, "class_name": "tv", "category": "Electronics", "states": [tv],
         "bounding_box": _bb(5.0, 1.0, 5.0, 1.6, 0.8, 1.2)},
        {"id": 5, "class_name": "table", "category": "Furniture", "states": [],
         "bounding_box": _bb(3.0, 0.4, 3.0, 1.6, 0.8, 1.0)},
        {"id": 6, "class_name": "cup", "category": "Props", "states": []},
    ]
    close = 4 if near_tv else 3
    edges = [
        {"from_id": 2, "to_id": 1, "relation_type": "INSIDE"},
        {"from_id": 2, "to_id": close, "relation_type": "CLOSE"},
        {"from_id": 2, "to_id": 5, "relation_type": "FACING"},
    ] + [{"from_id": i, "to_id": 1, "relation_type": "INSIDE"} for i in (3, 4, 5)]
    if holding:
        edges.append({"from_id": 2, "to_id": 6, "relation_type": "HOLDS_RH"})
    else:
        edges.append({"from_id": 6, "to_id": 5, "relation_type": "ON"})
    return {"nodes": nodes, "edges": edges}


def png(image: Image.Image) -> bytes:
    buf = io.BytesIO()
    image.save(buf, format="PNG")
    return buf.getvalue()


@pytest.mark.parametrize("view", VIEWS)
def test_same_graph_same_bytes(view: str) -> None:
    assert png(render(house(), view=view)) == png(render(copy.deepcopy(house()), view=view))


def test_views_differ() -> None:
    images = {v: png(render(house(), view=v)) for v in VIEWS}
    assert len(set(images.values())) == 3


# the agent stands at the fridge facing the table; the tv is beyond the table. The front camera
# stands between table and agent looking back, so the tv is behind it there; the fridge is
# behind the agent's back in first person.
VISIBLE_CHANGES = [
    ("auto", {"fridge": "OPEN"}), ("auto", {"tv": "ON"}), ("auto", {"holding": True}),
    ("auto", {"near_tv": True}),
    ("first-person", {"tv": "ON"}), ("first-person", {"holding": True}),
    ("first-person", {"near_tv": True}),
    ("front-person", {"fridge": "OPEN"}), ("front-person", {"holding": True}),
    ("front-person", {"near_tv": True}),
]


@pytest.mark.parametrize(("view", "change"), VISIBLE_CHANGES)
def test_state_changes_change_the_pixels(view: str, change: dict[str, Any]) -> None:
    changed, base = render(house(**change), view=view), render(house(), view=view)
    assert hashlib.sha256(png(changed)).hexdigest() != hashlib.sha256(png(base)).hexdigest()


def test_plan_view_colours_objects_by_category() -> None:
    # 300 px wide, header 18 px: the 6.6 m frame (6 m room + 0.3 m margins) maps to 300 px
    image = render(house(), view="auto", size=(300, 318))
    scale = 300 / 6.6

    def pixel(x: float, z: float) -> tuple[int, ...]:
        return image.getpixel((round((x + 0.3) * scale), round(18 + (6.3 - z) * scale)))

    assert pixel(1.0, 0.6) == CATEGORY_COLOURS["Appliances"]  # fridge, below its label
    assert pixel(5.0, 4.7) == CATEGORY_COLOURS["Electronics"]  # tv
    assert pixel(2.5, 2.7) == CATEGORY_COLOURS["Furniture"]  # table, beside the cup


def test_held_objects_are_listed_and_schematic_is_labelled() -> None:
    held = render(house(holding=True), view="auto")
    free = render(house(), view="auto")
    w, h = held.size
    bottom = (0, h - 16, w, h)
    assert png(held.crop(bottom)) != png(free.crop(bottom))
    top = (0, 0, w, 16)
    assert held.crop(top).getpixel((1, 1)) == (40, 40, 40)  # the "SCHEMATIC ..." band


def test_unboxed_object_on_a_boxed_one_is_drawn() -> None:
    without = house()
    without["nodes"] = [n for n in without["nodes"] if n["id"] != 6]
    without["edges"] = [e for e in without["edges"] if 6 not in (e["from_id"], e["to_id"])]
    assert png(render(house(), view="auto")) != png(render(without, view="auto"))


def test_bad_inputs() -> None:
    with pytest.raises(ConfigError, match="view must be one of"):
        render(house(), view="top")
    with pytest.raises(ConfigError, match="size"):
        render(house(), size=(8, 8))
    with pytest.raises(GraphError):
        render({"edges": []})
    # no character, no boxes: still an image (the header says so), not a crash
    assert render({"nodes": [], "edges": []}).size == (384, 288)


def test_real_trimmed_scene_with_testscene_geometry(shared_vh: Path) -> None:
    base = shared_vh / "example_graphs"
    graph = json.loads((base / "TrimmedTestScene1_graph.json").read_text())
    geometry = json.loads((base / "TestScene1_graph.json").read_text())
    images = {v: render(graph, view=v, geometry=geometry) for v in VIEWS}
    for image in images.values():
        assert len(image.getcolors(maxcolors=1 << 16) or []) > 8  # objects drawn, not blank
    assert len({png(i) for i in images.values()}) == 3
    bare = render(graph, view="auto")  # trimmed nodes carry no boxes: a grid layout instead
    assert png(bare) != png(images["auto"])
    assert len(bare.getcolors(maxcolors=1 << 16) or []) > 8
    assert png(render(graph, view="auto", geometry=geometry)) == png(images["auto"])


def test_cli_render(tmp_path: Path, shared_vh: Path) -> None:
    from vheval_cli.app import app

    base = shared_vh / "example_graphs"
    out = tmp_path / "img.png"
    args = ["render", "--graph", str(base / "TrimmedTestScene1_graph.json"), "--geometry",
            str(base / "TestScene1_graph.json"), "--view", "front-person", "--out", str(out),
            "--size", "200x150"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert Image.open(out).size == (200, 150)
    bad = CliRunner().invoke(app, [*args[:-2], "--size", "big"])
    assert bad.exit_code == 2


def test_graph_without_any_boxes_gets_a_layout() -> None:
    g = house()
    for n in g["nodes"]:
        n.pop("bounding_box", None)
    plain = render(g, view="auto")
    assert len(plain.getcolors(maxcolors=1 << 16) or []) > 8
    assert png(render(house(fridge="OPEN"), view="auto")) != png(plain)
    g_open = copy.deepcopy(g)
    g_open["nodes"][2]["states"] = ["OPEN"]
    assert png(render(g_open, view="auto")) != png(plain)
    assert png(render(copy.deepcopy(g), view="auto")) == png(plain)


def test_render_file_reads_bare_and_init_and_final_graphs(tmp_path: Path) -> None:
    from vheval.env.render import render_file
    from vheval.errors import DataError

    (tmp_path / "bare.json").write_text(json.dumps(house()))
    (tmp_path / "pair.json").write_text(json.dumps({"init_graph": house(), "final_graph": {}}))
    a = render_file(tmp_path / "bare.json", tmp_path / "a.png", view="first-person")
    b = render_file(tmp_path / "pair.json", tmp_path / "out" / "b.png", view="first-person")
    assert a.read_bytes() == b.read_bytes() == png(render(house(), view="first-person"))
    (tmp_path / "bad.json").write_text('{"nodes": [}')
    with pytest.raises(DataError, match="not JSON") as info:
        render_file(tmp_path / "bad.json", tmp_path / "c.png")
    assert info.value.line == 1
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(GraphError):
        render_file(tmp_path / "list.json", tmp_path / "c.png")
