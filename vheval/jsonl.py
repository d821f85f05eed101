"""Reading JSON Lines files that users hand us: every problem is a ``DataError`` with file:line."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from vheval.errors import DataError
from vheval.jsonstrict import check_unique_keys

__all__ = ["iter_jsonl"]


def iter_jsonl(path: str | Path, *, what: str) -> Iterator[tuple[int, dict[str, Any]]]:
    """Stream ``(line number, object)`` from a JSONL file, skipping blank lines.

    Lines end at ``"\n"`` only: U+2028, U+2029 and U+0085 are ordinary characters inside JSON
    strings (``str.splitlines`` would split on them). A UTF-8 byte-order mark at the start of
    the file is ignored.

    Args:
        path: the file.
        what: what the file is, for messages (``"observations manifest"``).

    Raises:
        DataError: the file is missing or unreadable, is not UTF-8, or a line is not a JSON
            object or repeats a key in one object (the line is named).

    Example:
        >>> import tempfile, os
        >>> f = tempfile.NamedTemporaryFile("w", suffix=".jsonl", delete=False)
        >>> _ = f.write('{"a": 1}\\n\\n{"a": 2}\\n'); f.close()
        >>> [(n, o["a"]) for n, o in iter_jsonl(f.name, what="demo")]
        [(1, 1), (3, 2)]
        >>> os.unlink(f.name)
    """
    path = Path(path)
    try:
        handle = path.open("rb")  # decoded per line, so a bad byte is reported at its line
    except FileNotFoundError:
        raise DataError(f"{what} not found", path=path) from None
    except OSError as exc:
        raise DataError(f"cannot read {what}: {exc.strerror}", path=path) from None
    with handle:
        for lineno, raw in enumerate(handle, start=1):
            try:
                line = raw.decode("utf-8-sig" if lineno == 1 else "utf-8")
            except UnicodeDecodeError as exc:
                raise DataError(f"{what} is not UTF-8 text ({exc.reason})", path=path,
                                line=lineno) from None
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
            except json.JSONDecodeError as exc:
                raise DataError(f"not JSON: {exc.msg}", path=path, line=lineno) from None
            except RecursionError:
                raise DataError("JSON nested too deeply to read", path=path,
                                line=lineno) from None
            if not isinstance(obj, dict):
                raise DataError(f"expected a JSON object per line in the {what}", path=path,
                                line=lineno)
            check_unique_keys(line, obj, path=path, line=lineno, what=what)
            yield lineno, obj
