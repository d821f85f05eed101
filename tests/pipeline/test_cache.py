"""The SQLite output cache: keys, JSON values, sampling rule, two writers at once."""

from __future__ import annotations

import multiprocessing as mp
import sqlite3
from pathlib import Path

import pytest

from vheval.errors import ConfigError
from vheval.pipeline.cache import CACHE_VERSION, OutputCache, cache_key

ADAPTER = {"name": "bart", "checkpoint": "sha256:abc"}
GREEDY = {"strategy": "greedy", "num_beams": 1, "max_new_tokens": 64, "seed": None}


def test_key_changes_with_every_component() -> None:
    base = cache_key(kind="apm", adapter=ADAPTER, decoding=GREEDY, input_hash="h")
    assert base == cache_key(kind="apm", adapter=dict(ADAPTER), decoding=dict(GREEDY),
                             input_hash="h")
    variants = [
        cache_key(kind="sum", adapter=ADAPTER, decoding=GREEDY, input_hash="h"),
        cache_key(kind="apm", adapter={**ADAPTER, "checkpoint": "sha256:abd"}, decoding=GREEDY,
                  input_hash="h"),
        cache_key(kind="apm", adapter=ADAPTER, decoding={**GREEDY, "max_new_tokens": 65},
                  input_hash="h"),
        cache_key(kind="apm", adapter=ADAPTER, decoding=GREEDY, input_hash="h2"),
    ]
    assert len({base, *variants}) == 5
    assert isinstance(CACHE_VERSION, int)


def test_sampling_is_cached_only_with_a_seed() -> None:
    sample = {**GREEDY, "strategy": "sample"}
    assert cache_key(kind="apm", adapter=ADAPTER, decoding=sample, input_hash="h") is None
    k0 = cache_key(kind="apm", adapter=ADAPTER, decoding={**sample, "seed": 0}, input_hash="h")
    k1 = cache_key(kind="apm", adapter=ADAPTER, decoding={**sample, "seed": 1}, input_hash="h")
    assert k0 and k1 and k0 != k1


def test_roundtrip_json_values_and_stats(tmp_path: Path) -> None:
    db = tmp_path / "c" / "outputs.sqlite"
    with OutputCache(db) as cache:
        cache.put_many({"k1": "[WALK] <kitchen> (1)", "k2": {"text": "é"}, None: "skipped"})
        assert cache.get_many(["k1", "k2", "k3", None]) == {
            "k1": "[WALK] <kitchen> (1)", "k2": {"text": "é"}}
        assert (cache.hits, cache.misses) == (2, 1)
        assert len(cache) == 2
    # values are JSON text, not pickles
    raw = sqlite3.connect(db).execute("SELECT value FROM outputs WHERE key='k2'").fetchone()[0]
    assert raw == '{"text": "é"}'
    assert sqlite3.connect(db).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_disabled_cache_stores_nothing(tmp_path: Path) -> None:
    cache = OutputCache(tmp_path / "c.sqlite", enabled=False)
    cache.put_many({"k": "v"})
    assert cache.get_many(["k"]) == {}
    assert not (tmp_path / "c.sqlite").exists()


def test_corrupt_cache_file_is_a_config_error(tmp_path: Path) -> None:
    db = tmp_path / "c.sqlite"
    db.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ConfigError, match="--no-cache"):
        OutputCache(db)


def _writer(db: str, prefix: str, n: int) -> None:
    cache = OutputCache(Path(db))
    for i in range(n):
        cache.put_many({f"{prefix}{i}": i})
        cache.get_many([f"{prefix}{i}"])
    cache.close()


def test_two_processes_write_at_once(tmp_path: Path) -> None:
    db = str(tmp_path / "c.sqlite")
    ctx = mp.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(db, p, 150)) for p in ("a", "b")]
    for p in procs:
        p.start()
    for p in procs:
        p.join(60)
    assert [p.exitcode for p in procs] == [0, 0]
    with OutputCache(Path(db)) as cache:
        assert len(cache) == 300
