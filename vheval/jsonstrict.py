"""Duplicate keys in JSON data are an error, with file and line.

``json`` and ``orjson`` both keep the last of repeated keys: ``{"a": [...], "a": [...]}`` then
silently scores one list, not the other (issue 22, item 9). :func:`check_unique_keys` runs
after whichever parser a reader uses, so the check adds little time. It counts the parsed
key-value pairs and compares them with the ``:`` characters in the text. Every pair has one,
so equal counts prove there is no duplicate. When ``:`` also occurs inside strings, the file is
parsed again with an ``object_pairs_hook`` that is exact. Only then is the duplicate located,
for the message.

Strings are never parsed as JSON here. An EAI ``llm_output`` string, for example, whose repeated
keys are model output, is left to the code that reads it.
"""

from __future__ import annotations

import json
import json.decoder
import json.scanner
from typing import Any

from vheval.errors import DataError

__all__ = ["check_unique_keys", "loads"]


class _Duplicate(ValueError):
    def __init__(self, key: str, start: int) -> None:
        super().__init__(key)
        self.key = key
        self.start = start


def _count_pairs(obj: Any) -> int:
    """Key-value pairs in all objects of a parsed value (iterative: no recursion limit)."""
    n = 0
    stack = [obj]
    pop, push = stack.pop, stack.append
    while stack:
        item = pop()
        if type(item) is dict:
            n += len(item)
            for v in item.values():
                if type(v) is dict or type(v) is list:
                    push(v)
        elif type(item) is list:
            for v in item:
                if type(v) is dict or type(v) is list:
                    push(v)
    return n


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _Duplicate(key, -1)
            seen.add(key)
    return out


def _locate(text: str) -> tuple[str, int] | None:
    """(duplicate key, 1-based line of its second occurrence), by a pure-Python parse that
    knows where each object starts."""
    found: list[tuple[str, int]] = []

    def parse_object(s_and_end: tuple[str, int], strict: bool, scan_once: Any,
                     object_hook: Any, object_pairs_hook: Any, memo: Any = None) -> Any:
        s, end = s_and_end
        pairs, new_end = json.decoder.JSONObject(  # type: ignore[attr-defined]
            s_and_end, strict, scan_once, None, lambda p: p, memo)
        keys = [k for k, _ in pairs]
        dup = next((k for i, k in enumerate(keys) if k in keys[:i]), None)
        if dup is not None:
            found.append((dup, _second_key_line(s, end - 1, new_end, dup)))
            raise _Duplicate(dup, end - 1)
        return dict(pairs), new_end

    decoder = json.JSONDecoder()
    decoder.parse_object = parse_object  # type: ignore[attr-defined]
    decoder.scan_once = json.scanner.py_make_scanner(decoder)  # type: ignore[attr-defined]
    try:
        decoder.decode(text)
    except (_Duplicate, ValueError, RecursionError):
        pass
    return found[0] if found else None


def _second_key_line(s: str, start: int, end: int, key: str) -> int:
    """Line of the second top-level occurrence of ``key`` in the object ``s[start:end]``."""
    depth = 0
    i = start
    hits = 0
    while i < end:
        ch = s[i]
        if ch == '"':
            j = i + 1
            while s[j] != '"':
                j += 2 if s[j] == "\\" else 1
            token = s[i:j + 1]
            k = j + 1
            while k < end and s[k] in " \t\r\n":
                k += 1
            if depth == 1 and k < end and s[k] == ":" and json.loads(token) == key:
                hits += 1
                if hits == 2:
                    return s.count("\n", 0, i) + 1
            i = j + 1
            continue
        if ch in "{[":
            depth += 1
        elif ch in "}]":
            depth -= 1
        i += 1
    return s.count("\n", 0, start) + 1


def check_unique_keys(text: str | bytes, parsed: Any, *, path: str | Any,
                      line: int | None = None, what: str = "JSON") -> None:
    """Raise :class:`DataError` when ``text`` (already parsed into ``parsed``) repeats a key in
    one object.

    Args:
        line: the line ``text`` is (JSON Lines); default: the line is located in ``text``.
        what: what the input is, for the message.
    """
    colons = text.count(b":") if isinstance(text, bytes) else text.count(":")
    if _count_pairs(parsed) == colons:
        return
    source = text.decode("utf-8-sig", "surrogateescape") if isinstance(text, bytes) else text
    try:
        json.loads(source, object_pairs_hook=_unique)
        return
    except _Duplicate as exc:
        key = exc.key
    except (ValueError, RecursionError):
        return  # the caller's parser accepted it; nothing more to say here
    located = _locate(source)
    where = line if line is not None else (located[1] if located else None)
    raise DataError(
        f"key {key!r} appears twice in one object of this {what}; JSON readers keep only the "
        "last one, so the data would silently change",
        path=path, line=where,
        hint="remove or rename the repeated key (each id, field or setting appears once)")


def loads(text: str | bytes, *, path: str | Any, line: int | None = None,
          what: str = "JSON") -> Any:
    """``json.loads`` that refuses duplicate keys (:func:`check_unique_keys`)."""
    obj = json.loads(text)
    check_unique_keys(text, obj, path=path, line=line, what=what)
    return obj
