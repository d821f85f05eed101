"""Read run directories (or bare ``scores.json`` files) into one tidy pandas DataFrame.

The frame has one row per (config, env, split, seed, target, metric) with the columns
:data:`COLUMNS`; ``value`` is a fraction (tables multiply by 100) and ``NaN`` where the run
recorded ``null`` (metric unavailable, e.g. SPICE without CoreNLP). A cell that no run covers has
no row at all, so "unavailable" and "absent" stay distinguishable. See docs/design/report.md.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from vheval.errors import ConfigError, DataError
from vheval.jsonl import iter_jsonl
from vheval.seeds import SEED_LIMIT

__all__ = [
    "COLUMNS",
    "CONFIG_FIELDS",
    "SCHEMA_VERSION",
    "RunSource",
    "iter_records",
    "load_frame",
    "read_items",
    "read_scores",
    "resolve_source",
]

#: the run-directory schema this module reads (docs/design/interfaces.md, "Run directory")
SCHEMA_VERSION = 1

#: the fields of a run's config that identify a table configuration
CONFIG_FIELDS = ("sum", "apm", "objective", "regime")

#: tidy-frame columns, in order; ``run`` names the file a row came from
COLUMNS = (
    "env", "sum", "apm", "objective", "regime", "split", "seed",
    "target", "metric", "value", "n", "run",
)

_ROW_KEYS = ("env", "seed", "split", "target", "metric", "value", "n")
_KEY_COLUMNS = ("sum", "apm", "objective", "regime", "env", "split", "seed", "target", "metric")


@dataclass(frozen=True, slots=True)
class RunSource:
    """Where one side of a report or comparison lives on disk."""

    scores: Path
    """The ``scores.json`` file."""
    records: Path | None
    """``records.jsonl`` next to it, or ``None`` when only scores were given / exist."""
    run_dir: Path | None
    """The run directory, or ``None`` for a bare ``scores.json`` argument."""


def resolve_source(path: str | Path) -> RunSource:
    """Turn a CLI argument (run dir or ``scores.json``) into a :class:`RunSource`.

    Raises:
        ConfigError: the path does not exist or is neither a run dir nor a JSON file.
    """
    p = Path(path)
    if p.is_dir():
        scores = p / "scores.json"
        if not scores.is_file():
            raise ConfigError(
                f"{p}: expected a run directory holding scores.json, found none",
                hint="pass a directory written by `vheval run`, or its scores.json",
            )
        records = p / "records.jsonl"
        return RunSource(scores, records if records.is_file() else None, p)
    if p.is_file():
        if p.suffix != ".json":
            raise ConfigError(f"{p}: expected a run directory or a scores.json, got a {p.suffix} file")
        return RunSource(p, None, None)
    raise ConfigError(f"{p}: no such run directory or scores.json")


def _load_json(path: Path) -> Any:
    try:
        text = path.read_text(encoding="utf-8-sig")  # -sig: a leading BOM is not content
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror}", path=path) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", path=path) from None
    try:
        return json.loads(text)
    except RecursionError:
        raise DataError("JSON nested too deeply to read", path=path) from None
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON ({exc.msg}, column {exc.colno})", path=path,
                        line=exc.lineno) from None


def _check_version(obj: Any, path: Path, line: int | None = None) -> None:
    if not isinstance(obj, dict):
        raise DataError(f"expected a JSON object, got {type(obj).__name__}", path=path, line=line)
    version = obj.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DataError(
            f"expected schema_version {SCHEMA_VERSION}, got {version!r}",
            path=path, line=line,
            hint="regenerate the run with this vheval version (`vheval run`)",
        )


def _text(config: dict[str, Any], key: str, path: Path, default: str | None = None) -> str:
    value = config.get(key, default)
    if not isinstance(value, str) or not value:
        raise DataError(f"config.{key}: expected a non-empty string, got {value!r}", path=path)
    return value


def read_scores(path: str | Path) -> pd.DataFrame:
    """Read one ``scores.json`` into tidy rows (columns :data:`COLUMNS`).

    Raises:
        DataError: the file is unreadable, has another ``schema_version``, or a row is malformed
            (the message names the file and the row index).
    """
    path = Path(path)
    obj = _load_json(path)
    _check_version(obj, path)
    config = obj.get("config")
    if not isinstance(config, dict):
        raise DataError("expected a 'config' object", path=path)
    ident = {
        "sum": _text(config, "sum", path),
        "apm": _text(config, "apm", path),
        "objective": _text(config, "objective", path, "none"),
        "regime": _text(config, "regime", path, "none"),
    }
    rows = obj.get("rows")
    if not isinstance(rows, list):
        raise DataError("expected a 'rows' list", path=path)
    run = str(path.parent.name if path.name == "scores.json" else path)
    out: dict[str, list[Any]] = {c: [] for c in COLUMNS}
    for i, row in enumerate(rows):
        _check_row(row, i, path)
        value = row["value"]
        out["env"].append(str(row["env"]))
        out["split"].append(row["split"])
        out["seed"].append(int(row["seed"]))
        out["target"].append(row["target"])
        out["metric"].append(row["metric"])
        out["value"].append(math.nan if value is None else float(value))
        out["n"].append(int(row["n"]))
        for key, val in ident.items():
            out[key].append(val)
        out["run"].append(run)
    frame = _typed(pd.DataFrame(out, columns=list(COLUMNS)))
    scope = obj.get("cider_scope")
    frame.attrs["cider_scope"] = scope if isinstance(scope, str) else None
    return frame


def _check_row(row: Any, i: int, path: Path) -> None:
    where = f"rows[{i}]"
    if not isinstance(row, dict):
        raise DataError(f"{where}: expected an object, got {type(row).__name__}", path=path)
    missing = [k for k in _ROW_KEYS if k not in row]
    if missing:
        raise DataError(f"{where}: missing key(s) {', '.join(missing)}", path=path)
    for key in ("env", "split", "target", "metric"):
        if not isinstance(row[key], str) or not row[key]:
            raise DataError(f"{where}.{key}: expected a non-empty string, got {row[key]!r}",
                            path=path)
    for key in ("seed", "n"):
        if not isinstance(row[key], int) or isinstance(row[key], bool):
            raise DataError(f"{where}.{key}: expected an integer, got {row[key]!r}", path=path)
        if not 0 <= row[key] < SEED_LIMIT:
            raise DataError(f"{where}.{key}: expected 0 <= {key} < 2**32, got {row[key]!r}",
                            path=path)
    value = row["value"]
    if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                              or not math.isfinite(value)):
        raise DataError(f"{where}.value: expected a finite number or null, got {value!r}",
                        path=path)


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.astype({"seed": "int64", "n": "int64", "value": "float64"})
    return frame


def read_items(path: str | Path) -> dict[tuple[str, str], dict[tuple[str, int], float]]:
    """Sentence-level text scores of a ``scores.json`` (its optional ``items`` list).

    Returns ``(target, metric) -> {(episode_id, seed): value}``; empty when the file has none.

    Raises:
        DataError: an item is malformed (names the file and the index).
    """
    path = Path(path)
    obj = _load_json(path)
    _check_version(obj, path)
    raw = obj.get("items") or []
    if not isinstance(raw, list):
        raise DataError("expected 'items' to be a list", path=path)
    out: dict[tuple[str, str], dict[tuple[str, int], float]] = {}
    for i, item in enumerate(raw):
        if not (isinstance(item, dict) and isinstance(item.get("target"), str)
                and isinstance(item.get("metric"), str) and isinstance(item.get("seed"), int)
                and isinstance(item.get("value"), int | float)
                and not isinstance(item.get("value"), bool) and "episode_id" in item):
            raise DataError(f"items[{i}]: expected episode_id, seed, target, metric and a "
                            f"numeric value, got {item!r}"[:300], path=path)
        key = (item["target"], item["metric"])
        out.setdefault(key, {})[(str(item["episode_id"]), item["seed"])] = float(item["value"])
    return out


def iter_records(path: str | Path) -> Iterator[dict[str, Any]]:
    """Stream ``records.jsonl`` objects, checking each line's ``schema_version``.

    Raises:
        DataError: a line is not JSON or has another schema version (names file and line).
    """
    path = Path(path)
    for lineno, obj in iter_jsonl(path, what="records"):
        _check_version(obj, path, lineno)
        for key in ("episode_id", "env_id", "seed"):
            if key not in obj:
                raise DataError(f"record is missing {key!r}", path=path, line=lineno)
        if (not isinstance(obj["seed"], int) or isinstance(obj["seed"], bool)
                or not 0 <= obj["seed"] < SEED_LIMIT):
            raise DataError(f"record seed must be an integer with 0 <= seed < 2**32, got "
                            f"{obj['seed']!r}", path=path, line=lineno)
        if not isinstance(obj["env_id"], str) or not isinstance(obj["episode_id"], str | int):
            raise DataError("record env_id must be a string and episode_id a string or "
                            "integer", path=path, line=lineno)
        yield obj


def load_frame(paths: Sequence[str | Path]) -> pd.DataFrame:
    """Read many run dirs / ``scores.json`` files into one tidy frame.

    Raises:
        ConfigError: no paths, or a path is neither a run dir nor a scores file.
        DataError: a file is malformed, or two files hold the same cell (names both).
    """
    if not paths:
        raise ConfigError("expected at least one run directory or scores.json")
    sources = [resolve_source(p) for p in paths]
    frames = [read_scores(s.scores) for s in sources]
    for frame, source in zip(frames, sources, strict=True):
        frame["run"] = str(source.run_dir or source.scores)
    frame = pd.concat(frames, ignore_index=True)
    dup = frame.duplicated(list(_KEY_COLUMNS), keep=False)
    if dup.any():
        clash = frame.loc[dup]
        first = clash.iloc[0]
        files = sorted(set(clash.loc[(clash[list(_KEY_COLUMNS)] == first[list(_KEY_COLUMNS)])
                                     .all(axis=1), "run"]))
        cell = ", ".join(f"{k}={first[k]}" for k in _KEY_COLUMNS)
        raise DataError(
            f"the same cell ({cell}) appears more than once in: {', '.join(files)}",
            path=files[0],
            hint="pass each configuration and seed once (different run names for repeats)",
        )
    frame = _typed(frame)
    scopes = sorted({f.attrs["cider_scope"] for f in frames if f.attrs.get("cider_scope")})
    frame.attrs["cider_scope"] = ", ".join(scopes) if scopes else None
    return frame
