"""open_source: directories, zips and tars read in place, streamed, with clear errors."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import pytest

from vheval.data import open_source
from vheval.data.sources import DirSource, TarSource, ZipSource
from vheval.errors import DataError

from .archives import write_tar


def _all_kinds(tmp_path: Path, files: dict[str, bytes]) -> list[Path]:
    d = tmp_path / "tree"
    for name, data in files.items():
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_bytes(data)
    z = tmp_path / "a.zip"
    with zipfile.ZipFile(z, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in files.items():
            zf.writestr(name, data)
    tars = [write_tar(tmp_path / f"a{suffix}", files, mode)
            for suffix, mode in ((".tar", "w"), (".tar.gz", "w:gz"), (".tar.xz", "w:xz"),
                                 (".tar.bz2", "w:bz2"))]
    return [d, z, *tars]


def test_every_kind_lists_and_reads_the_same_files(tmp_path: Path,
                                                   tiny_files: dict[str, bytes]) -> None:
    for path in _all_kinds(tmp_path, tiny_files):
        src = open_source(path)
        assert sorted(src.names()) == sorted(tiny_files), path
        for name, data in tiny_files.items():
            assert src.read_bytes(name) == data
        streamed = dict(src.iter_members(lambda n: n.endswith(".txt")))
        assert streamed == {k: v for k, v in tiny_files.items() if k.endswith(".txt")}


def test_kind_is_chosen_by_path(tmp_path: Path, tiny_files: dict[str, bytes]) -> None:
    d, z, t, *_ = _all_kinds(tmp_path, tiny_files)
    assert isinstance(open_source(d), DirSource)
    assert isinstance(open_source(z), ZipSource)
    assert isinstance(open_source(t), TarSource)


def test_tar_streams_in_archive_order(tmp_path: Path, tiny_files: dict[str, bytes]) -> None:
    order = list(reversed(tiny_files))
    path = write_tar(tmp_path / "r.tar.xz", {k: tiny_files[k] for k in order})
    assert [n for n, _ in open_source(path).iter_members()] == order


def test_shared_archive_read_in_place(program_archive: Path, tar_names: list[str],
                                      tar_reference: dict[str, bytes],
                                      members: tuple[str, str]) -> None:
    src = open_source(program_archive)
    assert src.names() == tar_names
    assert sum(n.endswith(".txt") for n in tar_names) == 518
    for name in members:
        assert src.read_bytes(name) == tar_reference[name]


def test_tar_member_index_is_cached(tmp_path: Path, tiny_files: dict[str, bytes],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    path = write_tar(tmp_path / "c.tar.xz", tiny_files)
    first = open_source(path).names()
    index_dir = Path(os.environ["VHEVAL_CACHE"]) / "archive-index"
    assert len(list(index_dir.glob("*.json"))) == 1
    def rescan(*_a: object, **_k: object) -> None:
        raise AssertionError("the cached index should make a rescan unnecessary")

    monkeypatch.setattr(TarSource, "iter_members", rescan)
    assert TarSource(path).names() == first


@pytest.mark.parametrize("suffix,mode", [(".tar.xz", "w:xz"), (".tar.gz", "w:gz")])
def test_truncated_tar_is_a_data_error(tmp_path: Path, tiny_files: dict[str, bytes],
                                       suffix: str, mode: str) -> None:
    big = {**tiny_files, "pad/big.json": b'{"x": "' + b"ab" * 40000 + b'"}'}
    path = write_tar(tmp_path / f"t{suffix}", big, mode)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.raises(DataError) as exc:
        list(open_source(path).iter_members())
    assert str(path) in str(exc.value) and "truncated or corrupt" in str(exc.value)
    assert exc.value.hint and "download it again" in exc.value.hint


def test_corrupt_zip_is_a_data_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.zip"
    path.write_bytes(b"PK\x03\x04 not really a zip")
    with pytest.raises(DataError, match="truncated or corrupt"):
        open_source(path).names()


def test_missing_member_names_archive_and_member(tmp_path: Path,
                                                 tiny_files: dict[str, bytes]) -> None:
    for path in _all_kinds(tmp_path, tiny_files):
        with pytest.raises(DataError) as exc:
            open_source(path).read_bytes("nope/missing.txt")
        assert "missing.txt" in str(exc.value)


def test_missing_path_and_unknown_suffix(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no such file"):
        open_source(tmp_path / "absent.zip")
    odd = tmp_path / "data.rar"
    odd.write_bytes(b"x")
    with pytest.raises(DataError, match="expected a directory, a .zip or a .tar"):
        open_source(odd)


def test_member_names_cannot_escape_a_directory(tmp_path: Path) -> None:
    (tmp_path / "d").mkdir()
    with pytest.raises(DataError, match="escapes"):
        open_source(tmp_path / "d").read_bytes("../secret")
