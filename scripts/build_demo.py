#!/usr/bin/env python3
"""Generate the embedded demo benchmark (``fixtures/demo``) from the readable spec below.

Everything here is authored by the project (no VirtualHome data is copied); the output uses the
official VirtualHome formats so every loader reads it:

    fixtures/demo/example_graphs/TrimmedTestScene{1..7}_graph.json   execution graphs (env1..env7)
    fixtures/demo/example_graphs/TestScene{1..7}_graph.json          same + bounding boxes
    fixtures/demo/programs_processed_precond_nograb_morepreconds.zip program dataset layout
    fixtures/demo/eai/task_state_LTL_formula_accurate.json           EAI goal specs
    fixtures/demo/resources/*.json                                   class knowledge (demo classes)
    fixtures/demo/summaries.json                                     reference start summaries
    fixtures/demo/splits.json                                        held-out (novel) task titles

Gold programs are executed with ``vheval.env.execute`` (vh-dataset semantics) to produce each
``final_graph``; the build fails if any gold program does not execute or reach its goal.

Usage: ``python scripts/build_demo.py [--out fixtures/demo] [--seed 7]``
"""

from __future__ import annotations

import argparse
import io
import json
import random
import sys
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
DATASET = "programs_processed_precond_nograb_morepreconds"
BATCH = "demo_tasks"

# --------------------------------------------------------------------------------------------
# Object classes: category, properties, default states (VirtualHome vocabulary)
# --------------------------------------------------------------------------------------------
PLUGGED = ["PLUGGED_IN"]
CLASSES: dict[str, tuple[str, list[str], list[str]]] = {
    "bathroom": ("Rooms", [], []),
    "bedroom": ("Rooms", [], []),
    "kitchen": ("Rooms", [], []),
    "livingroom": ("Rooms", [], []),
    "floor": ("Floor", ["SURFACES"], []),
    "door": ("Doors", ["CAN_OPEN"], ["OPEN"]),
    "doorjamb": ("Doors", [], []),
    "character": ("Characters", [], []),
    "hands_both": ("Characters", ["BODY_PART"], []),
    "light": ("Electronics", ["HAS_SWITCH", "HAS_PLUG"], ["ON", *PLUGGED]),
    # kitchen
    "fridge": ("Appliances", ["CAN_OPEN", "HAS_SWITCH", "CONTAINERS", "HAS_PLUG"],
               ["CLOSED", *PLUGGED]),
    "microwave": ("Appliances", ["CAN_OPEN", "HAS_SWITCH", "CONTAINERS", "HAS_PLUG"],
                  ["CLOSED", "OFF", *PLUGGED]),
    "dishwasher": ("Appliances", ["CAN_OPEN", "HAS_SWITCH", "CONTAINERS"], ["CLOSED", "OFF"]),
    "coffe_maker": ("Appliances", ["RECIPIENT", "CAN_OPEN", "HAS_SWITCH", "CONTAINERS",
                                   "HAS_PLUG"], ["CLOSED", "OFF", *PLUGGED]),
    "kitchen_counter": ("Furniture", ["SURFACES"], []),
    "kitchen_cabinet": ("Furniture", ["SURFACES", "CAN_OPEN", "CONTAINERS"], ["CLOSED"]),
    "sink": ("Furniture", ["RECIPIENT", "CONTAINERS"], []),
    "faucet": ("Furniture", ["HAS_SWITCH"], ["OFF"]),
    "table": ("Furniture", ["SURFACES", "MOVABLE"], []),
    "chair": ("Furniture", ["SURFACES", "GRABBABLE", "SITTABLE", "MOVABLE"], []),
    "garbage_can": ("Furniture", ["CAN_OPEN", "CONTAINERS", "MOVABLE"], ["OPEN"]),
    "plate": ("Props", ["SURFACES", "GRABBABLE", "RECIPIENT", "MOVABLE"], ["DIRTY"]),
    "bowl": ("Props", ["GRABBABLE", "RECIPIENT", "MOVABLE"], ["CLEAN"]),
    "mug": ("Props", ["GRABBABLE", "RECIPIENT", "POURABLE", "MOVABLE"], ["CLEAN"]),
    "food_apple": ("Food", ["GRABBABLE", "EATABLE", "CUTTABLE", "MOVABLE"], []),
    "food_bread": ("Food", ["GRABBABLE", "EATABLE", "CUTTABLE", "MOVABLE"], []),
    "food_steak": ("Food", ["GRABBABLE", "EATABLE", "CUTTABLE", "MOVABLE"], []),
    "food_chicken": ("Food", ["GRABBABLE", "EATABLE", "CUTTABLE", "MOVABLE"], []),
    "milk": ("Food", ["GRABBABLE", "DRINKABLE", "POURABLE", "CAN_OPEN", "MOVABLE"], []),
    "juice": ("Food", ["GRABBABLE", "DRINKABLE", "POURABLE", "MOVABLE"], []),
    # living room
    "sofa": ("Furniture", ["SURFACES", "SITTABLE", "LIEABLE", "MOVABLE"], []),
    "television": ("Electronics", ["HAS_SWITCH", "LOOKABLE", "HAS_PLUG"], ["OFF", *PLUGGED]),
    "coffee_table": ("Furniture", ["SURFACES", "MOVABLE"], []),
    "bookshelf": ("Furniture", ["SURFACES", "CONTAINERS"], []),
    "radio": ("Electronics", ["GRABBABLE", "HAS_SWITCH", "HAS_PLUG", "MOVABLE"],
              ["OFF", *PLUGGED]),
    "remote_control": ("Electronics", ["GRABBABLE", "HAS_SWITCH", "MOVABLE"], ["OFF"]),
    "cellphone": ("Electronics", ["GRABBABLE", "HAS_SWITCH", "HAS_PLUG", "MOVABLE"],
                  ["OFF", *PLUGGED]),
    "novel": ("Props", ["GRABBABLE", "CUTTABLE", "CAN_OPEN", "READABLE", "HAS_PAPER", "MOVABLE"],
              ["CLOSED"]),
    "magazine": ("Props", ["GRABBABLE", "CAN_OPEN", "READABLE", "HAS_PAPER", "MOVABLE"],
                 ["CLOSED"]),
    "pillow": ("Decor", ["GRABBABLE", "MOVABLE"], []),
    "paper": ("Props", ["GRABBABLE", "CUTTABLE", "READABLE", "HAS_PAPER", "MOVABLE"], []),
    # bedroom
    "bed": ("Furniture", ["SURFACES", "SITTABLE", "LIEABLE"], []),
    "nightstand": ("Furniture", ["SURFACES", "CAN_OPEN", "CONTAINERS"], ["CLOSED"]),
    "closet": ("Furniture", ["CAN_OPEN", "CONTAINERS"], ["CLOSED"]),
    "desk": ("Furniture", ["SURFACES", "MOVABLE"], []),
    "computer": ("Electronics", ["HAS_SWITCH", "LOOKABLE"], ["OFF"]),
    "keyboard": ("Electronics", ["GRABBABLE", "HAS_PLUG", "MOVABLE"], []),
    "clothes_jacket": ("Clothes", ["GRABBABLE", "HANGABLE", "CLOTHES", "MOVABLE"], []),
    "clothes_pants": ("Clothes", ["GRABBABLE", "HANGABLE", "CLOTHES", "MOVABLE"], []),
    "clothes_shirt": ("Clothes", ["GRABBABLE", "HANGABLE", "CLOTHES", "MOVABLE"], []),
    # bathroom
    "toilet": ("Furniture", ["SITTABLE", "CAN_OPEN", "CONTAINERS"], ["CLOSED"]),
    "bathroom_counter": ("Furniture", ["SURFACES"], []),
    "washing_machine": ("Appliances", ["RECIPIENT", "CAN_OPEN", "HAS_SWITCH", "CONTAINERS",
                                       "HAS_PLUG"], ["CLOSED", "OFF", *PLUGGED]),
    "soap": ("Props", ["GRABBABLE", "MOVABLE", "CREAM"], []),
    "toothbrush": ("Props", ["GRABBABLE", "RECIPIENT", "MOVABLE"], []),
    "tooth_paste": ("Props", ["GRABBABLE", "POURABLE", "CAN_OPEN", "MOVABLE", "CREAM"], []),
    "towel": ("Props", ["GRABBABLE", "COVER_OBJECT", "MOVABLE"], []),
}

#: script names that may denote other graph classes (demo subset, VirtualHome convention)
EQUIVALENCE = {
    "fridge": ["freezer"], "sofa": ["couch"], "tv": ["television"], "mug": ["cup"],
    "computer": ["laptop"], "garbage_can": ["trashcan"], "phone": ["cellphone"],
    "book": ["novel"], "coffee_maker": ["coffe_maker"], "plate": ["dish"],
}

#: box size (x, y, z metres) per class for the geometry graph
SIZES: dict[str, tuple[float, float, float]] = {
    "fridge": (0.9, 1.9, 0.8), "microwave": (0.5, 0.3, 0.4), "dishwasher": (0.6, 0.85, 0.6),
    "coffe_maker": (0.25, 0.35, 0.25), "kitchen_counter": (2.0, 0.9, 0.6),
    "kitchen_cabinet": (1.2, 0.8, 0.4), "sink": (0.6, 0.2, 0.5), "faucet": (0.1, 0.3, 0.1),
    "table": (1.4, 0.75, 0.9), "chair": (0.5, 0.9, 0.5), "garbage_can": (0.35, 0.6, 0.35),
    "sofa": (2.0, 0.85, 0.9), "television": (1.2, 0.7, 0.1), "coffee_table": (1.0, 0.45, 0.6),
    "bookshelf": (1.0, 1.8, 0.35), "bed": (1.6, 0.6, 2.0), "nightstand": (0.5, 0.55, 0.4),
    "closet": (1.2, 2.0, 0.6), "desk": (1.2, 0.75, 0.6), "computer": (0.5, 0.4, 0.2),
    "toilet": (0.4, 0.8, 0.7), "bathroom_counter": (1.2, 0.85, 0.55),
    "washing_machine": (0.6, 0.85, 0.6), "light": (0.3, 0.2, 0.3), "character": (0.5, 1.8, 0.5),
    "door": (0.9, 2.1, 0.1), "doorjamb": (0.9, 2.1, 0.1),
}
SMALL = (0.2, 0.15, 0.2)

ROOM_WORDS = {"livingroom": "living room", "kitchen": "kitchen", "bedroom": "bedroom",
              "bathroom": "bathroom"}


def words(cls: str) -> str:
    """How a class reads in a sentence (``food_apple`` -> ``apple``)."""
    special = {"coffe_maker": "coffee maker", "tooth_paste": "toothpaste",
               "hands_both": "hands"}
    if cls in special:
        return special[cls]
    if cls in ROOM_WORDS:
        return ROOM_WORDS[cls]
    for prefix in ("food_", "clothes_"):
        cls = cls.removeprefix(prefix)
    return cls.replace("_", " ")


# --------------------------------------------------------------------------------------------
# Apartments: rooms, doors and furniture with what rests on / inside it
# --------------------------------------------------------------------------------------------
@dataclass
class Item:
    cls: str
    children: list[tuple[str, str]] = field(default_factory=list)
    """(class, "ON" | "INSIDE") objects placed on / in this item."""
    near: list[str] = field(default_factory=list)
    """Classes of sibling items within reach (CLOSE edges both ways)."""
    faces: list[str] = field(default_factory=list)
    """Classes this item faces (FACING edges), e.g. a sofa facing the television."""
    states: list[str] | None = None


@dataclass
class ApartmentSpec:
    rooms: dict[str, list[Item]]
    doors: list[tuple[str, str, str]]
    """(room, room, "door" | "doorjamb")."""
    light_off: str
    """The room whose light starts OFF (target of "Turn on light")."""
    food: str
    drink: str
    meal: str
    readable: str
    clothes: str
    tasks: list[str]


def kitchen(food: str, drink: str, *, meal: str, dishwasher: bool, washer: bool) -> list[Item]:
    items = [
        Item("fridge", [(drink, "INSIDE"), (meal, "INSIDE"), ("food_chicken", "INSIDE")]),
        Item("kitchen_counter", [(food, "ON"), ("plate", "ON"), ("mug", "ON")],
             near=["sink", "microwave", "coffe_maker", "kitchen_cabinet"]),
        Item("kitchen_cabinet", [("bowl", "INSIDE")]),
        Item("sink", [("faucet", "ON")], near=["kitchen_counter"]),
        Item("microwave"),
        Item("coffe_maker"),
        Item("table", [("paper", "ON")], near=["chair"]),
        Item("chair", near=["table"], faces=["table"]),
        Item("garbage_can"),
    ]
    if dishwasher:
        items.append(Item("dishwasher", near=["sink"]))
    if washer:
        items.append(Item("washing_machine"))
    return items


def living(readable: str, *, radio: bool, desk: bool) -> list[Item]:
    items = [
        Item("sofa", [("pillow", "ON")], near=["coffee_table"], faces=["television"]),
        Item("television", near=["coffee_table"]),
        Item("coffee_table", [("remote_control", "ON"), ("cellphone", "ON")], near=["sofa"]),
        Item("bookshelf", [(readable, "ON")]),
    ]
    if radio:
        items.append(Item("radio", near=["bookshelf"]))
    if desk:
        items.extend(desk_items())
    return items


def desk_items() -> list[Item]:
    return [
        Item("desk", [("computer", "ON"), ("keyboard", "ON")], near=["chair"]),
        Item("chair", near=["desk", "computer", "keyboard"], faces=["computer"]),
    ]


def bedroom(clothes: str, *, radio: bool, desk: bool) -> list[Item]:
    items = [
        Item("bed", [("pillow", "ON"), (clothes, "ON")], near=["nightstand"]),
        Item("nightstand", [("magazine", "ON")], near=["bed"]),
        Item("closet", [("clothes_shirt", "INSIDE")]),
    ]
    if radio:
        items.append(Item("radio", near=["nightstand"]))
    if desk:
        items.extend(desk_items())
    return items


def bathroom(*, washer: bool) -> list[Item]:
    items = [
        Item("toilet"),
        Item("sink", [("faucet", "ON"), ("soap", "ON")], near=["bathroom_counter"]),
        Item("bathroom_counter", [("toothbrush", "ON"), ("tooth_paste", "ON"), ("towel", "ON")],
             near=["sink"]),
        Item("garbage_can"),
    ]
    if washer:
        items.append(Item("washing_machine"))
    return items


HUB = [("livingroom", "kitchen", "doorjamb"), ("livingroom", "bedroom", "door"),
       ("livingroom", "bathroom", "door")]
CHAIN = [("kitchen", "livingroom", "doorjamb"), ("livingroom", "bedroom", "door"),
         ("bedroom", "bathroom", "door")]


def apartments() -> dict[int, ApartmentSpec]:
    """The seven apartments (env1..env7). Task lists use the keys of :data:`TASKS`."""
    def make(k: int, *, doors: list[tuple[str, str, str]], food: str, drink: str, meal: str,
             readable: str, clothes: str, radio_in: str, desk_in: str, washer_in: str,
             dishwasher: bool, light_off: str, tasks: list[str]) -> ApartmentSpec:
        return ApartmentSpec(
            rooms={
                "kitchen": kitchen(food, drink, meal=meal, dishwasher=dishwasher,
                                   washer=washer_in == "kitchen"),
                "livingroom": living(readable, radio=radio_in == "livingroom",
                                     desk=desk_in == "livingroom"),
                "bedroom": bedroom(clothes, radio=radio_in == "bedroom",
                                   desk=desk_in == "bedroom"),
                "bathroom": bathroom(washer=washer_in == "bathroom"),
            },
            doors=doors, light_off=light_off, food=food, drink=drink, meal=meal,
            readable=readable,
            clothes=clothes, tasks=tasks,
        )

    return {
        1: make(1, doors=HUB, food="food_apple", drink="juice", meal="food_steak",
                readable="novel", clothes="clothes_jacket", radio_in="livingroom",
                desk_in="bedroom", washer_in="bathroom", dishwasher=True, light_off="bedroom",
                tasks=["turn_on_light", "watch_tv", "put_groceries", "wash_hands", "go_to_sleep",
                       "browse_internet", "make_coffee", "throw_away_paper"]),
        2: make(2, doors=CHAIN, food="food_bread", drink="milk", meal="food_chicken",
                readable="magazine", clothes="clothes_pants", radio_in="bedroom",
                desk_in="livingroom", washer_in="bathroom", dishwasher=False,
                light_off="kitchen",
                tasks=["turn_on_light", "relax_on_sofa", "drink", "wash_dishes_by_hand",
                       "read_book", "listen_to_music", "wash_clothes"]),
        3: make(3, doors=HUB, food="food_apple", drink="milk", meal="food_steak",
                readable="novel", clothes="clothes_shirt", radio_in="livingroom",
                desk_in="bedroom", washer_in="kitchen", dishwasher=True, light_off="livingroom",
                tasks=["watch_tv", "get_food_from_fridge", "wash_dishes_with_dishwasher",
                       "go_to_toilet", "pick_up_phone", "put_away_clothes", "cook_food"]),
        4: make(4, doors=CHAIN, food="food_bread", drink="juice", meal="food_chicken",
                readable="novel", clothes="clothes_jacket", radio_in="bedroom",
                desk_in="bedroom", washer_in="bathroom", dishwasher=False,
                light_off="bathroom",
                tasks=["turn_on_light", "put_groceries", "brush_teeth", "set_up_table",
                       "tidy_books", "relax_on_sofa", "browse_internet"]),
        5: make(5, doors=HUB, food="food_apple", drink="juice", meal="food_chicken",
                readable="magazine", clothes="clothes_pants", radio_in="livingroom",
                desk_in="livingroom", washer_in="kitchen", dishwasher=True,
                light_off="bedroom",
                tasks=["drink", "go_to_sleep", "wash_clothes", "listen_to_music", "wash_hands",
                       "pick_up_phone", "cook_food"]),
        6: make(6, doors=CHAIN, food="food_bread", drink="milk", meal="food_steak",
                readable="novel", clothes="clothes_shirt", radio_in="bedroom",
                desk_in="bedroom", washer_in="bathroom", dishwasher=True, light_off="kitchen",
                tasks=["watch_tv", "read_book", "wash_dishes_with_dishwasher", "make_coffee",
                       "go_to_toilet", "throw_away_paper", "get_food_from_fridge"]),
        7: make(7, doors=HUB, food="food_apple", drink="juice", meal="food_steak",
                readable="magazine", clothes="clothes_jacket", radio_in="livingroom",
                desk_in="livingroom", washer_in="bathroom", dishwasher=False,
                light_off="livingroom",
                tasks=["turn_on_light", "put_away_clothes", "brush_teeth", "set_up_table",
                       "wash_dishes_by_hand", "tidy_books", "watch_tv", "put_groceries"]),
    }


# --------------------------------------------------------------------------------------------
# Graph construction (nodes, edges, geometry)
# --------------------------------------------------------------------------------------------
ROOM_ORDER = ["livingroom", "kitchen", "bedroom", "bathroom"]
ROOM_SIZE = (6.0, 2.6, 5.0)


@dataclass
class Built:
    graph: dict[str, Any]
    geometry: dict[str, Any]
    ids: dict[tuple[str, str], int]
    """(room, class) -> first node id of that class in that room."""
    rooms: dict[str, int]
    character: int
    parent: dict[int, tuple[int, str]]
    """node id -> (parent node id, relation) for placed objects."""
    cls: dict[int, str]
    room_of: dict[int, str]


def build_apartment(k: int, spec: ApartmentSpec) -> Built:
    nodes: list[dict[str, Any]] = []
    boxes: dict[int, dict[str, list[float]]] = {}
    edges: set[tuple[int, str, int]] = set()
    ids: dict[tuple[str, str], int] = {}
    parent: dict[int, tuple[int, str]] = {}
    cls_of: dict[int, str] = {}
    room_of: dict[int, str] = {}
    next_id = [1]

    def add(cls: str, center: tuple[float, float, float], size: tuple[float, float, float],
            states: list[str] | None = None) -> int:
        nid = next_id[0]
        next_id[0] += 1
        cat, props, default = CLASSES[cls]
        nodes.append({"id": nid, "class_name": cls, "category": cat, "properties": list(props),
                      "states": list(default if states is None else states),
                      "prefab_name": f"DEMO_{cls}"})
        boxes[nid] = {"center": [round(c, 3) for c in center], "size": list(size)}
        cls_of[nid] = cls
        return nid

    def close(a: int, b: int) -> None:
        edges.add((a, "CLOSE", b))
        edges.add((b, "CLOSE", a))

    # rooms on a 2x2 grid, shifted per apartment so the apartments differ in layout
    order = ROOM_ORDER[k % 4:] + ROOM_ORDER[: k % 4]
    rooms: dict[str, int] = {}
    centers: dict[str, tuple[float, float]] = {}
    for i, room in enumerate(order):
        cx, cz = (i % 2) * ROOM_SIZE[0], (i // 2) * ROOM_SIZE[2]
        centers[room] = (cx, cz)
        rooms[room] = add(room, (cx, ROOM_SIZE[1] / 2, cz), ROOM_SIZE)
        room_of[rooms[room]] = room
    for room in order:
        cx, cz = centers[room]
        fl = add("floor", (cx, 0.0, cz), (ROOM_SIZE[0], 0.02, ROOM_SIZE[2]))
        edges.add((fl, "INSIDE", rooms[room]))
        room_of[fl] = room
    for a, b, kind in spec.doors:
        (ax, az), (bx, bz) = centers[a], centers[b]
        d = add(kind, ((ax + bx) / 2, 1.05, (az + bz) / 2), SIZES[kind])
        edges.add((d, "BETWEEN", rooms[a]))
        edges.add((d, "BETWEEN", rooms[b]))
        edges.add((d, "INSIDE", rooms[a]))
        room_of[d] = a
    for room in order:
        cx, cz = centers[room]
        lid = add("light", (cx, ROOM_SIZE[1] - 0.1, cz), SIZES["light"],
                  states=["OFF", *PLUGGED] if room == spec.light_off else None)
        edges.add((lid, "INSIDE", rooms[room]))
        ids[(room, "light")] = lid
        room_of[lid] = room
    for room in order:
        cx, cz = centers[room]
        items = spec.rooms[room]
        by_cls: dict[str, int] = {}
        for j, item in enumerate(items):
            sx, sy, sz = SIZES.get(item.cls, SMALL)
            # furniture along the walls, the first items on the +z wall: an agent standing at
            # the room's centre looks along +z (the renderer's default heading) and sees them
            slot = [(-1.6, 1.8), (0.6, 1.9), (2.3, 1.2), (-2.3, 0.2), (2.3, -0.8),
                    (0.0, -1.9), (-2.2, -1.8), (2.2, -1.9), (-1.0, 0.6), (1.0, 0.6),
                    (0.0, -0.8)][j % 11]
            fx, fz = cx + slot[0], cz + slot[1]
            fid = add(item.cls, (fx, sy / 2, fz), (sx, sy, sz), item.states)
            edges.add((fid, "INSIDE", rooms[room]))
            ids.setdefault((room, item.cls), fid)
            by_cls[item.cls] = fid
            room_of[fid] = room
            for c, (child, rel) in enumerate(item.children):
                csx, csy, csz = SIZES.get(child, SMALL)
                top = sy if rel == "ON" else sy / 2
                oid = add(child, (fx - sx / 3 + c * sx / 3, top + csy / 2, fz), (csx, csy, csz))
                edges.add((oid, rel, fid))
                edges.add((oid, "INSIDE", rooms[room]))
                close(oid, fid)
                ids.setdefault((room, child), oid)
                parent[oid] = (fid, rel)
                room_of[oid] = room
                by_cls.setdefault(child, oid)
        for item in items:
            me = by_cls[item.cls]
            for other in item.near:
                if other in by_cls:
                    close(me, by_cls[other])
            for other in item.faces:
                if other in by_cls:
                    edges.add((me, "FACING", by_cls[other]))
    char_room = order[0]
    ch = add("character", (centers[char_room][0], 0.9, centers[char_room][1]), SIZES["character"])
    edges.add((ch, "INSIDE", rooms[char_room]))
    room_of[ch] = char_room
    hands = add("hands_both", (centers[char_room][0], 1.0, centers[char_room][1]), SMALL)
    edges.add((hands, "INSIDE", rooms[char_room]))
    room_of[hands] = char_room
    ids[("*", "hands_both")] = hands
    edge_list = [{"from_id": a, "relation_type": r, "to_id": b} for a, r, b in sorted(edges)]
    graph = {"nodes": nodes, "edges": edge_list}
    geometry = {"nodes": [{**n, "bounding_box": boxes[n["id"]]} for n in nodes],
                "edges": edge_list}
    return Built(graph, geometry, ids, rooms, ch, parent, cls_of, room_of)


def with_character_in(graph: dict[str, Any], b: Built, room: str) -> dict[str, Any]:
    """A copy of the apartment graph with the character (and hands) starting in ``room``."""
    movers = {b.character, b.ids[("*", "hands_both")]}
    edges = [e for e in graph["edges"]
             if not (e["from_id"] in movers and e["relation_type"] == "INSIDE")]
    edges += [{"from_id": m, "relation_type": "INSIDE", "to_id": b.rooms[room]}
              for m in sorted(movers)]
    edges.sort(key=lambda e: (e["from_id"], e["relation_type"], e["to_id"]))
    return {"nodes": graph["nodes"], "edges": edges}


# --------------------------------------------------------------------------------------------
# Tasks: title, descriptions, gold program, goal and reference summaries
# --------------------------------------------------------------------------------------------
@dataclass
class Task:
    title: str
    description: str
    steps: list[tuple[str, list[tuple[str, int]]]]
    goal: list[dict[str, Any]]
    actions: list[str]
    focus: list[int]
    """Node ids the reference summaries mention (first = the task's main object)."""


class Ctx:
    """Look-ups on one built apartment for the task templates."""

    def __init__(self, spec: ApartmentSpec, b: Built) -> None:
        self.spec, self.b = spec, b

    def room_with(self, cls: str) -> str:
        for room in ROOM_ORDER:
            if (room, cls) in self.b.ids:
                return room
        raise KeyError(f"no {cls} in the apartment")

    def node(self, cls: str, room: str | None = None) -> tuple[str, int]:
        r = room or self.room_with(cls)
        return cls, self.b.ids[(r, cls)]

    def room(self, name: str) -> tuple[str, int]:
        return name, self.b.rooms[name]


def st(ref: tuple[str, int], state: str) -> dict[str, Any]:
    return {"id": ref[1], "class_name": ref[0], "state": state}


def ed(a: tuple[str, int], rel: str, b: tuple[str, int]) -> dict[str, Any]:
    return {"from_id": a[1], "relation_type": rel, "to_id": b[1]}


def _pick_up(c: Ctx, obj: tuple[str, int]) -> list[tuple[str, list[tuple[str, int]]]]:
    room = c.b.room_of[obj[1]]
    return [("WALK", [c.room(room)]), ("WALK", [obj]), ("FIND", [obj]), ("GRAB", [obj])]


def t_turn_on_light(c: Ctx) -> Task:
    room = c.spec.light_off
    light = c.node("light", room)
    return Task("Turn on light", f"Go to the {words(room)} and switch on the light.",
                [("WALK", [c.room(room)]), ("WALK", [light]), ("FIND", [light]),
                 ("SWITCHON", [light])],
                [st(light, "ON")], [], [light[1], c.b.rooms[room]])


def t_watch_tv(c: Ctx) -> Task:
    tv, sofa = c.node("television"), c.node("sofa")
    return Task("Watch TV", "Turn on the television, sit on the sofa and watch a show.",
                [("WALK", [c.room("livingroom")]), ("WALK", [tv]), ("SWITCHON", [tv]),
                 ("WALK", [sofa]), ("SIT", [sofa]), ("WATCH", [tv])],
                [st(tv, "ON"), st(tv, "PLUGGED_IN"), ed(("character", c.b.character), "FACING",
                                                        tv)],
                ["LOOKAT|WATCH"], [tv[1], sofa[1]])


def t_relax_on_sofa(c: Ctx) -> Task:
    sofa = c.node("sofa")
    ch = ("character", c.b.character)
    return Task("Relax on sofa", "Walk to the living room and sit down on the sofa to rest.",
                [("WALK", [c.room("livingroom")]), ("WALK", [sofa]), ("FIND", [sofa]),
                 ("SIT", [sofa])],
                [st(ch, "SITTING"), ed(ch, "ON", sofa)], [], [sofa[1]])


def t_go_to_sleep(c: Ctx) -> Task:
    bed = c.node("bed")
    ch = ("character", c.b.character)
    return Task("Go to sleep", "Go to the bedroom, lie down on the bed and sleep.",
                [("WALK", [c.room("bedroom")]), ("WALK", [bed]), ("LIE", [bed]), ("SLEEP", [])],
                [st(ch, "LYING"), ed(ch, "ON", bed)], ["SLEEP"], [bed[1]])


def t_go_to_toilet(c: Ctx) -> Task:
    toilet = c.node("toilet")
    ch = ("character", c.b.character)
    return Task("Go to toilet", "Walk to the bathroom and sit on the toilet.",
                [("WALK", [c.room("bathroom")]), ("WALK", [toilet]), ("FIND", [toilet]),
                 ("SIT", [toilet])],
                [st(ch, "SITTING"), ed(ch, "ON", toilet)], [], [toilet[1]])


def t_pick_up_phone(c: Ctx) -> Task:
    phone = c.node("cellphone")
    ch = ("character", c.b.character)
    return Task("Pick up phone", "The phone is on the coffee table; pick it up.",
                _pick_up(c, phone), [ed(ch, "HOLDS_RH", phone)], [], [phone[1]])


def t_put_groceries(c: Ctx) -> Task:
    food, fridge = c.node(c.spec.food), c.node("fridge")
    return Task("Put groceries in Fridge",
                f"Take the {words(food[0])} from the counter and put it in the fridge.",
                [*_pick_up(c, food), ("WALK", [fridge]), ("OPEN", [fridge]),
                 ("PUTIN", [food, fridge]), ("CLOSE", [fridge])],
                [ed(food, "INSIDE", fridge), st(fridge, "CLOSED")], [], [food[1], fridge[1]])


def t_get_food(c: Ctx) -> Task:
    fridge, meal = c.node("fridge"), c.node("food_chicken")
    ch = ("character", c.b.character)
    return Task("Get food from fridge", "Open the fridge, take out the chicken and close it.",
                [("WALK", [c.room("kitchen")]), ("WALK", [fridge]), ("OPEN", [fridge]),
                 ("WALK", [meal]), ("GRAB", [meal]), ("CLOSE", [fridge])],
                [ed(ch, "HOLDS_RH", meal), st(fridge, "CLOSED")], [], [fridge[1], meal[1]])


def t_drink(c: Ctx) -> Task:
    fridge, drink = c.node("fridge"), c.node(c.spec.drink)
    ch = ("character", c.b.character)
    return Task("Drink", f"I am thirsty, so I take the {words(drink[0])} from the fridge and "
                "drink it.",
                [("WALK", [c.room("kitchen")]), ("WALK", [fridge]), ("OPEN", [fridge]),
                 ("WALK", [drink]), ("GRAB", [drink]), ("CLOSE", [fridge]), ("DRINK", [drink])],
                [ed(ch, "HOLDS_RH", drink)], ["DRINK"], [drink[1], fridge[1]])


def t_cook_food(c: Ctx) -> Task:
    fridge, meal, mw = c.node("fridge"), c.node(c.spec.meal), c.node("microwave")
    return Task("Cook some food", f"Take the {words(meal[0])} out of the fridge and heat it in "
                "the microwave.",
                [("WALK", [c.room("kitchen")]), ("WALK", [fridge]), ("OPEN", [fridge]),
                 ("WALK", [meal]), ("GRAB", [meal]), ("CLOSE", [fridge]), ("WALK", [mw]),
                 ("OPEN", [mw]), ("PUTIN", [meal, mw]), ("CLOSE", [mw]), ("SWITCHON", [mw])],
                [ed(meal, "INSIDE", mw), st(mw, "CLOSED"), st(mw, "ON")], [],
                [meal[1], mw[1], fridge[1]])


def t_wash_hands(c: Ctx) -> Task:
    sink, faucet = c.node("sink", "bathroom"), c.node("faucet", "bathroom")
    soap, hands = c.node("soap"), ("hands_both", c.b.ids[("*", "hands_both")])
    return Task("Wash hands", "Go to the bathroom sink, turn on the water and wash my hands "
                "with soap.",
                [("WALK", [c.room("bathroom")]), ("WALK", [sink]), ("FIND", [faucet]),
                 ("SWITCHON", [faucet]), ("FIND", [soap]), ("GRAB", [soap]), ("FIND", [hands]),
                 ("WASH", [hands]), ("PUTBACK", [soap, sink]), ("SWITCHOFF", [faucet])],
                [st(faucet, "OFF"), ed(soap, "ON", sink)], ["RINSE|WASH"],
                [sink[1], soap[1], faucet[1]])


def t_brush_teeth(c: Ctx) -> Task:
    paste, brush = c.node("tooth_paste"), c.node("toothbrush")
    sink, faucet = c.node("sink", "bathroom"), c.node("faucet", "bathroom")
    ch = ("character", c.b.character)
    return Task("Brush teeth", "Put toothpaste on the toothbrush, then rinse it at the sink.",
                [("WALK", [c.room("bathroom")]), ("WALK", [brush]), ("GRAB", [brush]),
                 ("FIND", [paste]), ("GRAB", [paste]), ("POUR", [paste, brush]),
                 ("WALK", [sink]), ("FIND", [faucet]), ("SWITCHON", [faucet]),
                 ("RINSE", [brush]), ("SWITCHOFF", [faucet])],
                [ed(ch, "HOLDS_RH", brush), st(faucet, "OFF")], ["RINSE|WASH"],
                [brush[1], paste[1], sink[1]])


def t_wash_dishes_by_hand(c: Ctx) -> Task:
    plate = c.node("plate")
    sink, faucet = c.node("sink", "kitchen"), c.node("faucet", "kitchen")
    return Task("Wash dishes by hand", "Put the dirty plate in the kitchen sink and wash it "
                "under running water.",
                [*_pick_up(c, plate), ("WALK", [sink]), ("PUTIN", [plate, sink]),
                 ("FIND", [faucet]), ("SWITCHON", [faucet]), ("WASH", [plate]),
                 ("SWITCHOFF", [faucet])],
                [st(plate, "CLEAN"), st(faucet, "OFF")], ["WASH|RINSE|SCRUB|WIPE"],
                [plate[1], sink[1]])


def t_wash_dishes_dishwasher(c: Ctx) -> Task:
    plate, dw = c.node("plate"), c.node("dishwasher")
    return Task("Wash dishes with dishwasher", "Load the dirty plate into the dishwasher and "
                "start it.",
                [*_pick_up(c, plate), ("WALK", [dw]), ("OPEN", [dw]), ("PUTIN", [plate, dw]),
                 ("CLOSE", [dw]), ("SWITCHON", [dw])],
                [ed(plate, "INSIDE", dw), st(dw, "CLOSED"), st(dw, "ON")], [],
                [plate[1], dw[1]])


def t_wash_clothes(c: Ctx) -> Task:
    clothes, wm = c.node(c.spec.clothes), c.node("washing_machine")
    return Task("Wash clothes", f"Bring the {words(clothes[0])} to the washing machine and "
                "start a wash.",
                [*_pick_up(c, clothes), ("WALK", [c.room(c.room_with("washing_machine"))]),
                 ("WALK", [wm]), ("OPEN", [wm]), ("PUTIN", [clothes, wm]), ("CLOSE", [wm]),
                 ("SWITCHON", [wm])],
                [ed(clothes, "INSIDE", wm), st(wm, "CLOSED"), st(wm, "ON")], [],
                [clothes[1], wm[1]])


def t_put_away_clothes(c: Ctx) -> Task:
    clothes, closet = c.node(c.spec.clothes), c.node("closet")
    return Task("Put away clothes", f"Hang the {words(clothes[0])} from the bed in the closet.",
                [*_pick_up(c, clothes), ("WALK", [closet]), ("OPEN", [closet]),
                 ("PUTIN", [clothes, closet]), ("CLOSE", [closet])],
                [ed(clothes, "INSIDE", closet), st(closet, "CLOSED")], [],
                [clothes[1], closet[1]])


def t_read_book(c: Ctx) -> Task:
    book, sofa = c.node(c.spec.readable, "livingroom"), c.node("sofa")
    ch = ("character", c.b.character)
    return Task("Read book", f"Take the {words(book[0])} from the bookshelf, sit on the sofa and "
                "read.",
                [*_pick_up(c, book), ("WALK", [sofa]), ("SIT", [sofa]), ("READ", [book])],
                [ed(ch, "HOLDS_RH", book), st(ch, "SITTING")], ["READ|LOOKAT"],
                [book[1], sofa[1]])


def t_tidy_books(c: Ctx) -> Task:
    mag, shelf = c.node("magazine", "bedroom"), c.node("bookshelf")
    return Task("Tidy up books", "Carry the magazine from the nightstand to the bookshelf.",
                [*_pick_up(c, mag), ("WALK", [c.room("livingroom")]), ("WALK", [shelf]),
                 ("PUTBACK", [mag, shelf])],
                [ed(mag, "ON", shelf)], [], [mag[1], shelf[1]])


def t_listen_to_music(c: Ctx) -> Task:
    radio = c.node("radio")
    room = c.room_with("radio")
    seat = c.node("sofa") if room == "livingroom" else c.node("bed")
    ch = ("character", c.b.character)
    return Task("Listen to music", "Switch on the radio and sit down to listen to music.",
                [("WALK", [c.room(room)]), ("WALK", [radio]), ("SWITCHON", [radio]),
                 ("WALK", [seat]), ("SIT", [seat])],
                [st(radio, "ON"), st(ch, "SITTING")], [], [radio[1], seat[1]])


def t_browse_internet(c: Ctx) -> Task:
    room = c.room_with("desk")
    comp, chair, kb = c.node("computer"), c.node("chair", room), c.node("keyboard")
    ch = ("character", c.b.character)
    return Task("Browse internet", "Turn on the computer, sit at the desk and type a search.",
                [("WALK", [c.room(room)]), ("WALK", [comp]), ("SWITCHON", [comp]),
                 ("WALK", [chair]), ("SIT", [chair]), ("FIND", [kb]), ("TYPE", [kb])],
                [st(comp, "ON"), st(ch, "SITTING")], ["TYPE"], [comp[1], chair[1]])


def t_make_coffee(c: Ctx) -> Task:
    mug, cm = c.node("mug"), c.node("coffe_maker")
    return Task("Make coffee", "Put a mug under the coffee maker and switch it on.",
                [*_pick_up(c, mug), ("WALK", [cm]), ("PUTBACK", [mug, cm]), ("SWITCHON", [cm])],
                [ed(mug, "ON", cm), st(cm, "ON")], [], [mug[1], cm[1]])


def t_set_up_table(c: Ctx) -> Task:
    cab, bowl, table = c.node("kitchen_cabinet"), c.node("bowl"), c.node("table")
    return Task("Set up table", "Take a bowl out of the kitchen cabinet and put it on the "
                "table.",
                [("WALK", [c.room("kitchen")]), ("WALK", [cab]), ("OPEN", [cab]),
                 ("WALK", [bowl]), ("GRAB", [bowl]), ("CLOSE", [cab]), ("WALK", [table]),
                 ("PUTBACK", [bowl, table])],
                [ed(bowl, "ON", table), st(cab, "CLOSED")], [], [bowl[1], table[1], cab[1]])


def t_throw_away_paper(c: Ctx) -> Task:
    paper, can = c.node("paper"), c.node("garbage_can", "kitchen")
    return Task("Throw away paper", "Pick up the paper from the table and throw it in the "
                "garbage can.",
                [*_pick_up(c, paper), ("WALK", [can]), ("PUTIN", [paper, can])],
                [ed(paper, "INSIDE", can)], [], [paper[1], can[1]])


TASKS = {
    "turn_on_light": t_turn_on_light, "watch_tv": t_watch_tv, "relax_on_sofa": t_relax_on_sofa,
    "go_to_sleep": t_go_to_sleep, "go_to_toilet": t_go_to_toilet,
    "pick_up_phone": t_pick_up_phone, "put_groceries": t_put_groceries,
    "get_food_from_fridge": t_get_food, "drink": t_drink, "cook_food": t_cook_food,
    "wash_hands": t_wash_hands, "brush_teeth": t_brush_teeth,
    "wash_dishes_by_hand": t_wash_dishes_by_hand,
    "wash_dishes_with_dishwasher": t_wash_dishes_dishwasher, "wash_clothes": t_wash_clothes,
    "put_away_clothes": t_put_away_clothes, "read_book": t_read_book,
    "tidy_books": t_tidy_books, "listen_to_music": t_listen_to_music,
    "browse_internet": t_browse_internet, "make_coffee": t_make_coffee,
    "set_up_table": t_set_up_table, "throw_away_paper": t_throw_away_paper,
}


def format_program(task: Task) -> list[str]:
    """Step lines in the dataset's ``[VERB] <name> (script_id.graph_id)`` form."""
    script_ids: dict[tuple[str, int], int] = {}
    per_name: dict[str, int] = {}
    lines = []
    for verb, args in task.steps:
        parts = []
        for name, gid in args:
            if (name, gid) not in script_ids:
                per_name[name] = per_name.get(name, 0) + 1
                script_ids[(name, gid)] = per_name[name]
            parts.append(f"<{name}> ({script_ids[(name, gid)]}.{gid})")
        lines.append(" ".join([f"[{verb}]", *parts]))
    return lines


def tl_goal(goal: list[dict[str, Any]], actions: list[str], cls: dict[int, str]) -> str:
    """The EAI ``tl_goal`` string, in the EAI file's grammar: actions in order joined by
    ``then`` (``exists x0. ((A(x0) or B(x0)))``, ``SLEEP()``), then the conjunction of states
    and relations (``ON(light.12)``, ``ONTOP(mug.3, coffe_maker.9)``)."""
    rel = {"ON": "ONTOP", "INSIDE": "INSIDE", "HOLDS_RH": "HOLDS_RH", "FACING": "FACING",
           "HOLDS_LH": "HOLDS_LH", "CLOSE": "NEXT_TO"}
    terms = []
    for g in goal:
        if "state" in g:
            terms.append(f"{g['state']}({g['class_name']}.{g['id']})")
        else:
            a, b = g["from_id"], g["to_id"]
            terms.append(f"{rel[g['relation_type']]}({cls[a]}.{a}, {cls[b]}.{b})")
    seq = []
    for act in actions:
        alts = act.split("|")
        if alts[0] in ("SLEEP", "STANDUP", "WAKEUP"):
            seq.append(f"{alts[0]}()")
            continue
        inner = f"{alts[0]}(x0)" if len(alts) == 1 else \
            "(" + " or ".join(f"{a}(x0)" for a in alts) + ")"
        seq.append(f"exists x0. ({inner})")
    if terms:
        seq.append(terms[0] if len(terms) == 1 else "(" + " and ".join(terms) + ")")
    return seq[0] if len(seq) == 1 else "(" + " then ".join(seq) + ")"


def place_phrase(b: Built, nid: int) -> str:
    """Where a node is, in words: ``on the kitchen counter`` / ``in the fridge`` / room."""
    cls = b.cls[nid]
    if nid in b.parent:
        pid, rel = b.parent[nid]
        prep = "on" if rel == "ON" else "in"
        return f"the {words(cls)} is {prep} the {words(b.cls[pid])} in the " \
               f"{words(b.room_of[nid])}"
    if cls in ROOM_WORDS:
        return f"the {words(cls)} is nearby"
    node = next(n for n in b.graph["nodes"] if n["id"] == nid)
    state = next((st.lower() for st in ("OFF", "CLOSED") if st in node["states"]), None)
    if state is not None:
        return f"the {words(cls)} in the {words(b.room_of[nid])} is {state}"
    return f"there is a {words(cls)} in the {words(b.room_of[nid])}"


def _and(items: list[str]) -> str:
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def summaries(spec: ApartmentSpec, b: Built, task: Task, start: str,
              rng: random.Random) -> list[str]:
    """1-3 reference summaries of what the agent sees at the start: the start room's furniture
    (and its light when off); the second also names the task's main object and where it is."""
    here = words(start)
    seen: list[str] = []
    for item in spec.rooms[start]:
        if words(item.cls) not in seen:
            seen.append(words(item.cls))
    seen = seen[:3]  # the items on the wall the agent faces at the start (see the slots)
    dark = start == spec.light_off
    light = " The light is off." if dark else ""
    fact = place_phrase(b, task.focus[0])
    out = [f"I am in the {here}. I can see the {_and(seen)}.{light}",
           f"The agent stands in the {here} next to the {seen[0]}; {fact}."]
    if rng.random() < 0.6:
        lit = "a dark" if dark else "a"
        out.append(f"View of {lit} {here} with a {_and(seen[1:] or seen)}.")
    return out


# --------------------------------------------------------------------------------------------
# Writing the fixture
# --------------------------------------------------------------------------------------------
def dump(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":"), sort_keys=False)


def build(out: Path, seed: int) -> dict[str, int]:
    sys.path.insert(0, str(REPO))
    from vheval.env import Goal, execute  # the project's interpreter produces final graphs

    rng = random.Random(seed)
    specs = apartments()
    (out / "example_graphs").mkdir(parents=True, exist_ok=True)
    (out / "eai").mkdir(exist_ok=True)
    (out / "resources").mkdir(exist_ok=True)
    members: dict[str, bytes] = {}
    goals: dict[str, dict[str, dict[str, Any]]] = {}
    refs: dict[str, list[str]] = {}
    titles: set[str] = set()
    failures: list[str] = []
    for k, spec in specs.items():
        b = build_apartment(k, spec)
        (out / "example_graphs" / f"TrimmedTestScene{k}_graph.json").write_text(dump(b.graph))
        (out / "example_graphs" / f"TestScene{k}_graph.json").write_text(dump(b.geometry))
        ctx = Ctx(spec, b)
        scene = f"TrimmedTestScene{k}_graph"
        for j, key in enumerate(spec.tasks):
            task = TASKS[key](ctx)
            titles.add(task.title)
            pid = f"{list(TASKS).index(key) + 1}{k}_{1 + j % 2}"
            target_rooms = {b.room_of[n] for n in task.focus}
            start = rng.choice([r for r in ROOM_ORDER if r not in target_rooms] or ROOM_ORDER)
            init = with_character_in(b.graph, b, start)
            lines = format_program(task)
            vh_goal = {"actions": task.actions, "goal": task.goal}
            res = execute("\n".join(lines), init, goal=Goal.from_eai(vh_goal))
            if not (res.executable and res.success):
                failures.append(f"env{k} {task.title}: executable={res.executable} "
                                f"success={res.success} step={res.first_failed_step} "
                                f"{res.error_category}: {res.error}")
                continue
            rel = f"{scene}/{BATCH}/file{pid}"
            text = "\n".join([task.title, task.description, "", "", *lines]) + "\n"
            members[f"{DATASET}/executable_programs/{rel}.txt"] = text.encode()
            members[f"{DATASET}/init_and_final_graphs/{rel}.json"] = dump(
                {"init_graph": init, "final_graph": res.final_graph()}).encode()
            goals.setdefault(f"scene_{k}", {}).setdefault(task.title, {})[pid] = {
                "vh_goal": vh_goal, "tl_goal": tl_goal(task.goal, task.actions, b.cls)}
            refs[f"env{k}/file{pid}"] = summaries(spec, b, task, start, rng)
    if failures:
        raise SystemExit("gold programs that fail:\n  " + "\n  ".join(failures))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=(2024, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, members[name])
    (out / f"{DATASET}.zip").write_bytes(buf.getvalue())
    (out / "eai" / "task_state_LTL_formula_accurate.json").write_text(
        json.dumps(goals, indent=1) + "\n")
    (out / "summaries.json").write_text(json.dumps(refs, indent=1, sort_keys=True) + "\n")
    ordered = sorted(titles)
    novel = sorted(random.Random(seed).sample(ordered, k=max(1, len(ordered) // 4)))
    (out / "splits.json").write_text(json.dumps(
        {"seed": seed, "novel_titles": novel,
         "note": "whole task titles held out: every episode with one of these titles is novel"},
        indent=1) + "\n")
    resources = {
        "class_name_equivalence.json": EQUIVALENCE,
        "properties_data.json": {c: p for c, (_, p, _) in sorted(CLASSES.items())},
        "object_states.json": {c: sorted({s.lower() for s in d}) for c, (_, _, d) in
                               sorted(CLASSES.items()) if d},
        "object_script_placing.json": {},
    }
    for name, doc in resources.items():
        (out / "resources" / name).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return {"envs": len(specs), "episodes": len(refs), "titles": len(titles),
            "novel_titles": len(novel)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=REPO / "fixtures" / "demo")
    ap.add_argument("--seed", type=int, default=7)
    args = ap.parse_args()
    print(json.dumps(build(args.out, args.seed)))


if __name__ == "__main__":
    main()
