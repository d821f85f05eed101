"""A deterministic schematic renderer: a state graph plus node bounding boxes -> a PIL image.

It stands in for VirtualHome's Unity renderer on machines without it, and says so on every
image ("SCHEMATIC"). Three views mirror VirtualHome's camera modes:

- ``auto``: a room camera, the agent's room seen from above (plan view);
- ``first-person``: a pinhole camera at eye height looking where the agent faces;
- ``front-person``: a fixed third-person camera in front of the agent, looking back at it.

Geometry: a node's own ``bounding_box`` ({center, size}, metres, y up) or, failing that, the
box of the node with the same id and category in ``geometry`` (the TestScene graphs, whose ids
below 1000 match the trimmed graphs for most objects). Objects without a box that are ON or
INSIDE another object are drawn as small boxes on it; rooms without a box are laid out in a
row and their free-standing objects on a grid inside them, so any graph renders.

The agent's position comes from the state, not from the static geometry: the centroid of the
objects it is CLOSE to in its room, else its own box if inside that room, else the room centre.
It faces the centroid of what it is FACING, else the room centre.

Objects are coloured by category and labelled; OPEN objects have a broken outline and an
"open" tag, CLOSED a solid dark outline, ON a yellow halo, OFF a grey tag; held objects are
listed in a "holding" panel. Same input, same bytes (no randomness, fixed font).
See docs/design/models.md ("Observations").
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from PIL import Image, ImageDraw, ImageFont

from vheval.errors import ConfigError, DataError, GraphError
from vheval.fileio import atomic_output

#: bump when the drawing changes (observation cache keys include it)
RENDER_VERSION = 2

__all__ = [
    "CATEGORY_COLOURS", "RENDER_VERSION", "VIEWS", "Box", "View", "render", "render_file",
    "render_to_file",
]

View = Literal["auto", "first-person", "front-person"]
VIEWS: tuple[str, ...] = ("auto", "first-person", "front-person")

CATEGORY_COLOURS: dict[str, tuple[int, int, int]] = {
    "Furniture": (166, 118, 72),
    "Appliances": (70, 130, 180),
    "Electronics": (128, 80, 170),
    "Props": (240, 150, 40),
    "Decor": (220, 110, 160),
    "Lamps": (235, 205, 60),
    "Food": (110, 180, 70),
    "Doors": (110, 70, 40),
    "Windows": (150, 205, 235),
    "Characters": (215, 40, 40),
}
_SKIP = frozenset({"Walls", "Ceiling", "Floor", "Floors", "Rooms", "Characters"})
_BG, _FLOOR, _WALL, _INK = (245, 245, 240), (226, 222, 210), (200, 205, 212), (30, 30, 30)
_HALO, _OFF = (255, 225, 0), (120, 120, 120)
_EYE, _FOV = 1.6, math.radians(90.0)


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned box in metres (x, z horizontal; y up)."""

    center: tuple[float, float, float]
    """Centre (x, y, z)."""
    size: tuple[float, float, float]
    """Extent along x, y, z."""

    def corners(self) -> list[tuple[float, float, float]]:
        (cx, cy, cz), (sx, sy, sz) = self.center, self.size
        return [(cx + dx * sx / 2, cy + dy * sy / 2, cz + dz * sz / 2)
                for dx in (-1, 1) for dy in (-1, 1) for dz in (-1, 1)]

    def contains_xz(self, x: float, z: float) -> bool:
        (cx, _, cz), (sx, _, sz) = self.center, self.size
        return abs(x - cx) <= sx / 2 and abs(z - cz) <= sz / 2


def _box(raw: Any) -> Box | None:
    if not isinstance(raw, Mapping):
        return None
    c, s = raw.get("center"), raw.get("size")
    try:
        center = (float(c[0]), float(c[1]), float(c[2]))  # type: ignore[index]
        size = (float(s[0]), float(s[1]), float(s[2]))  # type: ignore[index]
    except (TypeError, ValueError, IndexError, KeyError):
        return None
    return Box(center, size) if all(map(math.isfinite, center + size)) else None


def _colour(category: str) -> tuple[int, int, int]:
    if category in CATEGORY_COLOURS:
        return CATEGORY_COLOURS[category]
    h = hashlib.sha256(category.encode()).digest()
    return (80 + h[0] % 150, 80 + h[1] % 150, 80 + h[2] % 150)


@dataclass(frozen=True, slots=True)
class _Scene:
    nodes: dict[int, Mapping[str, Any]]
    boxes: dict[int, Box]
    room: int | None
    agent: tuple[float, float]
    facing: tuple[float, float]
    held: tuple[int, ...]
    room_of: dict[int, int]


def _index(graph: Mapping[str, Any], geometry: Mapping[str, Any] | None) -> _Scene:
    raw_nodes = graph.get("nodes")
    if not isinstance(raw_nodes, list):
        raise GraphError("cannot render: the graph has no 'nodes' list")
    nodes = {n["id"]: n for n in raw_nodes if isinstance(n, Mapping) and isinstance(n.get("id"), int)}
    geo: dict[int, Mapping[str, Any]] = {}
    if geometry is not None:
        for n in geometry.get("nodes", ()) or ():
            if isinstance(n, Mapping) and isinstance(n.get("id"), int):
                geo[n["id"]] = n
    boxes: dict[int, Box] = {}
    for i, n in nodes.items():
        box = _box(n.get("bounding_box"))
        if box is None and i in geo and geo[i].get("category") == n.get("category"):
            box = _box(geo[i].get("bounding_box"))
        if box is not None:
            boxes[i] = box
    rooms = {i for i, n in nodes.items() if n.get("category") == "Rooms"}
    char = next((i for i in sorted(nodes) if nodes[i].get("class_name") == "character"), None)
    room_of: dict[int, int] = {}
    parent: dict[int, int] = {}
    close, facing, held = set(), set(), []
    room = None
    for e in graph.get("edges", ()) or ():
        if not isinstance(e, Mapping):
            continue
        src, dst, rel = e.get("from_id"), e.get("to_id"), e.get("relation_type")
        if not isinstance(src, int) or not isinstance(dst, int) or dst not in nodes:
            continue
        if rel == "INSIDE" and dst in rooms:
            room_of.setdefault(src, dst)
        elif rel in ("ON", "INSIDE"):
            parent.setdefault(src, dst)
        if src == char:
            if rel == "INSIDE" and dst in rooms:
                room = room if room is not None else dst
            elif rel == "CLOSE":
                close.add(dst)
            elif rel == "FACING":
                facing.add(dst)
            elif rel in ("HOLDS_RH", "HOLDS_LH"):
                held.append((rel != "HOLDS_RH", dst))
    held_ids = tuple(dict.fromkeys(i for _, i in sorted(held)))
    _layout_missing(nodes, boxes, rooms, room_of, parent, set(held_ids))
    room_box = boxes.get(room) if room is not None else None

    def xz(i: int) -> tuple[float, float]:
        return boxes[i].center[0], boxes[i].center[2]

    def usable(i: int) -> bool:
        return (i in boxes and nodes[i].get("category") not in _SKIP and i not in held_ids
                and (room_box is None or room_box.contains_xz(*xz(i))))

    near = [xz(i) for i in sorted(close) if usable(i)]
    if near:
        agent = (sum(p[0] for p in near) / len(near), sum(p[1] for p in near) / len(near))
    elif char in boxes and (room_box is None or room_box.contains_xz(*xz(char))):
        agent = xz(char)
    elif room_box is not None:
        agent = (room_box.center[0], room_box.center[2])
    else:
        agent = (0.0, 0.0)
    seen = [xz(i) for i in sorted(facing) if usable(i)]
    target = ((sum(p[0] for p in seen) / len(seen), sum(p[1] for p in seen) / len(seen)) if seen
              else (room_box.center[0], room_box.center[2]) if room_box is not None else
              (agent[0], agent[1] + 1.0))
    dx, dz = target[0] - agent[0], target[1] - agent[1]
    norm = math.hypot(dx, dz)
    direction = (dx / norm, dz / norm) if norm > 1e-6 else (0.0, 1.0)
    return _Scene(nodes, boxes, room, agent, direction, held_ids, room_of)


def _on_parent(nodes: Mapping[int, Any], boxes: dict[int, Box], parent: Mapping[int, int],
               skip: set[int]) -> None:
    """Unboxed objects ON/INSIDE a boxed one get a 0.2 m box on top of it (chains: repeat)."""
    for _ in range(4):
        placed = False
        for i in sorted(nodes):
            if i not in boxes and i not in skip and parent.get(i) in boxes:
                (px, py, pz), (sx, sy, _) = boxes[parent[i]].center, boxes[parent[i]].size
                k = i % 5 - 2
                boxes[i] = Box((px + k * min(sx, 1.0) / 6, py + sy / 2 + 0.1, pz), (0.2, 0.2, 0.2))
                placed = True
        if not placed:
            return


def _layout_missing(nodes: Mapping[int, Mapping[str, Any]], boxes: dict[int, Box],
                    rooms: set[int], room_of: Mapping[int, int], parent: Mapping[int, int],
                    skip: set[int]) -> None:
    """Give every drawable node a box when geometry lacks one (deterministic, by id).

    Rooms without a box are laid out in a row of 6 x 6 m squares east of the known ones; objects
    standing in a room without a box are put on a grid inside it; objects on or in another
    object sit on top of it.
    """
    known = [boxes[r] for r in rooms if r in boxes]
    east = max((b.center[0] + b.size[0] / 2 for b in known), default=-1.0) + 1.0
    for r in sorted(rooms):
        if r not in boxes:
            boxes[r] = Box((east + 3.0, 1.25, 3.0), (6.0, 2.5, 6.0))
            east += 7.0
    _on_parent(nodes, boxes, parent, skip)
    free: dict[int, list[int]] = {}
    for i in sorted(nodes):
        if (i not in boxes and i not in skip and i in room_of and i not in parent
                and nodes[i].get("category") not in _SKIP):
            free.setdefault(room_of[i], []).append(i)
    for r, ids in free.items():
        (cx, _, cz), (sx, _, sz) = boxes[r].center, boxes[r].size
        cols = math.ceil(math.sqrt(len(ids)))
        rows = math.ceil(len(ids) / cols)
        cw, ch = sx / cols, sz / rows
        for k, i in enumerate(ids):
            height = 0.9 if nodes[i].get("category") in ("Furniture", "Appliances") else 0.5
            x = cx - sx / 2 + (k % cols + 0.5) * cw
            z = cz + sz / 2 - (k // cols + 0.5) * ch
            boxes[i] = Box((x, height / 2, z), (0.6 * cw, height, 0.6 * ch))
    _on_parent(nodes, boxes, parent, skip)


def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except (OSError, TypeError, ValueError):  # Pillow without FreeType: the bitmap font
        return ImageFont.load_default()


def _name(node: Mapping[str, Any]) -> str:
    return str(node.get("class_name", "?")).replace("_", " ")


def _states(node: Mapping[str, Any]) -> set[str]:
    return {str(s).upper() for s in node.get("states", ()) or ()}


def _draw_object(draw: ImageDraw.ImageDraw, rect: tuple[float, float, float, float],
                 node: Mapping[str, Any], font: Any, label: bool) -> None:
    x0, y0, x1, y1 = (round(v) for v in rect)
    if x1 - x0 < 1 or y1 - y0 < 1:
        x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
    states = _states(node)
    if "ON" in states:
        draw.rectangle((x0 - 3, y0 - 3, x1 + 3, y1 + 3), outline=_HALO, width=3)
    draw.rectangle((x0, y0, x1, y1), fill=_colour(str(node.get("category", ""))))
    if "OPEN" in states:  # broken outline: dashes along every side
        for a, b in (((x0, y0), (x1, y0)), ((x1, y0), (x1, y1)), ((x1, y1), (x0, y1)),
                     ((x0, y1), (x0, y0))):
            length = max(abs(b[0] - a[0]), abs(b[1] - a[1]))
            for t in range(0, length, 6):
                f0, f1 = t / length, min(t + 3, length) / length
                draw.line((a[0] + (b[0] - a[0]) * f0, a[1] + (b[1] - a[1]) * f0,
                           a[0] + (b[0] - a[0]) * f1, a[1] + (b[1] - a[1]) * f1),
                          fill=_INK, width=2)
    else:
        draw.rectangle((x0, y0, x1, y1), outline=_INK, width=2 if "CLOSED" in states else 1)
    if label:
        tags = [s.lower() for s in ("OPEN", "CLOSED", "ON", "OFF") if s in states]
        text = _name(node) + (f" [{','.join(tags)}]" if tags else "")
        draw.text((x0 + 2, y0 + 1), text, fill=_OFF if "OFF" in states else _INK, font=font)


def _order(scene: _Scene, ids: Sequence[int]) -> list[int]:
    """Lower objects first (a cup is drawn over its table), then by id."""
    return sorted(ids, key=lambda i: (scene.boxes[i].center[1] + scene.boxes[i].size[1] / 2, i))


def _visible(scene: _Scene) -> list[int]:
    """Drawable objects of the agent's room: by INSIDE edge, else by position in its box."""
    room_box = scene.boxes.get(scene.room) if scene.room is not None else None

    def in_room(i: int) -> bool:
        if i in scene.room_of:
            return scene.room is None or scene.room_of[i] == scene.room
        return room_box is None or room_box.contains_xz(scene.boxes[i].center[0],
                                                        scene.boxes[i].center[2])

    return [i for i in sorted(scene.boxes) if scene.nodes[i].get("category") not in _SKIP
            and i not in scene.held and in_room(i)]


def _plan(scene: _Scene, size: tuple[int, int], draw: ImageDraw.ImageDraw, font: Any) -> None:
    w, h = size
    room_box = scene.boxes.get(scene.room) if scene.room is not None else None
    frames = [room_box] if room_box else [scene.boxes[i] for i in scene.boxes
                                          if scene.nodes[i].get("category") == "Rooms"]
    if not frames:
        frames = [Box((scene.agent[0], 0.0, scene.agent[1]), (6.0, 3.0, 6.0))]
    xs = [c for b in frames for c in (b.center[0] - b.size[0] / 2, b.center[0] + b.size[0] / 2)]
    zs = [c for b in frames for c in (b.center[2] - b.size[2] / 2, b.center[2] + b.size[2] / 2)]
    x0, x1, z0, z1 = min(xs) - 0.3, max(xs) + 0.3, min(zs) - 0.3, max(zs) + 0.3
    top = 18  # header band
    scale = min(w / (x1 - x0), (h - top) / (z1 - z0))
    ox, oz = (w - scale * (x1 - x0)) / 2, top + (h - top - scale * (z1 - z0)) / 2

    def pt(x: float, z: float) -> tuple[float, float]:  # seen from above: +x right, +z up
        return ox + (x - x0) * scale, oz + (z1 - z) * scale

    def rect(b: Box) -> tuple[float, float, float, float]:
        a = pt(b.center[0] - b.size[0] / 2, b.center[2] + b.size[2] / 2)
        c = pt(b.center[0] + b.size[0] / 2, b.center[2] - b.size[2] / 2)
        return a[0], a[1], c[0], c[1]

    for i in sorted(scene.boxes):
        if scene.nodes[i].get("category") == "Rooms":
            r = rect(scene.boxes[i])
            draw.rectangle(r, fill=_FLOOR if i == scene.room else _BG, outline=(90, 90, 90), width=2)
            draw.text((r[0] + 3, r[3] - 13), _name(scene.nodes[i]), fill=(90, 90, 90), font=font)
    for i in _order(scene, _visible(scene)):
        _draw_object(draw, rect(scene.boxes[i]), scene.nodes[i], font, label=True)
    ax, az = pt(*scene.agent)
    rad = max(4.0, 0.25 * scale)
    draw.ellipse((ax - rad, az - rad, ax + rad, az + rad), fill=CATEGORY_COLOURS["Characters"],
                 outline=_INK)
    fx, fz = scene.facing
    draw.line((ax, az, ax + fx * rad * 2.5, az - fz * rad * 2.5), fill=_INK, width=2)


def _camera(scene: _Scene, view: str) -> tuple[tuple[float, float, float], tuple[float, ...]]:
    (ax, az), (fx, fz) = scene.agent, scene.facing
    if view == "first-person":
        return (ax, _EYE, az), (fx, 0.0, fz)
    # front-person: 2.5 m in front of the agent, 2 m up, looking back at its chest
    pos = (ax + 2.5 * fx, 2.0, az + 2.5 * fz)
    d = (ax - pos[0], 1.0 - pos[1], az - pos[2])
    n = math.sqrt(sum(c * c for c in d))
    return pos, tuple(c / n for c in d)


def _perspective(scene: _Scene, view: str, size: tuple[int, int], draw: ImageDraw.ImageDraw,
                 font: Any) -> None:
    w, h = size
    pos, fwd = _camera(scene, view)
    # Unity is left-handed (y up): looking along +z, screen right is +x
    rn = math.hypot(fwd[0], fwd[2]) or 1.0
    right = (fwd[2] / rn, 0.0, -fwd[0] / rn)
    up = (fwd[1] * right[2] - fwd[2] * right[1], fwd[2] * right[0] - fwd[0] * right[2],
          fwd[0] * right[1] - fwd[1] * right[0])
    focal = (w / 2) / math.tan(_FOV / 2)

    def project(p: tuple[float, float, float]) -> tuple[float, float, float]:
        d = (p[0] - pos[0], p[1] - pos[1], p[2] - pos[2])
        x = sum(a * b for a, b in zip(d, right, strict=True))
        y = sum(a * b for a, b in zip(d, up, strict=True))
        z = sum(a * b for a, b in zip(d, fwd, strict=True))
        return x, y, z

    # floor and walls: horizon where the camera's optical axis meets eye level
    horizon = h / 2 - focal * fwd[1] / max(1e-6, math.hypot(fwd[0], fwd[2]))
    horizon = min(max(horizon, 0.0), float(h))
    draw.rectangle((0, 0, w, horizon), fill=_WALL)
    draw.rectangle((0, horizon, w, h), fill=_FLOOR)
    items = []
    ids = _visible(scene)
    if view == "front-person":
        ids = ids + [-1]  # the agent itself
    for i in ids:
        if i == -1:
            box = Box((scene.agent[0], 0.85, scene.agent[1]), (0.5, 1.7, 0.5))
        else:
            box = scene.boxes[i]
        depth = project(box.center)[2]
        if depth < 0.3 or depth > 12.0:
            continue
        pts = [project(c) for c in box.corners()]
        pts = [(x, y, max(z, 0.1)) for x, y, z in pts]
        us = [w / 2 + focal * x / z for x, _, z in pts]
        vs = [h / 2 - focal * y / z for _, y, z in pts]
        r = (min(us), min(vs), max(us), max(vs))
        if r[2] < 0 or r[0] > w or r[3] < 0 or r[1] > h:
            continue
        items.append((-depth, i, r))
    for _, i, r in sorted(items):
        if i == -1:
            draw.rectangle(r, fill=CATEGORY_COLOURS["Characters"], outline=_INK, width=2)
            draw.text((r[0] + 2, r[1] + 1), "agent", fill=_BG, font=font)
        else:
            _draw_object(draw, r, scene.nodes[i], font, label=(r[2] - r[0]) >= 12)


def render(
    graph: Mapping[str, Any],
    *,
    view: str = "auto",
    geometry: Mapping[str, Any] | None = None,
    size: tuple[int, int] = (384, 288),
) -> Image.Image:
    """Draw ``graph`` schematically from ``view`` (see module doc); deterministic.

    Args:
        graph: a VirtualHome state graph (nodes with states, edges).
        view: ``auto`` | ``first-person`` | ``front-person``.
        geometry: a graph with ``bounding_box`` per node, matched by id and category (e.g.
            ``TestScene1_graph.json`` for ``TrimmedTestScene1_graph.json``); optional when
            ``graph``'s nodes carry their own boxes.
        size: (width, height) in pixels, each 32..4096.

    Raises:
        ConfigError: unknown view or bad size.
        GraphError: ``graph`` has no ``nodes`` list.
    """
    if view not in VIEWS:
        raise ConfigError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    w, h = size
    if not (32 <= w <= 4096 and 32 <= h <= 4096):
        raise ConfigError(f"image size must be within 32..4096 pixels, got {w}x{h}")
    scene = _index(graph, geometry)
    image = Image.new("RGB", (w, h), _BG)
    draw = ImageDraw.Draw(image)
    font = _font(max(8, min(w, h) // 28))
    if view == "auto":
        _plan(scene, (w, h), draw, font)
    else:
        _perspective(scene, view, (w, h), draw, font)
    room = _name(scene.nodes[scene.room]) if scene.room is not None else "unknown room"
    draw.rectangle((0, 0, w, 16), fill=(40, 40, 40))
    draw.text((3, 2), f"SCHEMATIC  {view}  {room}", fill=(255, 255, 255), font=font)
    if scene.held:
        text = "holding: " + ", ".join(_name(scene.nodes[i]) for i in scene.held)
        draw.rectangle((0, h - 16, w, h), fill=(40, 40, 40))
        draw.text((3, h - 14), text, fill=_HALO, font=font)
    return image


def render_to_file(graph: Mapping[str, Any], out: Any, **kwargs: Any) -> None:
    """Render and save as PNG (no timestamps or other metadata: same input, same bytes)."""
    render(graph, **kwargs).save(out, format="PNG", optimize=False)


def _read_graph(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(f"cannot read graph: {exc}", path=path) from exc
    except json.JSONDecodeError as exc:
        raise DataError(f"not JSON: {exc.msg}", path=path, line=exc.lineno) from exc
    except RecursionError:
        raise DataError("JSON nested too deeply to read", path=path) from None
    if isinstance(doc, dict) and "nodes" not in doc and isinstance(doc.get("init_graph"), dict):
        doc = doc["init_graph"]  # an init_and_final_graphs file
    if not isinstance(doc, dict):
        raise GraphError("expected a graph object with 'nodes' and 'edges'", path=path)
    return doc


def render_file(
    graph: str | Path,
    out: str | Path,
    *,
    view: str = "auto",
    geometry: str | Path | None = None,
    size: tuple[int, int] = (384, 288),
) -> Path:
    """Read a graph JSON (bare or ``init_and_final_graphs``), render it, write a PNG to ``out``.

    Raises:
        DataError / GraphError: unreadable or malformed graph files.
        ConfigError: bad view or size.
    """
    g = _read_graph(Path(graph))
    geo = _read_graph(Path(geometry)) if geometry is not None else None
    from vheval.env.graph import EnvGraph

    try:  # the loader's checks (duplicate ids, several characters...), named with the file
        EnvGraph.from_dict(g, require_character=False)
    except GraphError as exc:
        raise GraphError(exc.message, path=graph, hint=exc.hint) from None
    target = Path(out)
    target.parent.mkdir(parents=True, exist_ok=True)
    image = render(g, view=view, geometry=geo, size=size)  # fails before anything is written
    with atomic_output(target, "wb", encoding=None) as fh:  # complete PNG or none
        image.save(fh, format="PNG", optimize=False)
    return target
