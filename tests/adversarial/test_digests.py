"""Issue 22 item 10: file-backed inputs are keyed by content digest, never by size and mtime:
a file rewritten at the same size with its mtime restored (``touch -r``) is a new input."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from vheval.digest import file_sha256
from vheval.errors import ConfigError
from vheval.pipeline import RunConfig, read_records, run
from vheval.pipeline.runner import spec_fingerprints


def _rewrite_same_size_same_mtime(path: Path, old: str, new: str) -> None:
    assert len(old) == len(new)
    st = path.stat()
    text = path.read_text(encoding="utf-8")
    assert old in text
    path.write_text(text.replace(old, new), encoding="utf-8")
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))  # what `touch -r` does
    after = path.stat()
    assert (after.st_size, after.st_mtime_ns) == (st.st_size, st.st_mtime_ns)


def test_file_digest_sees_a_same_size_same_mtime_rewrite(tmp_path: Path) -> None:
    path = tmp_path / "f.txt"
    path.write_text("summary one\n")
    first = file_sha256(path)
    assert file_sha256(path) == first  # memoised
    _rewrite_same_size_same_mtime(path, "one", "two")
    assert file_sha256(path) != first


def test_spec_fingerprints_are_content_digests(tmp_path: Path) -> None:
    path = tmp_path / "summaries.jsonl"
    path.write_text(json.dumps({"episode_id": "e", "step": 0, "summary": "aaa"}) + "\n")
    cfg = RunConfig(sum=f"precomputed={path}", apm="retrieval")
    before = spec_fingerprints(cfg)
    _rewrite_same_size_same_mtime(path, "aaa", "bbb")
    assert spec_fingerprints(cfg) != before


def test_archive_index_is_keyed_by_content(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                           ) -> None:
    import io
    import tarfile

    from vheval.data.sources import open_source as source_for

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))

    def make(content: bytes) -> None:
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as tf:
            info = tarfile.TarInfo("a.txt")
            info.size = len(content)
            tf.addfile(info, io.BytesIO(content))
        path.write_bytes(buf.getvalue())

    path = tmp_path / "data.tar"
    make(b"first")
    st = path.stat()
    src = source_for(str(path))
    assert src.read_bytes("a.txt") == b"first"
    key = src._index_file()
    make(b"other")
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert path.stat().st_size == st.st_size
    assert source_for(str(path))._index_file() != key
    assert source_for(str(path)).read_bytes("a.txt") == b"other"


@pytest.mark.java
def test_a_rerun_never_returns_results_of_the_old_summaries(tmp_path: Path,
                                                            monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    """Same size, same mtime, other content: once the old run's results came back (exit 0)."""
    from vheval.pipeline.selection import select

    monkeypatch.setenv("VHEVAL_CACHE", str(tmp_path / "cache"))
    episodes = list(select(RunConfig(sum="oracle", apm="retrieval", limit=2)).episodes)
    path = tmp_path / "summaries.jsonl"
    path.write_text("".join(json.dumps({"episode_id": ep.id, "step": 0,
                                        "summary": f"summary AAAA of {ep.id}"}) + "\n"
                            for ep in episodes))
    cfg = RunConfig(sum=f"precomputed={path}", apm="retrieval", limit=2,
                    output=tmp_path / "run", metrics=("Bleu_1",), progress=False)
    run(cfg)
    _rewrite_same_size_same_mtime(path, "AAAA", "BBBB")
    with pytest.raises(ConfigError, match="other model checkpoints"):
        run(cfg)  # the run directory holds the old summaries' records: refused, not reused
    fresh = run(RunConfig(sum=f"precomputed={path}", apm="retrieval", limit=2,
                          output=tmp_path / "fresh", metrics=("Bleu_1",), progress=False))
    summaries = {r["summary"] for r in read_records(fresh.run_dir / "records.jsonl")}
    assert all("BBBB" in s for s in summaries)
