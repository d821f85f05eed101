"""Reading refs/hyps files for ``vheval score`` (every malformed file names its path and line).

Accepted layouts (detected from the content, not the suffix):

- refs: COCO-style JSON ``{id: [ref, ...]}``, JSONL lines ``{"id": ..., "refs": [...]}``, or a
  COCO annotation list ``[{"image_id": ..., "caption": ...}, ...]`` (grouped by id);
- hyps: JSON ``{id: [hyp]}`` (or ``{id: hyp}``), JSONL lines ``{"id": ..., "hyp": ...}``, or a
  COCO results list ``[{"image_id": ..., "caption": ...}]``.

Ids are compared as strings, so ``1`` in one file matches ``"1"`` in the other. JSONL lines are
separated by ``"\n"`` only (raw U+2028, U+2029 or U+0085 inside a string are text, as JSON says);
a leading UTF-8 byte-order mark is ignored. A string holding a lone UTF-16 surrogate (``"\ud800"``)
cannot be scored (it is no character) and is reported with its file, line and id.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

from vheval.errors import DataError
from vheval.jsonstrict import check_unique_keys

__all__ = ["load_hyps", "load_refs"]


def _read(path: Path) -> str:
    if path.is_dir():
        raise DataError("is a directory, not a file", path=path)
    try:
        return path.read_text(encoding="utf-8-sig")  # -sig: a leading BOM is not content
    except FileNotFoundError:
        raise DataError("file not found", path=path) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", path=path) from None
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror}", path=path) from None


def _parses(line: str) -> bool:
    try:
        json.loads(line)
    except (json.JSONDecodeError, RecursionError):
        return False
    return True


_TOO_DEEP = "JSON nested too deeply to read (beyond Python's recursion limit)"


def _records(path: Path) -> tuple[Any, list[tuple[int, Any]] | None]:
    """Either the whole-file JSON value, or JSONL ``(line, value)`` pairs."""
    text = _read(path)
    if not text.strip():
        raise DataError("file is empty", path=path)
    try:
        whole_doc = json.loads(text)
        check_unique_keys(text, whole_doc, path=path)
        return whole_doc, None
    except RecursionError:
        raise DataError(_TOO_DEEP, path=path) from None
    except json.JSONDecodeError as whole:
        # "\n" only: str.splitlines() also splits on U+2028/U+2029/U+0085, which JSON strings
        # may hold raw, and would break valid lines apart
        lines = [(i, ln) for i, ln in enumerate(text.split("\n"), 1) if ln.strip()]
        if len(lines) <= 1 or not _parses(lines[0][1]):  # not JSONL: one broken JSON document
            raise DataError(f"invalid JSON: {whole.msg} (column {whole.colno})", path=path,
                            line=whole.lineno) from None
    out: list[tuple[int, Any]] = []
    for i, ln in lines:
        try:
            value = json.loads(ln)
        except json.JSONDecodeError as exc:
            raise DataError(f"invalid JSON line: {exc.msg} (column {exc.colno})", path=path,
                            line=i) from None
        except RecursionError:
            raise DataError(_TOO_DEEP, path=path, line=i) from None
        check_unique_keys(ln, value, path=path, line=i)
        out.append((i, value))
    return None, out


# one JSON string escape; scanning escapes left to right keeps "\\\\ud800" (a backslash, then
# text) apart from "\\ud800" (an escaped surrogate)
_ESCAPE = re.compile(r"\\(?:u([0-9a-fA-F]{4})|.)", re.DOTALL)


def _surrogate_line(text: str) -> int | None:
    """1-based line of the first lone surrogate escape in JSON ``text`` (None if none)."""
    pending: re.Match[str] | None = None  # a high surrogate waiting for its low half
    for m in _ESCAPE.finditer(text):
        cp = int(m.group(1), 16) if m.group(1) else None
        low = cp is not None and 0xDC00 <= cp <= 0xDFFF
        if pending is not None:
            if low and m.start() == pending.end():
                pending = None
                continue
            return text.count("\n", 0, pending.start()) + 1
        if cp is not None and 0xD800 <= cp <= 0xDBFF:
            pending = m
        elif low:
            return text.count("\n", 0, m.start()) + 1
    return None if pending is None else text.count("\n", 0, pending.start()) + 1


def _check_text(value: str, path: Path, line: int | None, what: str) -> str:
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        if line is None:
            line = _surrogate_line(_read(path))
        raise DataError(
            f"{what} holds a lone surrogate U+{ord(value[exc.start]):04X} (an escape such as "
            "\"\\ud800\" that is not half of a pair), which is no character and cannot be scored",
            path=path, line=line,
            hint="write the character itself or a valid surrogate pair, or remove the escape") \
            from None
    return value


def _strings(value: Any, path: Path, line: int | None, what: str) -> list[str]:
    if isinstance(value, str):
        return [_check_text(value, path, line, what)]
    if isinstance(value, list) and value and all(isinstance(v, str) for v in value):
        return [_check_text(v, path, line, what) for v in value]
    raise DataError(f"{what} must be a string or a non-empty list of strings, got {value!r:.80}",
                    path=path, line=line)


def _key(value: Any, path: Path, line: int | None) -> str:
    if isinstance(value, bool) or not isinstance(value, str | int):
        raise DataError(f"id must be a string or an integer, got {value!r:.40}", path=path,
                        line=line)
    return str(value)


def _load(path: Path, field: str) -> dict[str, list[str]]:
    whole, lines = _records(path)
    out: dict[str, list[str]] = {}
    if isinstance(whole, dict) and "id" in whole and not isinstance(whole["id"], list):
        whole, lines = None, [(1, whole)]  # a one-line JSONL file
    if isinstance(whole, dict):
        for k, v in whole.items():
            out[k] = _strings(v, path, None, f"value of id {k!r}")
        return out
    if isinstance(whole, list):  # COCO annotations / results
        for i, item in enumerate(whole):
            if not isinstance(item, dict) or "image_id" not in item or "caption" not in item:
                raise DataError(f"list item {i} must be an object with image_id and caption",
                                path=path)
            k = _key(item["image_id"], path, None)
            out.setdefault(k, []).extend(_strings(item["caption"], path, None, f"caption {i}"))
        return out
    if lines is None or whole is not None:
        raise DataError(f"expected a JSON object {{id: [{field}, ...]}} or JSONL, got "
                        f"{type(whole).__name__}", path=path, line=1)
    for i, item in lines:
        if not isinstance(item, dict) or "id" not in item or field not in item:
            raise DataError(f'each line must be an object with "id" and "{field}"', path=path,
                            line=i)
        k = _key(item["id"], path, i)
        if k in out:
            raise DataError(f"duplicate id {k!r}", path=path, line=i)
        out[k] = _strings(item[field], path, i, f'"{field}"')
    return out


def load_refs(path: str | Path) -> dict[str, list[str]]:
    """References per id from a refs file (see the module docstring for layouts).

    Raises:
        DataError: missing, unreadable or malformed file (with path and, for JSONL, line).
    """
    return _load(Path(path), "refs")


def load_hyps(path: str | Path) -> dict[str, str]:
    """One hypothesis per id from a hyps file.

    Raises:
        DataError: malformed file, or an id with more than one hypothesis.
    """
    p = Path(path)
    out: dict[str, str] = {}
    for k, v in _load(p, "hyp").items():
        if len(v) != 1:
            raise DataError(f"id {k!r} has {len(v)} hypotheses; expected exactly one", path=p)
        out[k] = v[0]
    return out
