"""SQLite cache of model outputs (summaries, programs), shared by all runs of one user.

One table, ``outputs(key, value, ...)``: ``key`` is the SHA-256 of the adapter's identity
(``describe()``: registry name, arguments, checkpoint digest), its decoding settings, the input hash
and :data:`CACHE_VERSION`; ``value`` is JSON (never a pickle). WAL mode and a busy timeout let two
runs read and write at once. See docs/design/pipeline.md.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sqlite3
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Self

from vheval.errors import ConfigError

__all__ = ["CACHE_VERSION", "OutputCache", "cache_key", "stable_hash"]

#: bump when the meaning of a cached value changes (prompt format, truncation, parsing...)
CACHE_VERSION = 1

_log = logging.getLogger(__name__)
_SCHEMA = """
CREATE TABLE IF NOT EXISTS outputs (
    key TEXT PRIMARY KEY,
    adapter TEXT NOT NULL,
    value TEXT NOT NULL,
    created REAL NOT NULL
)
"""


def stable_hash(obj: Any) -> str:
    """SHA-256 of the canonical JSON of ``obj`` (sorted keys, no whitespace)."""
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, default=str)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def cache_key(
    *, kind: str, adapter: Mapping[str, Any], decoding: Mapping[str, Any] | None, input_hash: str
) -> str | None:
    """The cache key of one model call, or ``None`` when the output must not be cached.

    Sampled generations are cacheable only with a seed (the seed is part of ``decoding``).

    Args:
        kind: ``"sum"`` or ``"apm"``.
        adapter: the adapter's ``describe()`` (name, args, checkpoint digest).
        decoding: its decoding settings (strategy, beams, max tokens, seed, temperature).
        input_hash: hash of everything the output depends on (image/graph, request text).
    """
    dec = dict(decoding or {})
    if dec.get("strategy") == "sample" and dec.get("seed") is None:
        return None
    parts = {
        "v": CACHE_VERSION,
        "kind": kind,
        "adapter": dict(adapter),
        "decoding": dec,
        "input": input_hash,
    }
    key = stable_hash(parts)
    _log.debug("cache key %s <- %s", key[:16], parts)
    return key


class OutputCache:
    """Key -> JSON value store; a disabled cache misses everything and stores nothing.

    Args:
        path: the SQLite file (created with its folder); ignored when ``enabled`` is false.
        enabled: false for ``--no-cache``.

    Raises:
        ConfigError: the file exists but is not a usable SQLite database.
    """

    def __init__(self, path: Path | None, *, enabled: bool = True) -> None:
        self.path = path
        self.enabled = enabled and path is not None
        self.hits = 0
        self.misses = 0
        self._conn: sqlite3.Connection | None = None
        if self.enabled and path is not None:
            self._conn = _connect(path)

    def get_many(self, keys: Iterable[str | None]) -> dict[str, Any]:
        """Cached values for the keys present (``None`` keys always miss)."""
        wanted = [k for k in dict.fromkeys(keys) if k is not None]
        found: dict[str, Any] = {}
        if self._conn is not None and wanted:
            for start in range(0, len(wanted), 500):
                chunk = wanted[start : start + 500]
                marks = ",".join("?" * len(chunk))
                rows = self._conn.execute(
                    f"SELECT key, value FROM outputs WHERE key IN ({marks})", chunk
                ).fetchall()
                for key, value in rows:
                    try:
                        found[key] = json.loads(value)
                    except json.JSONDecodeError:
                        _log.warning("ignoring a corrupt cache entry %s", key[:16])
        self.hits += len(found)
        self.misses += len(wanted) - len(found)
        return found

    def put_many(self, items: Mapping[str | None, Any], *, adapter: str = "") -> None:
        """Store values (JSON-serialisable) in one transaction; ``None`` keys are skipped."""
        if self._conn is None:
            return
        now = time.time()
        rows = [
            (key, adapter, json.dumps(value, ensure_ascii=False), now)
            for key, value in items.items()
            if key is not None
        ]
        if not rows:
            return
        with self._conn:
            self._conn.executemany(
                "INSERT OR REPLACE INTO outputs (key, adapter, value, created) VALUES (?, ?, ?, ?)",
                rows,
            )

    def __len__(self) -> int:
        if self._conn is None:
            return 0
        return int(self._conn.execute("SELECT COUNT(*) FROM outputs").fetchone()[0])

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _connect(path: Path) -> sqlite3.Connection:
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        conn = sqlite3.connect(str(path), timeout=60.0, isolation_level="DEFERRED")
        conn.execute("PRAGMA busy_timeout = 60000")
        conn.execute("PRAGMA journal_mode = WAL")
        conn.execute("PRAGMA synchronous = NORMAL")
        conn.execute(_SCHEMA)
        conn.commit()
    except sqlite3.DatabaseError as exc:
        raise ConfigError(
            f"the model-output cache {path} is not a usable SQLite database: {exc}",
            hint=f"delete {path} (it only holds cached outputs) or run with --no-cache",
        ) from None
    return conn


def keys_for(kind: str, adapter: Mapping[str, Any], decoding: Mapping[str, Any] | None,
             input_hashes: Sequence[str]) -> list[str | None]:
    """:func:`cache_key` for a batch of inputs of one adapter."""
    return [cache_key(kind=kind, adapter=adapter, decoding=decoding, input_hash=h)
            for h in input_hashes]
