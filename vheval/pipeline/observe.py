"""Where observations come from: the schematic renderer, or a manifest of pre-rendered images.

Each source gives a cheap *key* for an observation (what the image depends on) before producing
it, so a cached summary never needs the image rendered or read. Producing an observation may
fail (missing or corrupt image): that is :class:`ObservationFailure`, recorded on the episode.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from vheval.errors import DataError
from vheval.jsonl import iter_jsonl
from vheval.pipeline.cache import stable_hash
from vheval.pipeline.calls import InputFailure

_log = logging.getLogger(__name__)

__all__ = [
    "ObservationFailure",
    "ObservationSaver",
    "ObservationSource",
    "PrerenderedObservations",
    "RenderedObservations",
    "graph_hash",
]


class ObservationFailure(InputFailure):
    """An observation could not be produced for one episode step (not a user error: recorded).

    Args:
        category: ``observation:missing``, ``observation:corrupt`` or ``observation:render``.
        message: what happened (path and reason).
    """

    def __init__(self, category: str, message: str) -> None:
        super().__init__(category, message)
        self.message = message


def graph_hash(graph: Mapping[str, Any]) -> str:
    """Content hash of a state graph (canonical JSON)."""
    return stable_hash(graph)


class ObservationSource(Protocol):
    """Produces the image the SUM sees at ``(episode, step)``."""

    def key(self, episode_id: str, step: int, view: str, state_hash: str, env_id: str) -> str:
        """What the image depends on, without producing it."""
        ...

    def image(
        self, episode_id: str, step: int, view: str, graph: dict[str, Any], env_id: str
    ) -> tuple[Any, str | None]:
        """``(PIL image, source path or None)``; raises :class:`ObservationFailure`."""
        ...


@dataclass(slots=True)
class RenderedObservations:
    """The schematic renderer (``vheval.env.render``) over each environment's geometry."""

    geometry: Mapping[str, dict[str, Any] | None]
    """env id -> geometry graph (bounding boxes) or None (the renderer lays rooms out itself)."""
    size: tuple[int, int] = (384, 288)
    """Image size in pixels (the renderer's default, 4:3 like `vheval train sum` images)."""
    _geo_hashes: dict[str, str | None] = field(default_factory=dict)

    def _version(self) -> str:
        from vheval.env import render as render_mod

        return str(getattr(render_mod, "RENDER_VERSION", "1"))

    def key(self, episode_id: str, step: int, view: str, state_hash: str, env_id: str) -> str:
        if env_id not in self._geo_hashes:
            geo = self.geometry.get(env_id)
            self._geo_hashes[env_id] = None if geo is None else stable_hash(geo)
        return stable_hash({
            "source": "render",
            "version": self._version(),
            "view": view,
            "size": list(self.size),
            "state": state_hash,
            "geometry": self._geo_hashes[env_id],
        })

    def image(
        self, episode_id: str, step: int, view: str, graph: dict[str, Any], env_id: str
    ) -> tuple[Any, str | None]:
        from vheval.env.render import render

        try:
            img = render(graph, view=view, geometry=self.geometry.get(env_id), size=self.size)
        except Exception as exc:
            raise ObservationFailure(
                "observation:render", f"rendering {episode_id} step {step} failed: {exc!r}"
            ) from exc
        return img, None


class PrerenderedObservations:
    """Users' own renders, listed in a JSONL manifest: ``{"episode_id", "step", "view", "image"}``.

    ``image`` is a path relative to the manifest's folder (or absolute). A manifest line that is
    not such an object stops the run before work starts; a missing or unreadable image fails only
    its episode.

    Raises:
        DataError: the manifest is missing or a line is malformed (named with its number).
    """

    def __init__(self, manifest: Path) -> None:
        self.manifest = manifest
        self.entries: dict[tuple[str, int, str], Path] = {}
        self._hashes: dict[Path, str] = {}
        for number, obj in iter_jsonl(manifest, what="observations manifest"):
            if not {"episode_id", "image"} <= set(obj):
                raise DataError(
                    'expected {"episode_id", "step", "view", "image"}', path=manifest, line=number
                )
            step, view, image = obj.get("step", 0), obj.get("view", "auto"), obj["image"]
            if isinstance(step, bool) or not isinstance(step, int) or not isinstance(image, str):
                raise DataError("step must be an integer and image a path", path=manifest,
                                line=number)
            path = Path(image).expanduser()
            self.entries[(str(obj["episode_id"]), step, str(view))] = (
                path if path.is_absolute() else manifest.parent / path
            )

    def _path(self, episode_id: str, step: int, view: str) -> Path:
        path = self.entries.get((episode_id, step, view))
        if path is None:
            raise ObservationFailure(
                "observation:missing",
                f"{self.manifest} lists no {view!r} image for {episode_id} step {step}",
            )
        return path

    def key(self, episode_id: str, step: int, view: str, state_hash: str, env_id: str) -> str:
        try:
            path = self._path(episode_id, step, view)
            digest = self._hashes.get(path)
            if digest is None:
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                self._hashes[path] = digest
        except ObservationFailure:
            digest = None
            why = "missing"
        except OSError:
            digest = None
            why = "unreadable"
        if digest is None:  # no image content to share: a key of this episode step alone
            return stable_hash({"source": "file", "image": why, "episode": episode_id,
                                "step": step, "view": view, "state": state_hash})
        return stable_hash({"source": "file", "image": digest, "view": view, "state": state_hash})

    def image(
        self, episode_id: str, step: int, view: str, graph: dict[str, Any], env_id: str
    ) -> tuple[Any, str | None]:
        from PIL import Image, UnidentifiedImageError

        path = self._path(episode_id, step, view)
        if not path.is_file():
            raise ObservationFailure("observation:missing", f"image {path} does not exist")
        try:
            with Image.open(path) as img:
                img.load()
                return img.convert("RGB"), str(path)
        except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
            raise ObservationFailure(
                "observation:corrupt", f"image {path} cannot be decoded: {exc}"
            ) from exc


class ObservationSaver:
    """Writes each episode's initial observation into the run directory (report thumbnails).

    Rendered images are content-addressed in ``store`` (the cache dir) by observation key, so a
    rerun into a new directory links the file instead of rendering and encoding it again.
    Pre-rendered images are not copied: the record points at the user's file.
    """

    def __init__(self, source: ObservationSource, view: str, run_dir: Path,
                 store: Path | None) -> None:
        self.source = source
        self.view = view
        self.run_dir = run_dir
        self.store = store

    def __call__(self, episode_id: str, env_id: str, step: int, graph: dict[str, Any],
                 state_hash: str) -> str | None:
        """The saved image's path relative to the run dir (or the user's file), or None."""
        if isinstance(self.source, PrerenderedObservations):
            path = self.source.entries.get((episode_id, step, self.view))
            return None if path is None else str(path)
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", episode_id).strip("_") or "episode"
        target = self.run_dir / "observations" / f"{safe}-{step}.png"
        if target.exists():
            return str(target.relative_to(self.run_dir))
        key = self.source.key(episode_id, step, self.view, state_hash, env_id)
        stored = None if self.store is None else self.store / key[:2] / f"{key}.png"
        target.parent.mkdir(parents=True, exist_ok=True)
        if stored is None or not stored.exists():
            try:
                image, _ = self.source.image(episode_id, step, self.view, graph, env_id)
            except ObservationFailure:
                return None  # the summary stage records why
            out = stored if stored is not None else target
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
            image.save(tmp, format="PNG", compress_level=1)
            os.replace(tmp, out)
        if stored is not None:
            try:
                os.link(stored, target)
            except FileExistsError:
                pass  # another shard of this run saved it meanwhile (the same content)
            except OSError:  # another filesystem, or links not allowed
                tmp = target.with_name(f".{target.name}.{os.getpid()}.tmp")
                shutil.copyfile(stored, tmp)
                os.replace(tmp, target)
        return str(target.relative_to(self.run_dir))
