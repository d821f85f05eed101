"""``iter_jsonl``: every malformed input is a DataError naming the file and line."""

from __future__ import annotations

from pathlib import Path

import pytest

from vheval.errors import DataError
from vheval.jsonl import iter_jsonl


@pytest.mark.parametrize(("content", "line", "message"), [
    (b'{"a": 1}\n{oops\n', 2, "not JSON"),
    (b'{"a": 1}\n[1, 2]\n', 2, "JSON object per line"),
    (b'{"a": 1}\n\n{"b": "\xff\xfe"}\n', 3, "not UTF-8"),
])
def test_bad_lines_name_file_and_line(tmp_path: Path, content: bytes, line: int,
                                      message: str) -> None:
    path = tmp_path / "x.jsonl"
    path.write_bytes(content)
    with pytest.raises(DataError, match=message) as info:
        list(iter_jsonl(path, what="demo file"))
    assert info.value.path == str(path) and info.value.line == line


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="demo file not found"):
        list(iter_jsonl(tmp_path / "nope.jsonl", what="demo file"))


def test_blank_lines_are_skipped_and_numbers_kept(tmp_path: Path) -> None:
    path = tmp_path / "ok.jsonl"
    path.write_text('\n{"a": 1}\n  \n{"a": 2}\n')
    assert [(n, o["a"]) for n, o in iter_jsonl(path, what="x")] == [(2, 1), (4, 2)]


def test_atomic_output_gets_the_usual_file_mode(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import os

    from vheval.fileio import write_text_atomic

    umask = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "o.txt", "x")
    finally:
        os.umask(umask)
    assert (tmp_path / "o.txt").stat().st_mode & 0o777 == 0o644
@pytest.mark.parametrize("sep", ["\u2028", "\u2029", "\x85"])
def test_only_newline_separates_lines(tmp_path: Path, sep: str) -> None:
    """Raw separators inside strings are valid JSON text, not line breaks (str.splitlines)."""
    path = tmp_path / "x.jsonl"
    path.write_bytes(('{"a": "one' + sep + 'two"}\n{"a": "three"}\n').encode("utf-8"))
    assert list(iter_jsonl(path, what="demo file")) == [(1, {"a": f"one{sep}two"}),
                                                        (2, {"a": "three"})]


def test_leading_bom_is_ignored(tmp_path: Path) -> None:
    path = tmp_path / "x.jsonl"
    path.write_bytes(b'\xef\xbb\xbf{"a": 1}\n{"a": 2}\n')
    assert [o["a"] for _, o in iter_jsonl(path, what="demo file")] == [1, 2]


@pytest.mark.parametrize("sep", ["\x0b", "\x0c", "\x1c", "\r"])
def test_raw_control_characters_in_strings_are_invalid_json(tmp_path: Path, sep: str) -> None:
    path = tmp_path / "x.jsonl"
    path.write_bytes(('{"a": "one' + sep + 'two"}\n').encode("utf-8"))
    with pytest.raises(DataError, match="not JSON: Invalid control character") as info:
        list(iter_jsonl(path, what="demo file"))
    assert info.value.line == 1
