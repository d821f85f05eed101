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


def _filled(db: Path, n: int = 400) -> dict[str, str]:
    values = {f"k{i}": f"summary number {i} " * 8 for i in range(n)}
    with OutputCache(db) as cache:
        cache.put_many(values)
    assert not Path(f"{db}-wal").exists() or Path(f"{db}-wal").stat().st_size == 0
    return values


def _assert_recovered(db: Path, cache: OutputCache, caplog: pytest.LogCaptureFixture) -> None:
    assert len(cache.recovered) == 1 and cache.recovered[0].exists()  # moved aside, not deleted
    assert "moved it to" in caplog.text and str(cache.recovered[0]) in caplog.text
    cache.put_many({"new": "value"})  # the fresh cache works
    assert cache.get_many(["new"]) == {"new": "value"}


def test_file_that_is_not_sqlite_is_set_aside_and_rebuilt(tmp_path: Path,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    db = tmp_path / "c.sqlite"
    db.write_bytes(b"this is not sqlite" * 100)
    with OutputCache(db) as cache:
        assert cache.get_many(["k1"]) == {}
        _assert_recovered(db, cache, caplog)
    assert cache.recovered[0].read_bytes() == b"this is not sqlite" * 100


def test_corrupt_inner_page_with_intact_header_is_set_aside(
        tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    db = tmp_path / "c.sqlite"
    _filled(db)
    raw = bytearray(db.read_bytes())
    assert raw[:16] == b"SQLite format 3\x00" and len(raw) > 5 * 4096
    raw[2 * 4096: 4 * 4096] = b"\xa5" * (2 * 4096)  # pages 3-4 garbage, header intact
    db.write_bytes(bytes(raw))
    with OutputCache(db) as cache:
        assert cache.get_many([f"k{i}" for i in range(400)]) == {}  # nothing from a bad file
        _assert_recovered(db, cache, caplog)


def test_tampered_value_is_never_returned(tmp_path: Path,
                                          caplog: pytest.LogCaptureFixture) -> None:
    """A byte changed inside a value leaves SQLite's structure valid: the row digest catches it."""
    db = tmp_path / "c.sqlite"
    _filled(db)
    raw = db.read_bytes()
    pos = raw.index(b"summary number 17 ")
    db.write_bytes(raw[:pos] + b"summary number 71 " + raw[pos + 18:])
    with OutputCache(db) as cache:
        got = cache.get_many(["k17"])
        assert got == {}
        _assert_recovered(db, cache, caplog)


@pytest.mark.parametrize("schema", [
    ("CREATE TABLE outputs (key TEXT PRIMARY KEY, adapter TEXT NOT NULL, value TEXT NOT NULL, "
     "created REAL NOT NULL)"),  # the first layout, without digests
    "CREATE TABLE outputs (id INTEGER, blob BLOB)",
    "CREATE TABLE something_else (x TEXT)",
])
def test_wrong_schema_is_set_aside(tmp_path: Path, schema: str,
                                   caplog: pytest.LogCaptureFixture) -> None:
    db = tmp_path / "c.sqlite"
    conn = sqlite3.connect(db)
    conn.execute(schema)
    conn.commit()
    conn.close()
    with OutputCache(db) as cache:
        assert "cache layout" in caplog.text
        _assert_recovered(db, cache, caplog)


def test_unwritable_cache_folder_is_a_config_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ConfigError, match="--no-cache"):
        OutputCache(blocker / "sub" / "c.sqlite")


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
