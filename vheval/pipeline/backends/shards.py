"""Shards of a run: which (seed, episode) pairs each covers, where its records go, assembly.

A shard is a run of consecutive *batches* of the local order (``for seed in seeds: for episode
in selection``, cut every ``batch_size`` episodes within a seed), so a fresh shard makes exactly
the model calls a local run makes. Each shard appends to its own ``records.jsonl`` under
``<run_dir>/shards/<name>/`` (a locked :class:`~vheval.pipeline.rundir.RunDir`, so a retried
shard resumes: no duplicate, no lost pair). Assembly puts every record of the run into the run's
``records.jsonl`` in the local order, byte for byte what an uninterrupted local run writes
(``RunDir.append``'s encoding), then removes the shard folders. Nothing here imports Ray.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vheval.errors import ConfigError
from vheval.pipeline.cache import stable_hash
from vheval.pipeline.config import RunConfig
from vheval.pipeline.rundir import RecordKey, read_records

__all__ = ["SHARDS_DIR", "Pair", "Shard", "assemble_records", "batches", "encode_record", "gather", "plan_shards",
           "remove_shards", "wanted_pairs"]

#: the folder of a run directory that holds its shards while they run
SHARDS_DIR = "shards"

Pair = tuple[int, str]
"""``(seed, episode_id)``, in the order a local run rolls them out."""


@dataclass(frozen=True, slots=True)
class Shard:
    """One unit of work of a run: consecutive local batches."""

    name: str
    """Folder name under ``<run_dir>/shards/``: index, count and a digest of the pairs."""
    pairs: tuple[Pair, ...]
    """Every pair the shard covers, in local order."""


def wanted_pairs(config: RunConfig, episode_ids: Sequence[str]) -> list[Pair]:
    """Every (seed, episode) pair of a run, in the order a local run rolls them out."""
    return [(seed, ep) for seed in config.seeds for ep in episode_ids]


def batches(pairs: Sequence[Pair], size: int) -> list[list[Pair]]:
    """Consecutive chunks of at most ``size`` pairs sharing one seed (the local batching)."""
    out: list[list[Pair]] = []
    for pair in pairs:
        if out and len(out[-1]) < size and out[-1][0][0] == pair[0]:
            out[-1].append(pair)
        else:
            out.append([pair])
    return out


def plan_shards(config: RunConfig, episode_ids: Sequence[str], n: int) -> list[Shard]:
    """Cut a run into at most ``n`` shards of whole batches (fewer when there are fewer batches).

    The plan depends only on the selection, ``batch_size`` and ``n``, so a rerun finds the same
    shard folders.

    Raises:
        ConfigError: ``n`` < 1.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"--shards must be a positive integer, got {n!r}")
    cuts = batches(wanted_pairs(config, episode_ids), config.batch_size)
    count = min(n, len(cuts))
    shards: list[Shard] = []
    start = 0
    for index in range(count):
        # spread the batches evenly: the first (len % count) shards get one more
        size = len(cuts) // count + (1 if index < len(cuts) % count else 0)
        pairs = tuple(p for batch in cuts[start:start + size] for p in batch)
        start += size
        digest = stable_hash({"pairs": pairs, "batch_size": config.batch_size})[:8]
        shards.append(Shard(f"{index:03d}-of-{count:03d}-{digest}", pairs))
    return shards


def _key(record: dict[str, Any]) -> RecordKey:
    return (str(record.get("episode_id")), int(record.get("seed", 0)))


def gather(run_dir: Path, config_hash: str) -> dict[RecordKey, dict[str, Any]]:
    """Every record the shard folders of ``run_dir`` hold, by (episode, seed); first wins.

    Raises:
        ConfigError: a shard folder written for other settings (its manifest's config hash).
        DataError: a corrupt line other than a torn last one.
    """
    out: dict[RecordKey, dict[str, Any]] = {}
    root = run_dir / SHARDS_DIR
    if not root.is_dir():
        return out
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        manifest = folder / "manifest.json"
        try:
            doc = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            doc = None
        if not isinstance(doc, dict):
            continue  # a shard killed before its manifest: it holds no record either
        if doc.get("config_hash") != config_hash:
            raise ConfigError(
                f"shard folder {folder} was written for other settings "
                f"(config hash {doc.get('config_hash')} vs {config_hash})",
                hint=f"delete {folder} (or the whole run directory) and rerun",
            )
        for record in read_records(folder / "records.jsonl"):
            out.setdefault(_key(record), record)
    return out


def encode_record(record: dict[str, Any]) -> bytes:
    """One records.jsonl line, exactly as ``RunDir.append`` writes it."""
    line = json.dumps(record, ensure_ascii=False, separators=(",", ":")).encode("utf-8")
    return line + b"\n"


def assemble_records(path: Path, existing: Iterable[dict[str, Any]],
                     found: dict[RecordKey, dict[str, Any]],
                     order: Sequence[Pair]) -> list[dict[str, Any]]:
    """Write ``path`` (the run's records.jsonl) atomically: the records of ``order`` (local
    order), then any other record the file already held, in its order. Returns the records of
    ``order``.

    ``existing`` (the file's records) wins over ``found`` (the shards') for a pair both hold.

    Raises:
        RuntimeError: a pair of ``order`` has no record (a shard reported success without it).
    """
    held = list(existing)
    by_key: dict[RecordKey, dict[str, Any]] = {}
    for record in held:
        by_key.setdefault(_key(record), record)
    for key, record in found.items():
        by_key.setdefault(key, record)
    missing = [(seed, ep) for seed, ep in order if (ep, seed) not in by_key]
    if missing:
        raise RuntimeError(f"{path.parent}: no record for {len(missing)} pair(s) after every "
                           f"shard finished, e.g. (seed, episode) {missing[:3]}")
    wanted = {(ep, seed) for seed, ep in order}
    ordered = [by_key[(ep, seed)] for seed, ep in order]
    extra = [r for r in held if _key(r) not in wanted]
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as fh:
        for record in ordered + extra:
            fh.write(encode_record(record))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return ordered


def remove_shards(run_dir: Path) -> None:
    """Delete the shard folders once their records are in the run's records.jsonl."""
    shutil.rmtree(run_dir / SHARDS_DIR, ignore_errors=True)
