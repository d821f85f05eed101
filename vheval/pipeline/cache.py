"""SQLite cache of model outputs (summaries, programs), shared by all runs of one user.

One table, ``outputs(key, value, ...)``: ``key`` is the SHA-256 of the adapter's identity
(``describe()``: registry name, arguments, checkpoint digest), its decoding settings, the input hash
and :data:`CACHE_VERSION`; ``value`` is JSON (never a pickle). WAL mode and a busy timeout let two
runs read and write at once. See docs/design/pipeline.md.

A cache must never hand back a wrong output. Each row carries a digest of its key and value,
checked on every read; the file's structure is checked when it is opened (``PRAGMA quick_check``,
the table's exact columns, ``user_version``). A file that fails any check (a corrupt page, a
foreign or older schema, a row whose digest does not match) is moved aside to
``outputs.sqlite.unusable-<time>`` (never deleted), an empty cache is started in its place, and
a warning on stderr says so: the outputs are recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import sqlite3
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Self, TypeVar

from vheval.errors import ConfigError

__all__ = ["CACHE_VERSION", "OutputCache", "cache_key", "stable_hash"]

#: bump when the meaning of a cached value changes (prompt format, truncation, parsing...)
CACHE_VERSION = 1

_log = logging.getLogger(__name__)
_T = TypeVar("_T")
#: the file layout (``PRAGMA user_version``); another value is a foreign or older cache
_SCHEMA_VERSION = 2
_SCHEMA = """
CREATE TABLE IF NOT EXISTS outputs (
    key TEXT PRIMARY KEY,
    adapter TEXT NOT NULL,
    value TEXT NOT NULL,
    created REAL NOT NULL,
    digest TEXT NOT NULL
)
"""
#: ``PRAGMA table_info(outputs)`` as (name, type, notnull, pk)
_COLUMNS = [("key", "TEXT", 0, 1), ("adapter", "TEXT", 1, 0), ("value", "TEXT", 1, 0),
            ("created", "REAL", 1, 0), ("digest", "TEXT", 1, 0)]
#: primary SQLite result codes that mean the file itself is damaged (CORRUPT, NOTADB)
_DAMAGED = {11, 26}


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

    A damaged or foreign file is moved aside and replaced by an empty cache (see the module
    docstring); :attr:`recovered` lists where each unusable file went.

    Raises:
        ConfigError: a fresh cache file cannot be created either (folder not writable...).
    """

    def __init__(self, path: Path | None, *, enabled: bool = True) -> None:
        self.path = path
        self.enabled = enabled and path is not None
        self.hits = 0
        self.misses = 0
        #: files moved aside because they were unusable (this session)
        self.recovered: list[Path] = []
        self._conn: sqlite3.Connection | None = None
        self._inode: int | None = None
        if self.enabled and path is not None:
            self._open()

    def get_many(self, keys: Iterable[str | None]) -> dict[str, Any]:
        """Cached values for the keys present (``None`` keys always miss)."""
        wanted = [k for k in dict.fromkeys(keys) if k is not None]
        found: dict[str, Any] = {}
        if self._conn is not None and wanted:
            found = self._guarded(lambda conn: _select(conn, wanted), {})
        self.hits += len(found)
        self.misses += len(wanted) - len(found)
        return found

    def put_many(self, items: Mapping[str | None, Any], *, adapter: str = "") -> None:
        """Store values (JSON-serialisable) in one transaction; ``None`` keys are skipped."""
        if self._conn is None:
            return
        now = time.time()
        rows = []
        for key, value in items.items():
            if key is not None:
                blob = json.dumps(value, ensure_ascii=False)
                rows.append((key, adapter, blob, now, _digest(key, blob)))
        if not rows:
            return

        def insert(conn: sqlite3.Connection) -> bool:
            with conn:
                conn.executemany(
                    "INSERT OR REPLACE INTO outputs (key, adapter, value, created, digest) "
                    "VALUES (?, ?, ?, ?, ?)", rows)
            return True

        if not self._guarded(insert, False):
            self._guarded(insert, False)  # the file was set aside: store into the fresh one

    def __len__(self) -> int:
        if self._conn is None:
            return 0
        return self._guarded(
            lambda conn: int(conn.execute("SELECT COUNT(*) FROM outputs").fetchone()[0]), 0)

    # -- recovery from a damaged file (kept apart from the key logic above)
    def _open(self) -> None:
        assert self.path is not None
        try:
            self._conn = _connect(self.path)
        except _Unusable as exc:
            self._set_aside(str(exc))
            try:
                self._conn = _connect(self.path)
            except _Unusable as again:
                raise ConfigError(f"cannot create the model-output cache {self.path}: {again}",
                                  hint="run with --no-cache or set VHEVAL_CACHE to a folder "
                                       "you can write") from None
        self._inode = _inode(self.path)

    def _guarded(self, op: Callable[[sqlite3.Connection], _T], default: _T) -> _T:
        """Run ``op``; on a damaged file set it aside, reopen empty and return ``default``."""
        assert self._conn is not None
        try:
            return op(self._conn)
        except _Unusable as exc:
            reason = str(exc)
        except sqlite3.DatabaseError as exc:
            if not _is_damage(exc):
                raise
            reason = f"SQLite reports: {exc}"
        self._conn.close()
        self._conn = None
        if self.path is not None and _inode(self.path) == self._inode:
            self._set_aside(reason)  # (another process may have replaced it already)
        self._open()
        return default

    def _set_aside(self, reason: str) -> None:
        assert self.path is not None
        aside = self.path.with_name(f"{self.path.name}.unusable-{time.strftime('%Y%m%d-%H%M%S')}"
                                    f"-{os.getpid()}")
        for suffix in ("", "-wal", "-shm"):
            src = Path(f"{self.path}{suffix}")
            if src.exists():
                try:
                    os.replace(src, Path(f"{aside}{suffix}"))
                except OSError as exc:
                    raise ConfigError(f"the model-output cache {self.path} is unusable ({reason}) "
                                      f"and cannot be moved aside: {exc.strerror}",
                                      hint=f"delete {self.path} (it only holds cached outputs) "
                                           "or run with --no-cache") from None
        self.recovered.append(aside)
        _log.warning("the model-output cache %s was unusable (%s); moved it to %s and started an "
                     "empty cache: cached outputs are recomputed, none is reused", self.path,
                     reason, aside)

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
            self._conn = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Unusable(Exception):
    """Internal: the cache file is damaged or not ours (the message says how)."""


def _digest(key: str, blob: str) -> str:
    return hashlib.sha256(f"{key}\0{blob}".encode("utf-8", "surrogatepass")).hexdigest()[:32]


def _inode(path: Path) -> int | None:
    try:
        return os.stat(path).st_ino
    except OSError:
        return None


def _is_damage(exc: sqlite3.DatabaseError) -> bool:
    code = getattr(exc, "sqlite_errorcode", None)
    if isinstance(code, int):
        return (code & 0xFF) in _DAMAGED
    text = str(exc)
    return "malformed" in text or "not a database" in text


def _select(conn: sqlite3.Connection, wanted: Sequence[str]) -> dict[str, Any]:
    found: dict[str, Any] = {}
    for start in range(0, len(wanted), 500):
        chunk = wanted[start : start + 500]
        marks = ",".join("?" * len(chunk))
        rows = conn.execute(
            f"SELECT key, value, digest FROM outputs WHERE key IN ({marks})", chunk
        ).fetchall()
        for key, value, digest in rows:
            if not isinstance(value, str) or digest != _digest(key, value):
                raise _Unusable(f"the entry {str(key)[:16]} does not match its digest")
            try:
                found[key] = json.loads(value)
            except json.JSONDecodeError:
                raise _Unusable(f"the entry {key[:16]} is not JSON") from None
    return found


def _check_layout(conn: sqlite3.Connection) -> None:
    """Create the table in an empty file; otherwise demand exactly our layout and no damage."""
    conn.execute("BEGIN IMMEDIATE")  # two runs may create the file at once: decide in one lock
    try:
        tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        version = int(conn.execute("PRAGMA user_version").fetchone()[0])
        if not tables and version == 0:
            conn.execute(_SCHEMA)
            conn.execute(f"PRAGMA user_version = {_SCHEMA_VERSION}")
            conn.commit()
            return
    finally:
        if conn.in_transaction:
            conn.rollback()
    check = [str(r[0]) for r in conn.execute("PRAGMA quick_check").fetchall()]
    if check != ["ok"]:
        raise _Unusable(f"integrity check failed: {'; '.join(check[:3])}")
    columns = [(str(r[1]), str(r[2]).upper(), int(r[3]), int(r[5]))
               for r in conn.execute("PRAGMA table_info(outputs)")]
    if version != _SCHEMA_VERSION or columns != _COLUMNS:
        got = ", ".join(c[0] for c in columns) or "no outputs table"
        raise _Unusable(f"not this vheval's cache layout (version {version}, columns: {got})")


#: how long opening the cache keeps retrying while another process is setting the file up
_OPEN_TIMEOUT_S = 60.0


def _is_lock_contention(exc: sqlite3.OperationalError) -> bool:
    text = str(exc).lower()
    return "database is locked" in text or "database is busy" in text


def _connect(path: Path) -> sqlite3.Connection:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"cannot create the cache folder {path.parent}: {exc.strerror}",
                          hint="run with --no-cache or set VHEVAL_CACHE to a folder you can "
                               "write") from None
    conn: sqlite3.Connection | None = None
    deadline = time.monotonic() + _OPEN_TIMEOUT_S
    pause = 0.01
    try:
        while True:
            conn = sqlite3.connect(str(path), timeout=60.0, isolation_level="DEFERRED")
            try:
                conn.execute("PRAGMA busy_timeout = 60000")
                conn.execute("PRAGMA journal_mode = WAL")
                conn.execute("PRAGMA synchronous = NORMAL")
                _check_layout(conn)
                break
            except sqlite3.OperationalError as exc:
                # Two processes opening a fresh file at once: switching it to WAL can answer
                # "database is locked" without waiting on the busy handler (SQLite gives up on
                # that lock at once); the other opener finishes in milliseconds, so try again.
                if not _is_lock_contention(exc) or time.monotonic() > deadline:
                    raise
                conn.close()
                conn = None
                time.sleep(pause)
                pause = min(pause * 2, 0.5)
    except _Unusable:
        if conn is not None:
            conn.close()
        raise
    except sqlite3.DatabaseError as exc:
        if conn is not None:
            conn.close()
        if _is_damage(exc):
            raise _Unusable(f"SQLite reports: {exc}") from None
        raise ConfigError(
            f"the model-output cache {path} cannot be opened: {exc}",
            hint=f"run with --no-cache, or delete {path} (it only holds cached outputs)",
        ) from None
    return conn


def keys_for(kind: str, adapter: Mapping[str, Any], decoding: Mapping[str, Any] | None,
             input_hashes: Sequence[str]) -> list[str | None]:
    """:func:`cache_key` for a batch of inputs of one adapter."""
    return [cache_key(kind=kind, adapter=adapter, decoding=decoding, input_hash=h)
            for h in input_hashes]
