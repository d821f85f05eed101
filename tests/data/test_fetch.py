"""fetch: verified downloads from one release table (file:// URLs stand in for the network)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from vheval.data.fetch import RELEASES, Release, fetch
from vheval.errors import DataError


def _release(tmp_path: Path, data: bytes, *, size: int | None, sha: str | None) -> Release:
    src = tmp_path / "upstream" / "x.json"
    src.parent.mkdir(parents=True, exist_ok=True)
    src.write_bytes(data)
    return Release("resources/x.json", src.as_uri(), size, sha)


def test_table_covers_programs_graphs_and_resources() -> None:
    targets = {r.target for r in RELEASES}
    assert "programs_processed_precond_nograb_morepreconds.zip" in targets
    assert {f"example_graphs/TrimmedTestScene{k}_graph.json" for k in range(1, 8)} <= targets
    assert {f"example_graphs/TestScene{k}_graph.json" for k in range(1, 8)} <= targets
    assert "resources/class_name_equivalence.json" in targets
    assert all(r.url.startswith(("http://", "https://")) for r in RELEASES)


def test_table_hashes_match_the_shared_release_files(shared_vh: Path) -> None:
    for r in RELEASES:
        local = shared_vh / r.target
        if r.sha256 is None or not local.is_file():
            continue
        assert local.stat().st_size == r.size
        assert hashlib.sha256(local.read_bytes()).hexdigest() == r.sha256


def test_download_verify_and_skip(tmp_path: Path) -> None:
    data = b'{"a": 1}'
    rel = _release(tmp_path, data, size=len(data), sha=hashlib.sha256(data).hexdigest())
    root = tmp_path / "root"
    first = fetch(root, releases=(rel,))
    assert [r.status for r in first] == ["downloaded"]
    assert (root / "resources" / "x.json").read_bytes() == data
    assert [r.status for r in fetch(root, releases=(rel,))] == ["present"]


def test_unknown_hash_is_pinned_on_first_download(tmp_path: Path) -> None:
    rel = _release(tmp_path, b"v1", size=None, sha=None)
    root = tmp_path / "root"
    fetch(root, releases=(rel,))
    lock = json.loads((root / "fetch-lock.json").read_text())
    assert lock["resources/x.json"]["sha256"] == hashlib.sha256(b"v1").hexdigest()
    (root / "resources" / "x.json").write_bytes(b"tampered")
    (tmp_path / "upstream" / "x.json").write_bytes(b"v2")  # upstream changed
    with pytest.raises(DataError, match="does not match the release"):
        fetch(root, releases=(rel,))
    assert not (root / "resources" / "x.json").exists()


def test_size_mismatch_is_rejected(tmp_path: Path) -> None:
    rel = _release(tmp_path, b"abc", size=99, sha=None)
    with pytest.raises(DataError, match="size 3 bytes, expected 99"):
        fetch(tmp_path / "root", releases=(rel,))
