"""Helpers for pipeline tests: episodes over a real scene graph, scripted adapters, manifests."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from PIL import Image

from vheval.data.episode import Episode, GraphRef
from vheval.models.types import ActionRequest, Decoding

#: an executable program in TrimmedTestScene1 (home office computer, node 417)
GOLD = "[WALK] <home_office> (1.319)\n[WALK] <computer> (1.417)\n[SWITCHON] <computer> (1.417)"


def make_episode(path: Path, i: int, *, split: str = "in-distribution",
                 program: str = GOLD) -> Episode:
    return Episode(
        id=f"t/{i}", env_id="env1", task_title="Turn on computer",
        description="Go to the office and switch the computer on.", program_text=program,
        graph=GraphRef(str(path)), split=split,  # type: ignore[arg-type]
    )


@dataclass
class Scripted:
    """An ActionPredictor whose output per episode id is scripted (str, callable or exception)."""

    script: dict[str, Any]
    name: str = "scripted"
    decoding: Decoding = field(default_factory=Decoding)
    calls: list[int] = field(default_factory=list)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {}, "checkpoint_digest": "scripted-v1"}

    def fit(self, episodes: Sequence[Episode]) -> None:
        return None

    def predict(self, requests: Sequence[ActionRequest]) -> list[Any]:
        self.calls.append(len(requests))
        out = []
        for req in requests:
            value = self.script.get(req.episode_id, GOLD)
            if isinstance(value, BaseException):
                raise value
            out.append(value(req) if callable(value) else value)
        return out


def write_manifest(root: Path, entries: dict[str, str | None]) -> Path:
    """A pre-rendered manifest: ``episode id -> "ok" | "corrupt" | None (missing file)``."""
    lines = []
    for n, (ep_id, kind) in enumerate(entries.items()):
        image = root / f"{ep_id.replace('/', '_')}.png"
        if kind == "ok":
            Image.new("RGB", (16, 16), (10 * n % 256, 200, 30)).save(image)
        elif kind == "corrupt":
            image.write_bytes(b"\x89PNG\r\n\x1a\n garbage")
        lines.append(json.dumps({"episode_id": ep_id, "step": 0, "view": "auto",
                                 "image": image.name}))
    manifest = root / "obs.jsonl"
    manifest.write_text("\n".join(lines) + "\n")
    return manifest


ScriptedFactory = Callable[[dict[str, Any]], Scripted]


@dataclass
class PixelSummarizer:
    """A torch-free SUM that reads the image (its size and mean colour) and nothing else."""

    name: str = "pixels"
    decoding: Decoding = field(default_factory=Decoding)
    output_depends_on: frozenset[str] = frozenset({"image"})
    calls: list[int] = field(default_factory=list)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "args": {}, "checkpoint_digest": "pixels-v1"}

    def summarize(self, observations: Sequence[Any]) -> list[str]:
        self.calls.append(len(observations))
        out = []
        for obs in observations:
            if obs.image is None:
                raise ValueError("the pixels SUM needs an image")
            from PIL import ImageStat

            mean = tuple(int(v) for v in ImageStat.Stat(obs.image.convert("RGB")).mean)
            out.append(f"an image of {obs.image.size[0]}x{obs.image.size[1]} pixels, mean {mean}")
        return out


def build_pixels(arg: str | None, **_: Any) -> PixelSummarizer:
    """Registry factory for :class:`PixelSummarizer` (``--sum pixels``)."""
    return PixelSummarizer()
