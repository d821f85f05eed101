"""Decode bytes read from a :class:`~vheval.data.sources.DataSource` into text or JSON, with
errors that name the file, the line and the fix."""

from __future__ import annotations

import json
from typing import Any

from vheval.errors import DataError
from vheval.jsonstrict import check_unique_keys

__all__ = ["decode_text", "parse_json"]


def decode_text(data: bytes, where: str) -> str:
    """UTF-8 text (a BOM is tolerated); :class:`DataError` with the line of the first bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise DataError(
            f"not valid UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
            "expected a UTF-8 program file",
            path=where,
            line=line,
            hint="re-save the file as UTF-8 (e.g. `iconv -f latin1 -t utf-8`)",
        ) from None


def parse_json(data: bytes | str, where: str) -> Any:
    """Parse JSON; :class:`DataError` naming the file, line and column on malformed input or a
    key repeated in one object."""
    text = decode_text(data, where) if isinstance(data, bytes) else data
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(
            f"malformed JSON: {exc.msg} (column {exc.colno})",
            path=where,
            line=exc.lineno,
            hint="the file is truncated or was edited by hand; restore it from the release "
            "(`vheval data fetch`)",
        ) from None
    check_unique_keys(text, obj, path=where)
    return obj
